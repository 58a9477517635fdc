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
use super::dispatch::with_joints;
use super::kinematics::{distance_lanes, tool_position_lanes};
use super::lanes::Lanes;
use super::model::LaneModel;
use super::plan::Plan;
use super::spatial::Vec3;
use super::spec::{Chain, ChainError, MAX_JOINTS};
use super::unroll::for_joints;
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
    let outcome = with_joints!(plan.joints(), N => match algorithm {
        FdAlgorithm::Aba => scalar_run::<N, true>(plan, actual, noise.map(|n| (n, 1, 0))),
        FdAlgorithm::CrbaCholesky => scalar_run::<N, false>(plan, actual, noise.map(|n| (n, 1, 0))),
    });
    outcome.ok_or(SimulationError::Chain {
        run: 0,
        source: ChainError::JointCount(plan.joints()),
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
        let qdd = super::dynamics::forward_dynamics(actual, KERNEL_FD, &q, &qd, &tau).map_err(chain_error)?;
        for j in 0..n {
            q[j] = plan.dt.mul_add(qd[j], q[j]);
            qd[j] = plan.dt.mul_add(qdd[j], qd[j]);
        }
    }
    let position = super::kinematics::forward_kinematics(actual, &q).map_err(chain_error)?;
    let mut outcome = Outcome {
        joints: n,
        final_position: position,
        final_error_m: super::kinematics::distance(position, plan.desired_point),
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

/// One run on the scalar path: the 1-lane instance of the kernel, reading
/// its disturbance as lane `first` of a layout of `stride` lanes.
#[inline(never)]
fn scalar_run<const N: usize, const ABA: bool>(
    plan: &Plan,
    actual: &Chain,
    noise: Option<(&[f64], usize, usize)>,
) -> Outcome {
    let model = LaneModel::<1, N>::new(|_| actual);
    time_loop::<1, N, ABA>(plan, &model, noise).outcome(0)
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
        if matches!(isa, Isa::Avx512 | Isa::Avx2) && (cfg!(feature = "bench") || !aba) {
            // Unused lanes repeat the batch's last run (and have no noise).
            let model = LaneModel::<LANES, N>::new(|l| &batch[l.min(batch.len() - 1)]);
            let noise = noise.map(|n| (n, LANES, 0));
            let end = match isa {
                // SAFETY: the caller checked that the processor runs `isa`.
                #[cfg(feature = "bench")]
                Isa::Avx512 if aba => unsafe { loop_avx512::<N, true>(plan, &model, noise) },
                // SAFETY: as above.
                Isa::Avx512 => unsafe { loop_avx512::<N, false>(plan, &model, noise) },
                // SAFETY: as above (AVX2 and FMA both checked).
                #[cfg(feature = "bench")]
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
                scalar_run::<N, true>(plan, run, noise)
            } else {
                scalar_run::<N, false>(plan, run, noise)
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
    let dt = Lanes::splat(plan.dt);
    let mut q = [Lanes::ZERO; N];
    for (qj, start) in q.iter_mut().zip(&plan.start_q) {
        *qj = Lanes::splat(*start);
    }
    let mut qd = [Lanes::ZERO; N];
    for (k, commanded) in plan.commanded_torque().chunks_exact(N).enumerate() {
        let mut tau = [Lanes::ZERO; N];
        for_joints!(N, j => {
            tau[j] = Lanes::splat(commanded[j]);
        });
        if let Some((values, stride, first)) = noise {
            let step = &values[k * N * stride..(k + 1) * N * stride];
            for_joints!(N, j => {
                // One bounds check per joint, none per lane.
                let lanes = &step[j * stride + first..j * stride + first + W];
                #[allow(clippy::needless_range_loop)]
                for l in 0..W {
                    tau[j].0[l] = commanded[j] + lanes[l];
                }
            });
        }
        let qdd = forward_dynamics(algorithm, model, &q, &qd, &tau);
        for_joints!(N, j => {
            q[j] = dt.mul_add(qd[j], q[j]);
            qd[j] = dt.mul_add(qdd[j], qd[j]);
        });
    }
    let position = tool_position_lanes(&model.links, model.tool, &q);
    let [x, y, z] = plan.desired_point;
    let error = distance_lanes(position, [Lanes::splat(x), Lanes::splat(y), Lanes::splat(z)]);
    LaneEnd { q, qd, position, error }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::kinematics::tests_support::random_chain;
    use crate::chain::plan::{ChainTask, Endpoints};
    use crate::chain::spec::Link;
    use rand::{RngExt, SeedableRng};
    use robopt_protocol::{Design, PlanarProblem as Problem, Trajectory};

    fn joint_task(rng: &mut impl rand::Rng, n: usize, duration_s: f64) -> ChainTask {
        let mut q = || (0..n).map(|_| rng.random_range(-1.5..1.5)).collect::<Vec<f64>>();
        ChainTask {
            trajectory: Trajectory::Quintic,
            duration_s,
            endpoints: Endpoints::Joint {
                start_q: q(),
                destination_q: q(),
            },
        }
    }

    /// 11 runs (a full batch and a padded one) of random corners of a
    /// random chain with friction.
    fn setup(rng: &mut impl rand::Rng, n: usize) -> (Plan, Vec<Chain>, Vec<Vec<f64>>) {
        let mut nominal = random_chain(rng, n);
        for link in nominal.links_mut() {
            link.friction = rng.random_range(0.0..0.3);
        }
        let plan = Plan::new(&nominal, &joint_task(rng, n, 0.15), 0.001).unwrap();
        let runs: Vec<Chain> = (0..11)
            .map(|_| {
                let mut run = nominal;
                for link in run.links_mut() {
                    link.a += rng.random_range(-1e-4..1e-4);
                    link.m += rng.random_range(-1e-3..1e-3);
                    link.alpha += rng.random_range(-1e-4..1e-4);
                }
                run
            })
            .collect();
        let noise = (0..runs.len())
            .map(|_| (0..plan.steps() * n).map(|_| rng.random_range(-0.02..0.02)).collect())
            .collect();
        (plan, runs, noise)
    }

    #[test]
    fn every_lane_has_the_bits_of_the_scalar_path_on_every_isa() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
        for n in 1..=7 {
            let (plan, runs, noise) = setup(&mut rng, n);
            let mut lanes_noise = RunNoise::new(runs.len(), plan.steps(), n);
            for (r, realisation) in noise.iter().enumerate() {
                lanes_noise.set_run(r, realisation).unwrap();
            }
            for algorithm in [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky] {
                for with_noise in [false, true] {
                    let scalar: Vec<Outcome> = runs
                        .iter()
                        .zip(&noise)
                        .map(|(run, n)| {
                            simulate_with(algorithm, &plan, run, with_noise.then_some(n.as_slice())).unwrap()
                        })
                        .collect();
                    for isa in Isa::available() {
                        let mut out = vec![Outcome::default(); runs.len()];
                        let noise = with_noise.then_some(&lanes_noise);
                        simulate_runs_on(isa, algorithm, &plan, &runs, noise, &mut out).unwrap();
                        for (r, (lane, one)) in out.iter().zip(&scalar).enumerate() {
                            let bits = |o: &Outcome| {
                                let mut b: Vec<u64> =
                                    o.final_q().iter().chain(o.final_qd()).map(|x| x.to_bits()).collect();
                                b.extend(o.final_position.map(f64::to_bits));
                                b.push(o.final_error_m.to_bits());
                                b
                            };
                            assert_eq!(
                                bits(lane),
                                bits(one),
                                "n {n} {algorithm:?} {isa:?} noise {with_noise} run {r}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_observed_simulation_has_the_bits_of_the_kernel_and_shows_every_step() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(35);
        for n in [1, 3, 6, 7] {
            let (plan, runs, noise) = setup(&mut rng, n);
            let mut seen = Vec::new();
            let observed = simulate_observed(&plan, &runs[1], Some(&noise[1]), |k, q, _, tau| {
                seen.push((k, q[0], tau[n - 1]))
            })
            .unwrap();
            let plain = simulate(&plan, &runs[1], Some(&noise[1])).unwrap();
            assert_eq!(observed, plain, "n {n}");
            assert_eq!(seen.len(), plan.steps());
            assert_eq!(seen[0].1, plan.start_q[0]);
            let last = plan.steps() - 1;
            assert_eq!(
                seen[last].2,
                plan.commanded_torque()[last * n + n - 1] + noise[1][last * n + n - 1]
            );
        }
    }

    #[test]
    fn both_algorithms_simulate_the_same_motion() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(32);
        for n in 1..=7 {
            let (plan, runs, noise) = setup(&mut rng, n);
            let aba = simulate_with(FdAlgorithm::Aba, &plan, &runs[0], Some(&noise[0])).unwrap();
            let crba = simulate_with(FdAlgorithm::CrbaCholesky, &plan, &runs[0], Some(&noise[0])).unwrap();
            assert!((aba.final_error_m - crba.final_error_m).abs() < 1e-12, "n {n}");
            for (a, c) in aba.final_q().iter().zip(crba.final_q()) {
                assert!((a - c).abs() < 1e-12, "n {n}");
            }
        }
    }

    #[test]
    fn the_nominal_arm_without_noise_lands_within_a_shrinking_integration_error() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(33);
        let mut nominal = random_chain(&mut rng, 3);
        for link in nominal.links_mut() {
            link.friction = 0.5;
        }
        let task = joint_task(&mut rng, 3, 0.5);
        let error = |dt: f64| {
            let plan = Plan::new(&nominal, &task, dt).unwrap();
            simulate(&plan, &nominal, None).unwrap().final_error_m
        };
        // Explicit Euler is first order: 10× smaller dt, about 10× smaller error.
        let ratio = error(1e-3) / error(1e-4);
        assert!((5.0..20.0).contains(&ratio), "ratio {ratio}");
    }

    /// SPEC §7: the planar 2R of §2 is the chain n = 2, a = (l1, l2),
    /// d = α = θ = 0, gravity [0, −9.81, 0]; its simulations agree with the
    /// closed-form model to about 1e-13.
    #[test]
    fn the_planar_2r_as_a_chain_equals_the_planar_model() {
        let problem = Problem::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(34);
        for _ in 0..10 {
            let design = Design::new(
                rng.random_range(0.3..0.6),
                rng.random_range(0.3..0.6),
                rng.random_range(1.0..5.0),
                rng.random_range(1.0..5.0),
            );
            let actual = Design::new(design.l1 + 1e-4, design.l2 - 1e-4, design.m1 - 1e-3, design.m2 + 1e-3);
            let planar_plan = crate::simulation::CommandPlan::new(&problem, design).unwrap();
            let ik = |p| crate::kinematics::inverse_kinematics(design.l1, design.l2, p, 1).unwrap();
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
                trajectory: problem.task.trajectory,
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
                let planar = crate::simulation::simulate(
                    &planar_plan,
                    &crate::dynamics::Arm::new(actual, &problem.simulation),
                    with_noise.then_some(noise2.as_slice()),
                );
                let general = simulate(&plan, &chain_of(actual), with_noise.then_some(noise.as_slice())).unwrap();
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

    #[test]
    fn inconsistent_calls_are_refused_not_run() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(35);
        let (plan, runs, noise) = setup(&mut rng, 3);
        let other = random_chain(&mut rng, 4);
        assert!(matches!(
            simulate(&plan, &other, None),
            Err(SimulationError::JointCount { got: 4, want: 3, .. })
        ));
        assert!(simulate(&plan, &runs[0], Some(&noise[0][1..])).is_err());
        let mut bad = runs[0];
        bad.links_mut()[1].m = -1.0;
        assert!(matches!(
            simulate(&plan, &bad, None),
            Err(SimulationError::Chain { .. })
        ));
        let mut out = vec![Outcome::default(); 2];
        assert!(simulate_runs(&plan, &runs, None, &mut out).is_err());
        let mut out = vec![Outcome::default(); runs.len()];
        let wrong = RunNoise::new(runs.len(), plan.steps() + 1, 3);
        assert!(simulate_runs(&plan, &runs, Some(&wrong), &mut out).is_err());
    }
}
