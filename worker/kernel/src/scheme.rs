//! How a run is simulated (docs/model.md §8): the controller evaluated once
//! per period dt and held over it, the integrator and its substeps within
//! the period, the hold at the destination, and whether the path is
//! measured. The default is the study's: open loop, one explicit Euler
//! step per period, no hold, the end point only.

/// What drives the joints over a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Controller {
    /// `u_k = τ_ff,k`: the nominal feed-forward alone.
    #[default]
    OpenLoop,
    /// `u_k = τ_ff,k + Kp ∘ (q_d,k − q_k) + Kd ∘ (q̇_d,k − q̇_k)`, with each
    /// run's gains (`Link::kp`, `Link::kd`).
    Pd,
}

/// How the arm is integrated over a period, in `substeps` steps of
/// `h = dt / substeps` with the period's torque held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// `q ← q + h q̇`, `q̇ ← q̇ + h f(q, q̇)`, both from the old state.
    #[default]
    Euler,
    /// `q̇ ← q̇ + h f(q, q̇)`, then `q ← q + h q̇` with the new q̇.
    SemiImplicit,
    /// The classical fourth-order Runge–Kutta step on `x = (q, q̇)`.
    Rk4,
}

impl Integrator {
    /// Forward-dynamics evaluations per substep.
    pub fn stages(self) -> usize {
        match self {
            Integrator::Euler | Integrator::SemiImplicit => 1,
            Integrator::Rk4 => 4,
        }
    }
}

/// The simulation's settings beside the period dt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scheme {
    pub controller: Controller,
    pub integrator: Integrator,
    /// s ≥ 1.
    pub substeps: u32,
    /// M = round(settle/dt) hold periods at q_f after the motion, s.
    pub settle_s: f64,
    /// Whether each run measures its path as well as its end
    /// (`Outcome::path_rms_m`, `path_max_m`).
    pub track_path: bool,
}

impl Scheme {
    /// Anything beyond one Euler step a period without the path (the
    /// kernel's loops of the study's integration run that alone; the
    /// controller and the hold are in both).
    pub fn is_general(&self) -> bool {
        self.integrator != Integrator::Euler || self.substeps != 1 || self.track_path
    }
}

impl Default for Scheme {
    fn default() -> Self {
        Scheme {
            controller: Controller::OpenLoop,
            integrator: Integrator::Euler,
            substeps: 1,
            settle_s: 0.0,
            track_path: false,
        }
    }
}
