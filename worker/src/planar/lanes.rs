//! The planar arm's simulation (docs/model.md §2, §8) for N arms at once
//! (the corners of one candidate), one arm per lane, so the compiler keeps
//! each state variable in one SIMD register; `simulation.rs`'s one run is
//! its one-lane instance.
//!
//! Every lane evaluates the expressions of `Arm::forward_dynamics` in the
//! same order with the same [`sincos`], using only IEEE
//! additions, multiplications, divisions, bit operations and the fused
//! multiply-adds written out as `mul_add` (Rust fuses nothing by itself; a
//! `mul_add` rounds once, whether the processor's FMA or libm's `fma` does
//! it), so a lane's bits equal the scalar simulation's and do not depend on
//! which instruction set ran: AVX-512, AVX2 or baseline x86-64, chosen at
//! run time.

use nalgebra::Vector2;
use robopt_protocol::{Design, SimulationSettings};

pub use robopt_kernel::isa::{Isa, ISA_VARIABLE};

use robopt_kernel::scheme::{Controller, Integrator};

use crate::planar::dynamics::Arm;
use crate::planar::kinematics::{distance, forward_kinematics};
use crate::planar::simulation::CommandPlan;
use crate::planar::trajectory::JointTrajectory;
use crate::trig::sincos;

/// The constants of N built arms, one per lane (see [`Arm`]).
#[derive(Debug, Clone, Copy)]
pub struct LaneArms<const N: usize> {
    pub l1: [f64; N],
    pub l2: [f64; N],
    inertia_11: [f64; N],
    coupling: [f64; N],
    half_coupling: [f64; N],
    inertia_22: [f64; N],
    gravity_1: [f64; N],
    gravity_2: [f64; N],
    friction: [f64; 2],
    /// Each lane's PD gains per joint: Kp (N·m/rad), Kd (N·m·s/rad).
    kp: [[f64; N]; 2],
    kd: [[f64; N]; 2],
}

impl<const N: usize> LaneArms<N> {
    /// Lane l is `designs[l]`, without gains.
    pub fn new(designs: &[Design; N], settings: &SimulationSettings) -> Self {
        LaneArms::of(&designs.map(|d| Arm::new(d, settings)))
    }

    /// Lane l is `arms[l]`, its gains included.
    pub fn of(arms: &[Arm; N]) -> Self {
        LaneArms {
            kp: [arms.map(|a| a.kp[0]), arms.map(|a| a.kp[1])],
            kd: [arms.map(|a| a.kd[0]), arms.map(|a| a.kd[1])],
            l1: arms.map(|a| a.l1),
            l2: arms.map(|a| a.l2),
            inertia_11: arms.map(|a| a.inertia_11),
            coupling: arms.map(|a| a.coupling),
            half_coupling: arms.map(|a| a.half_coupling),
            inertia_22: arms.map(|a| a.inertia_22),
            gravity_1: arms.map(|a| a.gravity_1),
            gravity_2: arms.map(|a| a.gravity_2),
            friction: arms[0].friction,
        }
    }
}

/// Where the N experiments ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneOutcome<const N: usize> {
    /// θ1, θ2 per lane, rad.
    pub final_q: [[f64; N]; 2],
    /// θ̇1, θ̇2 per lane, rad/s.
    pub final_qd: [[f64; N]; 2],
    /// x, y per lane, m.
    pub final_position: [[f64; N]; 2],
    /// Final positional error per lane, m.
    pub final_error_m: [f64; N],
    /// With the plan's `track_path` (NaN otherwise), per lane:
    /// `sqrt(mean_{k=1…N+M} ‖FK(actual; q_k) − p_d,k‖²)` and the largest of
    /// those distances, m.
    pub path_rms_m: [f64; N],
    pub path_max_m: [f64; N],
}

impl<const N: usize> LaneOutcome<N> {
    /// Each lane's final error, m, or +∞ where its simulation diverged
    /// ([`robopt_kernel::diverged`]) — the errors a cost uses.
    pub fn errors(&self, plan: &CommandPlan) -> [f64; N] {
        std::array::from_fn(|l| {
            let q = [self.final_q[0][l], self.final_q[1][l]];
            let qd = [self.final_qd[0][l], self.final_qd[1][l]];
            if robopt_kernel::diverged(plan.start_q.as_slice(), &q, &qd) {
                f64::INFINITY
            } else {
                self.final_error_m[l]
            }
        })
    }
}

