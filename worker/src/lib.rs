//! How one robot design is costed: kinematics, dynamics, trajectories, the
//! torque disturbance, one corner simulation, the L8 corners and the robust
//! cost. Knows nothing about optimizers.

pub mod chain;
pub mod constraints;
pub mod corners;
pub mod cost;
pub mod disturbance;
pub mod dynamics;
pub mod kernel;
pub mod kinematics;
pub mod montecarlo;
pub mod remote;
pub mod serve;
pub mod simulation;
pub mod trajectory;
pub mod trig;

pub use constraints::Feasibility;
pub use cost::{mean_error, CostModel, Evaluation};
pub use dynamics::Arm;
pub use simulation::{simulate, simulate_observed, CommandPlan, Outcome, StepRecord, Unreachable};
