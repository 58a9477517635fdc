//! What the controller commands for one nominal chain (SPEC §7 "Task", §2
//! "One simulation"): the end configurations, the desired point, and the
//! commanded torque along the trajectory, built once per nominal design and
//! shared by all its runs.

use robopt_protocol::Trajectory;

use super::dispatch::with_joints;
use super::kinematics::{forward_kinematics, inverse_kinematics, IkError};
use super::lanes::Lanes;
use super::model::LaneModel;
use super::rnea::inverse_dynamics;
use super::spec::{Chain, ChainError};
use crate::kernel::Isa;
use crate::trajectory::time_law;

/// Where a motion starts and ends.
#[derive(Debug, Clone, PartialEq)]
pub enum Endpoints {
    /// Joint configurations, rad (n values each).
    Joint { start_q: Vec<f64>, destination_q: Vec<f64> },
    /// Points in frame 0, m, through the inverse kinematics of the nominal
    /// chain: q_s from `ik_seed` (rad, n values; empty = all zeros), q_f from
    /// q_s.
    Cartesian {
        start: [f64; 3],
        destination: [f64; 3],
        ik_seed: Vec<f64>,
    },
}

/// A point-to-point motion.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainTask {
    pub trajectory: Trajectory,
    /// Tg, s.
    pub duration_s: f64,
    pub endpoints: Endpoints,
}

/// Why no plan exists.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Chain(#[from] ChainError),
    #[error("the {label} point {point:?} is out of reach of the nominal arm: {source}")]
    Unreachable {
        label: &'static str,
        point: [f64; 3],
        #[source]
        source: IkError,
    },
    #[error("{field} = {value}: must be a positive number of seconds")]
    Time { field: &'static str, value: f64 },
}

/// The command for one nominal chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    joints: usize,
    /// q_s, rad.
    pub start_q: Vec<f64>,
    /// q_f, rad.
    pub destination_q: Vec<f64>,
    /// The task's destination, or FK(nominal; destination_q), m.
    pub desired_point: [f64; 3],
    /// Euler step, s.
    pub dt: f64,
    pub trajectory: Trajectory,
    /// Tg, s.
    pub duration_s: f64,
    /// IK updates to q_s and q_f (Cartesian tasks).
    pub ik_iterations: Option<[usize; 2]>,
    /// τc(k)_j at entry `k·n + j`, N·m.
    commanded_torque: Vec<f64>,
}

impl Plan {
    /// `N = round(Tg/dt)`; `τc(k) = ID(nominal; q(t), q̇(t), q̈(t))` at
    /// `t = k·dt`, k = 0 … N−1, along `q(t) = qs + (qf − qs) r(t/Tg)`.
    pub fn new(nominal: &Chain, task: &ChainTask, dt: f64) -> Result<Plan, PlanError> {
        Plan::new_on(Isa::detect(), nominal, task, dt)
    }

