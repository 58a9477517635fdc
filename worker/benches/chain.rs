//! `cargo bench -p robopt-worker --bench chain`: the serial-chain physics of
//! docs/model.md §7.
//!
//! - `forward_dynamics/…`: one forward-dynamics evaluation (joint rotations
//!   included, as in a time step) by ABA and by CRBA + Cholesky (LDLᵀ), at
//!   n = 3 and n = 6, on one lane and on 8, per instruction set. Throughput
//!   is in lane-evaluations.
//! - `runs/…`: whole simulations of 8 tolerance corners in the kernel,
//!   throughput in corner-steps: a UR5-like 6R, a planar 3R, an elbow 3R
//!   (α1 = π/2), and the planar 2R through the general kernel beside the
//!   special planar kernel (`kernel::simulate_lanes_on`).
//!
//! Times are the benchmark thread's CPU time (Linux's
//! `/proc/thread-self/schedstat`), not wall time: the machines this runs on
//! are shared, and wall time would count the time the thread waited for a
//! core. Elsewhere it falls back to wall time.

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use robopt_protocol::{paper, Design};
use robopt_worker::chain::{
    self, simulate::forward_dynamics, Chain, ChainTask, Endpoints, FdAlgorithm, LaneModel, Lanes, Link, NoiseFactor,
    Outcome, Parameter, ParameterKey, Plan,
};
use robopt_worker::planar::corners::corner_designs;
use robopt_worker::planar::lanes::{simulate_lanes_on, Isa, LaneArms};
use robopt_worker::CommandPlan;

/// The CPU time this thread has run, ns, or None where the kernel does not
/// say.
fn thread_cpu_ns() -> Option<u64> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    stat.split_whitespace().next()?.parse().ok()
}

/// Criterion measurement of the thread's CPU time.
pub struct ThreadCpuTime;

static WALL: WallTime = WallTime;

impl Measurement for ThreadCpuTime {
    type Intermediate = (Option<u64>, std::time::Instant);
    type Value = Duration;

    fn start(&self) -> Self::Intermediate {
        (thread_cpu_ns(), std::time::Instant::now())
    }

    fn end(&self, (cpu, wall): Self::Intermediate) -> Duration {
        match (cpu, thread_cpu_ns()) {
            (Some(start), Some(end)) => Duration::from_nanos(end.saturating_sub(start)),
            _ => wall.elapsed(),
        }
    }

    fn add(&self, v1: &Duration, v2: &Duration) -> Duration {
        *v1 + *v2
    }

    fn zero(&self) -> Duration {
        Duration::ZERO
    }

    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        WALL.formatter()
    }
}

type Bench = Criterion<ThreadCpuTime>;

/// The UR5's standard DH parameters and masses, with the cylinder radii
/// (m) and viscous friction (N·m·s/rad) this bench gives its links so that
/// M is regular along the motion and dt·λmax(M⁻¹B) ≤ 1 at dt = 1 ms.
pub const UR5_RADII: [f64; 6] = [0.06, 0.054, 0.045, 0.04, 0.04, 0.035];
pub const UR5_FRICTION: [f64; 6] = [2.0, 2.0, 1.5, 0.3, 0.3, 0.04];

fn ur5() -> Chain {
    let dh = [
        (0.0, 0.089159, FRAC_PI_2, 3.7),
        (-0.425, 0.0, 0.0, 8.393),
        (-0.39225, 0.0, 0.0, 2.275),
        (0.0, 0.10915, FRAC_PI_2, 1.219),
        (0.0, 0.09465, -FRAC_PI_2, 1.219),
        (0.0, 0.0823, 0.0, 0.1879),
    ];
    let links: Vec<Link> = dh
        .iter()
        .zip(UR5_RADII.iter().zip(UR5_FRICTION))
        .map(|(&(a, d, alpha, m), (&radius, friction))| {
            Link::new(a, d, alpha, 0.0, m)
                .with_radius(radius)
                .with_friction(friction)
        })
        .collect();
    Chain::new(&links).expect("a valid chain")
}

fn ur5_task() -> ChainTask {
    ChainTask {
        trajectory: robopt_kernel::TimeLaw::Quintic,
        duration_s: 1.0,
        endpoints: Endpoints::Joint {
            start_q: vec![0.0, -1.2, 1.5, -1.8, -FRAC_PI_2, 0.0],
            destination_q: vec![0.6, -1.5, 1.1, -1.2, -1.2, 0.5],
        },
    }
}

fn planar_3r() -> (Chain, ChainTask) {
    let links: Vec<Link> = [(0.3, 2.0, 2.0), (0.25, 1.5, 1.5), (0.2, 1.0, 1.0)]
        .iter()
        .map(|&(a, m, b)| Link::new(a, 0.0, 0.0, 0.0, m).with_friction(b))
        .collect();
    let chain = Chain::new(&links)
        .expect("a valid chain")
        .with_gravity([0.0, -9.81, 0.0]);
    let task = ChainTask {
        trajectory: robopt_kernel::TimeLaw::Quintic,
        duration_s: 1.0,
        endpoints: Endpoints::Cartesian {
            start: [0.55, 0.25, 0.0],
            destination: [0.3, 0.5, 0.0],
            ik_seed: vec![-0.3, 1.2, 0.6],
        },
    };
    (chain, task)
}

