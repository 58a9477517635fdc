//! What crosses a robopt process boundary: the problem definition (task,
//! bounds, tolerances, disturbance, simulation settings), the design vector,
//! the fixed-layout messages of the worker pool, its service names and the
//! one function that opens them.

pub mod control;
pub mod design;
pub mod dh;
pub mod error;
#[cfg(feature = "transport")]
pub mod messages;
pub mod paper;
pub mod planar;
pub mod pose;
pub mod problem;
#[cfg(feature = "transport")]
pub mod remote;
pub mod robust;
#[cfg(feature = "transport")]
pub mod services;
#[cfg(feature = "transport")]
pub mod tls_events;

pub use control::{Control, ControlKind, ErrorMeasure, Integrator};
pub use design::{Design, DesignError};
pub use dh::DhProblem;
pub use error::ProblemError;
pub use planar::{Bounds, Disturbance, PlanarProblem, SimulationSettings, Task, Tolerance, Trajectory};
pub use pose::Pose;
pub use problem::Problem;
pub use robust::{Estimator, Objective, Redraw, Robust};
#[cfg(feature = "transport")]
pub use services::PROTOCOL_VERSION;
