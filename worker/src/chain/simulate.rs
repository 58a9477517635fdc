//! One simulation of a serial chain (SPEC §7, the loop of §2 with n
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

use super::aba;
use super::crba;
use super::dispatch::{best_isa, isa_runs_here, with_joints};
use super::kinematics::{distance_lanes, tool_position_lanes};
use super::lanes::Lanes;
use super::model::LaneModel;
use super::plan::Plan;
use super::spatial::Vec3;
use super::spec::{Chain, ChainError, MAX_JOINTS};
use crate::kernel::Isa;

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

/// The algorithm the simulations use: the faster in `benches/chain.rs`.
pub const KERNEL_FD: FdAlgorithm = FdAlgorithm::Aba;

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
        self.runs = runs;
        self.steps = steps;
        self.joints = joints;
        self.values.clear();
        self.values.resize(runs.div_ceil(LANES) * LANES * steps * joints, 0.0);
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
        for (kj, value) in realisation.iter().enumerate() {
            let (k, j) = (kj / self.joints, kj % self.joints);
            self.set(run, k, j, *value);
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
    NoiseShape { what: &'static str, got: usize, want: usize },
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
    let outcome = with_joints!(plan.joints(), N => {
        let model = LaneModel::<1, N>::new(|_| actual);
        let end = match algorithm {
            FdAlgorithm::Aba => time_loop::<1, N, true>(plan, &model, noise),
            FdAlgorithm::CrbaCholesky => time_loop::<1, N, false>(plan, &model, noise),
        };
        end.outcome(0)
    });
    outcome.ok_or(SimulationError::Chain {
        run: 0,
        source: ChainError::JointCount(plan.joints()),
    })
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
    simulate_runs_on(best_isa(), KERNEL_FD, plan, runs, noise, out)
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
    if !isa_runs_here(isa) {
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
    chain.validate().map_err(|source| SimulationError::Chain { run, source })
}

fn runs_of<const N: usize>(
    isa: Isa,
    algorithm: FdAlgorithm,
    plan: &Plan,
    runs: &[Chain],
    noise: Option<&RunNoise>,
    out: &mut [Outcome],
) {
    for (b, (batch, out)) in runs.chunks(LANES).zip(out.chunks_mut(LANES)).enumerate() {
        // Unused lanes repeat the batch's last run (and have no noise).
        let model = LaneModel::<LANES, N>::new(|l| &batch[l.min(batch.len() - 1)]);
        let noise = noise.map(|n| n.batch(b));
        let aba = algorithm == FdAlgorithm::Aba;
        let end = match isa {
            // SAFETY: the caller checked that the processor runs `isa`.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 if aba => unsafe { loop_avx512::<N, true>(plan, &model, noise) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { loop_avx512::<N, false>(plan, &model, noise) },
            // SAFETY: as above (AVX2 and FMA both checked).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 if aba => unsafe { loop_avx2::<N, true>(plan, &model, noise) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { loop_avx2::<N, false>(plan, &model, noise) },
            _ if aba => loop_baseline::<N, true>(plan, &model, noise),
            _ => loop_baseline::<N, false>(plan, &model, noise),
        };
        for (l, slot) in out.iter_mut().enumerate() {
            *slot = end.outcome(l);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn loop_avx512<const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<LANES, N>,
    noise: Option<&[f64]>,
) -> LaneEnd<LANES, N> {
    time_loop::<LANES, N, ABA>(plan, model, noise)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn loop_avx2<const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<LANES, N>,
    noise: Option<&[f64]>,
) -> LaneEnd<LANES, N> {
    time_loop::<LANES, N, ABA>(plan, model, noise)
}

fn loop_baseline<const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<LANES, N>,
    noise: Option<&[f64]>,
) -> LaneEnd<LANES, N> {
    time_loop::<LANES, N, ABA>(plan, model, noise)
}

/// The final state of W runs.
struct LaneEnd<const W: usize, const N: usize> {
    q: [Lanes<W>; N],
    qd: [Lanes<W>; N],
    position: Vec3<W>,
    error: Lanes<W>,
}

impl<const W: usize, const N: usize> LaneEnd<W, N> {
    fn outcome(&self, lane: usize) -> Outcome {
        let mut outcome = Outcome {
            joints: N,
            final_position: self.position.map(|x| x.0[lane]),
            final_error_m: self.error.0[lane],
            ..Outcome::default()
        };
        for j in 0..N {
            outcome.final_q[j] = self.q[j].0[lane];
            outcome.final_qd[j] = self.qd[j].0[lane];
        }
        outcome
    }
}

/// For k = 0 … N−1: `τa = τc(k) + n_k`, `q̈ = FD(actual; q_k, q̇_k, τa)`,
/// `q_{k+1} = q_k + dt·q̇_k`, `q̇_{k+1} = q̇_k + dt·q̈` (each one fused
/// multiply-add), in every lane; `noise` is laid out as one batch of
/// [`RunNoise`] with W lanes.
#[inline(always)]
fn time_loop<const W: usize, const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<W, N>,
    noise: Option<&[f64]>,
) -> LaneEnd<W, N> {
    let algorithm = if ABA { FdAlgorithm::Aba } else { FdAlgorithm::CrbaCholesky };
    let dt = Lanes::splat(plan.dt);
    let mut q: [Lanes<W>; N] = std::array::from_fn(|j| Lanes::splat(plan.start_q[j]));
    let mut qd = [Lanes::ZERO; N];
    for (k, commanded) in plan.commanded_torque().chunks_exact(N).enumerate() {
        let mut tau: [Lanes<W>; N] = std::array::from_fn(|j| Lanes::splat(commanded[j]));
        if let Some(noise) = noise {
            let step = &noise[k * N * W..(k + 1) * N * W];
            for j in 0..N {
                for l in 0..W {
                    tau[j].0[l] = commanded[j] + step[j * W + l];
                }
            }
        }
        let qdd = forward_dynamics(algorithm, model, &q, &qd, &tau);
        for j in 0..N {
            q[j] = dt.mul_add(qd[j], q[j]);
            qd[j] = dt.mul_add(qdd[j], qd[j]);
        }
    }
    let position = tool_position_lanes(&model.links, model.tool, &q);
    let error = distance_lanes(position, plan.desired_point.map(Lanes::splat));
    LaneEnd { q, qd, position, error }
}
