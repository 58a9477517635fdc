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

use robopt_protocol::messages::{ProblemMessage, WorkMessage, WorkerHello};
use robopt_protocol::remote::{self, keys, Credentials, Endpoint, TlsFiles};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use super::batch::Costing;
use super::session::{new_worker_id, Joining, ServeEnd, Session};
use super::ServeError;

/// How a remote worker was started.
#[derive(Debug, Clone)]
pub struct RemoteOptions {
    pub endpoint: Endpoint,
    pub credentials: Option<Credentials>,
    /// Over TLS: the coordinator's CA, and this worker's certificate and key.
    pub tls: Option<TlsFiles>,
    /// How it joins; it announces its costing threads as cores.
    pub joining: Joining,
    /// Serve one run and leave.
    pub once: bool,
}

/// What the zenoh callbacks hand to the worker's loop.
enum Incoming {
    Work(Vec<u8>),
    Problem(Vec<u8>),
    Control(Vec<u8>),
    Coordinator { alive: bool },
}

/// Waits for the endpoint to accept connections (a TCP probe, or over TLS
/// the session itself), then opens the session.
/// Says once on stderr that it is waiting, for whom and until when. A
/// session refused although the port answers is a refusal of this worker
/// (its credentials), not something a retry mends.
fn connect(options: &RemoteOptions, stop: &AtomicBool) -> Result<Result<zenoh::Session, ServeEnd>, ServeError> {
    let started = Instant::now();
    let mut pause = Duration::from_millis(20);
    let mut told = false;
    // Over TLS: the port answered a probe after a failed session.
    let mut answered = false;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(Err(ServeEnd::Signalled));
        }
        // Over TLS the port is not probed (a probe is a connection that
        // hangs up in the handshake, which the coordinator would report):
        // the session is tried, and a failure that is no TLS refusal is
        // waited out like a closed port.
        let tls = options.tls.is_some();
        let reachable = tls || port_answers(&options.endpoint);
        if reachable {
            let config = remote::worker_config(&options.endpoint, options.credentials.as_ref(), options.tls.as_ref())?;
            let events = robopt_protocol::tls_events::tls_events();
            let before = events.map_or(0, |e| e.count());
            match zenoh::open(config).wait() {
                Ok(session) => return Ok(Ok(session)),
                Err(e) if tls => {
                    let reason = events.and_then(|events| events.reason_since(before));
                    if let Some(reason) = reason.as_deref().filter(|r| tls_refusal(r)) {
                        let identity = match options.tls.as_ref().and_then(|t| t.identity.as_ref()) {
                            Some((certificate, _)) => format!("this worker's certificate {}", certificate.display()),
                            None => "no certificate of this worker's own (--tls holds only ca.pem)".to_string(),
                        };
                        return Ok(Err(ServeEnd::Refused(format!(
                            "the TLS connection to {} failed, with {identity}: {reason}; the coordinator admits only an unexpired certificate its CA signed, and this worker only a coordinator certificate for that host from the CA in {}",
                            options.endpoint,
                            options.tls.as_ref().map_or_else(String::new, |t| t.ca.display().to_string())
                        ))));
                    }
                    // No TLS refusal: a port that does not accept
                    // connections has no one listening yet, and is waited
                    // out; one that does refused this session (credentials).
                    // The port is probed only now, after a failure: a probe
                    // is a hang-up in the handshake to the coordinator.
                    // A coordinator that began to listen just now gets a
                    // second try: refused only if the port answered before.
                    if port_answers(&options.endpoint) {
                        if answered {
                            return Ok(Err(refused_session(options, &e)));
                        }
                        answered = true;
                        continue;
                    }
                }
                Err(e) => return Ok(Err(refused_session(options, &e))),
            }
        }
        if started.elapsed() > options.joining.join_timeout {
            return Ok(Err(ServeEnd::NoCoordinator));
        }
        if !told {
            eprintln!(
                "robopt-worker: no coordinator listens at {} yet (robopt run … --listen {}); waiting up to {:.0} s, until {} (--join-timeout-s)",
                options.endpoint,
                options.endpoint,
                options.joining.join_timeout.as_secs_f64(),
                clock_time_after(options.joining.join_timeout.saturating_sub(started.elapsed()))
            );
            told = true;
        }
        std::thread::sleep(pause);
        pause = (pause * 2).min(Duration::from_millis(500));
    }
}

