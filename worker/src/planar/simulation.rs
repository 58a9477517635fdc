//! One experiment (docs/model.md §2 "One simulation", §8): the feed-forward
//! torque of the nominal design along the nominal trajectory (and, with a
//! PD loop, the correction toward the desired state), plus the disturbance,
//! drives the arm as actually built, integrated over each period dt; the
//! one-lane instance of the lane kernel (`lanes.rs`).

use nalgebra::Vector2;
use robopt_kernel::scheme::{Controller, Scheme};
use robopt_protocol::{Design, PlanarProblem};

use crate::planar::dynamics::Arm;
use crate::planar::kinematics::{forward_kinematics, inverse_kinematics};
use crate::planar::lanes::{observed_lane, LaneArms, Observer};
use crate::planar::trajectory::JointTrajectory;

/// What the controller commands for one nominal design: computed once per
/// candidate and shared by all its corners.
#[derive(Debug, Clone, Default)]
pub struct CommandPlan {
    /// qs = IK(nominal lengths; start), rad.
    pub start_q: Vector2<f64>,
    /// The task's destination, m.
    pub destination: [f64; 2],
    /// The controller's period, s.
    pub dt: f64,
    /// How the runs are simulated.
    pub scheme: Scheme,
    /// N = round(Tg/dt).
    pub motion_steps: usize,
    /// τ_ff,k for k = 0 … N+M−1, N·m: the nominal inverse dynamics at the
    /// desired state, the holding torque at q_f for k ≥ N.
    pub commanded_torque: Vec<Vector2<f64>>,
    /// For a PD loop, per period: (q_d1, q_d2, q̇_d1, q̇_d2), rad and rad/s.
    pub desired_state: Vec<[f64; 4]>,
    /// With `scheme.track_path`: p_d,k for k = 1 … N+M, m.
    pub desired_path: Vec<[f64; 2]>,
    /// |u_j| ≤ this per joint, N·m; None: no limit.
    pub torque_limit: Option<[f64; 2]>,
    /// The nominal trajectory, for the desired states.
    pub trajectory: JointTrajectory,
}

/// A task point the nominal design cannot reach, so no trajectory exists.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the {label} ({x}, {y}) is out of reach of l1 = {l1} m, l2 = {l2} m: it needs (l1-l2)² <= x²+y² <= (l1+l2)²")]
pub struct Unreachable {
    pub label: &'static str,
    pub x: f64,
    pub y: f64,
    pub l1: f64,
    pub l2: f64,
}

impl CommandPlan {
    /// The plan of the problem's scheme (the path tracked where its error
    /// measure asks for it).
    pub fn new(problem: &PlanarProblem, nominal: Design) -> Result<CommandPlan, Unreachable> {
        let mut plan = CommandPlan::default();
        plan.prepare(problem, nominal)?;
        Ok(plan)
    }

    /// [`CommandPlan::new`] tracking the path whatever the error measure
    /// (for `robopt simulate`, which reports every measure).
    pub fn tracking(problem: &PlanarProblem, nominal: Design) -> Result<CommandPlan, Unreachable> {
        let mut plan = CommandPlan::default();
        plan.prepare_scheme(problem, nominal, crate::scheme::scheme_of_planar(problem, true))?;
        Ok(plan)
    }

    /// Refills this plan for another nominal design, reusing its buffers.
    /// `τc(k) = ID(nominal; q(t), q̇(t), q̈(t))`, `t = k·dt`, along
    /// `q(t) = qs + (qf − qs) r(t/Tg)`, qs and qf by IK with nominal
    /// lengths, for k < N; `ID(nominal; q_f, 0, 0)` for the M hold periods.
    pub fn prepare(&mut self, problem: &PlanarProblem, nominal: Design) -> Result<(), Unreachable> {
        self.prepare_scheme(problem, nominal, crate::scheme::scheme_of_planar(problem, false))
    }

