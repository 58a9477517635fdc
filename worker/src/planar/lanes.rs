//! The corner-simulation kernel: the simulation of `simulation.rs` for N
//! arms at once (the 8 L8 corners of one candidate), one arm per lane, so
//! the compiler keeps each state variable in one SIMD register.
//!
//! Every lane evaluates the expressions of `Arm::forward_dynamics` and
//! `simulate` in the same order with the same [`sincos`], using only IEEE
//! additions, multiplications, divisions, bit operations and the fused
//! multiply-adds written out as `mul_add` (Rust fuses nothing by itself; a
//! `mul_add` rounds once, whether the processor's FMA or libm's `fma` does
//! it), so a lane's bits equal the scalar simulation's and do not depend on
//! which instruction set ran: AVX-512, AVX2 or baseline x86-64, chosen at
//! run time.

use nalgebra::Vector2;
use robopt_protocol::{Design, SimulationSettings};

pub use robopt_kernel::isa::{Isa, ISA_VARIABLE};

use crate::planar::dynamics::Arm;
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
}

impl<const N: usize> LaneArms<N> {
    /// Lane l is `designs[l]`.
    pub fn new(designs: &[Design; N], settings: &SimulationSettings) -> Self {
        let arms = designs.map(|d| Arm::new(d, settings));
        LaneArms {
            l1: arms.map(|a| a.l1),
            l2: arms.map(|a| a.l2),
            inertia_11: arms.map(|a| a.inertia_11),
            coupling: arms.map(|a| a.coupling),
            half_coupling: arms.map(|a| a.half_coupling),
            inertia_22: arms.map(|a| a.inertia_22),
            gravity_1: arms.map(|a| a.gravity_1),
            gravity_2: arms.map(|a| a.gravity_2),
            friction: settings.friction,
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
        _ => lanes(plan, arms, noise),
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
    lanes(plan, arms, noise)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lanes_avx2<const N: usize>(plan: &CommandPlan, arms: &LaneArms<N>, noise: Option<&[f64]>) -> LaneOutcome<N> {
    lanes(plan, arms, noise)
}

/// For k = 0 … N−1: `τa = τc(k) + n_k`; `q̈ = FD(arm; q_k, q̇_k, τa)`;
/// `q_{k+1} = q_k + dt·q̇_k`; `q̇_{k+1} = q̇_k + dt·q̈` — in every lane.
#[inline(always)]
fn lanes<const N: usize>(plan: &CommandPlan, arms: &LaneArms<N>, noise: Option<&[f64]>) -> LaneOutcome<N> {
    let dt = plan.dt;
    let [b1, b2] = arms.friction;
    let mut q1 = [plan.start_q[0]; N];
    let mut q2 = [plan.start_q[1]; N];
    let mut qd1 = [0.0; N];
    let mut qd2 = [0.0; N];
    for (k, commanded) in plan.commanded_torque.iter().enumerate() {
        let mut tau1 = [commanded[0]; N];
        let mut tau2 = [commanded[1]; N];
        if let Some(noise) = noise {
            let step = &noise[k * 2 * N..(k + 1) * 2 * N];
            for l in 0..N {
                tau1[l] = commanded[0] + step[l];
                tau2[l] = commanded[1] + step[N + l];
            }
        }
        for l in 0..N {
            let (s1, c1) = sincos(q1[l]);
            let (s2, c2) = sincos(q2[l]);
            // Arm::mass_matrix
            let m11 = arms.coupling[l].mul_add(c2, arms.inertia_11[l]);
            let m12 = arms.half_coupling[l].mul_add(c2, arms.inertia_22[l]);
            let m22 = arms.inertia_22[l];
            // Arm::bias_torque
            let h = arms.half_coupling[l] * s2;
            let c12 = c1.mul_add(c2, -(s1 * s2));
            let g2 = arms.gravity_2[l] * c12;
            let g1 = arms.gravity_1[l].mul_add(c1, g2);
            let coriolis = (-2.0 * h * qd1[l]).mul_add(qd2[l], -(h * qd2[l]) * qd2[l]);
            let bias1 = b1.mul_add(qd1[l], coriolis + g1);
            let bias2 = b2.mul_add(qd2[l], (h * qd1[l]).mul_add(qd1[l], g2));
            // Arm::forward_dynamics (Cramer's rule)
            let rhs1 = tau1[l] - bias1;
            let rhs2 = tau2[l] - bias2;
            let det = m11.mul_add(m22, -(m12 * m12));
            let qdd1 = m22.mul_add(rhs1, -(m12 * rhs2)) / det;
            let qdd2 = m11.mul_add(rhs2, -(m12 * rhs1)) / det;
            // Explicit Euler
            q1[l] = dt.mul_add(qd1[l], q1[l]);
            q2[l] = dt.mul_add(qd2[l], q2[l]);
            qd1[l] = dt.mul_add(qdd1, qd1[l]);
            qd2[l] = dt.mul_add(qdd2, qd2[l]);
        }
    }
    let mut outcome = LaneOutcome {
        final_q: [q1, q2],
        final_qd: [qd1, qd2],
        final_position: [[0.0; N]; 2],
        final_error_m: [0.0; N],
    };
    for l in 0..N {
        let position =
            crate::planar::kinematics::forward_kinematics(arms.l1[l], arms.l2[l], nalgebra::Vector2::new(q1[l], q2[l]));
        outcome.final_position[0][l] = position[0];
        outcome.final_position[1][l] = position[1];
        outcome.final_error_m[l] = crate::planar::kinematics::distance(position, plan.destination);
    }
    outcome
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
