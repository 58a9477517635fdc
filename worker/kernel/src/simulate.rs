//! One simulation of a serial chain (docs/model.md §7, the loop of §2 with n
//! joints), and the kernel that runs 8 of them at once as SIMD lanes.
//!
//! The time loop is written once, generic over the lane count W and the
//! joint count N: the scalar path is its 1-lane instance, the kernel its
//! 8-lane instance compiled for AVX-512, AVX2+FMA or baseline x86-64, chosen
//! at run time. Each lane does the IEEE operations of the scalar path in the
//! same order (see `lanes.rs`), so every lane has the scalar path's bits on
//! every instruction set. The commanded torque is the plan's, shared by the
//! runs; the time loop allocates nothing, calls nothing dynamically, and
//! its joint count is a compile-time constant.

use crate::aba;
use crate::crba;
use crate::dispatch::with_joints;
use crate::isa::Isa;
use crate::kinematics::{distance_lanes, tool_position_lanes};
use crate::lanes::Lanes;
use crate::model::LaneModel;
use crate::plan::Plan;
use crate::scheme::{Controller, Integrator};
use crate::spatial::Vec3;
use crate::spec::{Chain, ChainError, MAX_JOINTS};
use crate::unroll::{for_joints, ANY};

/// Runs per kernel call.
pub const LANES: usize = 8;

/// How forward dynamics is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FdAlgorithm {
    /// Featherstone's articulated-body algorithm (`aba.rs`).
    Aba,
    /// Mass matrix by CRBA, bias by RNEA, `M = L D Lᵀ` (`crba.rs`).
    CrbaCholesky,
}

/// The algorithm the simulations use: the faster in `benches/chain.rs`
/// (CRBA + Cholesky beat ABA at n = 3 and n = 6, on one lane and on 8).
pub const KERNEL_FD: FdAlgorithm = FdAlgorithm::CrbaCholesky;

/// `q̈ = FD(model; q, q̇, τ)` (rad/s²) by `algorithm`, for W lanes at once.
#[inline(always)]
pub fn forward_dynamics<const W: usize, const N: usize>(
    algorithm: FdAlgorithm,
    model: &LaneModel<W, N>,
    q: &[Lanes<W>; N],
    qd: &[Lanes<W>; N],
    tau: &[Lanes<W>; N],
) -> [Lanes<W>; N] {
    let rotations = model.joint_rotations(q);
    match algorithm {
        FdAlgorithm::Aba => aba::forward_dynamics(model, &rotations, qd, tau),
        FdAlgorithm::CrbaCholesky => crba::forward_dynamics(model, &rotations, qd, tau),
    }
}

/// Where one run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    joints: usize,
    final_q: [f64; MAX_JOINTS],
    final_qd: [f64; MAX_JOINTS],
    /// FK(actual; q_N), m.
    pub final_position: [f64; 3],
    /// ‖final_position − desired point‖, m.
    pub final_error_m: f64,
    /// With the plan's `track_path` (None otherwise):
    /// `sqrt(mean_{k=1…N+M} ‖FK(actual; q_k) − p_d,k‖²)` and the largest of
    /// those distances, m.
    pub path_rms_m: Option<f64>,
    pub path_max_m: Option<f64>,
}

impl Outcome {
    /// q_N, rad.
    pub fn final_q(&self) -> &[f64] {
        &self.final_q[..self.joints]
    }

    /// q̇_N, rad/s.
    pub fn final_qd(&self) -> &[f64] {
        &self.final_qd[..self.joints]
    }
}

impl Default for Outcome {
    fn default() -> Self {
        Outcome {
            joints: 0,
            final_q: [0.0; MAX_JOINTS],
            final_qd: [0.0; MAX_JOINTS],
            final_position: [0.0; 3],
            final_error_m: f64::NAN,
            path_rms_m: None,
            path_max_m: None,
        }
    }
}