fn elbow_3r() -> (Chain, ChainTask) {
    let chain = Chain::new(&[
        Link::new(0.0, 0.2, FRAC_PI_2, 0.0, 3.0)
            .with_radius(0.05)
            .with_friction(2.0),
        Link::new(0.4, 0.0, 0.0, 0.0, 2.5).with_radius(0.04).with_friction(1.5),
        Link::new(0.35, 0.0, 0.0, 0.0, 1.5).with_radius(0.03).with_friction(0.8),
    ])
    .expect("a valid chain")
    .with_tool([0.05, 0.0, 0.0]);
    let task = ChainTask {
        trajectory: robopt_kernel::TimeLaw::Cubic,
        duration_s: 1.0,
        endpoints: Endpoints::Cartesian {
            start: [0.45, 0.1, 0.35],
            destination: [0.2, 0.4, 0.5],
            ik_seed: vec![0.2, 0.6, -0.9],
        },
    };
    (chain, task)
}

/// The planar 2R of paper:cubic-i as a chain, with its §2 plan's end
/// configurations as a joint-space task.
fn planar_2r(design: Design) -> (Chain, ChainTask) {
    let problem = paper::planar_case("paper:cubic-i").expect("a built-in case");
    let ik = |p| robopt_worker::planar::kinematics::inverse_kinematics(design.l1, design.l2, p, 1).expect("reachable");
    let (qs, qf) = (ik(problem.task.start), ik(problem.task.destination));
    let chain = Chain::new(&[
        Link::new(design.l1, 0.0, 0.0, 0.0, design.m1).with_friction(2.0),
        Link::new(design.l2, 0.0, 0.0, 0.0, design.m2).with_friction(3.5),
    ])
    .expect("a valid chain")
    .with_gravity([0.0, -9.81, 0.0]);
    let task = ChainTask {
        trajectory: robopt_worker::planar::trajectory::time_law_of(problem.task.trajectory),
        duration_s: problem.task.duration,
        endpoints: Endpoints::Joint {
            start_q: vec![qs[0], qs[1]],
            destination_q: vec![qf[0], qf[1]],
        },
    };
    (chain, task)
}

