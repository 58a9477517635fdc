//! What the controller commands for one nominal chain (docs/model.md §7
//! "Task", §2 "One simulation", §8 "Time grid"): the end configurations,
//! the desired point, the feed-forward torque at every period (the motion's
//! N, then the hold's M), and what the scheme needs beside it (the desired
//! state for a PD loop, the desired path for the path measures); built once
//! per nominal design and shared by all its runs.

use crate::time_law::TimeLaw;

use crate::dispatch::with_joints;
use crate::isa::Isa;
use crate::kinematics::{forward_kinematics, inverse_kinematics, IkError};
use crate::lanes::Lanes;
use crate::model::LaneModel;
use crate::rnea::inverse_dynamics;
use crate::scheme::{Controller, Scheme};
use crate::spec::{Chain, ChainError};
use crate::time_law::time_law;
use crate::unroll::ANY;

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
    pub trajectory: TimeLaw,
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
    #[error("settle = {0}: must be a number of seconds >= 0")]
    Settle(f64),
    #[error("substeps = 0: a period needs at least one integration step")]
    Substeps,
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
    /// The controller's period, s.
    pub dt: f64,
    pub trajectory: TimeLaw,
    /// Tg, s.
    pub duration_s: f64,
    /// IK updates to q_s and q_f (Cartesian tasks).
    pub ik_iterations: Option<[usize; 2]>,
    /// How the runs are simulated.
    pub scheme: Scheme,
    /// N = round(Tg/dt).
    motion_steps: usize,
    /// τ_ff,k of joint j at entry `k·n + j`, k = 0 … N+M−1, N·m: the
    /// nominal inverse dynamics at the desired state (the holding torque at
    /// q_f for k ≥ N).
    commanded_torque: Vec<f64>,
    /// For a PD loop: q_d,k of joint j at `2k·n + j`, q̇_d,k at `(2k+1)·n + j`
    /// (rad, rad/s); empty otherwise.
    desired_state: Vec<f64>,
    /// With `scheme.track_path`: p_d,k (m, frame 0) at `3(k−1) + c`,
    /// k = 1 … N+M; empty otherwise.
    desired_path: Vec<f64>,
}

impl Plan {
    /// The study's plan (open loop, Euler, no hold): `N = round(Tg/dt)`;
    /// `τc(k) = ID(nominal; q(t), q̇(t), q̈(t))` at `t = k·dt`, k = 0 … N−1,
    /// along `q(t) = qs + (qf − qs) r(t/Tg)`.
    pub fn new(nominal: &Chain, task: &ChainTask, dt: f64) -> Result<Plan, PlanError> {
        Plan::with_scheme(nominal, task, dt, Scheme::default())
    }

    /// The plan of `scheme`: as [`Plan::new`] for the motion's N periods,
    /// then `M = round(settle/dt)` hold periods at q_f with the nominal
    /// holding torque `ID(nominal; q_f, 0, 0)`.
    pub fn with_scheme(nominal: &Chain, task: &ChainTask, dt: f64, scheme: Scheme) -> Result<Plan, PlanError> {
        Plan::new_on(Isa::detect(), nominal, task, dt, scheme)
    }

