//! How one robot design is costed: kinematics, dynamics, trajectories, the
//! torque disturbance, one corner simulation, the L8 corners and the robust
//! cost. Knows nothing about optimizers.

pub mod build_id;
pub mod chain;
pub mod chain_cost;
pub mod constraints;
pub mod corners;
pub mod cost;
pub mod disturbance;
pub mod dynamics;
pub mod estimator;
pub mod kernel;
pub mod kinematics;
pub mod montecarlo;
pub mod planar_cost;
#[cfg(feature = "serve")]
pub mod serve;
pub mod simulation;
pub mod stats;
pub mod trajectory;
pub mod trig;

pub use build_id::MODEL_BUILD_ID;
pub use constraints::Feasibility;
pub use cost::{mean_error, CostModel, Evaluation};
pub use dynamics::Arm;
pub use estimator::{objective_value, sn_db};
pub use simulation::{simulate, simulate_observed, CommandPlan, Outcome, StepRecord, Unreachable};