    fn prepare_scheme(&mut self, problem: &PlanarProblem, nominal: Design, scheme: Scheme) -> Result<(), Unreachable> {
        let task = &problem.task;
        let ik = |label, point: [f64; 2]| {
            inverse_kinematics(nominal.l1, nominal.l2, point, task.elbow_sign).ok_or(Unreachable {
                label,
                x: point[0],
                y: point[1],
                l1: nominal.l1,
                l2: nominal.l2,
            })
        };
        let trajectory = JointTrajectory {
            start: ik("start", task.start)?,
            end: ik("destination", task.destination)?,
            duration_s: task.duration,
            law: task.trajectory,
        };
        let arm = Arm::new(nominal, &problem.simulation);
        let dt = problem.simulation.dt;
        let (motion, hold) = (problem.steps(), problem.hold_steps());
        self.start_q = trajectory.start;
        self.destination = task.destination;
        self.dt = dt;
        self.scheme = scheme;
        self.motion_steps = motion;
        self.trajectory = trajectory;
        self.commanded_torque.resize(motion + hold, Vector2::zeros());
        let (moving, holding) = self.commanded_torque.split_at_mut(motion);
        crate::planar::lanes::commanded_torque(&trajectory, &arm, dt, moving);
        let holding_torque = arm.inverse_dynamics(trajectory.end, Vector2::zeros(), Vector2::zeros());
        holding.fill(holding_torque);
        self.torque_limit = problem.control.torque_limit.as_ref().map(|limit| [limit[0], limit[1]]);
        self.desired_state.clear();
        if scheme.controller == Controller::Pd {
            let mut desired = std::mem::take(&mut self.desired_state);
            desired.extend((0..self.steps()).map(|k| self.desired(k)));
            self.desired_state = desired;
        }
        self.desired_path.clear();
        if scheme.track_path {
            let mut path = std::mem::take(&mut self.desired_path);
            for k in 1..=self.steps() {
                let point = if k < motion {
                    let [q1, q2, ..] = self.desired(k);
                    forward_kinematics(nominal.l1, nominal.l2, Vector2::new(q1, q2))
                } else {
                    task.destination
                };
                path.push(point);
            }
            self.desired_path = path;
        }
        Ok(())
    }

    /// N + M: the periods simulated (the disturbance has one entry each).
    pub fn steps(&self) -> usize {
        self.commanded_torque.len()
    }

    /// The desired (q_d1, q_d2, q̇_d1, q̇_d2) of period k: the trajectory at
    /// `t_k = k·dt` for k < N, `(q_f, 0)` after.
    pub fn desired(&self, k: usize) -> [f64; 4] {
        if k < self.motion_steps {
            let (q, qd, _) = self.trajectory.sample(k as f64 * self.dt);
            [q[0], q[1], qd[0], qd[1]]
        } else {
            let q = self.trajectory.end;
            [q[0], q[1], 0.0, 0.0]
        }
    }
}

/// Where one experiment ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// q_N, rad.
    pub final_q: Vector2<f64>,
    /// q̇_N, rad/s.
    pub final_qd: Vector2<f64>,
    /// FK(actual lengths; q_N), m.
    pub final_position: [f64; 2],
    /// ‖final_position − destination‖, m.
    pub final_error_m: f64,
    /// With the plan's `track_path` (None otherwise): the path's RMS and
    /// largest distance from the desired path, m.
    pub path_rms_m: Option<f64>,
    pub path_max_m: Option<f64>,
}

impl Outcome {
    /// See [`diverged`].
    pub fn diverged(&self, plan: &CommandPlan) -> bool {
        robopt_kernel::diverged(
            plan.start_q.as_slice(),
            self.final_q.as_slice(),
            self.final_qd.as_slice(),
        )
    }
}

/// The state before step k and the torque the drives deliver during it.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord {
    pub step: usize,
    pub q: Vector2<f64>,
    pub qd: Vector2<f64>,
    /// τa = τc + n_k, N·m.
    pub applied_torque: Vector2<f64>,
}

/// Runs one experiment. `noise` is the torque disturbance n_k, one entry per
/// period, or None for none.
///
/// # Panics
/// If `noise` is given and is not `plan.steps()` long (a caller's bug: user
/// files are checked on load).
pub fn simulate(plan: &CommandPlan, actual: &Arm, noise: Option<&[[f64; 2]]>) -> Outcome {
    simulate_observed(plan, actual, noise, |_| {})
}