/// A session the coordinator's port answered but zenoh did not open: this
/// worker's credentials (or their absence) refused.
fn refused_session(options: &RemoteOptions, e: &zenoh::Error) -> ServeEnd {
    let with = match &options.credentials {
        Some(c) => format!(
            "the credentials of user {:?} (--credentials {}): wrong user or password?",
            c.user,
            c.path.display()
        ),
        None => "no credentials: does the coordinator require --credentials, or TLS (a tls/ endpoint and --tls)?"
            .to_string(),
    };
    // Zenoh's message without the source location it appends.
    let text = e.to_string();
    let reason = text.split("  at ").next().unwrap_or_default().trim().to_string();
    ServeEnd::Refused(format!(
        "the coordinator at {} accepts connections but refused this session with {with} (zenoh: {reason})",
        options.endpoint
    ))
}

/// Whether the endpoint's port accepts a TCP connection.
fn port_answers(endpoint: &Endpoint) -> bool {
    endpoint
        .socket_addrs()
        .unwrap_or_default()
        .iter()
        .any(|a| TcpStream::connect_timeout(a, Duration::from_secs(1)).is_ok())
}

/// Whether zenoh's reason for a failed TLS session is a refusal (of a
/// certificate, by either side) rather than no one listening yet.
fn tls_refusal(reason: &str) -> bool {
    let lower = reason.to_ascii_lowercase();
    ["certificate", "alert", "handshake", "hung up"]
        .iter()
        .any(|w| lower.contains(w))
}

/// The UTC time of day `wait` from now, `HH:MM:SS UTC`.
fn clock_time_after(wait: Duration) -> String {
    let at = std::time::SystemTime::now() + wait;
    let seconds = at.duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()) % 86_400;
    format!("{:02}:{:02}:{:02} UTC", seconds / 3600, seconds / 60 % 60, seconds % 60)
}

/// Serves one coordinator over zenoh until the run ends.
/// Serves coordinators over zenoh: one run with `--once`, else run after run
/// (a session each) until stopped or idle for the join timeout.
pub fn serve_remote(options: &RemoteOptions) -> Result<(ServeEnd, u64), ServeError> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .map_err(|source| ServeError::Signal { signal, source })?;
    }
    let mut items_costed = 0;
    let mut served = false;
    loop {
        let session = match connect(options, &stop)? {
            Ok(session) => session,
            Err(ServeEnd::NoCoordinator) if served => return Ok((ServeEnd::Idle, items_costed)),
            Err(end) => return Ok((end, items_costed)),
        };
        let (end, items) = serve_session(options, &stop, session)?;
        items_costed += items;
        if options.once || !end.ends_a_run() {
            return Ok((end, items_costed));
        }
        served = true;
    }
}

