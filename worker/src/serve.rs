//! A worker of the pool: joins a pool by name, announces itself, costs the
//! work items it is sent with the same [`CostModel`] `--workers 0` uses, and
//! publishes their corner errors. Leaves on SIGINT/SIGTERM, on the
//! coordinator's stop, or by itself when its coordinator is gone.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use robopt_protocol::messages::{
    ControlKind, HelloKind, ItemStatus, ResultItem, ResultMessage, WireProblem, WorkItem, WorkMessage, WorkerHello,
    MAX_CORNERS,
};
use robopt_protocol::services::{self, PoolEvent, PoolName, COORDINATOR_NODE};
use robopt_protocol::Design;

use crate::CostModel;

/// How a worker was started.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub pool: PoolName,
    /// Cores announced to the coordinator (a worker costs on one thread).
    pub cores: u32,
    /// Give up when no coordinator has admitted this worker in this time.
    pub join_timeout: Duration,
    /// Announce this protocol version instead of ours (tests of the refusal).
    pub announced_version: u32,
    /// Report joins and leaves on stderr.
    pub verbose: bool,
    /// Open the pool's shared services only once stdin has a byte or ends.
    pub start_on_stdin: bool,
}

/// Why a worker stopped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ServeEnd {
    /// The coordinator said the run is over.
    Stopped,
    /// SIGINT or SIGTERM.
    Signalled,
    /// The coordinator died or left without a word.
    CoordinatorGone,
    /// No coordinator admitted this worker in time.
    NoCoordinator,
    /// The coordinator refused this worker (another protocol version, or
    /// over zenoh, its credentials).
    Refused(String),
    /// The worker could not go on (e.g. its results could not be sent).
    Failed(String),
}

impl ServeEnd {
    /// 0 for an orderly end, 2 for a refusal, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            ServeEnd::Stopped | ServeEnd::Signalled | ServeEnd::CoordinatorGone => 0,
            ServeEnd::Refused(_) => 2,
            ServeEnd::NoCoordinator | ServeEnd::Failed(_) => 1,
        }
    }
}

/// How often the worker looks for its coordinator, and re-announces itself
/// until admitted.
const LIVENESS_PERIOD: Duration = Duration::from_millis(250);

/// The cost model of the run being served, rebuilt when the run changes.
pub(crate) struct RunCache {
    run_id: u64,
    seed: u64,
    problem: WireProblem,
    model: CostModel,
}

fn worker_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    (u64::from(std::process::id()) << 32) | u64::from(nanos | 1)
}

/// Costs one item; never panics on what a peer sent.
fn cost_item(cache: &mut RunCache, item: &WorkItem) -> ResultItem {
    let mut result = ResultItem {
        item_id: item.item_id,
        status: ItemStatus::Rejected as u32,
        corner_mask: item.corner_mask,
        errors_m: [0.0; MAX_CORNERS],
    };
    let corner_count = cache.model.corner_count();
    // The corners asked for, in order, without allocating per item.
    let mut asked = [0usize; MAX_CORNERS];
    let mut n = 0;
    for corner in (0..corner_count).filter(|r| item.corner_mask & (1 << r) != 0) {
        asked[n] = corner;
        n += 1;
    }
    let corners = &asked[..n];
    let unknown_corners = item.corner_mask >> corner_count != 0;
    let [l1, l2, m1, m2] = item.design;
    let design = Design::new(l1, l2, m1, m2);
    if corners.is_empty() || unknown_corners || design.check_physical("work item").is_err() {
        return result;
    }
    let mut errors = [0.0; MAX_CORNERS];
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        cache
            .model
            .corner_errors(design, item.replicate, corners, &mut errors[..corners.len()])
    }));
    match outcome {
        Ok(Ok(())) => {
            for (slot, &corner) in corners.iter().enumerate() {
                result.errors_m[corner] = errors[slot];
            }
            result.status = ItemStatus::Ok as u32;
        }
        Ok(Err(_)) => result.status = ItemStatus::Unreachable as u32,
        Err(_) => {}
    }
    result
}

