//! The time-step loop allocates nothing, and costing a candidate allocates a
//! fixed amount however long the motion is (issue 2, "fast enough").

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use robopt_protocol::{Design, PlanarProblem, Problem};
use robopt_worker::{simulate, Arm, CommandPlan, CostModel};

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
fn simulating_allocates_nothing_and_costing_a_fixed_amount() {
    let problem = PlanarProblem::default();
    let design = Design::new(0.4, 0.4, 2.0, 2.0);
    let plan = CommandPlan::new(&problem, design).unwrap();
    let arm = Arm::new(design, &problem.simulation);
    let noise = vec![[0.001, -0.002]; plan.steps()];
    assert_eq!(
        allocations_during(|| {
            simulate(&plan, &arm, Some(&noise));
        }),
        0
    );
    assert_eq!(
        allocations_during(|| {
            simulate(&plan, &arm, None);
        }),
        0
    );

    let per_evaluation = |duration: f64| {
        let mut p = problem.clone();
        p.task.duration = duration;
        let mut model = CostModel::new(&Problem::Planar(p), 1);
        model.evaluate(&design.to_array(), 0); // warm the plan buffer
        allocations_during(|| {
            model.evaluate(&design.to_array(), 0);
        })
    };
    let short = per_evaluation(0.5);
    let long = per_evaluation(2.0);
    assert_eq!(short, long, "allocations must not grow with the number of steps");
    assert!(short < 30, "{short} allocations per evaluation");

    // What the optimizer's hot path calls: the errors of a candidate's
    // simulations, once the draw's realisations are held, allocate nothing,
    // whatever the estimator.
    for robust in [
        "",
        "[robust]\nestimator = \"sobol\"\nsamples = 16\nreplicates = 2\n",
        "[robust]\nestimator = \"lhs\"\nsamples = 12\n",
    ] {
        let mut model = CostModel::new(&Problem::from_toml(robust).unwrap(), 1);
        let sims: Vec<usize> = (0..model.runs()).collect();
        let mut out = vec![0.0; sims.len()];
        let other = Design::new(0.41, 0.39, 2.0, 2.0);
        model.corner_errors(&design.to_array(), 0, &sims, &mut out).unwrap();
        let n = allocations_during(|| {
            model.corner_errors(&other.to_array(), 0, &sims, &mut out).unwrap();
        });
        assert_eq!(n, 0, "{robust:?}: {n} allocations costing a candidate");
    }
}
