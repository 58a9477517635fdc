//! A hostile member of a pool, for the tests in `tests/tests/hostile.rs`:
//! it speaks the pool's protocol over iceoryx2 but does what no robopt
//! process does.
//!
//! - `robopt-rogue worker POOL`: joins as a worker that costs honestly but
//!   floods the coordinator with hellos (its own, repeated; strangers' ids
//!   with no node; another protocol version; id 0; unknown kinds) and sends
//!   every result twice, once more for another run, once more under a
//!   stranger's id and once more for items never sent.
//! - `robopt-rogue coordinator POOL`: takes the pool as its coordinator,
//!   admits the first worker and sends it hostile designs and malformed
//!   items, then stops it. It prints one line per item answered:
//!   `item <id> status <s> errors <e0,e1,…>`.
//!
//! It exits 0 when it did all that, 1 with a message otherwise. Nothing
//! here is part of robopt.

use std::time::{Duration, Instant};

use robopt_protocol::messages::{
    ControlKind, HelloKind, PoolControl, ProblemMessage, ResultMessage, WorkItem, WorkMessage, WorkerHello,
    MAX_BATCH_ITEMS, MAX_DESIGN,
};
use robopt_protocol::services::{self, PoolEvent, PoolName, COORDINATOR_NODE};
use robopt_protocol::PROTOCOL_VERSION;
use robopt_worker::serve::batch::Costing;
use robopt_worker::serve::session::new_worker_id;
use robopt_worker::MODEL_BUILD_ID;

type Failure = Box<dyn std::error::Error>;

/// How long either side waits for the other before giving up.
const PATIENCE: Duration = Duration::from_secs(60);

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let outcome = match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["worker", pool] => PoolName::parse(pool).map_err(Failure::from).and_then(|p| {
            let outcome = worker(&p);
            robopt_worker::serve::remove_pool_files_if_last(&p);
            outcome
        }),
        ["coordinator", pool] => PoolName::parse(pool).map_err(Failure::from).and_then(|p| {
            let outcome = coordinator(&p);
            robopt_worker::serve::remove_pool_files_if_last(&p);
            outcome
        }),
        _ => Err("usage: robopt-rogue worker|coordinator POOL".into()),
    };
    if let Err(e) = outcome {
        eprintln!("robopt-rogue: {e}");
        std::process::exit(1);
    }
}

fn hello(protocol_version: u32, kind: u32, worker_id: u64) -> WorkerHello {
    let mut message = WorkerHello::new(protocol_version, HelloKind::Hello, worker_id, 1, MODEL_BUILD_ID);
    message.kind = kind;
    message
}

/// One burst of hellos no worker sends, and `repeats` of its own.
fn flood(own: u64, repeats: usize) -> Vec<WorkerHello> {
    let mut burst = Vec::new();
    for k in 0..16u64 {
        // A stranger: an id with no node in the pool.
        burst.push(hello(
            PROTOCOL_VERSION,
            HelloKind::Hello as u32,
            (own ^ (k + 1) << 8) | 1,
        ));
        burst.push(hello(
            PROTOCOL_VERSION + 1,
            HelloKind::Hello as u32,
            (own ^ (k + 1) << 16) | 1,
        ));
        burst.push(hello(PROTOCOL_VERSION, HelloKind::Hello as u32, 0));
        burst.push(hello(PROTOCOL_VERSION, 77 + k as u32, own));
    }
    burst.extend((0..repeats).map(|_| hello(PROTOCOL_VERSION, HelloKind::Hello as u32, own)));
    burst
}