    /// [`Plan::new`] computing the torque with the code for `isa` (the same
    /// bits on every one); the baseline when this processor lacks it.
    pub fn new_on(isa: Isa, nominal: &Chain, task: &ChainTask, dt: f64) -> Result<Plan, PlanError> {
        nominal.validate()?;
        for (field, value) in [("dt", dt), ("duration", task.duration_s)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(PlanError::Time { field, value });
            }
        }
        let n = nominal.joints();
        let (start_q, destination_q, desired_point, ik_iterations) = match &task.endpoints {
            Endpoints::Joint { start_q, destination_q } => {
                nominal.check_length("start_q", start_q)?;
                nominal.check_length("destination_q", destination_q)?;
                let desired = forward_kinematics(nominal, destination_q)?;
                (start_q.clone(), destination_q.clone(), desired, None)
            }
            Endpoints::Cartesian {
                start,
                destination,
                ik_seed,
            } => {
                let seed = if ik_seed.is_empty() {
                    vec![0.0; n]
                } else {
                    ik_seed.clone()
                };
                let solve = |label, point: [f64; 3], seed: &[f64]| {
                    inverse_kinematics(nominal, point, seed).map_err(|source| match source {
                        IkError::Chain(e) => PlanError::Chain(e),
                        source => PlanError::Unreachable { label, point, source },
                    })
                };
                let qs = solve("start", *start, &seed)?;
                let qf = solve("destination", *destination, &qs.q)?;
                (qs.q, qf.q, *destination, Some([qs.iterations, qf.iterations]))
            }
        };
        let steps = (task.duration_s / dt).round() as usize;
        let mut plan = Plan {
            joints: n,
            start_q,
            destination_q,
            desired_point,
            dt,
            trajectory: task.trajectory,
            duration_s: task.duration_s,
            ik_iterations,
            commanded_torque: vec![0.0; steps * n],
        };
        let isa = if isa.is_supported() { isa } else { Isa::Baseline };
        let mut torque = std::mem::take(&mut plan.commanded_torque);
        with_joints!(n, N => fill_torque::<N>(isa, &plan, nominal, &mut torque)).ok_or(ChainError::JointCount(n))?;
        plan.commanded_torque = torque;
        Ok(plan)
    }

    /// n.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// N = round(Tg/dt).
    pub fn steps(&self) -> usize {
        self.commanded_torque.len() / self.joints
    }

    /// τc(k)_j at entry `k·n + j`, N·m.
    pub fn commanded_torque(&self) -> &[f64] {
        &self.commanded_torque
    }

    /// (q, q̇, q̈) of joint j at time t: `q = qs + Δ r(s)`, `q̇ = Δ (r'(s)/Tg)`,
    /// `q̈ = Δ (r''(s)/Tg/Tg)`, `Δ = qf − qs`, `s = t/Tg` (the expressions of
    /// `crate::trajectory::JointTrajectory::sample`).
    #[inline(always)]
    pub fn sample(&self, t: f64, j: usize) -> [f64; 3] {
        let [r, dr, ddr] = time_law(self.trajectory, t / self.duration_s);
        let inv_t = 1.0 / self.duration_s;
        let delta = self.destination_q[j] - self.start_q[j];
        [
            self.start_q[j] + delta * r,
            delta * (dr * inv_t),
            delta * (ddr * inv_t * inv_t),
        ]
    }

    /// q(t_k) at `t_k = k·dt` for k = 0 … N (both ends), rad: the
    /// configurations the pre-work checks look at.
    pub fn configurations(&self) -> impl Iterator<Item = Vec<f64>> + '_ {
        (0..=self.steps()).map(move |k| {
            (0..self.joints)
                .map(|j| self.sample(k as f64 * self.dt, j)[0])
                .collect()
        })
    }
}