/// The torque disturbance n_k of several runs, laid out for the kernel: run
/// r is lane `r mod 8` of batch `r div 8`, and batch b's entry for step k,
/// joint j, lane l is `((b·N + k)·n + j)·8 + l` (N steps). Lanes past the
/// last run stay zero.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunNoise {
    runs: usize,
    steps: usize,
    joints: usize,
    values: Vec<f64>,
}

impl RunNoise {
    /// No disturbance yet (all zeros) for `runs` runs of `steps` steps and
    /// `joints` joints.
    pub fn new(runs: usize, steps: usize, joints: usize) -> RunNoise {
        let mut noise = RunNoise::default();
        noise.resize(runs, steps, joints);
        noise
    }

    /// Reshapes to all zeros, reusing the buffer.
    pub fn resize(&mut self, runs: usize, steps: usize, joints: usize) {
        self.reshape(runs, steps, joints);
        self.values.fill(0.0);
    }

    /// Reshapes for `runs` runs whose every value the caller then sets by
    /// [`RunNoise::set_run`]: only the padding lanes past the last run are
    /// zeroed (clearing the whole buffer each candidate, 0.9 MB for the
    /// UR5-like arm's 64 runs, took 6 % of a run's time).
    pub fn reshape(&mut self, runs: usize, steps: usize, joints: usize) {
        self.runs = runs;
        self.steps = steps;
        self.joints = joints;
        self.values.resize(runs.div_ceil(LANES) * LANES * steps * joints, 0.0);
        if !runs.is_multiple_of(LANES) {
            let last = runs / LANES;
            for slot in self.values[last * LANES * steps * joints..].chunks_exact_mut(LANES) {
                slot[runs % LANES..].fill(0.0);
            }
        }
    }

    pub fn runs(&self) -> usize {
        self.runs
    }

    pub fn steps(&self) -> usize {
        self.steps
    }

    /// n_k of joint j in run `run`, N·m.
    pub fn set(&mut self, run: usize, step: usize, joint: usize, value: f64) {
        let index = self.index(run, step, joint);
        self.values[index] = value;
    }

    pub fn get(&self, run: usize, step: usize, joint: usize) -> f64 {
        self.values[self.index(run, step, joint)]
    }

    /// Run `run` becomes `realisation`, entry `k·n + j` being n_k of joint j.
    pub fn set_run(&mut self, run: usize, realisation: &[f64]) -> Result<(), SimulationError> {
        if run >= self.runs || realisation.len() != self.steps * self.joints {
            return Err(SimulationError::NoiseShape {
                what: "a run's disturbance",
                got: realisation.len(),
                want: self.steps * self.joints,
            });
        }
        // Run r's values of step k are every 8th of the batch's step block.
        let (batch, lane) = (run / LANES, run % LANES);
        let block = self.joints * LANES;
        let start = batch * self.steps * block;
        let values = &mut self.values[start..start + self.steps * block];
        for (to, from) in values.chunks_exact_mut(LANES).zip(realisation) {
            to[lane] = *from;
        }
        Ok(())
    }

    fn index(&self, run: usize, step: usize, joint: usize) -> usize {
        let (batch, lane) = (run / LANES, run % LANES);
        ((batch * self.steps + step) * self.joints + joint) * LANES + lane
    }

    fn batch(&self, batch: usize) -> &[f64] {
        let size = self.steps * self.joints * LANES;
        &self.values[batch * size..(batch + 1) * size]
    }
}

/// A simulation that cannot be run as asked (a caller's inconsistency).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    #[error("run {run}: {source}")]
    Chain {
        run: usize,
        #[source]
        source: ChainError,
    },
    #[error("run {run} has {got} joints, the plan {want}")]
    JointCount { run: usize, got: usize, want: usize },
    #[error("{what} has {got} values, {want} expected")]
    NoiseShape {
        what: &'static str,
        got: usize,
        want: usize,
    },
    #[error("{isa:?} is not available on this processor")]
    Isa { isa: Isa },
}

