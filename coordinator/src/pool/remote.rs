//! The dispatcher's transport over zenoh, for workers on other hosts: one
//! work topic per worker, one results topic per worker, hellos and goodbyes
//! as on shared memory, and liveliness tokens for joins and deaths. The
//! session listens on the `--listen` endpoint and, with credentials, admits
//! only sessions that authenticate (zenoh's user/password authentication).
//!
//! Zenoh delivers on its own threads; the callbacks queue what arrived and
//! write a byte to a socket the coordinator's wait set watches, so one wait
//! serves both transports.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2_bb_posix::socket_pair::StreamingSocket;
use robopt_protocol::messages::{
    ControlKind, HelloKind, PoolControl, ProblemMessage, ResultMessage, WorkItem, WorkMessage, WorkerHello,
};
use robopt_protocol::remote::{self, keys, Credentials, Endpoint};
use robopt_protocol::services::MAX_WORKERS;
use robopt_protocol::PROTOCOL_VERSION;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use super::admission::admissible;
use super::dispatcher::{log_dropped, TransportEvent, WorkerId};
use super::shm::TransportStats;
use crate::RunError;

/// Set in the dispatcher's id of every remote worker (and never in a
/// local worker's, or a remote worker's own): the two transports' ids never
/// meet.
pub const REMOTE_ID_BIT: u64 = 1 << 63;

/// Whether the dispatcher's worker id is a remote worker's.
pub fn is_remote(worker: WorkerId) -> bool {
    worker & REMOTE_ID_BIT != 0
}

/// How long a goodbye may trail the end of its worker's token.
const GOODBYE_GRACE: Duration = Duration::from_millis(500);

/// What a zenoh callback received.
enum Incoming {
    Hello(Vec<u8>),
    Results { key: String, bytes: Vec<u8> },
    Token { worker: Option<u64>, alive: bool },
}

/// Filled by zenoh's threads, emptied by the coordinator's.
struct Inbox {
    queue: Mutex<VecDeque<Incoming>>,
    wake: Mutex<StreamingSocket>,
}

impl Inbox {
    fn push(&self, incoming: Incoming) {
        if let Ok(mut queue) = self.queue.lock() {
            queue.push_back(incoming);
        }
        if let Ok(wake) = self.wake.lock() {
            // A full socket already holds a wake-up.
            let _ = wake.try_send(&[1]);
        }
    }
}

struct RemoteWorker {
    work: Publisher<'static>,
    problem: Publisher<'static>,
}

pub struct RemoteTransport {
    pub endpoint: Endpoint,
    run_id: u64,
    seed: u64,
    /// The run's problem as sent to every worker before its work.
    problem: Box<ProblemMessage>,
    session: zenoh::Session,
    inbox: Arc<Inbox>,
    /// The wait set's end of the wake-up socket.
    pub wake: StreamingSocket,
    workers: BTreeMap<u64, RemoteWorker>,
    /// Workers whose liveliness token is present.
    alive: BTreeSet<u64>,
    /// Workers whose token went before their goodbye came (zenoh may
    /// deliver a token's end before the worker's last message), since when.
    departed: BTreeMap<u64, Instant>,
    control: Publisher<'static>,
    pub stats: TransportStats,
    /// Stop was sent: hellos are no longer answered.
    stopping: bool,
    /// Over TLS: zenoh's events, and how many there were at the start.
    tls_events: Option<(Arc<robopt_protocol::tls_events::TlsEvents>, usize)>,
    _hello: Subscriber<()>,
    _results: Subscriber<()>,
    _tokens: Subscriber<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

/// zenoh's errors as the cause of a failure to declare `what`.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct ZenohCause(zenoh::Error);

fn zenoh_error(what: &str) -> impl Fn(zenoh::Error) -> RunError + '_ {
    move |e| RunError::failed_because(format!("cannot declare the coordinator's {what}"), ZenohCause(e))
}