/// 8 corners: ±0.1 mm on every a and d, ±1 g on every m, taken from the
/// orthogonal array of those factors (rows 0 … 7).
fn corners(nominal: &Chain) -> Vec<Chain> {
    let n = nominal.joints();
    let factors: Vec<NoiseFactor> = [ParameterKey::A, ParameterKey::D, ParameterKey::M]
        .into_iter()
        .flat_map(|key| (1..=n).map(move |link| Parameter::new(key, link)))
        .filter(|p| p.key == ParameterKey::M || nominal.links()[p.link - 1].get(p.key) != 0.0)
        .map(|parameter| NoiseFactor {
            parameter,
            tolerance: if parameter.key == ParameterKey::M { 1e-3 } else { 1e-4 },
        })
        .collect();
    let (_, runs) = chain::run_chains(nominal, &factors).expect("valid factors");
    runs.into_iter().take(8).collect()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fd_avx512<const W: usize, const N: usize>(
    a: FdAlgorithm,
    m: &LaneModel<W, N>,
    s: &[[Lanes<W>; N]; 3],
) -> [Lanes<W>; N] {
    forward_dynamics(a, m, &s[0], &s[1], &s[2])
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fd_avx2<const W: usize, const N: usize>(
    a: FdAlgorithm,
    m: &LaneModel<W, N>,
    s: &[[Lanes<W>; N]; 3],
) -> [Lanes<W>; N] {
    forward_dynamics(a, m, &s[0], &s[1], &s[2])
}

#[inline(never)]
fn fd_baseline<const W: usize, const N: usize>(
    a: FdAlgorithm,
    m: &LaneModel<W, N>,
    s: &[[Lanes<W>; N]; 3],
) -> [Lanes<W>; N] {
    forward_dynamics(a, m, &s[0], &s[1], &s[2])
}

fn fd_on<const W: usize, const N: usize>(
    isa: Isa,
    a: FdAlgorithm,
    m: &LaneModel<W, N>,
    s: &[[Lanes<W>; N]; 3],
) -> [Lanes<W>; N] {
    assert!(isa.is_supported());
    match isa {
        // SAFETY: checked above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { fd_avx512(a, m, s) },
        // SAFETY: checked above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { fd_avx2(a, m, s) },
        _ => fd_baseline(a, m, s),
    }
}

fn fd_group<const N: usize>(c: &mut Bench, name: &str, nominal: &Chain) {
    let runs = corners(nominal);
    let one = LaneModel::<1, N>::new(|_| nominal);
    let eight = LaneModel::<8, N>::new(|l| &runs[l % runs.len()]);
    let state = |lane: usize| -> [[f64; N]; 3] {
        std::array::from_fn(|v| std::array::from_fn(|j| 0.3 + 0.1 * (v * N + j) as f64 - 0.05 * lane as f64))
    };
    let one_state: [[Lanes<1>; N]; 3] = std::array::from_fn(|v| std::array::from_fn(|j| Lanes([state(0)[v][j]])));
    let eight_state: [[Lanes<8>; N]; 3] =
        std::array::from_fn(|v| std::array::from_fn(|j| Lanes(std::array::from_fn(|l| state(l)[v][j]))));
    let four = LaneModel::<4, N>::new(|l| &runs[l % runs.len()]);
    let four_state: [[Lanes<4>; N]; 3] =
        std::array::from_fn(|v| std::array::from_fn(|j| Lanes(std::array::from_fn(|l| state(l)[v][j]))));
    let mut group = c.benchmark_group(format!("forward_dynamics/{name}"));
    for algorithm in [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky] {
        for isa in Isa::available() {
            group.throughput(Throughput::Elements(1));
            group.bench_function(BenchmarkId::new(format!("{algorithm:?}/1-lane"), isa.name()), |b| {
                b.iter(|| fd_on(isa, algorithm, black_box(&one), black_box(&one_state)))
            });
            group.throughput(Throughput::Elements(4));
            group.bench_function(BenchmarkId::new(format!("{algorithm:?}/4-lanes"), isa.name()), |b| {
                b.iter(|| fd_on(isa, algorithm, black_box(&four), black_box(&four_state)))
            });
            group.throughput(Throughput::Elements(8));
            group.bench_function(BenchmarkId::new(format!("{algorithm:?}/8-lanes"), isa.name()), |b| {
                b.iter(|| fd_on(isa, algorithm, black_box(&eight), black_box(&eight_state)))
            });
        }
    }
    group.finish();
}

fn forward_dynamics_benches(c: &mut Bench) {
    fd_group::<3>(c, "elbow_3r", &elbow_3r().0);
    fd_group::<6>(c, "ur5_6r", &ur5());
}

fn run_group(c: &mut Bench, name: &str, nominal: &Chain, task: &ChainTask, algorithms: &[FdAlgorithm]) {
    let plan = Plan::new(nominal, task, 0.001).expect("a plan");
    let runs = corners(nominal);
    let mut group = c.benchmark_group(format!("runs/{name}"));
    group.throughput(Throughput::Elements((8 * plan.steps()) as u64));
    let mut out = vec![Outcome::default(); runs.len()];
    for &algorithm in algorithms {
        for isa in Isa::available() {
            group.bench_function(BenchmarkId::new(format!("{algorithm:?}"), isa.name()), |b| {
                b.iter(|| chain::simulate_runs_on(isa, algorithm, &plan, black_box(&runs), None, &mut out))
            });
        }
    }
    group.finish();
}

/// docs/model.md §7's checks on the UR5-like arm along its motion: M regular, and
/// the Euler figure at most 1 (printed, so the bench says what it ran).
fn check_ur5(plan: &Plan) {
    let arm = ur5();
    let q: Vec<Vec<f64>> = plan.configurations().collect();
    let mass = chain::mass_matrix_check(&arm, &q)
        .expect("6 joints")
        .expect("configurations");
    let euler = chain::euler_check(&arm, plan.dt, &q)
        .expect("6 joints")
        .expect("configurations");
    eprintln!(
        "UR5-like 6R, radii {UR5_RADII:?} m, friction {UR5_FRICTION:?} N·m·s/rad: \
         λmin(M) {:.3e} kg·m², cond(M) ≤ {:.0}, dt·λmax(M⁻¹B) ≤ {:.3} (joint {})",
        mass.min_eigenvalue, mass.max_condition, euler.figure, euler.joint
    );
    assert!(mass.is_positive_definite() && euler.figure <= 1.0);
}

fn run_benches(c: &mut Bench) {
    let both = [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky];
    check_ur5(&Plan::new(&ur5(), &ur5_task(), 0.001).expect("a plan"));
    run_group(c, "ur5_6r", &ur5(), &ur5_task(), &both);
    let (planar, task) = planar_3r();
    run_group(c, "planar_3r", &planar, &task, &both);
    let (elbow, task) = elbow_3r();
    run_group(c, "elbow_3r", &elbow, &task, &both);

    let design = Design::new(0.43, 0.41, 2.2, 1.6);
    let (planar, task) = planar_2r(design);
    run_group(c, "planar_2r", &planar, &task, &[chain::KERNEL_FD]);
    let problem = paper::planar_case("paper:cubic-i").expect("a built-in case");
    let plan = CommandPlan::new(&problem, design).expect("reachable");
    let arms = LaneArms::new(
        &corner_designs(design, problem.tolerance.as_array()),
        &problem.simulation,
    );
    let mut group = c.benchmark_group("runs/planar_2r");
    group.throughput(Throughput::Elements((8 * plan.steps()) as u64));
    for isa in Isa::available() {
        group.bench_function(BenchmarkId::new("special_kernel", isa.name()), |b| {
            b.iter(|| simulate_lanes_on(isa, &plan, black_box(&arms), None))
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .with_measurement(ThreadCpuTime)
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = forward_dynamics_benches, run_benches
}
criterion_main!(benches);