/// The torque disturbance of N lanes, laid out for the kernel: entry
/// `(k·2 + j)·N + l` is n_k of joint j in lane l.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LaneNoise {
    pub values: Vec<f64>,
}

impl LaneNoise {
    /// From one realisation per lane, each one entry per step.
    pub fn from_lanes<const N: usize>(lanes: &[&[[f64; 2]]; N]) -> LaneNoise {
        let mut noise = LaneNoise::default();
        noise.resize(lanes.first().map_or(0, |l| l.len()), N);
        for (l, lane) in lanes.iter().enumerate() {
            noise.set_lane(N, l, lane);
        }
        noise
    }

    /// Room for `steps` steps of `lanes` lanes (reusing the buffer).
    pub fn resize(&mut self, steps: usize, lanes: usize) {
        self.values.resize(steps * 2 * lanes, 0.0);
    }

    /// Lane `lane` of `lanes` becomes `realisation` (step-major: joint 1,
    /// joint 2 of each step).
    pub fn set_lane_flat(&mut self, lanes: usize, lane: usize, realisation: &[f64]) {
        for (k, n) in realisation.chunks_exact(2).enumerate() {
            self.values[(k * 2) * lanes + lane] = n[0];
            self.values[(k * 2 + 1) * lanes + lane] = n[1];
        }
    }

    /// Lane `lane` of `lanes` becomes `realisation` (one entry per step).
    pub fn set_lane(&mut self, lanes: usize, lane: usize, realisation: &[[f64; 2]]) {
        for (k, n) in realisation.iter().enumerate() {
            self.values[(k * 2) * lanes + lane] = n[0];
            self.values[(k * 2 + 1) * lanes + lane] = n[1];
        }
    }
}

/// Runs N experiments: the plan's commanded torque plus the lane's
/// disturbance drives each lane's arm, with explicit Euler.
pub fn simulate_lanes<const N: usize>(
    plan: &CommandPlan,
    arms: &LaneArms<N>,
    noise: Option<&LaneNoise>,
) -> LaneOutcome<N> {
    simulate_lanes_on(Isa::detect(), plan, arms, noise)
}

/// [`simulate_lanes`] on a given instruction set (for tests and benches).
///
/// # Panics
/// If `isa` is not supported by this processor ([`Isa::is_supported`]), or
/// `noise` is given and not `plan.steps()` long.
pub fn simulate_lanes_on<const N: usize>(
    isa: Isa,
    plan: &CommandPlan,
    arms: &LaneArms<N>,
    noise: Option<&LaneNoise>,
) -> LaneOutcome<N> {
    if let Some(noise) = noise {
        assert_eq!(
            noise.values.len(),
            plan.steps() * 2 * N,
            "a disturbance needs one entry per step, joint and lane"
        );
    }
    let noise = noise.map(|n| n.values.as_slice());
    assert!(isa.is_supported(), "{} is not available on this processor", isa.name());
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the processor supports AVX-512F (asserted above).
        Isa::Avx512 => unsafe { lanes_avx512(plan, arms, noise) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the processor supports AVX2 and FMA (asserted above).
        Isa::Avx2 => unsafe { lanes_avx2(plan, arms, noise) },
        _ => lanes(plan, arms, noise, &mut ()),
    }
}

/// What the time loop shows of each period before it is taken (lane 0 of a
/// one-lane loop, for `simulation::simulate_observed`; nothing in the
/// kernel's loops, where `()` compiles away): the step, q_k, q̇_k and τa_k.
pub(crate) trait Observer {
    fn step(&mut self, k: usize, q: [f64; 2], qd: [f64; 2], tau: [f64; 2]);
}

impl Observer for () {
    #[inline(always)]
    fn step(&mut self, _: usize, _: [f64; 2], _: [f64; 2], _: [f64; 2]) {}
}