impl RemoteTransport {
    /// Listens on `endpoint`; with `credentials`, only workers presenting
    /// them can open a session.
    pub fn open(
        endpoint: Endpoint,
        credentials: Option<&Credentials>,
        tls: Option<&robopt_protocol::remote::TlsFiles>,
        run_id: u64,
        seed: u64,
        problem: Box<ProblemMessage>,
    ) -> Result<RemoteTransport, RunError> {
        // A refused TLS connection is only a zenoh log event: said as it
        // comes, and counted.
        let tls_events = tls
            .and_then(|_| robopt_protocol::tls_events::tls_events())
            .map(|events| {
                events.echo(Some("robopt: refused a worker's TLS connection: "));
                (std::sync::Arc::clone(events), events.refusals())
            });
        let config = remote::coordinator_config(&endpoint, credentials, tls)?;
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| RunError::bad_input(format!("--listen {endpoint}: cannot listen there: {e}")))?;
        let (wake, wake_writer) =
            StreamingSocket::create_pair().map_err(RunError::because("cannot create the zenoh wake-up socket"))?;
        let inbox = Arc::new(Inbox {
            queue: Mutex::new(VecDeque::new()),
            wake: Mutex::new(wake_writer),
        });
        let to = Arc::clone(&inbox);
        let hello = session
            .declare_subscriber(keys::HELLO)
            .callback(move |sample| to.push(Incoming::Hello(sample.payload().to_bytes().into_owned())))
            .wait()
            .map_err(zenoh_error("hello subscriber"))?;
        let to = Arc::clone(&inbox);
        let results = session
            .declare_subscriber(keys::all_results())
            .callback(move |sample| {
                to.push(Incoming::Results {
                    key: sample.key_expr().as_str().to_string(),
                    bytes: sample.payload().to_bytes().into_owned(),
                })
            })
            .wait()
            .map_err(zenoh_error("results subscriber"))?;
        let to = Arc::clone(&inbox);
        let tokens = session
            .liveliness()
            .declare_subscriber(keys::WORKERS)
            .history(true)
            .callback(move |sample| {
                to.push(Incoming::Token {
                    worker: keys::worker_of(sample.key_expr().as_str()),
                    alive: sample.kind() == SampleKind::Put,
                })
            })
            .wait()
            .map_err(zenoh_error("liveliness subscriber"))?;
        let control = remote::declare_publisher(&session, keys::CONTROL).map_err(zenoh_error("control publisher"))?;
        let token = session
            .liveliness()
            .declare_token(keys::COORDINATOR)
            .wait()
            .map_err(zenoh_error("liveliness token"))?;
        Ok(RemoteTransport {
            endpoint,
            run_id,
            seed,
            problem,
            session,
            inbox,
            wake,
            workers: BTreeMap::new(),
            alive: BTreeSet::new(),
            departed: BTreeMap::new(),
            control,
            stats: TransportStats::default(),
            stopping: false,
            tls_events,
            _hello: hello,
            _results: results,
            _tokens: tokens,
            _token: token,
        })
    }

    pub fn set_run(&mut self, seed: u64, problem: Box<ProblemMessage>) {
        self.seed = seed;
        self.problem = problem;
        for worker in self.workers.values() {
            let _ = worker.problem.put(remote::bytes_of(&*self.problem)).wait();
        }
    }

    /// Workers whose goodbye may still come: the admitted ones, and those
    /// whose token went less than [`GOODBYE_GRACE`] ago.
    pub fn goodbyes_due(&mut self) -> usize {
        self.departed.retain(|_, since| since.elapsed() < GOODBYE_GRACE);
        self.workers.len() + self.departed.len()
    }

    fn publish_control(&self, kind: ControlKind, worker_id: u64) {
        self.publish(PoolControl::new(kind, worker_id, self.run_id));
    }

    fn publish(&self, message: PoolControl) {
        let _ = self.control.put(remote::bytes_of(&message)).wait();
    }

    /// Tells every worker the run is over; from now on no worker is admitted.
    pub fn stop_all(&mut self) {
        self.stopping = true;
        self.publish_control(ControlKind::Stop, 0);
    }

    fn admit(&mut self, hello: &WorkerHello) -> Result<Option<TransportEvent>, RunError> {
        if self.stopping {
            return Ok(None); // the run is over: it may join the next one
        }
        if let Err(refusal) = admissible(hello, "a remote worker", self.run_id, &mut self.stats) {
            if let Some(refusal) = refusal {
                self.publish(refusal);
            }
            return Ok(None);
        }
        // Admitted only with its liveliness token present, so that its
        // death is seen; it repeats its hello until welcomed.
        if !self.alive.contains(&hello.worker_id) {
            return Ok(None);
        }
        if !self.workers.contains_key(&hello.worker_id) {
            if self.workers.len() >= MAX_WORKERS {
                self.stats.dropped_messages += 1;
                return Ok(None);
            }
            let work = remote::declare_publisher(&self.session, keys::work(hello.worker_id))
                .map_err(zenoh_error("work publisher"))?;
            let problem = remote::declare_publisher(&self.session, keys::problem(hello.worker_id))
                .map_err(zenoh_error("problem publisher"))?;
            self.workers.insert(hello.worker_id, RemoteWorker { work, problem });
        }
        // The problem before the welcome (the worker keeps it whatever run
        // it names); again on a repeated hello, as the welcome.
        if let Some(worker) = self.workers.get(&hello.worker_id) {
            let _ = worker.problem.put(remote::bytes_of(&*self.problem)).wait();
        }
        self.publish_control(ControlKind::Welcome, hello.worker_id);
        Ok(Some(TransportEvent::Joined {
            worker: hello.worker_id | REMOTE_ID_BIT,
            pid: hello.pid,
            cores: hello.cores.clamp(1, 1024),
            queue: None,
        }))
    }

    /// What arrived since the last call.
    pub fn drain(&mut self) -> Result<Vec<TransportEvent>, RunError> {
        let mut byte = [0u8; 256];
        while self.wake.try_receive(&mut byte).is_ok_and(|n| n > 0) {}
        let incoming: Vec<Incoming> = match self.inbox.queue.lock() {
            Ok(mut queue) => queue.drain(..).collect(),
            Err(_) => return Err(RunError::failed("the zenoh inbox is poisoned")),
        };
        let mut events = Vec::new();
        for item in incoming {
            match item {
                Incoming::Token {
                    worker: Some(id),
                    alive: true,
                } => {
                    self.alive.insert(id);
                }
                Incoming::Token {
                    worker: Some(id),
                    alive: false,
                } => {
                    self.alive.remove(&id);
                    if self.workers.remove(&id).is_some() {
                        self.departed.insert(id, Instant::now());
                        events.push(TransportEvent::Left {
                            worker: id | REMOTE_ID_BIT,
                            died: true,
                        });
                    }
                }
                Incoming::Token { worker: None, .. } => self.stats.dropped_messages += 1,
                Incoming::Hello(bytes) => {
                    let Some(hello) = remote::hello_from_bytes(&bytes) else {
                        self.stats.dropped_messages += 1;
                        log_dropped(self.stats.dropped_messages, "a malformed remote hello");
                        continue;
                    };
                    match hello.kind() {
                        Some(HelloKind::Hello) => events.extend(self.admit(&hello)?),
                        Some(HelloKind::Goodbye) if hello.protocol_version == PROTOCOL_VERSION => {
                            let admitted = self.workers.remove(&hello.worker_id).is_some();
                            if admitted || self.departed.remove(&hello.worker_id).is_some() {
                                self.stats.goodbyes += 1;
                                self.stats.items_costed_by_workers += hello.items_costed();
                            }
                            if admitted {
                                events.push(TransportEvent::Left {
                                    worker: hello.worker_id | REMOTE_ID_BIT,
                                    died: false,
                                });
                            }
                        }
                        _ => self.stats.dropped_messages += 1,
                    }
                }
                Incoming::Results { key, bytes } => {
                    let message = remote::batch_from_bytes::<ResultMessage>(&bytes);
                    let from = keys::worker_of(&key);
                    let usable = message.as_ref().filter(|m| {
                        m.run_id == self.run_id && from == Some(m.worker_id) && self.workers.contains_key(&m.worker_id)
                    });
                    let Some(message) = usable else {
                        self.stats.dropped_messages += 1;
                        log_dropped(
                            self.stats.dropped_messages,
                            &format!(
                                "remote results on {key}: malformed, of another run, or from a worker not admitted"
                            ),
                        );
                        continue;
                    };
                    events.push(TransportEvent::Results {
                        worker: message.worker_id | REMOTE_ID_BIT,
                        items: message.items().to_vec(),
                        compute_s: message.compute_ns as f64 * 1e-9,
                    });
                }
            }
        }
        Ok(events)
    }

    pub fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), RunError> {
        let Some(remote) = self.workers.get(&(worker & !REMOTE_ID_BIT)) else {
            return Ok(()); // it left; the dispatcher re-sends its items
        };
        for message in WorkMessage::batches(self.run_id, self.seed, self.problem.digest, items) {
            remote
                .work
                .put(remote::batch_bytes(&message))
                .wait()
                .map_err(|e| RunError::failed_because("cannot send work to a remote worker", ZenohCause(e)))?;
        }
        Ok(())
    }

    /// TLS connections refused since the listener opened (`None` when
    /// zenoh's events could not be read: another tracing subscriber).
    pub fn tls_refusals(&self) -> Option<usize> {
        self.tls_events
            .as_ref()
            .map(|(events, before)| events.refusals().saturating_sub(*before))
    }

    /// Closes the session: every remote worker sees the coordinator's token
    /// go and leaves.
    pub fn close(self) {
        if let Some((events, _)) = &self.tls_events {
            events.echo(None);
        }
        let _ = self.session.close().wait();
    }
}

