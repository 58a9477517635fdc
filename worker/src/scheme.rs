//! The kernel's [`Scheme`] of a problem's `[control]`, `[simulation]
//! integrator, substeps` and `[task] settle, error` (docs/model.md §8).

use robopt_kernel::scheme::{Controller, Integrator, Scheme};
use robopt_protocol::control::{ControlKind, ErrorMeasure};
use robopt_protocol::Problem;

/// The scheme of a problem's settings; `track_path` where its error
/// measure is a path's, or where the caller wants every measure.
pub fn scheme(
    kind: ControlKind,
    integrator: robopt_protocol::Integrator,
    substeps: u32,
    settle_s: f64,
    measure: ErrorMeasure,
    every_measure: bool,
) -> Scheme {
    Scheme {
        controller: match kind {
            ControlKind::OpenLoop => Controller::OpenLoop,
            ControlKind::Pd => Controller::Pd,
        },
        integrator: match integrator {
            robopt_protocol::Integrator::Euler => Integrator::Euler,
            robopt_protocol::Integrator::SemiImplicit => Integrator::SemiImplicit,
            robopt_protocol::Integrator::Rk4 => Integrator::Rk4,
        },
        substeps,
        settle_s,
        track_path: every_measure || matches!(measure, ErrorMeasure::PathRms | ErrorMeasure::PathMax),
    }
}

/// [`scheme`] of a problem.
pub fn scheme_of(problem: &Problem, every_measure: bool) -> Scheme {
    scheme(
        problem.control().kind,
        problem.integrator(),
        problem.substeps(),
        problem.settle(),
        problem.error_measure(),
        every_measure,
    )
}

/// [`scheme`] of a planar problem.
pub fn scheme_of_planar(problem: &robopt_protocol::PlanarProblem, every_measure: bool) -> Scheme {
    scheme(
        problem.control.kind,
        problem.simulation.integrator,
        problem.simulation.substeps,
        problem.task.settle,
        problem.task.error,
        every_measure,
    )
}