/// One run through the one-lane instance, shown to `observer`; `noise` is
/// n_k of joint j at `2k + j` (the one-lane layout of [`LaneNoise`]).
pub(crate) fn observed_lane(
    plan: &CommandPlan,
    arm: &LaneArms<1>,
    noise: Option<&[f64]>,
    observer: &mut dyn Observer,
) -> LaneOutcome<1> {
    lanes(plan, arm, noise, &mut Dyn(observer))
}

struct Dyn<'a>(&'a mut dyn Observer);

impl Observer for Dyn<'_> {
    fn step(&mut self, k: usize, q: [f64; 2], qd: [f64; 2], tau: [f64; 2]) {
        self.0.step(k, q, qd, tau)
    }
}

/// Fills `out[k]` with `ID(arm; q(t), q̇(t), q̈(t))` at `t = k·dt` along
/// `trajectory`: every step is independent, so the loop is vectorised over
/// time on the best instruction set (same bits on every one).
pub fn commanded_torque(trajectory: &JointTrajectory, arm: &Arm, dt: f64, out: &mut [Vector2<f64>]) {
    #[inline(always)]
    fn fill(trajectory: &JointTrajectory, arm: &Arm, dt: f64, out: &mut [Vector2<f64>]) {
        for (k, slot) in out.iter_mut().enumerate() {
            let (q, qd, qdd) = trajectory.sample(k as f64 * dt);
            *slot = arm.inverse_dynamics(q, qd, qdd);
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn fill_avx512(trajectory: &JointTrajectory, arm: &Arm, dt: f64, out: &mut [Vector2<f64>]) {
        fill(trajectory, arm, dt, out)
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fill_avx2(trajectory: &JointTrajectory, arm: &Arm, dt: f64, out: &mut [Vector2<f64>]) {
        fill(trajectory, arm, dt, out)
    }
    match Isa::detect() {
        // SAFETY: detect() reported the feature.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { fill_avx512(trajectory, arm, dt, out) },
        // SAFETY: detect() reported the feature.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { fill_avx2(trajectory, arm, dt, out) },
        _ => fill(trajectory, arm, dt, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn lanes_avx512<const N: usize>(
    plan: &CommandPlan,
    arms: &LaneArms<N>,
    noise: Option<&[f64]>,
) -> LaneOutcome<N> {
    lanes(plan, arms, noise, &mut ())
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lanes_avx2<const N: usize>(plan: &CommandPlan, arms: &LaneArms<N>, noise: Option<&[f64]>) -> LaneOutcome<N> {
    lanes(plan, arms, noise, &mut ())
}

/// `q̈ = FD(arm of lane l; q, q̇, τ)`: `Arm::forward_dynamics`'s
/// expressions in its order (the mass matrix, the bias torque, Cramer's
/// rule).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn forward_dynamics<const N: usize>(
    arms: &LaneArms<N>,
    l: usize,
    q: [f64; 2],
    qd: [f64; 2],
    tau: [f64; 2],
) -> [f64; 2] {
    let [b1, b2] = arms.friction;
    let (s1, c1) = sincos(q[0]);
    let (s2, c2) = sincos(q[1]);
    // Arm::mass_matrix
    let m11 = arms.coupling[l].mul_add(c2, arms.inertia_11[l]);
    let m12 = arms.half_coupling[l].mul_add(c2, arms.inertia_22[l]);
    let m22 = arms.inertia_22[l];
    // Arm::bias_torque
    let h = arms.half_coupling[l] * s2;
    let c12 = c1.mul_add(c2, -(s1 * s2));
    let g2 = arms.gravity_2[l] * c12;
    let g1 = arms.gravity_1[l].mul_add(c1, g2);
    let coriolis = (-2.0 * h * qd[0]).mul_add(qd[1], -(h * qd[1]) * qd[1]);
    let bias1 = b1.mul_add(qd[0], coriolis + g1);
    let bias2 = b2.mul_add(qd[1], (h * qd[0]).mul_add(qd[0], g2));
    // Arm::forward_dynamics (Cramer's rule)
    let rhs1 = tau[0] - bias1;
    let rhs2 = tau[1] - bias2;
    let det = m11.mul_add(m22, -(m12 * m12));
    [
        m22.mul_add(rhs1, -(m12 * rhs2)) / det,
        m11.mul_add(rhs2, -(m12 * rhs1)) / det,
    ]
}

/// For each period k = 0 … N+M−1 (docs/model.md §8), in every lane: the
/// control `u = τ_ff,k` (open loop) or `τ_ff,k + Kp ∘ (q_d,k − q_k) +
/// Kd ∘ (q̇_d,k − q̇_k)` (PD, each product one fused multiply-add), clamped
/// to ±torque_limit; `τa = u + n_k` held over the period; the arm
/// integrated over it in s steps of `h = dt/s`, each evaluating
/// `FD(arm; q, q̇, τa)` once (Euler, semi-implicit) or four times (RK4);
/// with `track_path`, `‖FK(arm; q_{k+1}) − p_d,k+1‖` summed in squares and
/// maximised. Open loop, Euler, s = 1 is the study's
/// `q_{k+1} = q_k + dt·q̇_k`, `q̇_{k+1} = q̇_k + dt·q̈`.
#[inline(always)]
fn lanes<const N: usize, O: Observer>(
    plan: &CommandPlan,
    arms: &LaneArms<N>,
    noise: Option<&[f64]>,
    observer: &mut O,
) -> LaneOutcome<N> {
    let scheme = plan.scheme;
    // The study's integration (one Euler step a period, the end only) in
    // a loop of its own: the general one, with its substeps and stages
    // around the lanes, keeps the state out of registers (measured 10–20 %
    // slower on it).
    if scheme.integrator == Integrator::Euler && scheme.substeps == 1 && !scheme.track_path {
        time_loop::<N, O, false>(plan, arms, noise, observer)
    } else {
        time_loop::<N, O, true>(plan, arms, noise, observer)
    }
}

/// [`lanes`]' loop; `GENERAL` false for one Euler step a period without the
/// path.
#[inline(always)]
fn time_loop<const N: usize, O: Observer, const GENERAL: bool>(
    plan: &CommandPlan,
    arms: &LaneArms<N>,
    noise: Option<&[f64]>,
    observer: &mut O,
) -> LaneOutcome<N> {
    let scheme = plan.scheme;
    let pd = scheme.controller == Controller::Pd;
    let integrator = scheme.integrator;
    let substeps = scheme.substeps.max(1);
    let h = plan.dt / f64::from(substeps);
    let (half_h, sixth_h) = (0.5 * h, h / 6.0);
    let track = GENERAL && scheme.track_path && plan.desired_path.len() == plan.steps();
    let mut q1 = [plan.start_q[0]; N];
    let mut q2 = [plan.start_q[1]; N];
    let mut qd1 = [0.0; N];
    let mut qd2 = [0.0; N];
    let (mut path_squares, mut path_max) = ([0.0; N], [0.0; N]);
    for (k, commanded) in plan.commanded_torque.iter().enumerate() {
        let mut u1 = [commanded[0]; N];
        let mut u2 = [commanded[1]; N];
        if pd {
            let [d1, d2, dd1, dd2] = plan.desired_state[k];
            for l in 0..N {
                u1[l] = arms.kp[0][l].mul_add(d1 - q1[l], u1[l]);
                u1[l] = arms.kd[0][l].mul_add(dd1 - qd1[l], u1[l]);
                u2[l] = arms.kp[1][l].mul_add(d2 - q2[l], u2[l]);
                u2[l] = arms.kd[1][l].mul_add(dd2 - qd2[l], u2[l]);
            }
        }
        if let Some([limit1, limit2]) = plan.torque_limit {
            for l in 0..N {
                u1[l] = clamp_magnitude(u1[l], limit1);
                u2[l] = clamp_magnitude(u2[l], limit2);
            }
        }
        let (mut tau1, mut tau2) = (u1, u2);
        if let Some(noise) = noise {
            let step = &noise[k * 2 * N..(k + 1) * 2 * N];
            for l in 0..N {
                tau1[l] = u1[l] + step[l];
                tau2[l] = u2[l] + step[N + l];
            }
        }
        observer.step(k, [q1[0], q2[0]], [qd1[0], qd2[0]], [tau1[0], tau2[0]]);
        if !GENERAL {
            for l in 0..N {
                let [qdd1, qdd2] = forward_dynamics(arms, l, [q1[l], q2[l]], [qd1[l], qd2[l]], [tau1[l], tau2[l]]);
                q1[l] = h.mul_add(qd1[l], q1[l]);
                q2[l] = h.mul_add(qd2[l], q2[l]);
                qd1[l] = h.mul_add(qdd1, qd1[l]);
                qd2[l] = h.mul_add(qdd2, qd2[l]);
            }
            continue;
        }
        for _ in 0..substeps {
            // Each integrator its own lane loop (the lane loop innermost,
            // so each vectorises over the lanes).
            match integrator {
                Integrator::Euler => {
                    for l in 0..N {
                        let [qdd1, qdd2] =
                            forward_dynamics(arms, l, [q1[l], q2[l]], [qd1[l], qd2[l]], [tau1[l], tau2[l]]);
                        q1[l] = h.mul_add(qd1[l], q1[l]);
                        q2[l] = h.mul_add(qd2[l], q2[l]);
                        qd1[l] = h.mul_add(qdd1, qd1[l]);
                        qd2[l] = h.mul_add(qdd2, qd2[l]);
                    }
                }
                Integrator::SemiImplicit => {
                    for l in 0..N {
                        let [qdd1, qdd2] =
                            forward_dynamics(arms, l, [q1[l], q2[l]], [qd1[l], qd2[l]], [tau1[l], tau2[l]]);
                        qd1[l] = h.mul_add(qdd1, qd1[l]);
                        qd2[l] = h.mul_add(qdd2, qd2[l]);
                        q1[l] = h.mul_add(qd1[l], q1[l]);
                        q2[l] = h.mul_add(qd2[l], q2[l]);
                    }
                }
                Integrator::Rk4 => {
                    // Branch-free stages, so the lane loop vectorises: the
                    // point starts at x0, the sum at 0, and stage i adds
                    // w_i·k_i (w = 1, 2, 2, 1) and moves the point to
                    // x0 + c_i·k_i (c = h/2, h/2, h; unused after k4).
                    let x0 = [q1, q2, qd1, qd2];
                    let mut at = x0;
                    let mut sum = [[0.0; N]; 4];
                    for (c, w) in [(half_h, 1.0), (half_h, 2.0), (h, 2.0), (h, 1.0f64)] {
                        for l in 0..N {
                            let (v1, v2) = (at[2][l], at[3][l]);
                            let [a1, a2] =
                                forward_dynamics(arms, l, [at[0][l], at[1][l]], [v1, v2], [tau1[l], tau2[l]]);
                            sum[0][l] = w.mul_add(v1, sum[0][l]);
                            sum[1][l] = w.mul_add(v2, sum[1][l]);
                            sum[2][l] = w.mul_add(a1, sum[2][l]);
                            sum[3][l] = w.mul_add(a2, sum[3][l]);
                            at[0][l] = c.mul_add(v1, x0[0][l]);
                            at[1][l] = c.mul_add(v2, x0[1][l]);
                            at[2][l] = c.mul_add(a1, x0[2][l]);
                            at[3][l] = c.mul_add(a2, x0[3][l]);
                        }
                    }
                    for l in 0..N {
                        q1[l] = sixth_h.mul_add(sum[0][l], x0[0][l]);
                        q2[l] = sixth_h.mul_add(sum[1][l], x0[1][l]);
                        qd1[l] = sixth_h.mul_add(sum[2][l], x0[2][l]);
                        qd2[l] = sixth_h.mul_add(sum[3][l], x0[3][l]);
                    }
                }
            }
        }
        if track {
            for l in 0..N {
                let at = forward_kinematics(arms.l1[l], arms.l2[l], Vector2::new(q1[l], q2[l]));
                let e = distance(at, plan.desired_path[k]);
                path_squares[l] = e.mul_add(e, path_squares[l]);
                if e > path_max[l] || e.is_nan() {
                    path_max[l] = e;
                }
            }
        }
    }
    let mut outcome = LaneOutcome {
        final_q: [q1, q2],
        final_qd: [qd1, qd2],
        final_position: [[0.0; N]; 2],
        final_error_m: [0.0; N],
        path_rms_m: [f64::NAN; N],
        path_max_m: [f64::NAN; N],
    };
    for l in 0..N {
        let position = forward_kinematics(arms.l1[l], arms.l2[l], Vector2::new(q1[l], q2[l]));
        outcome.final_position[0][l] = position[0];
        outcome.final_position[1][l] = position[1];
        outcome.final_error_m[l] = distance(position, plan.destination);
        if track {
            outcome.path_rms_m[l] = (path_squares[l] / plan.steps() as f64).sqrt();
            outcome.path_max_m[l] = path_max[l];
        }
    }
    outcome
}

/// `x` clamped to `[−limit, limit]` (a NaN stays NaN).
#[inline(always)]
fn clamp_magnitude(x: f64, limit: f64) -> f64 {
    if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::realisation;
    use crate::planar::corners::corner_designs;
    use crate::planar::simulation::simulate;
    use robopt_protocol::PlanarProblem;

    fn setup(duration: f64) -> (PlanarProblem, CommandPlan, [Design; 8], Vec<Vec<[f64; 2]>>) {
        let mut problem = PlanarProblem::default();
        problem.task.duration = duration;
        let nominal = Design::new(0.43, 0.37, 2.2, 1.6);
        let plan = CommandPlan::new(&problem, nominal).unwrap();
        let designs = corner_designs(nominal, [1e-4, 1e-4, 1e-3, 1e-3]);
        let noise = (0..8)
            .map(|c| realisation(5, c, 0, [0.01, 0.02], 0.8, problem.steps()))
            .collect();
        (problem, plan, designs, noise)
    }

    #[test]
    fn each_lane_gives_the_bits_of_the_scalar_simulation() {
        let (problem, plan, designs, noise) = setup(0.7);
        let arms = LaneArms::new(&designs, &problem.simulation);
        let lanes_noise = LaneNoise::from_lanes(&std::array::from_fn::<_, 8, _>(|l| noise[l].as_slice()));
        for isa in Isa::available() {
            for with_noise in [true, false] {
                let out = simulate_lanes_on(isa, &plan, &arms, with_noise.then_some(&lanes_noise));
                for l in 0..8 {
                    let reference = simulate(
                        &plan,
                        &Arm::new(designs[l], &problem.simulation),
                        with_noise.then(|| noise[l].as_slice()),
                    );
                    assert_eq!(
                        out.final_q[0][l].to_bits(),
                        reference.final_q[0].to_bits(),
                        "{isa:?} lane {l}"
                    );
                    assert_eq!(
                        out.final_q[1][l].to_bits(),
                        reference.final_q[1].to_bits(),
                        "{isa:?} lane {l}"
                    );
                    assert_eq!(
                        out.final_qd[1][l].to_bits(),
                        reference.final_qd[1].to_bits(),
                        "{isa:?} lane {l}"
                    );
                    assert_eq!(
                        out.final_error_m[l].to_bits(),
                        reference.final_error_m.to_bits(),
                        "{isa:?} lane {l}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_avx2_path_is_offered_only_with_fma() {
        #[cfg(target_arch = "x86_64")]
        {
            let both = std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
            assert_eq!(Isa::Avx2.is_supported(), both);
            assert_eq!(Isa::available().contains(&Isa::Avx2), both);
        }
        assert!(Isa::available().contains(&Isa::detect()) && Isa::Baseline.is_supported());
    }

    #[test]
    fn one_lane_equals_the_same_arm_among_eight() {
        let (problem, plan, designs, noise) = setup(0.4);
        let eight = simulate_lanes(&plan, &LaneArms::new(&designs, &problem.simulation), None);
        for l in [0, 3, 7] {
            let one = simulate_lanes(&plan, &LaneArms::new(&[designs[l]], &problem.simulation), None);
            assert_eq!(one.final_error_m[0].to_bits(), eight.final_error_m[l].to_bits());
        }
        let _ = noise;
    }
}