#[cfg(test)]
mod tests {
    use std::sync::mpsc;
    use std::time::{Duration, Instant};

    use robopt_protocol::messages::{ResultItem, ResultMessage, WorkerHello, MAX_BATCH_ITEMS};
    use robopt_protocol::remote::{self, keys, Endpoint};
    use robopt_protocol::{Problem, PROTOCOL_VERSION};
    use zenoh::Wait;

    use super::*;

    const RUN: u64 = 77;

    fn free_port() -> u16 {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        listener.local_addr().unwrap().port()
    }

    fn results(worker_id: u64, run_id: u64) -> ResultMessage {
        let mut message = ResultMessage {
            run_id,
            worker_id,
            count: 1,
            _reserved: 0,
            compute_ns: 1000,
            items: [ResultItem::EMPTY; MAX_BATCH_ITEMS],
        };
        message.items[0].item_id = worker_id;
        message
    }

    fn hello(worker_id: u64, version: u32) -> WorkerHello {
        WorkerHello {
            protocol_version: version,
            kind: HelloKind::Hello as u32,
            worker_id,
            pid: 1,
            cores: 3,
            detail: robopt_worker::MODEL_BUILD_ID,
        }
    }

    /// Drains until `stop` says so, at most 5 s.
    fn drain_until(
        t: &mut RemoteTransport,
        mut stop: impl FnMut(&RemoteTransport, &[TransportEvent]) -> bool,
    ) -> Vec<TransportEvent> {
        let deadline = Instant::now() + Duration::from_secs(5);
        let mut all = Vec::new();
        while Instant::now() < deadline {
            all.extend(t.drain().unwrap());
            if stop(t, &all) {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        all
    }

    #[test]
    fn results_from_a_peer_that_is_not_an_admitted_worker_are_never_used() {
        let endpoint = Endpoint::parse(&format!("tcp/127.0.0.1:{}", free_port()), "--listen").unwrap();
        let problem = super::super::evaluator::problem_message(RUN, &Problem::default()).unwrap();
        let mut t = RemoteTransport::open(endpoint.clone(), None, None, RUN, 1, problem).unwrap();
        let peer = zenoh::open(remote::worker_config(&endpoint, None, None).unwrap())
            .wait()
            .unwrap();
        let (tx, control) = mpsc::channel();
        let _control = peer
            .declare_subscriber(keys::CONTROL)
            .callback(move |s| {
                let _ = tx.send(remote::control_from_bytes(&s.payload().to_bytes()));
            })
            .wait()
            .unwrap();

        // A hello without a liveliness token is not admitted.
        peer.put(keys::HELLO, remote::bytes_of(&hello(9, PROTOCOL_VERSION)))
            .wait()
            .unwrap();
        // Results of a worker that never joined are dropped.
        peer.put(keys::results(5), remote::batch_bytes(&results(5, RUN)))
            .wait()
            .unwrap();
        let events = drain_until(&mut t, |t, _| t.stats.dropped_messages >= 1);
        assert!(events.is_empty(), "{events:?}");

        // Worker 9 joins properly: token, then hellos until welcomed.
        let token = peer.liveliness().declare_token(keys::worker(9)).wait().unwrap();
        let joined = drain_until(&mut t, |_, events| {
            let _ = peer
                .put(keys::HELLO, remote::bytes_of(&hello(9, PROTOCOL_VERSION)))
                .wait();
            events.iter().any(|e| matches!(e, TransportEvent::Joined { .. }))
        });
        assert!(
            joined.contains(&TransportEvent::Joined {
                worker: 9 | REMOTE_ID_BIT,
                pid: 1,
                cores: 3,
                queue: None,
            }),
            "{joined:?}"
        );
        let welcomed = control
            .recv_timeout(Duration::from_secs(5))
            .ok()
            .flatten()
            .is_some_and(|m| m.kind() == Some(ControlKind::Welcome) && m.worker_id == 9);
        assert!(welcomed);

        // Under its key but naming another worker, of another run, or
        // malformed: dropped. Only the genuine message is used.
        let dropped_before = t.stats.dropped_messages;
        peer.put(keys::results(9), remote::batch_bytes(&results(5, RUN)))
            .wait()
            .unwrap();
        peer.put(keys::results(9), remote::batch_bytes(&results(9, RUN + 1)))
            .wait()
            .unwrap();
        peer.put(keys::results(9), &b"not a message"[..]).wait().unwrap();
        peer.put(keys::results(9), remote::batch_bytes(&results(9, RUN)))
            .wait()
            .unwrap();
        let events = drain_until(&mut t, |_, events| !events.is_empty());
        std::thread::sleep(Duration::from_millis(100));
        let mut events = events;
        events.extend(t.drain().unwrap());
        assert_eq!(t.stats.dropped_messages - dropped_before, 3, "{events:?}");
        let used: Vec<_> = events
            .iter()
            .filter_map(|e| match e {
                TransportEvent::Results { worker, items, .. } => Some((*worker, items[0].item_id)),
                _ => None,
            })
            .collect();
        assert_eq!(used, vec![(9 | REMOTE_ID_BIT, 9)]);

        // A worker of another protocol version is told why it is refused.
        let _other = peer.liveliness().declare_token(keys::worker(11)).wait().unwrap();
        peer.put(keys::HELLO, remote::bytes_of(&hello(11, PROTOCOL_VERSION + 1)))
            .wait()
            .unwrap();
        let _ = drain_until(&mut t, |t, _| t.stats.refused_workers >= 1);
        let refused = (0..20).find_map(|_| {
            let m = control.recv_timeout(Duration::from_millis(250)).ok().flatten()?;
            (m.kind() == Some(ControlKind::Refuse) && m.worker_id == 11).then_some(m)
        });
        assert!(refused.is_some_and(|m| m.protocol_version == PROTOCOL_VERSION));

        // The worker's token going is its death.
        drop(token);
        let left = drain_until(&mut t, |_, events| {
            events.iter().any(|e| matches!(e, TransportEvent::Left { .. }))
        });
        assert!(left.contains(&TransportEvent::Left {
            worker: 9 | REMOTE_ID_BIT,
            died: true
        }));
        let _ = peer.close().wait();
        t.close();
    }
}
