//! Work a worker is sent, made to break it (property tests): designs with
//! NaN, ±∞, subnormals, huge and negative values, lengths and counts that
//! lie, masks and runs beyond the problem. A worker answers every item it
//! can see, with a status that says what happened, never panics (the panic
//! hook counts), and answers the same message the same way twice.

use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use robopt_protocol::messages::{
    ItemStatus, ProblemMessage, WorkItem, WorkMessage, MAX_BATCH_ITEMS, MAX_DESIGN, RUNS_PER_ITEM,
};
use robopt_protocol::Problem;
use robopt_worker::serve::batch::Costing;

/// Cases per problem, each a message of 1 to 3 items (and what a lying
/// count adds): about 0.2 s in release for the whole file.
const CASES: u32 = 512;

static PANICS: AtomicUsize = AtomicUsize::new(0);

/// A value a hostile peer may put in a design.
fn hostile_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::from_bits(1)),
        Just(-f64::from_bits(1)),
        Just(f64::MIN_POSITIVE),
        Just(f64::MAX),
        Just(1e300),
        Just(-1.0),
        Just(0.0),
        Just(-0.0),
        any::<f64>(),
        0.0..3.0f64,
    ]
}

/// An item of `n` design values, honest (inside `bounds`) or hostile.
fn item(bounds: Vec<[f64; 2]>) -> impl Strategy<Value = WorkItem> {
    let n = bounds.len();
    let honest = bounds.iter().map(|&[lo, hi]| (lo..=hi).boxed()).collect::<Vec<_>>();
    let design = prop_oneof![
        3 => honest,
        2 => prop::collection::vec(hostile_value(), n),
        1 => prop::collection::vec(hostile_value(), 0..=MAX_DESIGN),
    ];
    (
        design,
        any::<u64>(),
        prop_oneof![3 => Just(0u32), 1 => any::<u32>()],
        prop_oneof![4 => Just(0u32), 1 => 0..16u32, 1 => any::<u32>()],
        prop_oneof![4 => Just(0xffu32), 1 => 1..256u32, 1 => any::<u32>()],
        prop_oneof![
            6 => Just(None),
            1 => Just(Some(u32::MAX)),
            1 => (0..=MAX_DESIGN as u32 + 4).prop_map(Some)
        ],
    )
        .prop_map(|(design, id, replicate, first_run, run_mask, lie)| {
            let mut item = WorkItem::new(&design, replicate, first_run, run_mask);
            item.item_id = id;
            if let Some(len) = lie {
                item.design_len = len;
            }
            item
        })
}

fn check(problem: &Problem, runs: usize, name: &str) {
    let bounds: Vec<[f64; 2]> = problem.variables().iter().map(|(_, _, b)| *b).collect();
    let problem_message = ProblemMessage::new(9, problem).expect("the problem fits a message");
    let strategy = (
        prop::collection::vec(item(bounds.clone()), 1..4),
        prop_oneof![
            6 => Just(None),
            1 => Just(Some(u32::MAX)),
            1 => (0..=MAX_BATCH_ITEMS as u32 + 2).prop_map(Some)
        ],
        any::<u64>(),
    );
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: CASES,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    let costing = std::cell::RefCell::new(Costing::new());
    costing.borrow_mut().learn(&problem_message);
    let statuses = std::cell::RefCell::new([0usize; 6]);
    let outcome = runner.run(&strategy, |(items, count, seed)| {
        let mut message = WorkMessage::batches(9, seed % 4, problem_message.digest, &items)
            .next()
            .expect("one batch");
        if let Some(count) = count {
            message.count = count;
        }
        let panics = PANICS.load(Ordering::SeqCst);
        let reply = costing.borrow_mut().cost(&message, 5);
        prop_assert_eq!(PANICS.load(Ordering::SeqCst), panics, "costing panicked");
        let seen = message.items();
        prop_assert_eq!(reply.count as usize, seen.len());
        for (answer, asked) in reply.items().iter().zip(seen) {
            prop_assert_eq!(answer.item_id, asked.item_id);
            let status = answer.status();
            prop_assert!(status.is_some(), "status {}", answer.status);
            statuses.borrow_mut()[answer.status as usize] += 1;
            let design = asked.design();
            let well_formed = design.len() == bounds.len()
                && design.iter().all(|v| v.is_finite())
                && asked.run_mask != 0
                && asked.run_mask >> RUNS_PER_ITEM == 0
                && (0..RUNS_PER_ITEM)
                    .filter(|r| asked.run_mask & (1 << r) != 0)
                    .all(|r| (asked.first_run as usize).saturating_add(r) < runs);
            if well_formed {
                statuses.borrow_mut()[5] += 1;
            }
            let asked_runs = (0..RUNS_PER_ITEM).filter(|r| asked.run_mask & (1 << r) != 0);
            match status {
                _ if !well_formed => prop_assert_eq!(status, Some(ItemStatus::Rejected)),
                Some(ItemStatus::Ok) => {
                    for r in asked_runs {
                        let e = answer.errors_m[r];
                        prop_assert!(e.is_finite() && e >= 0.0, "run {}: {}", r, e);
                    }
                }
                Some(ItemStatus::Diverged) => {
                    prop_assert!(asked_runs.map(|r| answer.errors_m[r]).any(|e| e.is_infinite()));
                }
                Some(ItemStatus::Unreachable) => {}
                other => prop_assert!(false, "a well-formed item answered {:?}", other),
            }
        }
        // The same message, the same answer, bit for bit.
        let again = costing.borrow_mut().cost(&message, 5);
        prop_assert!(again.items() == reply.items());
        Ok(())
    });
    if let Err(e) = outcome {
        panic!("{name}: {e}");
    }
    let statuses = statuses.into_inner();
    eprintln!("{name}: statuses Ok/Unreachable/Rejected/Diverged/BadProblem, well-formed {statuses:?}");
    assert!(statuses[ItemStatus::Ok as usize] > 0, "{name}: some items are honest");
    assert!(statuses[ItemStatus::Rejected as usize] > 0, "{name}: some are not");
    assert!(
        statuses[ItemStatus::Unreachable as usize] + statuses[ItemStatus::Diverged as usize] > 0,
        "{name}: some are well-formed but absurd"
    );
}

#[test]
fn hostile_work_never_panics_a_worker_and_every_item_is_answered_for_what_it_is() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        PANICS.fetch_add(1, Ordering::SeqCst);
        previous(info);
    }));
    let planar = robopt_protocol::paper::case("cubic-i").expect("a built-in case");
    check(
        &planar,
        robopt_worker::CostModel::new(&planar, 0).runs(),
        "paper:cubic-i",
    );
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/planar-2r-dh.toml"))
        .expect("the example");
    let chain = Problem::from_toml(&text).expect("the example is valid");
    let runs = robopt_worker::CostModel::new(&chain, 0).runs();
    check(&chain, runs, "examples/planar-2r-dh.toml");
}
