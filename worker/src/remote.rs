//! A worker on another host: joins a coordinator's zenoh endpoint instead of
//! a shared-memory pool, and costs the same work items with the same
//! [`crate::CostModel`] on several threads.
//!
//! Order of declarations: the work subscriber, then the liveliness token
//! (the coordinator's sign that the worker exists), then hellos until
//! welcomed, so nothing sent to the worker can precede its subscriber.

use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use robopt_protocol::messages::{ControlKind, HelloKind, WorkMessage, WorkerHello};
use robopt_protocol::remote::{self, keys, Credentials, Endpoint};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::serve::{cost_batch, RunCache, ServeEnd};

/// How a remote worker was started.
#[derive(Debug, Clone)]
pub struct RemoteOptions {
    pub endpoint: Endpoint,
    pub credentials: Option<Credentials>,
    /// Costing threads, announced to the coordinator as cores.
    pub threads: usize,
    pub join_timeout: Duration,
    pub announced_version: u32,
    pub verbose: bool,
}

/// What the zenoh callbacks hand to the worker's loop.
enum Incoming {
    Work(Vec<u8>),
    Control(Vec<u8>),
    Coordinator { alive: bool },
}

/// Waits for the endpoint to accept TCP connections, then opens the session.
/// A session refused although the port answers is a refusal of this worker
/// (its credentials), not something a retry mends.
fn connect(options: &RemoteOptions, stop: &AtomicBool) -> Result<zenoh::Session, ServeEnd> {
    let started = Instant::now();
    let mut pause = Duration::from_millis(20);
    let mut told = false;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(ServeEnd::Signalled);
        }
        let reachable = options
            .endpoint
            .socket_addrs()
            .unwrap_or_default()
            .iter()
            .any(|a| TcpStream::connect_timeout(a, Duration::from_secs(1)).is_ok());
        if reachable {
            let config =
                remote::worker_config(&options.endpoint, options.credentials.as_ref()).map_err(ServeEnd::Refused)?;
            match zenoh::open(config).wait() {
                Ok(session) => return Ok(session),
                Err(e) => {
                    let with = match &options.credentials {
                        Some(c) => format!(
                            "the credentials of user {:?} (--credentials {}): wrong user or password?",
                            c.user,
                            c.path.display()
                        ),
                        None => "no credentials: does the coordinator require --credentials?".to_string(),
                    };
                    // Zenoh's message without the source location it appends.
                    let text = e.to_string();
                    let reason = text.split("  at ").next().unwrap_or_default().trim().to_string();
                    return Err(ServeEnd::Refused(format!(
                        "the coordinator at {} accepts connections but refused this session with {with} (zenoh: {reason})",
                        options.endpoint
                    )));
                }
            }
        }
        if started.elapsed() > options.join_timeout {
            return Err(ServeEnd::NoCoordinator);
        }
        if options.verbose && !told {
            eprintln!("robopt-worker: waiting for a coordinator at {}", options.endpoint);
            told = true;
        }
        std::thread::sleep(pause);
        pause = (pause * 2).min(Duration::from_millis(500));
    }
}