/// Runs one simulation on the scalar path (the kernel's 1-lane instance).
/// `noise`: n_k of joint j at entry `k·n + j` (N·m), or None for none.
/// For k = 0 … N−1: `τa = τc(k) + n_k`, `q̈ = FD(actual; q_k, q̇_k, τa)`,
/// `q_{k+1} = q_k + dt q̇_k`, `q̇_{k+1} = q̇_k + dt q̈`; the error is
/// `‖FK(actual; q_N) − desired point‖`.
pub fn simulate(plan: &Plan, actual: &Chain, noise: Option<&[f64]>) -> Result<Outcome, SimulationError> {
    simulate_with(KERNEL_FD, plan, actual, noise)
}

/// [`simulate`] by a given forward-dynamics algorithm.
pub fn simulate_with(
    algorithm: FdAlgorithm,
    plan: &Plan,
    actual: &Chain,
    noise: Option<&[f64]>,
) -> Result<Outcome, SimulationError> {
    check_run(plan, 0, actual)?;
    if let Some(noise) = noise {
        let want = plan.steps() * plan.joints();
        if noise.len() != want {
            return Err(SimulationError::NoiseShape {
                what: "the disturbance",
                got: noise.len(),
                want,
            });
        }
    }
    Ok(match algorithm {
        FdAlgorithm::Aba => scalar_run::<true>(plan, actual, noise.map(|n| (n, 1, 0))),
        FdAlgorithm::CrbaCholesky => scalar_run::<false>(plan, actual, noise.map(|n| (n, 1, 0))),
    })
}

/// [`simulate`] step by step, showing `observe(k, q_k, q̇_k, τa_k)` each
/// step before it is taken (for trajectories and figures): the same bits as
/// [`simulate`], one allocation per step.
pub fn simulate_observed(
    plan: &Plan,
    actual: &Chain,
    noise: Option<&[f64]>,
    mut observe: impl FnMut(usize, &[f64], &[f64], &[f64]),
) -> Result<Outcome, SimulationError> {
    check_run(plan, 0, actual)?;
    let n = plan.joints();
    if let Some(noise) = noise {
        if noise.len() != plan.steps() * n {
            return Err(SimulationError::NoiseShape {
                what: "the disturbance",
                got: noise.len(),
                want: plan.steps() * n,
            });
        }
    }
    let model = LaneModel::<1, ANY>::new(|_| actual);
    // One instance of the loop for every caller's closure.
    let mut shown = Shown {
        observe: &mut observe as Observe,
        n,
    };
    let noise = noise.map(|values| (values, 1, 0));
    Ok(time_loop::<1, ANY, false, true, _>(plan, &model, noise, &mut shown).outcome(0))
}

/// What the time loop shows of each period before it is taken: `step(k,
/// q_k, q̇_k, τa_k)` (lane 0 of a one-lane loop; nothing for the kernel's
/// 8-lane loops, where `()` compiles away).
trait Observer<const W: usize, const N: usize> {
    fn step(&mut self, k: usize, q: &[Lanes<W>; N], qd: &[Lanes<W>; N], tau: &[Lanes<W>; N]);
}

impl<const W: usize, const N: usize> Observer<W, N> for () {
    #[inline(always)]
    fn step(&mut self, _: usize, _: &[Lanes<W>; N], _: &[Lanes<W>; N], _: &[Lanes<W>; N]) {}
}

/// [`simulate_observed`]'s caller's view: the first n joints as slices.
/// What [`simulate_observed`]'s caller is shown each period: k, q, q̇, τa.
type Observe<'a> = &'a mut dyn FnMut(usize, &[f64], &[f64], &[f64]);

struct Shown<'a> {
    observe: Observe<'a>,
    n: usize,
}