/// The commanded torque, 8 time steps at once as lanes of the nominal arm
/// (each step is independent), on the best instruction set.
fn fill_torque<const N: usize>(isa: Isa, plan: &Plan, nominal: &Chain, out: &mut [f64]) {
    let model = LaneModel::<8, N>::new(|_| nominal);
    match isa {
        // SAFETY: the caller checked that the processor runs `isa`.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { fill_avx512(plan, &model, out) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { fill_avx2(plan, &model, out) },
        // One step at a time: see `simulate::runs_of` on the baseline.
        _ => fill::<1, N>(plan, &LaneModel::<1, N>::new(|_| nominal), out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fill_avx512<const N: usize>(plan: &Plan, model: &LaneModel<8, N>, out: &mut [f64]) {
    fill::<8, N>(plan, model, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fill_avx2<const N: usize>(plan: &Plan, model: &LaneModel<8, N>, out: &mut [f64]) {
    fill::<8, N>(plan, model, out)
}

/// τc of steps `first … first + W − 1` in the W lanes.
#[inline(always)]
fn fill<const W: usize, const N: usize>(plan: &Plan, model: &LaneModel<W, N>, out: &mut [f64]) {
    let steps = out.len() / N;
    for first in (0..steps).step_by(W) {
        let mut q = [Lanes::<W>::ZERO; N];
        let mut qd = [Lanes::<W>::ZERO; N];
        let mut qdd = [Lanes::<W>::ZERO; N];
        for l in 0..W {
            // The last block repeats its last step in the unused lanes.
            let k = (first + l).min(steps - 1);
            let t = k as f64 * plan.dt;
            for j in 0..N {
                [q[j].0[l], qd[j].0[l], qdd[j].0[l]] = plan.sample(t, j);
            }
        }
        let tau = inverse_dynamics(model, &model.joint_rotations(&q), &qd, &qdd);
        for l in 0..W.min(steps - first) {
            for j in 0..N {
                out[(first + l) * N + j] = tau[j].0[l];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::dynamics::inverse_dynamics;
    use crate::chain::kinematics::tests_support::random_chain;
    use rand::{RngExt, SeedableRng};

    fn task(n: usize) -> ChainTask {
        ChainTask {
            trajectory: Trajectory::Cubic,
            duration_s: 0.0133,
            endpoints: Endpoints::Joint {
                start_q: (0..n).map(|j| 0.1 * j as f64).collect(),
                destination_q: (0..n).map(|j| 0.5 - 0.2 * j as f64).collect(),
            },
        }
    }

    #[test]
    fn the_commanded_torque_is_the_nominal_inverse_dynamics_at_each_step_on_every_isa() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
        for n in 1..=7 {
            let mut nominal = random_chain(&mut rng, n);
            for link in nominal.links_mut() {
                link.friction = rng.random_range(0.0..1.0);
            }
            let plan = Plan::new(&nominal, &task(n), 0.001).unwrap();
            assert_eq!(plan.steps(), 13);
            for k in 0..plan.steps() {
                let t = k as f64 * plan.dt;
                let [q, qd, qdd]: [Vec<f64>; 3] =
                    std::array::from_fn(|v| (0..n).map(|j| plan.sample(t, j)[v]).collect());
                let want = inverse_dynamics(&nominal, &q, &qd, &qdd).unwrap();
                assert_eq!(
                    &plan.commanded_torque()[k * n..(k + 1) * n],
                    want.as_slice(),
                    "n {n} step {k}"
                );
            }
            for isa in Isa::available() {
                assert_eq!(Plan::new_on(isa, &nominal, &task(n), 0.001).unwrap(), plan, "{isa:?}");
            }
        }
    }

    #[test]
    fn a_joint_space_task_wants_the_nominal_tool_point_at_its_destination() {
        let nominal = random_chain(&mut rand_chacha::ChaCha8Rng::seed_from_u64(42), 4);
        // A duration of whole steps, so that t_N = Tg.
        let task = ChainTask {
            duration_s: 0.013,
            ..task(4)
        };
        let plan = Plan::new(&nominal, &task, 0.001).unwrap();
        let Endpoints::Joint { destination_q, .. } = &task.endpoints else {
            unreachable!()
        };
        assert_eq!(plan.desired_point, forward_kinematics(&nominal, destination_q).unwrap());
        assert_eq!(plan.configurations().count(), plan.steps() + 1);
        let last = plan.configurations().last().unwrap();
        for (a, b) in last.iter().zip(destination_q) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn an_unreachable_or_malformed_task_has_no_plan() {
        let nominal = random_chain(&mut rand_chacha::ChaCha8Rng::seed_from_u64(43), 3);
        let far = ChainTask {
            trajectory: Trajectory::Quintic,
            duration_s: 1.0,
            endpoints: Endpoints::Cartesian {
                start: [9.0, 0.0, 0.0],
                destination: [0.1, 0.0, 0.0],
                ik_seed: vec![],
            },
        };
        let e = Plan::new(&nominal, &far, 0.001).unwrap_err();
        assert!(matches!(e, PlanError::Unreachable { label: "start", .. }), "{e}");
        assert!(matches!(
            Plan::new(&nominal, &task(3), 0.0),
            Err(PlanError::Time { field: "dt", .. })
        ));
        assert!(matches!(Plan::new(&nominal, &task(2), 0.001), Err(PlanError::Chain(_))));
    }
}