/// The reply of worker `worker_id` to `message`: every item costed, and the
/// time that took. The cost model is rebuilt when the message is for another
/// run, seed or problem; a problem that does not validate has every item
/// rejected.
pub(crate) fn cost_batch(cache: &mut Option<RunCache>, message: &WorkMessage, worker_id: u64) -> ResultMessage {
    let started = Instant::now();
    let mut reply = ResultMessage {
        run_id: message.run_id,
        worker_id,
        count: 0,
        _reserved: 0,
        compute_ns: 0,
        items: [ResultItem::EMPTY; robopt_protocol::messages::MAX_BATCH_ITEMS],
    };
    let fresh = cache
        .as_ref()
        .is_none_or(|c| c.run_id != message.run_id || c.seed != message.seed || c.problem != message.problem);
    if fresh {
        *cache = message.problem.to_problem().ok().map(|problem| RunCache {
            run_id: message.run_id,
            seed: message.seed,
            problem: message.problem,
            model: CostModel::new(&problem, message.seed),
        });
    }
    for (slot, item) in reply.items.iter_mut().zip(message.items()) {
        *slot = match cache.as_mut() {
            Some(cache) => cost_item(cache, item),
            None => ResultItem {
                item_id: item.item_id,
                status: ItemStatus::Rejected as u32,
                corner_mask: item.corner_mask,
                errors_m: [0.0; MAX_CORNERS],
            },
        };
        reply.count += 1;
    }
    reply.compute_ns = u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
    reply
}