impl<const N: usize> Observer<1, N> for Shown<'_> {
    fn step(&mut self, k: usize, q: &[Lanes<1>; N], qd: &[Lanes<1>; N], tau: &[Lanes<1>; N]) {
        let n = self.n;
        let flat = |x: &[Lanes<1>; N]| -> [f64; ANY] { std::array::from_fn(|j| if j < n { x[j].0[0] } else { 0.0 }) };
        (self.observe)(k, &flat(q)[..n], &flat(qd)[..n], &flat(tau)[..n]);
    }
}

/// Runs every chain of `runs` (one candidate's runs) in batches of 8 lanes
/// on the best instruction set; `out[r]` is run r's outcome, the same bits
/// as [`simulate`] of it.
pub fn simulate_runs(
    plan: &Plan,
    runs: &[Chain],
    noise: Option<&RunNoise>,
    out: &mut [Outcome],
) -> Result<(), SimulationError> {
    simulate_runs_on(Isa::detect(), KERNEL_FD, plan, runs, noise, out)
}

/// [`simulate_runs`] on a given instruction set and algorithm (tests and
/// benches).
pub fn simulate_runs_on(
    isa: Isa,
    algorithm: FdAlgorithm,
    plan: &Plan,
    runs: &[Chain],
    noise: Option<&RunNoise>,
    out: &mut [Outcome],
) -> Result<(), SimulationError> {
    if !isa.is_supported() {
        return Err(SimulationError::Isa { isa });
    }
    if out.len() != runs.len() {
        return Err(SimulationError::NoiseShape {
            what: "the outcome slice",
            got: out.len(),
            want: runs.len(),
        });
    }
    for (r, run) in runs.iter().enumerate() {
        check_run(plan, r, run)?;
    }
    if let Some(noise) = noise {
        if noise.runs != runs.len() || noise.steps != plan.steps() || noise.joints != plan.joints() {
            return Err(SimulationError::NoiseShape {
                what: "the runs' disturbance (runs × steps × joints)",
                got: noise.runs * noise.steps * noise.joints,
                want: runs.len() * plan.steps() * plan.joints(),
            });
        }
    }
    with_joints!(plan.joints(), N => runs_of::<N>(isa, algorithm, plan, runs, noise, out)).ok_or(
        SimulationError::Chain {
            run: 0,
            source: ChainError::JointCount(plan.joints()),
        },
    )
}

/// One whole 8-lane simulation of `runs` on `isa`: what `robopt bench`
/// times, 8 · N corner-steps.
pub fn simulate_eight(
    isa: Isa,
    plan: &Plan,
    runs: &[Chain; LANES],
    noise: Option<&RunNoise>,
) -> Result<[Outcome; LANES], SimulationError> {
    let mut out = [Outcome::default(); LANES];
    simulate_runs_on(isa, KERNEL_FD, plan, runs, noise, &mut out)?;
    Ok(out)
}

fn check_run(plan: &Plan, run: usize, chain: &Chain) -> Result<(), SimulationError> {
    if chain.joints() != plan.joints() {
        return Err(SimulationError::JointCount {
            run,
            got: chain.joints(),
            want: plan.joints(),
        });
    }
    chain
        .validate()
        .map_err(|source| SimulationError::Chain { run, source })
}

/// One run on the scalar path: the kernel's one plain instance (one lane,
/// any joint count: [`ANY`]), reading its disturbance as lane `first` of a
/// layout of `stride` lanes.
#[inline(never)]
fn scalar_run<const ABA: bool>(plan: &Plan, actual: &Chain, noise: Option<(&[f64], usize, usize)>) -> Outcome {
    let model = LaneModel::<1, ANY>::new(|_| actual);
    time_loop::<1, ANY, ABA, true, _>(plan, &model, noise, &mut ()).outcome(0)
}