    /// [`Plan::with_scheme`] computing the torque with the code for `isa`
    /// (the same bits on every one); the baseline when this processor lacks
    /// it.
    pub fn new_on(isa: Isa, nominal: &Chain, task: &ChainTask, dt: f64, scheme: Scheme) -> Result<Plan, PlanError> {
        nominal.validate()?;
        for (field, value) in [("dt", dt), ("duration", task.duration_s)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(PlanError::Time { field, value });
            }
        }
        if !(scheme.settle_s >= 0.0 && scheme.settle_s.is_finite()) {
            return Err(PlanError::Settle(scheme.settle_s));
        }
        if scheme.substeps == 0 {
            return Err(PlanError::Substeps);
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
        let motion_steps = (task.duration_s / dt).round() as usize;
        let hold_steps = (scheme.settle_s / dt).round() as usize;
        let mut plan = Plan {
            joints: n,
            start_q,
            destination_q,
            desired_point,
            dt,
            trajectory: task.trajectory,
            duration_s: task.duration_s,
            ik_iterations,
            scheme,
            motion_steps,
            commanded_torque: vec![0.0; (motion_steps + hold_steps) * n],
            desired_state: Vec::new(),
            desired_path: Vec::new(),
        };
        let isa = if isa.is_supported() { isa } else { Isa::Baseline };
        let mut torque = std::mem::take(&mut plan.commanded_torque);
        let (motion, hold) = torque.split_at_mut(motion_steps * n);
        with_joints!(n, N => fill_torque::<N>(isa, &plan, nominal, motion)).ok_or(ChainError::JointCount(n))?;
        if hold_steps > 0 {
            let rest = vec![0.0; n];
            let holding = crate::dynamics::inverse_dynamics(nominal, &plan.destination_q, &rest, &rest)?;
            for step in hold.chunks_exact_mut(n) {
                step.copy_from_slice(&holding);
            }
        }
        plan.commanded_torque = torque;
        if scheme.controller == Controller::Pd {
            plan.desired_state = (0..plan.steps())
                .flat_map(|k| {
                    let state: Vec<[f64; 3]> = (0..n).map(|j| plan.desired(k, j)).collect();
                    let (q, qd): (Vec<f64>, Vec<f64>) = state.iter().map(|s| (s[0], s[1])).unzip();
                    q.into_iter().chain(qd)
                })
                .collect();
        }
        if scheme.track_path {
            let mut path = Vec::with_capacity(plan.steps() * 3);
            for k in 1..=plan.steps() {
                let point = if k < motion_steps {
                    let q: Vec<f64> = (0..n).map(|j| plan.desired(k, j)[0]).collect();
                    forward_kinematics(nominal, &q)?
                } else {
                    plan.desired_point
                };
                path.extend(point);
            }
            plan.desired_path = path;
        }
        Ok(plan)
    }

    /// n.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// N + M: the periods simulated, the motion's then the hold's (the
    /// disturbance has one entry per period and joint).
    pub fn steps(&self) -> usize {
        self.commanded_torque.len() / self.joints
    }

    /// N = round(Tg/dt), the motion's periods.
    pub fn motion_steps(&self) -> usize {
        self.motion_steps
    }

    /// τ_ff,k of joint j at entry `k·n + j`, k = 0 … N+M−1, N·m.
    pub fn commanded_torque(&self) -> &[f64] {
        &self.commanded_torque
    }

    /// For a PD plan: (q_d,k, q̇_d,k), each n values, at `2k·n` and
    /// `(2k+1)·n`; empty otherwise.
    pub fn desired_state(&self) -> &[f64] {
        &self.desired_state
    }

    /// With `track_path`: p_d,k at `3(k−1)`, k = 1 … N+M; empty otherwise.
    pub fn desired_path(&self) -> &[f64] {
        &self.desired_path
    }

    /// The desired (q, q̇, q̈) of joint j at period k: the time law at
    /// `t_k = k·dt` for k < N, `(q_f, 0, 0)` after.
    pub fn desired(&self, k: usize, j: usize) -> [f64; 3] {
        if k < self.motion_steps {
            self.sample(k as f64 * self.dt, j)
        } else {
            [self.destination_q[j], 0.0, 0.0]
        }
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

    /// q(t_k) at `t_k = k·dt` for k = 0 … N (both ends of the motion),
    /// rad: the configurations the pre-work checks look at.
    pub fn configurations(&self) -> impl Iterator<Item = Vec<f64>> + '_ {
        (0..=self.motion_steps).map(move |k| {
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
        // One step at a time on the plain instance: see
        // `simulate::runs_of` on the baseline.
        _ => fill::<1, ANY>(plan, &LaneModel::<1, ANY>::new(|_| nominal), out),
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
    let n = model.count();
    let steps = out.len() / n;
    for first in (0..steps).step_by(W) {
        let mut q = [Lanes::<W>::ZERO; N];
        let mut qd = [Lanes::<W>::ZERO; N];
        let mut qdd = [Lanes::<W>::ZERO; N];
        for l in 0..W {
            // The last block repeats its last step in the unused lanes.
            let k = (first + l).min(steps - 1);
            let t = k as f64 * plan.dt;
            for j in 0..n {
                [q[j].0[l], qd[j].0[l], qdd[j].0[l]] = plan.sample(t, j);
            }
        }
        let tau = inverse_dynamics(model, &model.joint_rotations(&q), &qd, &qdd);
        for l in 0..W.min(steps - first) {
            for j in 0..n {
                out[(first + l) * n + j] = tau[j].0[l];
            }
        }
    }
}