/// [`simulate`], calling `observe` before every period: the lane kernel's
/// one-lane instance, so its bits are every lane's.
pub fn simulate_observed(
    plan: &CommandPlan,
    actual: &Arm,
    noise: Option<&[[f64; 2]]>,
    observe: impl FnMut(StepRecord),
) -> Outcome {
    if let Some(noise) = noise {
        assert_eq!(
            noise.len(),
            plan.steps(),
            "a disturbance must have one entry per period"
        );
    }
    struct Records<F>(F);
    impl<F: FnMut(StepRecord)> Observer for Records<F> {
        fn step(&mut self, k: usize, q: [f64; 2], qd: [f64; 2], tau: [f64; 2]) {
            (self.0)(StepRecord {
                step: k,
                q: Vector2::new(q[0], q[1]),
                qd: Vector2::new(qd[0], qd[1]),
                applied_torque: Vector2::new(tau[0], tau[1]),
            })
        }
    }
    // One lane's layout is the periods' pairs one after the other.
    let noise = noise.map(|n| n.as_flattened());
    let end = observed_lane(plan, &LaneArms::of(&[*actual]), noise, &mut Records(observe));
    Outcome {
        final_q: Vector2::new(end.final_q[0][0], end.final_q[1][0]),
        final_qd: Vector2::new(end.final_qd[0][0], end.final_qd[1][0]),
        final_position: [end.final_position[0][0], end.final_position[1][0]],
        final_error_m: end.final_error_m[0],
        path_rms_m: plan.scheme.track_path.then_some(end.path_rms_m[0]),
        path_max_m: plan.scheme.track_path.then_some(end.path_max_m[0]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::{self, Chain, ChainTask, Endpoints, Link, Plan};
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_nominal_arm_without_noise_lands_within_the_integration_error() {
        let problem = PlanarProblem::default();
        let design = Design::new(0.4, 0.4, 2.0, 2.0);
        let plan = CommandPlan::new(&problem, design).unwrap();
        assert_eq!(plan.steps(), 1000);
        let outcome = simulate(&plan, &Arm::new(design, &problem.simulation), None);
        // docs/model.md §2: pure integration error, about 1e-3 m.
        assert!(
            outcome.final_error_m > 1e-5 && outcome.final_error_m < 1e-2,
            "{}",
            outcome.final_error_m
        );
    }

    #[test]
    fn a_finer_step_shrinks_the_integration_error_like_euler() {
        let design = Design::new(0.4, 0.4, 2.0, 2.0);
        let error = |dt: f64| {
            let mut problem = PlanarProblem::default();
            problem.simulation.dt = dt;
            let plan = CommandPlan::new(&problem, design).unwrap();
            simulate(&plan, &Arm::new(design, &problem.simulation), None).final_error_m
        };
        // Explicit Euler is first order: 10× smaller dt, about 10× smaller error.
        let ratio = error(1e-3) / error(1e-4);
        assert!((5.0..20.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn an_unreachable_task_has_no_plan() {
        let e = CommandPlan::new(&PlanarProblem::default(), Design::new(0.2, 0.2, 2.0, 2.0)).unwrap_err();
        assert_eq!(e.label, "start");
    }

    /// docs/model.md §7: the planar 2R of §2 is the chain n = 2, a = (l1, l2),
    /// d = α = θ = 0, gravity [0, −9.81, 0]; its simulations agree with the
    /// closed-form model to about 1e-13.
    #[test]
    fn the_planar_2r_as_a_chain_equals_the_planar_model() {
        let problem = PlanarProblem::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(34);
        for _ in 0..10 {
            let design = Design::new(
                rng.random_range(0.3..0.6),
                rng.random_range(0.3..0.6),
                rng.random_range(1.0..5.0),
                rng.random_range(1.0..5.0),
            );
            let actual = Design::new(design.l1 + 1e-4, design.l2 - 1e-4, design.m1 - 1e-3, design.m2 + 1e-3);
            let planar_plan = CommandPlan::new(&problem, design).unwrap();
            let ik = |p| crate::planar::kinematics::inverse_kinematics(design.l1, design.l2, p, 1).unwrap();
            let (qs, qf) = (ik(problem.task.start), ik(problem.task.destination));
            let chain_of = |d: Design| {
                Chain::new(&[
                    Link::new(d.l1, 0.0, 0.0, 0.0, d.m1).with_friction(problem.simulation.friction[0]),
                    Link::new(d.l2, 0.0, 0.0, 0.0, d.m2).with_friction(problem.simulation.friction[1]),
                ])
                .unwrap()
                .with_gravity([0.0, -problem.simulation.gravity, 0.0])
            };
            let task = ChainTask {
                trajectory: crate::planar::trajectory::time_law_of(problem.task.trajectory),
                duration_s: problem.task.duration,
                endpoints: Endpoints::Joint {
                    start_q: vec![qs[0], qs[1]],
                    destination_q: vec![qf[0], qf[1]],
                },
            };
            let plan = Plan::new(&chain_of(design), &task, problem.simulation.dt).unwrap();
            let noise2 = crate::disturbance::realisation(3, 0, 0, [0.01, 0.02], 0.8, plan.steps());
            let noise: Vec<f64> = noise2.iter().flatten().copied().collect();
            for with_noise in [false, true] {
                let planar = simulate(
                    &planar_plan,
                    &crate::planar::dynamics::Arm::new(actual, &problem.simulation),
                    with_noise.then_some(noise2.as_slice()),
                );
                let general =
                    chain::simulate(&plan, &chain_of(actual), with_noise.then_some(noise.as_slice())).unwrap();
                let deviation = (general.final_error_m - planar.final_error_m).abs();
                assert!(
                    deviation <= 1e-13 || deviation <= 1e-11 * planar.final_error_m,
                    "{design:?}: {} vs {}",
                    general.final_error_m,
                    planar.final_error_m
                );
                for j in 0..2 {
                    assert!((general.final_q()[j] - planar.final_q[j]).abs() < 1e-12);
                    assert!((general.final_position[j] - planar.final_position[j]).abs() < 1e-13);
                }
            }
        }
    }
}