/// Each batch of up to 8 runs is one pass of 8 lanes with AVX-512 (a
/// quantity's 8 lanes in one register) or AVX2 (in two). Without them the
/// runs go one by one through the scalar path: the same bits, and without
/// hardware FMA an 8-lane pass gains nothing while its code (every fused
/// multiply-add a call, unrolled for 8 lanes and up to 7 joints) made the
/// crate take minutes longer to compile.
/// (Two passes of 4 on AVX2 measured no faster for CRBA, 8% for ABA:
/// `benches/chain.rs`, `forward_dynamics/…/4-lanes` against `8-lanes`.)
fn runs_of<const N: usize>(
    isa: Isa,
    algorithm: FdAlgorithm,
    plan: &Plan,
    runs: &[Chain],
    noise: Option<&RunNoise>,
    out: &mut [Outcome],
) {
    let aba = algorithm == FdAlgorithm::Aba;
    let general = plan.scheme.is_general();
    for (b, (batch, out)) in runs.chunks(LANES).zip(out.chunks_mut(LANES)).enumerate() {
        let noise = noise.map(|n| n.batch(b));
        // ABA in 8 lanes is compiled for the benches only (the kernel uses
        // CRBA, `KERNEL_FD`); elsewhere ABA runs take the scalar path, the
        // same bits.
        #[cfg(target_arch = "x86_64")]
        if matches!(isa, Isa::Avx512 | Isa::Avx2) && (cfg!(feature = "aba-lanes") || !aba) {
            // Unused lanes repeat the batch's last run (and have no noise).
            let model = LaneModel::<LANES, N>::new(|l| &batch[l.min(batch.len() - 1)]);
            let noise = noise.map(|n| (n, LANES, 0));
            // The study's integration (one Euler step a period, the end
            // only) has loops of its own; the others share the AVX2 loop
            // (an AVX-512 processor runs it too: the same bits, fewer
            // instances to compile).
            let end = match isa {
                // SAFETY: the caller checked that the processor runs `isa`.
                #[cfg(feature = "aba-lanes")]
                Isa::Avx512 if aba && !general => unsafe { loop_avx512::<N, true>(plan, &model, noise) },
                // SAFETY: as above.
                Isa::Avx512 if !general => unsafe { loop_avx512::<N, false>(plan, &model, noise) },
                // SAFETY: as above (AVX2 and FMA both checked); a processor
                // with AVX-512F has AVX2 and FMA.
                #[cfg(feature = "aba-lanes")]
                _ if aba => unsafe { loop_avx2::<N, true>(plan, &model, noise, general) },
                // SAFETY: as above.
                _ => unsafe { loop_avx2::<N, false>(plan, &model, noise, general) },
            };
            for (l, slot) in out.iter_mut().enumerate() {
                *slot = end.outcome(l);
            }
            continue;
        }
        let _ = isa;
        for (l, (run, slot)) in batch.iter().zip(out.iter_mut()).enumerate() {
            let noise = noise.map(|n| (n, LANES, l));
            *slot = if aba {
                scalar_run::<true>(plan, run, noise)
            } else {
                scalar_run::<false>(plan, run, noise)
            };
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn loop_avx512<const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<LANES, N>,
    noise: Option<(&[f64], usize, usize)>,
) -> LaneEnd<LANES, N> {
    time_loop::<LANES, N, ABA, false, _>(plan, model, noise, &mut ())
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn loop_avx2<const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<LANES, N>,
    noise: Option<(&[f64], usize, usize)>,
    general: bool,
) -> LaneEnd<LANES, N> {
    if general {
        time_loop::<LANES, N, ABA, true, _>(plan, model, noise, &mut ())
    } else {
        time_loop::<LANES, N, ABA, false, _>(plan, model, noise, &mut ())
    }
}

/// The final state of W runs of n joints, and their path measures.
struct LaneEnd<const W: usize, const N: usize> {
    joints: usize,
    q: [Lanes<W>; N],
    qd: [Lanes<W>; N],
    position: Vec3<W>,
    error: Lanes<W>,
    tracked: bool,
    path_rms: Lanes<W>,
    path_max: Lanes<W>,
}

impl<const W: usize, const N: usize> LaneEnd<W, N> {
    fn outcome(&self, lane: usize) -> Outcome {
        let mut outcome = Outcome {
            joints: self.joints,
            final_position: self.position.map(|x| x.0[lane]),
            final_error_m: self.error.0[lane],
            path_rms_m: self.tracked.then_some(self.path_rms.0[lane]),
            path_max_m: self.tracked.then_some(self.path_max.0[lane]),
            ..Outcome::default()
        };
        for j in 0..self.joints {
            outcome.final_q[j] = self.q[j].0[lane];
            outcome.final_qd[j] = self.qd[j].0[lane];
        }
        outcome
    }
}

/// For each period k = 0 … N+M−1 (docs/model.md §8), in every lane: the
/// control `u_k = τ_ff,k` (open loop) or `τ_ff,k + Kp ∘ (q_d,k − q_k) +
/// Kd ∘ (q̇_d,k − q̇_k)` (PD, each product one fused multiply-add), clamped
/// to ±torque_limit where a run has one; `τa = u_k + n_k` held over the
/// period; the arm integrated over it in s steps of `h = dt/s`, each
/// evaluating `f = FD(actual; q, q̇, τa)` once (Euler, semi-implicit) or four
/// times (RK4); with `track_path`, `‖FK(actual; q_{k+1}) − p_d,k+1‖` summed
/// in squares and maximised. Open loop, Euler, s = 1 is the study's
/// `q_{k+1} = q_k + dt·q̇_k`, `q̇_{k+1} = q̇_k + dt·q̈` (each one fused
/// multiply-add). `noise` is `(values, stride, first)`: n_k of joint j in
/// lane l at `(k·n + j)·stride + first + l`. `GENERAL` false: the plan's
/// scheme is one Euler step a period without the path, the instance of
/// that alone ([`crate::Scheme::is_general`]; the general one, with its
/// substeps and stages around the dynamics, measured 3–10 % slower on it).
#[inline(always)]
fn time_loop<const W: usize, const N: usize, const ABA: bool, const GENERAL: bool, O: Observer<W, N>>(
    plan: &Plan,
    model: &LaneModel<W, N>,
    noise: Option<(&[f64], usize, usize)>,
    observer: &mut O,
) -> LaneEnd<W, N> {
    let algorithm = if ABA {
        FdAlgorithm::Aba
    } else {
        FdAlgorithm::CrbaCholesky
    };
    let n = model.count();
    let scheme = plan.scheme;
    let pd = scheme.controller == Controller::Pd;
    let integrator = scheme.integrator;
    let stages = integrator.stages();
    let substeps = scheme.substeps.max(1);
    let h = Lanes::splat(plan.dt / f64::from(substeps));
    let half_h = Lanes::splat(0.5 * (plan.dt / f64::from(substeps)));
    let sixth_h = Lanes::splat((plan.dt / f64::from(substeps)) / 6.0);
    let mut rk = Rk4Stages::<W, N>::default();
    let track = GENERAL && scheme.track_path && plan.desired_path().len() == plan.steps() * 3;
    let mut q = [Lanes::ZERO; N];
    for (qj, start) in q.iter_mut().zip(&plan.start_q) {
        *qj = Lanes::splat(*start);
    }
    let mut qd = [Lanes::ZERO; N];
    let (mut path_squares, mut path_max) = (Lanes::ZERO, Lanes::ZERO);
    for (k, commanded) in plan.commanded_torque().chunks_exact(n).enumerate() {
        let mut u = [Lanes::ZERO; N];
        for_joints!(N, n, j => {
            u[j] = Lanes::splat(commanded[j]);
        });
        if pd {
            let desired = &plan.desired_state()[2 * k * n..2 * (k + 1) * n];
            for_joints!(N, n, j => {
                let joint = &model.joints[j];
                u[j] = joint.kp.mul_add(Lanes::splat(desired[j]) - q[j], u[j]);
                u[j] = joint.kd.mul_add(Lanes::splat(desired[n + j]) - qd[j], u[j]);
            });
        }
        if model.limited {
            for_joints!(N, n, j => {
                u[j] = u[j].clamp_magnitude(model.joints[j].torque_limit);
            });
        }
        let mut tau = u;
        if let Some((values, stride, first)) = noise {
            let step = &values[k * n * stride..(k + 1) * n * stride];
            for_joints!(N, n, j => {
                // One bounds check per joint, none per lane.
                let lanes = &step[j * stride + first..j * stride + first + W];
                #[allow(clippy::needless_range_loop)]
                for l in 0..W {
                    tau[j].0[l] = u[j].0[l] + lanes[l];
                }
            });
        }
        observer.step(k, &q, &qd, &tau);
        if !GENERAL {
            // One Euler step of the period.
            let qdd = forward_dynamics(algorithm, model, &q, &qd, &tau);
            for_joints!(N, n, j => {
                q[j] = h.mul_add(qd[j], q[j]);
                qd[j] = h.mul_add(qdd[j], qd[j]);
            });
            continue;
        }
        for _ in 0..substeps {
            for stage in 0..stages {
                // One forward-dynamics site for every integrator: at the
                // state itself (every Euler step, RK4's first stage), or
                // at RK4's stage point.
                let (at_q, at_v) = if stage == 0 { (&q, &qd) } else { (&rk.at_q, &rk.at_v) };
                let qdd = forward_dynamics(algorithm, model, at_q, at_v, &tau);
                match integrator {
                    Integrator::Euler => for_joints!(N, n, j => {
                        q[j] = h.mul_add(qd[j], q[j]);
                        qd[j] = h.mul_add(qdd[j], qd[j]);
                    }),
                    Integrator::SemiImplicit => for_joints!(N, n, j => {
                        qd[j] = h.mul_add(qdd[j], qd[j]);
                        q[j] = h.mul_add(qd[j], q[j]);
                    }),
                    Integrator::Rk4 => rk.stage(n, stage, &mut q, &mut qd, &qdd, [half_h, h, sixth_h]),
                }
            }
        }
        if track {
            let at = tool_position_lanes(&model.links[..n], model.tool, &q[..n]);
            let p = &plan.desired_path()[3 * k..3 * k + 3];
            let e = distance_lanes(at, [Lanes::splat(p[0]), Lanes::splat(p[1]), Lanes::splat(p[2])]);
            path_squares = e.mul_add(e, path_squares);
            path_max = path_max.max_or_nan(e);
        }
    }
    let position = tool_position_lanes(&model.links[..n], model.tool, &q[..n]);
    let [x, y, z] = plan.desired_point;
    let error = distance_lanes(position, [Lanes::splat(x), Lanes::splat(y), Lanes::splat(z)]);
    let (path_rms, path_max) = if track {
        let periods = Lanes::splat(plan.steps() as f64);
        ((path_squares / periods).sqrt(), path_max)
    } else {
        (Lanes::splat(f64::NAN), Lanes::splat(f64::NAN))
    };
    LaneEnd {
        joints: n,
        q,
        qd,
        position,
        error,
        tracked: track,
        path_rms,
        path_max,
    }
}

/// RK4's state within a step of `x = (q, q̇)`: where it started, the
/// slopes of the stage before, their sum `k1 + 2 k2 + 2 k3 + k4`, and the
/// next stage's point `x + h/2·k1`, `x + h/2·k2`, `x + h·k3`. Held across
/// steps so that nothing is zeroed per step.
struct Rk4Stages<const W: usize, const N: usize> {
    q0: [Lanes<W>; N],
    v0: [Lanes<W>; N],
    sum_q: [Lanes<W>; N],
    sum_v: [Lanes<W>; N],
    at_q: [Lanes<W>; N],
    at_v: [Lanes<W>; N],
}

impl<const W: usize, const N: usize> Default for Rk4Stages<W, N> {
    fn default() -> Self {
        let zero = [Lanes::ZERO; N];
        Rk4Stages {
            q0: zero,
            v0: zero,
            sum_q: zero,
            sum_v: zero,
            at_q: zero,
            at_v: zero,
        }
    }
}

impl<const W: usize, const N: usize> Rk4Stages<W, N> {
    /// After stage `stage` (0 … 3) evaluated `qdd` at its point (`q, q̇`
    /// itself for stage 0): its slope `k = (q̇ there, q̈)` into the sum, the
    /// next point, and after the last stage the new state
    /// `x ← x + h/6·(k1 + 2k2 + 2k3 + k4)`. `[h/2, h, h/6]`.
    #[inline(always)]
    fn stage(
        &mut self,
        n: usize,
        stage: usize,
        q: &mut [Lanes<W>; N],
        qd: &mut [Lanes<W>; N],
        qdd: &[Lanes<W>; N],
        [half_h, h, sixth_h]: [Lanes<W>; 3],
    ) {
        let two = Lanes::splat(2.0);
        if stage == 0 {
            self.q0 = *q;
            self.v0 = *qd;
        }
        let c = if stage == 2 { h } else { half_h };
        for_joints!(N, n, j => {
            // The slope of this stage: q̇ at its point, and q̈.
            let slope_q = if stage == 0 { self.v0[j] } else { self.at_v[j] };
            let slope_v = qdd[j];
            match stage {
                0 => {
                    self.sum_q[j] = slope_q;
                    self.sum_v[j] = slope_v;
                }
                1 | 2 => {
                    self.sum_q[j] = two.mul_add(slope_q, self.sum_q[j]);
                    self.sum_v[j] = two.mul_add(slope_v, self.sum_v[j]);
                }
                _ => {
                    self.sum_q[j] += slope_q;
                    self.sum_v[j] += slope_v;
                }
            }
            if stage < 3 {
                self.at_q[j] = c.mul_add(slope_q, self.q0[j]);
                self.at_v[j] = c.mul_add(slope_v, self.v0[j]);
            } else {
                q[j] = sixth_h.mul_add(self.sum_q[j], self.q0[j]);
                qd[j] = sixth_h.mul_add(self.sum_v[j], self.v0[j]);
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reshaped_noise_has_each_runs_values_and_zeros_past_the_last_run() {
        let (steps, joints) = (5, 3);
        let value = |r: usize, k: usize, j: usize| 1.0 + (r * 100 + k * 10 + j) as f64;
        let mut noise = RunNoise::new(16, steps, joints);
        for r in 0..16 {
            let run: Vec<f64> = (0..steps * joints)
                .map(|kj| -value(r, kj / joints, kj % joints))
                .collect();
            noise.set_run(r, &run).unwrap();
        }
        // Fewer runs of a new candidate over the old buffer: 9 set, 7 padding.
        noise.reshape(9, steps, joints);
        for r in 0..9 {
            let run: Vec<f64> = (0..steps * joints)
                .map(|kj| value(r, kj / joints, kj % joints))
                .collect();
            noise.set_run(r, &run).unwrap();
        }
        for k in 0..steps {
            for j in 0..joints {
                for r in 0..9 {
                    assert_eq!(noise.get(r, k, j), value(r, k, j), "run {r} step {k} joint {j}");
                }
                let padding = &noise.batch(1)[(k * joints + j) * LANES..][..LANES];
                assert!(
                    padding[1..].iter().all(|x| *x == 0.0),
                    "step {k} joint {j}: {padding:?}"
                );
            }
        }
    }
}
