//! Any serial arm (SPEC §7): a chain of 1 to 7 revolute joints described by
//! standard Denavit–Hartenberg parameters, its kinematics and dynamics, the
//! pre-work checks, one simulation and the 8-lane kernel that runs a
//! candidate's tolerance corners, and the orthogonal array chosen from the
//! number of noise factors. Pure physics: no problem files, no transport.

pub mod aba;
pub mod array;
pub mod body;
pub mod checks;
pub mod corners;
pub mod crba;
mod dispatch;
pub mod dynamics;
pub mod kinematics;
pub mod lanes;
pub mod model;
pub mod plan;
pub mod rnea;
pub mod simulate;
pub mod spatial;
pub mod spec;
mod unroll;

pub use array::OrthogonalArray;
pub use body::{link_inertia, LinkInertia};
pub use checks::{euler_check, mass_matrix_check, EulerCheck, MassMatrixCheck};
pub use corners::{run_chain, run_chains, CornerError, NoiseFactor};
pub use dynamics::{articulated_pivots, energy, forward_dynamics, inverse_dynamics, mass_matrix};
pub use kinematics::{distance, forward_kinematics, inverse_kinematics, jacobian, IkError, IkSolution};
pub use lanes::Lanes;
pub use model::LaneModel;
pub use plan::{ChainTask, Endpoints, Plan, PlanError};
pub use simulate::{
    simulate, simulate_eight, simulate_observed, simulate_runs, simulate_runs_on, simulate_with, FdAlgorithm, Outcome,
    RunNoise, SimulationError, KERNEL_FD, LANES,
};
pub use spec::{Body, Chain, ChainError, Link, Parameter, ParameterKey, MAX_JOINTS};
