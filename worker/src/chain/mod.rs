//! Any serial arm (docs/model.md §7): the kernel's chain
//! ([`robopt_kernel`]: its kinematics, dynamics, command plan and the
//! 8-lane time loop), the pre-work checks, and the orthogonal array chosen
//! from the number of noise factors with the runs it gives. Pure physics:
//! no problem files, no transport.

pub mod array;
pub mod checks;
pub mod corners;
pub mod cost;

pub use robopt_kernel::{aba, body, crba, dynamics, kinematics, lanes, model, plan, rnea, simulate, spatial, spec};

pub use array::OrthogonalArray;
pub use checks::{
    euler_check, mass_matrix_check, stability_check, stable_gain_scale, stable_period, EulerCheck, MassMatrixCheck,
    StabilityCheck,
};
pub use corners::{run_chain, run_chains, CornerError, NoiseFactor};
pub use robopt_kernel::{
    articulated_pivots, distance, energy, forward_dynamics, forward_kinematics, inverse_dynamics, inverse_kinematics,
    jacobian, link_inertia, mass_matrix, simulate_eight, simulate_observed, simulate_runs, simulate_runs_on,
    simulate_with, Body, Chain, ChainError, ChainTask, Endpoints, FdAlgorithm, IkError, IkSolution, LaneModel, Lanes,
    Link, LinkInertia, Outcome, Parameter, ParameterKey, Plan, PlanError, RunNoise, SimulationError, KERNEL_FD, LANES,
    MAX_JOINTS,
};
