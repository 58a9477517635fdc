//! How one robot design is costed: the two kinds of arm (the study's
//! planar 2R in `planar/`, any serial chain in `chain/` over the kernel
//! crate), the torque disturbance, the estimators of the robust cost and
//! the cost itself, Monte Carlo. Knows nothing about optimizers.

pub mod build_id;
pub mod chain;
pub mod cost;
pub mod disturbance;
pub mod estimator;
pub mod feasibility;
pub mod montecarlo;
pub mod planar;
pub mod scheme;
#[cfg(feature = "serve")]
pub mod serve;
pub mod stats;
pub use robopt_kernel as kernel;
pub use robopt_kernel::trig;

pub use build_id::MODEL_BUILD_ID;
pub use cost::{mean_error, CostModel, Evaluation};
pub use estimator::{objective_value, sn_db};
pub use feasibility::Feasibility;
pub use planar::dynamics::Arm;
pub use planar::simulation::{simulate, simulate_observed, CommandPlan, Outcome, StepRecord, Unreachable};