/// Serves one coordinator over zenoh until the run ends.
pub fn serve_remote(options: &RemoteOptions) -> Result<(ServeEnd, u64), String> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .map_err(|e| format!("cannot handle signal {signal}: {e}"))?;
    }
    let session = match connect(options, &stop) {
        Ok(session) => session,
        Err(end) => return Ok((end, 0)),
    };
    // Random, without the top bit (the coordinator's mark of remote ids).
    let id = (rand::random::<u64>() >> 1) | 1;
    fn zenoh_error(what: &'static str) -> impl Fn(zenoh::Error) -> String {
        move |e| format!("cannot declare the worker's {what}: {e}")
    }
    let (tx, rx) = mpsc::channel::<Incoming>();

    let work_tx = tx.clone();
    let _work = session
        .declare_subscriber(keys::work(id))
        .callback(move |sample| {
            let _ = work_tx.send(Incoming::Work(sample.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(zenoh_error("work subscriber"))?;
    let control_tx = tx.clone();
    let _control = session
        .declare_subscriber(keys::CONTROL)
        .callback(move |sample| {
            let _ = control_tx.send(Incoming::Control(sample.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(zenoh_error("control subscriber"))?;
    let coordinator_tx = tx;
    let _coordinator = session
        .liveliness()
        .declare_subscriber(keys::COORDINATOR)
        .history(true)
        .callback(move |sample| {
            let alive = sample.kind() == SampleKind::Put;
            let _ = coordinator_tx.send(Incoming::Coordinator { alive });
        })
        .wait()
        .map_err(zenoh_error("coordinator liveliness subscriber"))?;
    let token = session
        .liveliness()
        .declare_token(keys::worker(id))
        .wait()
        .map_err(zenoh_error("liveliness token"))?;
    let hello = remote::declare_publisher(&session, keys::HELLO).map_err(zenoh_error("hello publisher"))?;
    let results =
        Arc::new(remote::declare_publisher(&session, keys::results(id)).map_err(zenoh_error("results publisher"))?);

    let announce = |kind: HelloKind, items_costed: u64| {
        let message = WorkerHello::new(
            options.announced_version,
            kind,
            id,
            options.threads as u32,
            items_costed,
        );
        let _ = hello.put(remote::bytes_of(&message)).wait();
    };

    // The costing threads: each takes whole messages, keeps its own cost
    // model, and publishes its results itself.
    let items_costed = Arc::new(AtomicU64::new(0));
    let (queue_tx, queue_rx) = mpsc::channel::<WorkMessage>();
    let queue_rx = Arc::new(Mutex::new(queue_rx));
    let publish_failed = Arc::new(Mutex::new(None::<String>));
    let threads: Vec<_> = (0..options.threads)
        .map(|_| {
            let queue = Arc::clone(&queue_rx);
            let results = Arc::clone(&results);
            let counted = Arc::clone(&items_costed);
            let failed = Arc::clone(&publish_failed);
            std::thread::spawn(move || {
                let mut cache: Option<RunCache> = None;
                loop {
                    let message = match queue.lock() {
                        Ok(queue) => queue.recv(),
                        Err(_) => return,
                    };
                    let Ok(message) = message else { return };
                    let reply = cost_batch(&mut cache, &message, id);
                    counted.fetch_add(u64::from(reply.count), Ordering::Relaxed);
                    if let Err(e) = results.put(remote::results_bytes(&reply)).wait() {
                        if let Ok(mut failed) = failed.lock() {
                            failed.get_or_insert(format!("cannot publish results: {e}"));
                        }
                        return;
                    }
                }
            })
        })
        .collect();

    let started = Instant::now();
    let mut welcomed: Option<u64> = None; // run id
    let mut coordinator_seen = false;
    let mut hello_every = Duration::from_millis(1);
    let mut last_hello = Instant::now() - Duration::from_secs(1);
    let end = loop {
        if stop.load(Ordering::Relaxed) {
            break ServeEnd::Signalled;
        }
        if let Some(message) = publish_failed.lock().ok().and_then(|f| f.clone()) {
            break ServeEnd::Failed(message);
        }
        if welcomed.is_none() {
            if started.elapsed() > options.join_timeout {
                break ServeEnd::NoCoordinator;
            }
            if last_hello.elapsed() >= hello_every {
                announce(HelloKind::Hello, 0);
                last_hello = Instant::now();
                hello_every = (hello_every * 2).min(Duration::from_millis(250));
            }
        }
        let incoming = match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(incoming) => incoming,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => break ServeEnd::CoordinatorGone,
        };
        match incoming {
            Incoming::Coordinator { alive: true } => coordinator_seen = true,
            Incoming::Coordinator { alive: false } if coordinator_seen => break ServeEnd::CoordinatorGone,
            Incoming::Coordinator { .. } => {}
            Incoming::Control(bytes) => {
                let Some(message) = remote::control_from_bytes(&bytes) else {
                    continue;
                };
                if !message.addresses(id) {
                    continue;
                }
                match message.kind() {
                    Some(ControlKind::Welcome) if message.worker_id == id => {
                        if options.verbose && welcomed.is_none() {
                            eprintln!(
                                "robopt-worker {id:016x}: joined the coordinator at {} with {} threads",
                                options.endpoint, options.threads
                            );
                        }
                        welcomed = Some(message.run_id);
                    }
                    Some(ControlKind::Welcome) => {}
                    Some(ControlKind::Refuse) if message.worker_id == id => {
                        break ServeEnd::Refused(format!(
                            "the coordinator at {} speaks protocol version {}, this worker {}: rebuild robopt-worker from the same source as robopt",
                            options.endpoint, message.protocol_version, options.announced_version
                        ));
                    }
                    Some(ControlKind::Stop) if welcomed == Some(message.run_id) => break ServeEnd::Stopped,
                    _ => {}
                }
            }
            Incoming::Work(bytes) => {
                let Some(message) = remote::work_from_bytes(&bytes) else {
                    continue; // not a work message of this version
                };
                if welcomed == Some(message.run_id) && queue_tx.send(message).is_err() {
                    break ServeEnd::Failed("the costing threads are gone".to_string());
                }
            }
        }
    };
    drop(queue_tx);
    for thread in threads {
        let _ = thread.join();
    }
    let items_costed = items_costed.load(Ordering::Relaxed);
    if welcomed.is_some() && !matches!(end, ServeEnd::Refused(_)) {
        announce(HelloKind::Goodbye, items_costed);
    }
    if options.verbose {
        eprintln!(
            "robopt-worker {id:016x}: leaving the coordinator at {} ({end:?}, {items_costed} items costed)",
            options.endpoint
        );
    }
    let _ = token.undeclare().wait();
    let _ = session.close().wait();
    Ok((end, items_costed))
}