/// Serves one coordinator until the run ends.
pub fn serve(options: &ServeOptions) -> Result<(ServeEnd, u64), String> {
    let id = worker_id();
    let node = services::create_node(&options.pool, &services::worker_node_name(id))?;
    // This worker's own channel, which no other process creates.
    let channel = services::open_worker_channel(&node, id)?;
    let port = |what: &str, e: &dyn std::fmt::Debug| format!("cannot create the worker's {what} port: {e:?}");
    // The work subscriber exists before the hello, so nothing sent after the
    // welcome can be missed.
    let work = channel
        .work
        .subscriber_builder()
        .create()
        .map_err(|e| port("work", &e))?;
    let work_wakeup = channel
        .events
        .listener_builder()
        .create()
        .map_err(|e| port("work event", &e))?;
    if options.start_on_stdin {
        // The coordinator that spawned this worker writes a byte once it has
        // created the pool's services (its end closes if it dies first).
        // Whatever the read gives, go on: a termination request is seen by
        // the wait set below.
        let mut byte = [0u8; 1];
        let _ = std::io::Read::read(&mut std::io::stdin(), &mut byte);
    }
    let pool = services::open_pool(&node)?;
    let control = pool
        .control
        .subscriber_builder()
        .create()
        .map_err(|e| port("control", &e))?;
    let control_wakeup = pool
        .control_events
        .listener_builder()
        .create()
        .map_err(|e| port("control event", &e))?;
    let hello = pool.hello.publisher_builder().create().map_err(|e| port("hello", &e))?;
    let results = pool
        .results
        .publisher_builder()
        .create()
        .map_err(|e| port("results", &e))?;
    let coordinator = pool
        .coordinator_events
        .notifier_builder()
        .create()
        .map_err(|e| port("coordinator event", &e))?;

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| format!("cannot create the worker's wait set: {e:?}"))?;
    let _work_guard = waitset
        .attach_notification(&work_wakeup)
        .map_err(|e| format!("wait set: {e:?}"))?;
    let _control_guard = waitset
        .attach_notification(&control_wakeup)
        .map_err(|e| format!("wait set: {e:?}"))?;

    let announce = |kind: HelloKind, items_costed: u64| {
        let message = WorkerHello::new(options.announced_version, kind, id, options.cores, items_costed);
        if let Ok(sample) = hello.loan_uninit() {
            let _ = sample.write_payload(message).send();
        }
        let _ = coordinator.notify_with_custom_event_id(PoolEvent::Hello.into());
    };

    let started = Instant::now();
    let mut welcomed: Option<(u64, u32)> = None; // (run id, coordinator pid)
    let mut last_check = Instant::now() - LIVENESS_PERIOD;
    // Until admitted, hellos go out after 1, 2, 4 … ms, then every
    // LIVENESS_PERIOD: a worker started with its coordinator joins at once,
    // one waiting for a coordinator costs nothing.
    let mut hello_every = Duration::from_millis(1);
    let mut cache: Option<RunCache> = None;
    let mut items_costed = 0u64;

    let end = loop {
        let period = if welcomed.is_none() {
            hello_every
        } else {
            LIVENESS_PERIOD
        };
        if last_check.elapsed() >= period {
            last_check = Instant::now();
            match welcomed {
                None if started.elapsed() > options.join_timeout => break ServeEnd::NoCoordinator,
                None => {
                    announce(HelloKind::Hello, 0);
                    hello_every = (hello_every * 2).min(LIVENESS_PERIOD);
                }
                Some((_, pid)) => {
                    let alive = services::pool_nodes(&options.pool)
                        .map(|nodes| {
                            nodes
                                .iter()
                                .any(|n| n.alive && n.name == COORDINATOR_NODE && n.pid == pid)
                        })
                        .unwrap_or(true);
                    if !alive {
                        break ServeEnd::CoordinatorGone;
                    }
                }
            }
        }
        let period = if welcomed.is_none() {
            hello_every
        } else {
            LIVENESS_PERIOD
        };
        let waited = waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, period);
        match waited {
            Ok(WaitSetRunResult::TerminationRequest) | Ok(WaitSetRunResult::Interrupt) => break ServeEnd::Signalled,
            Ok(_) => {}
            Err(e) => return Err(format!("waiting for work failed: {e:?}")),
        }
        let _ = work_wakeup.try_wait(|_| {});
        let _ = control_wakeup.try_wait(|_| {});

        let mut stop = None;
        while let Ok(Some(sample)) = control.receive() {
            let message = *sample.payload();
            if !message.addresses(id) {
                continue;
            }
            match message.kind() {
                Some(ControlKind::Welcome) if message.worker_id == id => {
                    welcomed = Some((message.run_id, message.coordinator_pid));
                    if options.verbose {
                        eprintln!(
                            "robopt-worker {id:016x}: joined pool {} (coordinator pid {})",
                            options.pool.as_str(),
                            message.coordinator_pid
                        );
                    }
                }
                Some(ControlKind::Refuse) if message.worker_id == id => {
                    stop = Some(ServeEnd::Refused(format!(
                        "the coordinator of pool {} speaks protocol version {}, this worker {}: rebuild robopt-worker from the same source as robopt",
                        options.pool.as_str(), message.protocol_version, options.announced_version
                    )));
                }
                Some(ControlKind::Stop) if welcomed.is_some_and(|(run, _)| run == message.run_id) => {
                    stop = Some(ServeEnd::Stopped)
                }
                _ => {}
            }
        }
        if let Some(end) = stop {
            break end;
        }

        while let Ok(Some(sample)) = work.receive() {
            let message: &WorkMessage = sample.payload();
            if welcomed.is_none_or(|(run, _)| run != message.run_id) {
                continue; // not for the run this worker serves
            }
            let reply = cost_batch(&mut cache, message, id);
            items_costed += u64::from(reply.count);
            drop(sample);
            let sample = results
                .loan_uninit()
                .map_err(|e| format!("cannot publish results: {e:?}"))?;
            sample
                .write_payload(reply)
                .send()
                .map_err(|e| format!("cannot publish results: {e:?}"))?;
            let _ = coordinator.notify_with_custom_event_id(PoolEvent::Results.into());
        }
    };

    if welcomed.is_some() && !matches!(end, ServeEnd::Refused(_)) {
        announce(HelloKind::Goodbye, items_costed);
    }
    if options.verbose {
        eprintln!(
            "robopt-worker {id:016x}: leaving pool {} ({end:?}, {items_costed} items costed)",
            options.pool.as_str()
        );
    }
    // Whoever is last out removes what a dead coordinator left behind.
    node.try_cleanup_dead_nodes();
    Ok((end, items_costed))
}

/// After the node is gone: when no member of the pool is left alive, remove
/// the pool's files (iceoryx2 leaves one management file per prefix).
pub fn remove_pool_files_if_last(pool: &PoolName) {
    let others_alive = services::pool_nodes(pool)
        .map(|nodes| nodes.iter().any(|n| n.alive))
        .unwrap_or(true);
    if !others_alive {
        services::remove_pool_files(pool);
    }
}

