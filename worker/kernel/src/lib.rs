//! The simulation kernels of robopt (docs/model.md §7–§8): a serial chain of
//! 1 to 7 revolute joints in Denavit–Hartenberg parameters, its kinematics
//! and recursive dynamics written once over SIMD lanes ([`Lanes`]), the
//! command plan of a nominal chain, and the time loop that simulates 8 runs
//! of a candidate at once on AVX-512, AVX2+FMA or baseline x86-64 ([`Isa`]),
//! each lane with the bits of the one-lane path on every instruction set.
//!
//! What the compiler instantiates is chosen: the 8-lane time loop and
//! command fill per joint count (1 … 7) and vector instruction set, the hot
//! path; and one plain path for any joint count on one lane, for the scalar
//! API, checks, figures and processors without AVX2. Pure physics: no
//! problem files, no transport, no random numbers.

pub mod aba;
pub mod body;
pub mod crba;
mod dispatch;
pub mod divergence;
pub mod dynamics;
pub mod isa;
pub mod kinematics;
pub mod lanes;
pub mod model;
pub mod plan;
pub mod rnea;
pub mod scheme;
pub mod simulate;
pub mod spatial;
pub mod spec;
#[cfg(test)]
mod testing;
pub mod time_law;
pub mod trig;
mod unroll;

// So that `testing.rs` names the crate alike from the unit tests and from
// the integration tests that include it.
extern crate self as robopt_kernel;

pub use body::{link_inertia, LinkInertia};
pub use divergence::{diverged, DIVERGED_RATE_RAD_S, DIVERGED_TURN_RAD};
pub use dynamics::{articulated_pivots, energy, forward_dynamics, inverse_dynamics, mass_matrix};
pub use isa::{Isa, ISA_VARIABLE};
pub use kinematics::{distance, forward_kinematics, inverse_kinematics, jacobian, IkError, IkSolution};
pub use lanes::Lanes;
pub use model::LaneModel;
pub use plan::{ChainTask, Endpoints, Plan, PlanError};
pub use scheme::{Controller, Integrator, Scheme};
pub use simulate::{
    simulate, simulate_eight, simulate_observed, simulate_runs, simulate_runs_on, simulate_with, FdAlgorithm, Outcome,
    RunNoise, SimulationError, KERNEL_FD, LANES,
};
pub use spec::{Body, Chain, ChainError, Link, Parameter, ParameterKey, MAX_JOINTS};
pub use time_law::{time_law, TimeLaw};
