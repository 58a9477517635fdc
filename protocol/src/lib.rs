//! What crosses a robopt process boundary: the problem definition (task,
//! bounds, tolerances, disturbance, simulation settings), the design vector,
//! and (with the worker pool) the fixed-layout messages and service names.

pub mod design;
pub mod error;
pub mod paper;
pub mod problem;

pub use design::{Design, DesignError};
pub use error::ProblemError;
pub use problem::{Bounds, Disturbance, Problem, SimulationSettings, Task, Tolerance, Trajectory};
