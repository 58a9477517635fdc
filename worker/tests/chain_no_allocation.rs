//! The serial chain's time loop allocates nothing: one simulation on the
//! scalar path and a candidate's runs in the lane kernel, with and without
//! a torque disturbance, on every instruction set.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use robopt_kernel::TimeLaw;
use robopt_worker::chain::{self, Chain, ChainTask, Endpoints, FdAlgorithm, Link, Outcome, Plan, RunNoise};
use robopt_worker::planar::lanes::Isa;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only the measuring thread's allocations count: the test harness's
    // own thread allocates at times of its choosing (seen once in CI: 2
    // allocations in a window of a loop that makes none).
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

// One test function, so no other test allocates while this one counts.
#[test]
fn simulating_a_chain_allocates_nothing() {
    let nominal = Chain::new(&[
        Link::new(0.0, 0.2, std::f64::consts::FRAC_PI_2, 0.0, 3.0)
            .with_radius(0.05)
            .with_friction(2.0),
        Link::new(0.4, 0.0, 0.0, 0.0, 2.5).with_radius(0.04).with_friction(1.5),
        Link::new(0.35, 0.0, 0.0, 0.0, 1.5).with_radius(0.03).with_friction(0.8),
    ])
    .unwrap();
    let task = ChainTask {
        trajectory: TimeLaw::Quintic,
        duration_s: 0.3,
        endpoints: Endpoints::Joint {
            start_q: vec![0.1, 0.5, -0.4],
            destination_q: vec![0.6, 0.9, -1.0],
        },
    };
    let plan = Plan::new(&nominal, &task, 0.001).unwrap();
    let runs: Vec<Chain> = (0..11)
        .map(|r| {
            let mut run = nominal;
            run.links_mut()[1].a += 1e-5 * r as f64;
            run
        })
        .collect();
    let single = vec![0.003; plan.steps() * 3];
    let mut noise = RunNoise::new(runs.len(), plan.steps(), 3);
    for r in 0..runs.len() {
        noise.set_run(r, &single).unwrap();
    }
    let mut out = vec![Outcome::default(); runs.len()];
    let isas = Isa::available();

    for algorithm in [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky] {
        for disturbance in [None, Some(single.as_slice())] {
            let count = allocations_during(|| {
                chain::simulate_with(algorithm, &plan, &runs[0], disturbance).unwrap();
            });
            assert_eq!(count, 0, "{algorithm:?}, scalar path");
        }
        for &isa in &isas {
            for disturbance in [None, Some(&noise)] {
                let count = allocations_during(|| {
                    chain::simulate_runs_on(isa, algorithm, &plan, &runs, disturbance, &mut out).unwrap();
                });
                assert_eq!(count, 0, "{algorithm:?} on {isa:?}");
            }
        }
    }
}