fn worker(pool: &PoolName) -> Result<(), Failure> {
    let id = new_worker_id();
    let node = services::create_node(pool, &services::worker_node_name(id), services::Signals::Iceoryx)?;
    let channel = services::open_worker_channel(&node, id)?;
    let work = channel.work.subscriber_builder().create()?;
    let problems = channel.problem.subscriber_builder().create()?;
    let shared = services::open_pool(&node)?;
    let control = shared.control.subscriber_builder().create()?;
    let hellos = shared.hello.publisher_builder().create()?;
    let results = shared.results.publisher_builder().create()?;
    let coordinator = shared.coordinator_events.notifier_builder().create()?;
    let send_hellos = |burst: Vec<WorkerHello>| -> Result<(), Failure> {
        // In slices the coordinator's buffer holds, so that the flood is
        // read rather than overwritten.
        for slice in burst.chunks(services::QUEUE_MESSAGES / 2) {
            for message in slice {
                hellos.loan_uninit()?.write_payload(*message).send()?;
            }
            coordinator.notify_with_custom_event_id(PoolEvent::Hello.into())?;
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    };
    let publish = |message: ResultMessage| -> Result<(), Failure> {
        results.loan_uninit()?.write_payload(message).send()?;
        coordinator.notify_with_custom_event_id(PoolEvent::Results.into())?;
        Ok(())
    };

    let started = Instant::now();
    let mut costing = Costing::new();
    let mut run = None;
    let mut last_flood = Instant::now() - Duration::from_secs(1);
    let mut costed = 0u64;
    while started.elapsed() < PATIENCE {
        if last_flood.elapsed() > Duration::from_millis(100) {
            send_hellos(flood(id, if run.is_some() { 50 } else { 5 }))?;
            last_flood = Instant::now();
        }
        while let Some(sample) = control.receive()? {
            let message = *sample.payload();
            match message.kind() {
                Some(ControlKind::Welcome) if message.worker_id == id => {
                    if run.is_none() {
                        // A flood the coordinator is surely up to read.
                        send_hellos(flood(id, 50))?;
                    }
                    run = Some(message.run_id);
                }
                Some(ControlKind::Stop) if run == Some(message.run_id) && message.addresses(id) => {
                    let goodbye = WorkerHello::new(PROTOCOL_VERSION, HelloKind::Goodbye, id, 1, costed);
                    send_hellos(vec![goodbye])?;
                    return Ok(());
                }
                _ => {}
            }
        }
        while let Some(sample) = problems.receive()? {
            costing.learn(sample.payload());
        }
        while let Some(sample) = work.receive()? {
            let message: &WorkMessage = sample.payload();
            if Some(message.run_id) != run || !costing.knows(message.problem_digest) {
                continue;
            }
            let reply = costing.cost(message, id);
            costed += u64::from(reply.count);
            publish(reply)?;
            publish(reply)?;
            publish(ResultMessage {
                run_id: reply.run_id ^ 0x5a5a,
                ..reply
            })?;
            publish(ResultMessage {
                worker_id: id ^ 0x100,
                ..reply
            })?;
            let mut stray = reply;
            for item in stray.items.iter_mut() {
                item.item_id = item.item_id.wrapping_add(1 << 40);
            }
            publish(stray)?;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Err("no coordinator stopped this worker in time".into())
}

/// The hostile items, each with its id, and what they are.
fn hostile_items(nominal: &[f64], all: u32) -> Vec<(&'static str, WorkItem)> {
    let n = nominal.len();
    let with = |value: f64| vec![value; n];
    let mut one_nan = nominal.to_vec();
    one_nan[n - 1] = f64::NAN;
    let mut items = vec![
        ("nominal", WorkItem::new(nominal, 0, 0, all)),
        ("nan", WorkItem::new(&with(f64::NAN), 0, 0, all)),
        ("one-nan", WorkItem::new(&one_nan, 0, 0, all)),
        ("inf", WorkItem::new(&with(f64::INFINITY), 0, 0, all)),
        ("-inf", WorkItem::new(&with(f64::NEG_INFINITY), 0, 0, all)),
        ("subnormal", WorkItem::new(&with(f64::from_bits(1)), 0, 0, all)),
        ("huge", WorkItem::new(&with(1e300), 0, 0, all)),
        ("max", WorkItem::new(&with(f64::MAX), 0, 0, all)),
        ("negative", WorkItem::new(&with(-1.0), 0, 0, all)),
        ("zero", WorkItem::new(&with(0.0), 0, 0, all)),
        ("short", WorkItem::new(&nominal[..n - 1], 0, 0, all)),
        ("no-runs", WorkItem::new(nominal, 0, 0, 0)),
        ("runs-beyond", WorkItem::new(nominal, 0, 0, all << 8 | 1 << 31)),
        ("first-run-max", WorkItem::new(nominal, 0, u32::MAX, all)),
        ("replicate-max", WorkItem::new(nominal, u32::MAX, 0, all)),
        ("nominal-again", WorkItem::new(nominal, 0, 0, all)),
    ];
    let mut lying = WorkItem::new(nominal, 0, 0, all);
    lying.design_len = u32::MAX;
    items.push(("design-len-max", lying));
    let mut full = WorkItem::new(&vec![0.5; MAX_DESIGN], 0, 0, all);
    full.design_len = MAX_DESIGN as u32;
    items.push(("design-full", full));
    for (k, (_, item)) in items.iter_mut().enumerate() {
        item.item_id = k as u64 + 1;
    }
    items
}

fn coordinator(pool: &PoolName) -> Result<(), Failure> {
    let node = services::create_node(pool, COORDINATOR_NODE, services::Signals::Own)?;
    let _lock = services::claim_coordinator(&node)?;
    let shared = services::open_pool(&node)?;
    let hellos = shared.hello.subscriber_builder().create()?;
    let control = shared.control.publisher_builder().create()?;
    let control_wakeup = shared.control_events.notifier_builder().create()?;
    let results = shared.results.subscriber_builder().create()?;
    let say = |message: PoolControl| -> Result<(), Failure> {
        control.loan_uninit()?.write_payload(message).send()?;
        control_wakeup.notify_with_custom_event_id(PoolEvent::Control.into())?;
        Ok(())
    };

    let started = Instant::now();
    let worker = loop {
        if started.elapsed() > PATIENCE {
            return Err("no worker said hello".into());
        }
        if let Some(sample) = hellos.receive()? {
            if sample.payload().kind() == Some(HelloKind::Hello) {
                break sample.payload().worker_id;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let run_id = 0x7e57;
    let problem = robopt_protocol::paper::case("cubic-i")?;
    let runs = robopt_worker::CostModel::new(&problem, 3).runs().min(8);
    let all = ((1u64 << runs) - 1) as u32;
    let nominal: Vec<f64> = problem
        .variables()
        .iter()
        .map(|(_, _, [lo, hi])| 0.5 * (lo + hi))
        .collect();
    let message = ProblemMessage::new(run_id, &problem).ok_or("the problem does not fit a message")?;
    let mut corrupt = message;
    corrupt.digest ^= 1; // its text no longer matches: the worker must refuse it
    let channel = services::open_worker_channel(&node, worker)?;
    let work = channel.work.publisher_builder().create()?;
    let problem_port = channel.problem.publisher_builder().create()?;
    let wakeup = channel.events.notifier_builder().create()?;
    for m in [message, corrupt] {
        problem_port.loan_uninit()?.write_payload(m).send()?;
    }
    say(PoolControl::new(ControlKind::Welcome, worker, run_id))?;
    // A worker takes work only once it has read its welcome (work of a run
    // it has not joined is not its own): give it the moment robopt's
    // dispatcher would.
    std::thread::sleep(Duration::from_millis(300));

    let items = hostile_items(&nominal, all);
    let text: Vec<String> = nominal.iter().map(|v| v.to_string()).collect();
    println!("nominal {}", text.join(","));
    let mut batches: Vec<WorkMessage> = WorkMessage::batches(
        run_id,
        3,
        message.digest,
        &items.iter().map(|(_, i)| *i).collect::<Vec<_>>(),
    )
    .collect();
    // A count beyond the array, and work naming a problem that did not
    // validate. (Work naming a problem never sent waits for it: a worker
    // takes problems and work from two topics.)
    let mut overfull = WorkMessage::batches(run_id, 3, message.digest, &[items[0].1])
        .next()
        .ok_or("a batch")?;
    overfull.count = u32::MAX;
    overfull.items[0].item_id = 101;
    batches.push(overfull);
    let mut refused = WorkMessage::batches(run_id, 3, corrupt.digest, &[items[0].1])
        .next()
        .ok_or("a batch")?;
    refused.items[0].item_id = 102;
    batches.push(refused);
    let expected = items.len() + MAX_BATCH_ITEMS + 1;
    for m in &batches {
        work.loan_uninit()?.write_payload(*m).send()?;
    }
    wakeup.notify_with_custom_event_id(PoolEvent::Work.into())?;

    let mut answered = 0;
    let mut names: std::collections::BTreeMap<u64, &str> = items.iter().map(|(n, i)| (i.item_id, *n)).collect();
    names.insert(101, "overfull");
    names.insert(102, "bad-problem");
    while answered < expected {
        if started.elapsed() > PATIENCE {
            return Err(format!("{answered} of {expected} items answered").into());
        }
        let Some(sample) = results.receive()? else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        let reply: &ResultMessage = sample.payload();
        for item in reply.items() {
            answered += 1;
            let errors: Vec<String> = item.errors_m.iter().map(|e| format!("{e:e}")).collect();
            println!(
                "item {} {} status {} errors {}",
                item.item_id,
                names.get(&item.item_id).copied().unwrap_or("?"),
                item.status,
                errors.join(",")
            );
        }
    }
    say(PoolControl::new(ControlKind::Stop, 0, run_id))?;
    // The worker's goodbye, so it has left before this node goes.
    let bye = Instant::now();
    while bye.elapsed() < Duration::from_secs(5) {
        if let Some(sample) = hellos.receive()? {
            if sample.payload().kind() == Some(HelloKind::Goodbye) {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}