/// Serves the coordinator `session` is connected to until its run ends.
fn serve_session(
    options: &RemoteOptions,
    stop: &AtomicBool,
    session: zenoh::Session,
) -> Result<(ServeEnd, u64), ServeError> {
    let id = new_worker_id();
    let (tx, rx) = mpsc::channel::<Incoming>();

    let work_tx = tx.clone();
    let _work = session
        .declare_subscriber(keys::work(id))
        .callback(move |sample| {
            let _ = work_tx.send(Incoming::Work(sample.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(ServeError::zenoh("declare the worker's work subscriber"))?;
    let problem_tx = tx.clone();
    let _problem = session
        .declare_subscriber(keys::problem(id))
        .callback(move |sample| {
            let _ = problem_tx.send(Incoming::Problem(sample.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(ServeError::zenoh("declare the worker's problem subscriber"))?;
    let control_tx = tx.clone();
    let _control = session
        .declare_subscriber(keys::CONTROL)
        .callback(move |sample| {
            let _ = control_tx.send(Incoming::Control(sample.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(ServeError::zenoh("declare the worker's control subscriber"))?;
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
        .map_err(ServeError::zenoh("declare the coordinator liveliness subscriber"))?;
    let token = session
        .liveliness()
        .declare_token(keys::worker(id))
        .wait()
        .map_err(ServeError::zenoh("declare the worker's liveliness token"))?;
    let hello = remote::declare_publisher(&session, keys::HELLO)
        .map_err(ServeError::zenoh("declare the worker's hello publisher"))?;
    let results = Arc::new(
        remote::declare_publisher(&session, keys::results(id))
            .map_err(ServeError::zenoh("declare the worker's results publisher"))?,
    );
    let announce = |message: WorkerHello| {
        let _ = hello.put(remote::bytes_of(&message)).wait();
    };

    // The costing threads: each takes whole messages, keeps its own cost
    // model, and publishes its results itself.
    let items_costed = Arc::new(AtomicU64::new(0));
    // A work message goes with its problem, which each thread learns once.
    let (queue_tx, queue_rx) = mpsc::channel::<(WorkMessage, Arc<ProblemMessage>)>();
    let queue_rx = Arc::new(Mutex::new(queue_rx));
    let publish_failed = Arc::new(Mutex::new(None::<zenoh::Error>));
    let threads: Vec<_> = (0..options.joining.cores)
        .map(|_| {
            let queue = Arc::clone(&queue_rx);
            let results = Arc::clone(&results);
            let counted = Arc::clone(&items_costed);
            let failed = Arc::clone(&publish_failed);
            std::thread::spawn(move || {
                let mut costing = Costing::new();
                loop {
                    let message = match queue.lock() {
                        Ok(queue) => queue.recv(),
                        Err(_) => return,
                    };
                    let Ok((message, problem)) = message else { return };
                    costing.learn(&problem);
                    let reply = costing.cost(&message, id);
                    counted.fetch_add(u64::from(reply.count), Ordering::Relaxed);
                    if let Err(e) = results.put(remote::batch_bytes(&reply)).wait() {
                        if let Ok(mut failed) = failed.lock() {
                            failed.get_or_insert(e);
                        }
                        return;
                    }
                }
            })
        })
        .collect();

    let mut exchange = Session::new(id, options.joining, format!("the coordinator at {}", options.endpoint));
    let mut coordinator_seen = false;
    // The problems of the runs served, newest last, and work waiting for
    // its problem (zenoh may deliver two keys' samples in either order).
    let mut problems: Vec<Arc<ProblemMessage>> = Vec::new();
    let mut waiting: Vec<WorkMessage> = Vec::new();
    let outcome = loop {
        if stop.load(Ordering::Relaxed) {
            break Ok(ServeEnd::Signalled);
        }
        if let Some(e) = publish_failed.lock().ok().and_then(|mut f| f.take()) {
            break Err(ServeError::Zenoh {
                action: "publish results",
                source: e,
            });
        }
        match exchange.due_hello() {
            Ok(Some(message)) => announce(message),
            Ok(None) => {}
            Err(end) => break Ok(end),
        }
        let incoming = match rx.recv_timeout(exchange.wait().min(Duration::from_millis(20))) {
            Ok(incoming) => incoming,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => break Ok(ServeEnd::CoordinatorGone),
        };
        match incoming {
            Incoming::Coordinator { alive: true } => coordinator_seen = true,
            Incoming::Coordinator { alive: false } if coordinator_seen => break Ok(ServeEnd::CoordinatorGone),
            Incoming::Coordinator { .. } => {}
            Incoming::Control(bytes) => {
                let Some(message) = remote::control_from_bytes(&bytes) else {
                    continue;
                };
                if let Some(end) = exchange.on_control(&message) {
                    break Ok(end);
                }
            }
            Incoming::Problem(bytes) => {
                let Some(message) = remote::from_bytes::<ProblemMessage>(&bytes) else {
                    continue; // not a problem message of this version
                };
                // Kept whatever run it names: it may come before the welcome.
                if !problems.iter().any(|p| p.digest == message.digest) {
                    problems.push(Arc::new(message));
                    if problems.len() > 4 {
                        problems.remove(0);
                    }
                }
            }
            Incoming::Work(bytes) => {
                let Some(message) = remote::batch_from_bytes::<WorkMessage>(&bytes) else {
                    continue; // not a work message of this version
                };
                if exchange.serves(message.run_id) {
                    waiting.push(message);
                }
            }
        }
        let mut gone = false;
        waiting.retain(
            |message| match problems.iter().find(|p| p.digest == message.problem_digest) {
                Some(problem) => {
                    gone |= queue_tx.send((*message, Arc::clone(problem))).is_err();
                    false
                }
                None => true,
            },
        );
        if gone {
            break Err(ServeError::ThreadsGone);
        }
    };
    drop(queue_tx);
    for thread in threads {
        let _ = thread.join();
    }
    let items_costed = items_costed.load(Ordering::Relaxed);
    if let Ok(end) = &outcome {
        if let Some(goodbye) = exchange.goodbye(end, items_costed) {
            announce(goodbye);
        }
        exchange.report_leaving(end, items_costed);
    }
    let _ = token.undeclare().wait();
    let _ = session.close().wait();
    outcome.map(|end| (end, items_costed))
}