/// The worker's command line, shared by `robopt-worker` and `robopt worker`.
#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("coordinator").required(true).args(["pool", "connect"])))]
pub struct WorkerArgs {
    /// The shared-memory pool to join on this host (the coordinator's --pool).
    #[arg(long, conflicts_with = "connect")]
    pub pool: Option<String>,
    /// The zenoh endpoint of a coordinator on another host (its --listen), e.g. tcp/10.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Option<String>,
    /// With --connect: a file holding one line user:password, as the coordinator's.
    #[arg(long, value_name = "FILE", requires = "connect")]
    pub credentials: Option<std::path::PathBuf>,
    /// With --connect: costing threads (default: one per available core).
    #[arg(long, requires = "connect")]
    pub threads: Option<usize>,
    /// Give up when no coordinator admits this worker within this many seconds.
    #[arg(long, default_value_t = 600.0)]
    pub join_timeout_s: f64,
    /// Report joining and leaving on stderr.
    #[arg(long)]
    pub verbose: bool,
    /// Announce another protocol version (for testing the refusal).
    #[arg(long, hide = true)]
    pub announce_protocol_version: Option<u32>,
    /// Spawned by a coordinator: open the pool only once stdin has a byte or
    /// ends (the coordinator has created the pool's services).
    #[arg(long, hide = true, requires = "pool")]
    pub start_on_stdin: bool,
}

/// Reports how a worker ended and returns its exit code.
fn finish(outcome: Result<(ServeEnd, u64), String>, joined: &str, join_timeout_s: f64) -> u8 {
    match outcome {
        Ok((end, _)) => {
            match &end {
                ServeEnd::Refused(message) => eprintln!("robopt-worker: refused: {message}"),
                ServeEnd::Failed(message) => eprintln!("robopt-worker: {message}"),
                ServeEnd::NoCoordinator => {
                    eprintln!("robopt-worker: no coordinator admitted this worker to {joined} in {join_timeout_s} s")
                }
                _ => {}
            }
            end.exit_code()
        }
        Err(message) => {
            eprintln!("robopt-worker: {message}");
            1
        }
    }
}

/// Runs a worker to its end and returns the process exit code.
pub fn run_cli(args: &WorkerArgs) -> u8 {
    if !(args.join_timeout_s.is_finite() && args.join_timeout_s > 0.0) {
        eprintln!(
            "robopt-worker: --join-timeout-s {}: must be a positive number of seconds",
            args.join_timeout_s
        );
        return 2;
    }
    let join_timeout = Duration::from_secs_f64(args.join_timeout_s);
    let announced_version = args
        .announce_protocol_version
        .unwrap_or(robopt_protocol::PROTOCOL_VERSION);
    if let Some(connect) = &args.connect {
        let options = match remote_options(args, connect, join_timeout, announced_version) {
            Ok(options) => options,
            Err(message) => {
                eprintln!("robopt-worker: {message}");
                return 2;
            }
        };
        let outcome = crate::remote::serve_remote(&options);
        return finish(outcome, &format!("the coordinator at {connect}"), args.join_timeout_s);
    }
    let pool = match args.pool.as_deref().map(PoolName::parse) {
        Some(Ok(pool)) => pool,
        Some(Err(message)) => {
            eprintln!("robopt-worker: {message}");
            return 2;
        }
        None => {
            eprintln!("robopt-worker: give --pool NAME (this host) or --connect ENDPOINT (another host)");
            return 2;
        }
    };
    let options = ServeOptions {
        pool: pool.clone(),
        cores: 1,
        join_timeout,
        announced_version,
        verbose: args.verbose,
        start_on_stdin: args.start_on_stdin,
    };
    let outcome = serve(&options);
    remove_pool_files_if_last(&pool);
    finish(outcome, &format!("pool {}", pool.as_str()), args.join_timeout_s)
}

fn remote_options(
    args: &WorkerArgs,
    connect: &str,
    join_timeout: Duration,
    announced_version: u32,
) -> Result<crate::remote::RemoteOptions, String> {
    let endpoint = robopt_protocol::remote::Endpoint::parse(connect, "--connect")?;
    let credentials = args
        .credentials
        .as_deref()
        .map(|path| robopt_protocol::remote::Credentials::load(path, "--credentials"))
        .transpose()?;
    let threads = match args.threads {
        Some(0) => return Err("--threads 0: a worker needs at least one costing thread".to_string()),
        Some(n) if n > 1024 => return Err(format!("--threads {n}: at most 1024")),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    Ok(crate::remote::RemoteOptions {
        endpoint,
        credentials,
        threads,
        join_timeout,
        announced_version,
        verbose: args.verbose,
    })
}
