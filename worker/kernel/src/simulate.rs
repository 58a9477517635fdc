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
    let chain_error = |source| SimulationError::Chain { run: 0, source };
    let mut q = plan.start_q.clone();
    let mut qd = vec![0.0; n];
    let mut tau = vec![0.0; n];
    for (k, commanded) in plan.commanded_torque().chunks_exact(n).enumerate() {
        for j in 0..n {
            tau[j] = match noise {
                Some(noise) => commanded[j] + noise[k * n + j],
                None => commanded[j],
            };
        }
        observe(k, &q, &qd, &tau);
        let qdd = crate::dynamics::forward_dynamics(actual, KERNEL_FD, &q, &qd, &tau).map_err(chain_error)?;
        for j in 0..n {
            q[j] = plan.dt.mul_add(qd[j], q[j]);
            qd[j] = plan.dt.mul_add(qdd[j], qd[j]);
        }
    }
    let position = crate::kinematics::forward_kinematics(actual, &q).map_err(chain_error)?;
    let mut outcome = Outcome {
        joints: n,
        final_position: position,
        final_error_m: crate::kinematics::distance(position, plan.desired_point),
        ..Outcome::default()
    };
    outcome.final_q[..n].copy_from_slice(&q);
    outcome.final_qd[..n].copy_from_slice(&qd);
    Ok(outcome)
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
    time_loop::<1, ANY, ABA>(plan, &model, noise).outcome(0)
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
            let end = match isa {
                // SAFETY: the caller checked that the processor runs `isa`.
                #[cfg(feature = "aba-lanes")]
                Isa::Avx512 if aba => unsafe { loop_avx512::<N, true>(plan, &model, noise) },
                // SAFETY: as above.
                Isa::Avx512 => unsafe { loop_avx512::<N, false>(plan, &model, noise) },
                // SAFETY: as above (AVX2 and FMA both checked).
                #[cfg(feature = "aba-lanes")]
                _ if aba => unsafe { loop_avx2::<N, true>(plan, &model, noise) },
                // SAFETY: as above.
                _ => unsafe { loop_avx2::<N, false>(plan, &model, noise) },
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
    time_loop::<LANES, N, ABA>(plan, model, noise)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn loop_avx2<const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<LANES, N>,
    noise: Option<(&[f64], usize, usize)>,
) -> LaneEnd<LANES, N> {
    time_loop::<LANES, N, ABA>(plan, model, noise)
}

/// The final state of W runs of n joints.
struct LaneEnd<const W: usize, const N: usize> {
    joints: usize,
    q: [Lanes<W>; N],
    qd: [Lanes<W>; N],
    position: Vec3<W>,
    error: Lanes<W>,
}

impl<const W: usize, const N: usize> LaneEnd<W, N> {
    fn outcome(&self, lane: usize) -> Outcome {
        let mut outcome = Outcome {
            joints: self.joints,
            final_position: self.position.map(|x| x.0[lane]),
            final_error_m: self.error.0[lane],
            ..Outcome::default()
        };
        for j in 0..self.joints {
            outcome.final_q[j] = self.q[j].0[lane];
            outcome.final_qd[j] = self.qd[j].0[lane];
        }
        outcome
    }
}

/// For k = 0 … N−1: `τa = τc(k) + n_k`, `q̈ = FD(actual; q_k, q̇_k, τa)`,
/// `q_{k+1} = q_k + dt·q̇_k`, `q̇_{k+1} = q̇_k + dt·q̈` (each one fused
/// multiply-add), in every lane; `noise` is `(values, stride, first)`:
/// n_k of joint j in lane l at `(k·N + j)·stride + first + l`.
#[inline(always)]
fn time_loop<const W: usize, const N: usize, const ABA: bool>(
    plan: &Plan,
    model: &LaneModel<W, N>,
    noise: Option<(&[f64], usize, usize)>,
) -> LaneEnd<W, N> {
    let algorithm = if ABA {
        FdAlgorithm::Aba
    } else {
        FdAlgorithm::CrbaCholesky
    };
    let n = model.count();
    let dt = Lanes::splat(plan.dt);
    let mut q = [Lanes::ZERO; N];
    for (qj, start) in q.iter_mut().zip(&plan.start_q) {
        *qj = Lanes::splat(*start);
    }
    let mut qd = [Lanes::ZERO; N];
    for (k, commanded) in plan.commanded_torque().chunks_exact(n).enumerate() {
        let mut tau = [Lanes::ZERO; N];
        for_joints!(N, n, j => {
            tau[j] = Lanes::splat(commanded[j]);
        });
        if let Some((values, stride, first)) = noise {
            let step = &values[k * n * stride..(k + 1) * n * stride];
            for_joints!(N, n, j => {
                // One bounds check per joint, none per lane.
                let lanes = &step[j * stride + first..j * stride + first + W];
                #[allow(clippy::needless_range_loop)]
                for l in 0..W {
                    tau[j].0[l] = commanded[j] + lanes[l];
                }
            });
        }
        let qdd = forward_dynamics(algorithm, model, &q, &qd, &tau);
        for_joints!(N, n, j => {
            q[j] = dt.mul_add(qd[j], q[j]);
            qd[j] = dt.mul_add(qdd[j], qd[j]);
        });
    }
    let position = tool_position_lanes(&model.links[..n], model.tool, &q[..n]);
    let [x, y, z] = plan.desired_point;
    let error = distance_lanes(position, [Lanes::splat(x), Lanes::splat(y), Lanes::splat(z)]);
    LaneEnd {
        joints: n,
        q,
        qd,
        position,
        error,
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
