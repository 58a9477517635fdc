//! The study's planar 2R arm (docs/model.md §2), `[arm] kind = "planar-2r"`:
//! its closed-form dynamics and kinematics, trajectories, the constraint
//! check, the L8 corners, one simulation, the 8-lane kernel that runs a
//! candidate's corners at once, and its cost.

pub mod constraints;
pub mod corners;
pub mod cost;
pub mod dynamics;
pub mod kinematics;
pub mod lanes;
pub mod simulation;
pub mod trajectory;
