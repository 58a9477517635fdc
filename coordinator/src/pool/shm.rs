//! The dispatcher's transport over iceoryx2 shared memory: one work topic
//! per worker, one shared results topic, hellos and goodbyes for joins and
//! leaves, and iceoryx2's node list (plus the exit of spawned children) for
//! deaths.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::file_descriptor::{FileDescriptor, FileDescriptorBased};
use iceoryx2_bb_posix::socket_pair::StreamingSocket;
use robopt_protocol::messages::{
    ControlKind, HelloKind, PoolControl, ProblemMessage, ResultMessage, WorkItem, WorkMessage, WorkerHello,
};
use robopt_protocol::services::{self, PoolEvent, PoolName, PoolServices, COORDINATOR_NODE, MAX_WORKERS};
use robopt_protocol::PROTOCOL_VERSION;

use super::admission::admissible;
use super::dispatcher::{log_dropped, TransportEvent, WorkerId};
use crate::RunError;

type Ipc = ipc::Service;

/// How long a worker's node may be missing from the node list before the
/// worker counts as gone (a node being set up or torn down can be).
const MISSING_GRACE: Duration = Duration::from_secs(1);

struct WorkerPorts {
    pid: u32,
    work: Publisher<Ipc, WorkMessage, ()>,
    problem: Publisher<Ipc, ProblemMessage, ()>,
    wakeup: Notifier<Ipc>,
    // Keeps the worker's services open from this side too.
    _channel: services::WorkerChannel,
}

/// What the transport saw besides work, for the run's report.
#[derive(Debug, Default, Clone, Copy, serde::Serialize)]
pub struct TransportStats {
    /// Workers refused (a worker that repeats its hello before the refusal
    /// reaches it counts once).
    pub refused_workers: u64,
    /// The ids of the last workers refused, to count each once.
    #[serde(skip)]
    pub recently_refused: [u64; 32],
    pub dropped_messages: u64,
    /// Sum of the items the workers that said goodbye report having costed.
    pub items_costed_by_workers: u64,
    #[serde(rename = "worker_goodbyes")]
    pub goodbyes: u64,
}

pub struct ShmTransport {
    pub pool: PoolName,
    run_id: u64,
    seed: u64,
    /// The run's problem as sent to every worker before its work.
    problem: Box<ProblemMessage>,
    workers: BTreeMap<WorkerId, WorkerPorts>,
    hello: Subscriber<Ipc, WorkerHello, ()>,
    control: Publisher<Ipc, PoolControl, ()>,
    control_wakeup: Notifier<Ipc>,
    results: Subscriber<Ipc, ResultMessage, ()>,
    listener: Listener<Ipc>,
    last_liveness: Instant,
    liveness: Liveness,
    pub stats: TransportStats,
    /// Stop was sent: hellos are no longer answered.
    stopping: bool,
    _services: PoolServices,
    _lock: iceoryx2::service::port_factory::event::PortFactory<Ipc>,
    node: Node<Ipc>,
}

/// The pool's nodes, listed at most once during one drain, for the hellos
/// of new ids (None inside: the listing failed).
type NodeListing = std::cell::OnceCell<Option<Vec<services::PoolNode>>>;

/// How long the coordinator waits for another process's cleanup of a dead
/// node of its pool.
const DEAD_NODE_CLEANUP: Duration = Duration::from_secs(5);

fn port_error<E: std::error::Error + Send + Sync + 'static>(what: &str) -> impl FnOnce(E) -> RunError + '_ {
    move |e| RunError::failed_because(format!("cannot create the coordinator's {what} port"), e)
}

impl ShmTransport {
    /// Joins `pool` as its coordinator; refused when the pool has a living
    /// coordinator. Clears what dead members of the pool left behind.
    pub fn open(
        pool: PoolName,
        run_id: u64,
        seed: u64,
        problem: Box<ProblemMessage>,
    ) -> Result<ShmTransport, RunError> {
        let nodes = services::pool_nodes(&pool)?;
        if let Some(other) = nodes.iter().find(|n| n.alive && n.name == COORDINATOR_NODE) {
            return Err(RunError::bad_input(format!(
                "--pool {}: the pool already has a coordinator (pid {}); pick another pool name",
                pool.as_str(),
                other.pid
            )));
        }
        let node = services::create_node(&pool, COORDINATOR_NODE, services::Signals::Own)?;
        // A worker spawned a moment ago may be cleaning the same dead nodes
        // (iceoryx2 does so as a node is created): wait for it, or the lock
        // of a dead coordinator may still be there when it is claimed.
        node.blocking_cleanup_dead_nodes(DEAD_NODE_CLEANUP);
        let lock = services::claim_coordinator(&node)
            .map_err(|e| RunError::bad_input(format!("--pool {}: {e}; pick another pool name", pool.as_str())))?;
        let shared = services::open_pool(&node)?;
        let hello = shared
            .hello
            .subscriber_builder()
            .create()
            .map_err(port_error("hello"))?;
        let control = shared
            .control
            .publisher_builder()
            .create()
            .map_err(port_error("control"))?;
        let control_wakeup = shared
            .control_events
            .notifier_builder()
            .create()
            .map_err(port_error("control event"))?;
        let results = shared
            .results
            .subscriber_builder()
            .create()
            .map_err(port_error("results"))?;
        let listener = shared
            .coordinator_events
            .listener_builder()
            .create()
            .map_err(port_error("event"))?;
        Ok(ShmTransport {
            pool,
            run_id,
            seed,
            problem,
            workers: BTreeMap::new(),
            hello,
            control,
            control_wakeup,
            results,
            listener,
            last_liveness: Instant::now(),
            liveness: Liveness::default(),
            stats: TransportStats::default(),
            stopping: false,
            _services: shared,
            _lock: lock,
            node,
        })
    }

    fn publish_control(&self, kind: ControlKind, worker_id: u64) {
        self.publish(PoolControl::new(kind, worker_id, self.run_id));
    }

    fn publish(&self, message: PoolControl) {
        if let Ok(sample) = self.control.loan_uninit() {
            let _ = sample.write_payload(message).send();
        }
        let _ = self
            .control_wakeup
            .notify_with_custom_event_id(PoolEvent::Control.into());
    }

    /// Later work is for another problem or seed (a study reuses one pool
    /// for many runs; the workers rebuild their cost model when these change).
    pub fn set_run(&mut self, seed: u64, problem: Box<ProblemMessage>) {
        self.seed = seed;
        self.problem = problem;
        for ports in self.workers.values() {
            publish_problem(&ports.problem, &self.problem);
        }
    }

    /// Tells every worker the run is over; from now on no worker is admitted.
    pub fn stop_all(&mut self) {
        self.stopping = true;
        self.publish_control(ControlKind::Stop, 0);
    }

    pub fn worker_count(&self) -> usize {
        self.workers.len()
    }

    /// `nodes`: the pool's nodes, listed at the first hello of a new id in
    /// this drain.
    fn admit(&mut self, hello: &WorkerHello, nodes: &NodeListing) -> Result<Option<TransportEvent>, RunError> {
        if self.stopping {
            return Ok(None); // the run is over: it may join the next one
        }
        if let Err(refusal) = admissible(hello, "a worker", self.run_id, &mut self.stats) {
            if let Some(refusal) = refusal {
                self.publish(refusal);
            }
            return Ok(None);
        }
        if !self.workers.contains_key(&hello.worker_id) {
            // A worker creates its node before its first hello: a hello
            // naming an id with no living node in the pool is not a
            // worker's (shared memory and work would go to nobody).
            let name = services::worker_node_name(hello.worker_id);
            // Listed once per drain, at the first hello of a new id (a
            // flood of strangers' hellos costs one listing; a worker whose
            // node came after it is admitted at its next hello). A listing
            // that failed admits: the liveness check judges the worker.
            let has_node = nodes
                .get_or_init(|| services::pool_nodes(&self.pool).ok())
                .as_ref()
                .is_none_or(|listing| listing.iter().any(|n| n.alive && n.name == name));
            if !has_node {
                self.stats.dropped_messages += 1;
                log_dropped(
                    self.stats.dropped_messages,
                    &format!(
                        "a hello from worker {:016x}, which has no node in the pool",
                        hello.worker_id
                    ),
                );
                return Ok(None);
            }
            if self.workers.len() >= MAX_WORKERS {
                self.stats.dropped_messages += 1;
                return Ok(None);
            }
            let channel = services::open_worker_channel(&self.node, hello.worker_id)?;
            let work = channel.work.publisher_builder().create().map_err(port_error("work"))?;
            let problem = channel
                .problem
                .publisher_builder()
                .create()
                .map_err(port_error("problem"))?;
            let wakeup = channel
                .events
                .notifier_builder()
                .create()
                .map_err(port_error("work event"))?;
            self.workers.insert(
                hello.worker_id,
                WorkerPorts {
                    pid: hello.pid,
                    work,
                    problem,
                    wakeup,
                    _channel: channel,
                },
            );
        }
        // The problem before the welcome (the worker keeps it whatever run
        // it names); again on a repeated hello, as the welcome.
        if let Some(ports) = self.workers.get(&hello.worker_id) {
            publish_problem(&ports.problem, &self.problem);
        }
        // Welcome again on a repeated hello: the first welcome may have been
        // sent before the worker's control subscriber saw it.
        self.publish_control(ControlKind::Welcome, hello.worker_id);
        Ok(Some(TransportEvent::Joined {
            worker: hello.worker_id,
            pid: hello.pid,
            cores: hello.cores.clamp(1, 1024),
            queue: Some(services::QUEUE_MESSAGES),
        }))
    }

    /// What arrived since the last call, without waiting.
    pub fn drain(&mut self) -> Result<Vec<TransportEvent>, RunError> {
        let mut events = Vec::new();
        let nodes = NodeListing::new();
        let _ = self.listener.try_wait(|_| {});
        loop {
            let hello = match self.hello.receive() {
                Ok(Some(sample)) => *sample.payload(),
                Ok(None) => break,
                Err(e) => return Err(RunError::failed_because("cannot receive hellos", e)),
            };
            match hello.kind() {
                Some(HelloKind::Hello) => events.extend(self.admit(&hello, &nodes)?),
                Some(HelloKind::Goodbye) if hello.protocol_version == PROTOCOL_VERSION => {
                    if self.workers.remove(&hello.worker_id).is_some() {
                        self.stats.goodbyes += 1;
                        self.stats.items_costed_by_workers += hello.items_costed();
                        events.push(TransportEvent::Left {
                            worker: hello.worker_id,
                            died: false,
                        });
                    }
                }
                _ => {
                    self.stats.dropped_messages += 1;
                    log_dropped(
                        self.stats.dropped_messages,
                        &format!("a hello of unknown kind {}", hello.kind),
                    );
                }
            }
        }
        loop {
            let sample = match self.results.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => break,
                Err(e) => return Err(RunError::failed_because("cannot receive results", e)),
            };
            let message: &ResultMessage = sample.payload();
            if message.run_id != self.run_id || !self.workers.contains_key(&message.worker_id) {
                self.stats.dropped_messages += 1;
                // Once the run is stopping, a worker's last results may come
                // after its goodbye (hellos are read first): counted, not
                // said, so that the reason the run ended stands alone.
                if self.stopping {
                    continue;
                }
                log_dropped(
                    self.stats.dropped_messages,
                    &format!(
                        "results of run {:x} from worker {:016x}, not of this run or not admitted",
                        message.run_id, message.worker_id
                    ),
                );
                continue;
            }
            events.push(TransportEvent::Results {
                worker: message.worker_id,
                items: message.items().to_vec(),
                compute_s: message.compute_ns as f64 * 1e-9,
            });
        }
        Ok(events)
    }

    /// Pids of spawned children that exited (reaped): their workers are
    /// gone at the next look.
    pub fn children_exited(&mut self, pids: impl IntoIterator<Item = u32>) {
        self.liveness.exited_pids.extend(pids);
    }

    /// Workers whose node died or vanished, or whose process exited.
    fn check_liveness(&mut self) -> Vec<TransportEvent> {
        self.last_liveness = Instant::now();
        let Ok(nodes) = services::pool_nodes(&self.pool) else {
            return Vec::new();
        };
        let members: Vec<(WorkerId, u32)> = self.workers.iter().map(|(&id, ports)| (id, ports.pid)).collect();
        let gone = self.liveness.judge(&members, &nodes, Instant::now());
        if nodes.iter().any(|n| !n.alive) {
            self.node.try_cleanup_dead_nodes();
        }
        gone.into_iter()
            .map(|id| {
                self.workers.remove(&id);
                TransportEvent::Left { worker: id, died: true }
            })
            .collect()
    }
}

/// Sends the problem of a run to one worker; a worker that misses it
/// rejects that run's work, which the dispatcher then gives to others.
fn publish_problem(port: &Publisher<Ipc, ProblemMessage, ()>, problem: &ProblemMessage) {
    if let Ok(sample) = port.loan_uninit() {
        let _ = sample.write_payload(*problem).send();
    }
}

/// What the transport knows of its workers' lives besides the node list.
#[derive(Debug, Default)]
struct Liveness {
    /// Pids of spawned children that exited since the last look.
    exited_pids: Vec<u32>,
    /// Workers absent from the node list, since when.
    missing_since: BTreeMap<WorkerId, Instant>,
}

impl Liveness {
    /// The members (id, pid) that are gone: their process exited, iceoryx2
    /// reports their node dead, or their node has been missing from the
    /// listings for longer than [`MISSING_GRACE`] (a node being set up or
    /// torn down can be missing from one). The exits are used up: a pid the
    /// system reuses for a later worker never marks that worker dead.
    fn judge(&mut self, members: &[(WorkerId, u32)], nodes: &[services::PoolNode], now: Instant) -> Vec<WorkerId> {
        let exited = std::mem::take(&mut self.exited_pids);
        let mut gone = Vec::new();
        for &(id, pid) in members {
            let name = services::worker_node_name(id);
            let alive = nodes.iter().any(|n| n.alive && n.name == name);
            let dead = nodes.iter().any(|n| !n.alive && n.name == name);
            if exited.contains(&pid) || (dead && !alive) {
                gone.push(id);
            } else if alive {
                self.missing_since.remove(&id);
            } else if now.duration_since(*self.missing_since.entry(id).or_insert(now)) > MISSING_GRACE {
                gone.push(id);
            }
        }
        for id in &gone {
            self.missing_since.remove(id);
        }
        gone
    }
}

impl ShmTransport {
    /// Sends one batch to one worker (nothing if it left: the dispatcher
    /// re-sends its items).
    pub fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), RunError> {
        let Some(ports) = self.workers.get(&worker) else {
            return Ok(()); // it left; the dispatcher re-sends its items
        };
        for message in WorkMessage::batches(self.run_id, self.seed, self.problem.digest, items) {
            let sample = ports
                .work
                .loan_uninit()
                .map_err(RunError::because("cannot send work"))?;
            sample
                .write_payload(message)
                .send()
                .map_err(RunError::because("cannot send work"))?;
        }
        let _ = ports.wakeup.notify_with_custom_event_id(PoolEvent::Work.into());
        Ok(())
    }
}

impl ShmTransport {
    /// Blocks until a worker signals, `extra` becomes readable, or `timeout`
    /// passes.
    pub fn wait(&mut self, timeout: Duration, extra: Option<&StreamingSocket>) -> Result<(), RunError> {
        crate::interrupt::check()?;
        // poll(2) on the listener's socket (and the zenoh side's), as a wait
        // set would, but without attaching and detaching every time: each
        // attachment reads /proc/sys/fs/epoll/max_user_watches, several
        // times a generation. The notifications are taken by drain().
        let pollfd = |fd: &FileDescriptor| libc::pollfd {
            // SAFETY: only polled, never closed here; the descriptors stay
            // open while `self` and `extra` live, which outlasts the call.
            fd: unsafe { fd.native_handle() },
            events: libc::POLLIN,
            revents: 0,
        };
        let listener = pollfd(self.listener.file_descriptor());
        let mut fds = [listener, extra.map_or(listener, |s| pollfd(s.file_descriptor()))];
        let count = if extra.is_some() { 2 } else { 1 };
        let timeout = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: `fds` holds `count` valid pollfd entries; a null sigmask
        // leaves the signal mask as it is.
        let ready = unsafe { libc::ppoll(fds.as_mut_ptr(), count as libc::nfds_t, &timeout, std::ptr::null()) };
        crate::interrupt::check()?;
        if ready < 0 {
            let error = std::io::Error::last_os_error();
            if error.kind() != std::io::ErrorKind::Interrupted {
                return Err(RunError::failed(format!("cannot wait for workers: {error}")));
            }
        }
        Ok(())
    }

    /// Deaths, looked for at most every 100 ms, or at once when a child exited.
    pub fn liveness_events(&mut self) -> Vec<TransportEvent> {
        if self.last_liveness.elapsed() >= Duration::from_millis(100) || !self.liveness.exited_pids.is_empty() {
            self.check_liveness()
        } else {
            Vec::new()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(id: WorkerId, alive: bool) -> services::PoolNode {
        services::PoolNode {
            name: services::worker_node_name(id),
            pid: 1,
            alive,
        }
    }

    #[test]
    fn an_exit_marks_its_worker_gone_once_and_never_a_later_worker_with_its_pid() {
        let mut liveness = Liveness::default();
        let t0 = Instant::now();
        liveness.exited_pids.push(100);
        assert_eq!(
            liveness.judge(&[(1, 100), (2, 200)], &[node(1, true), node(2, true)], t0),
            vec![1]
        );
        assert!(liveness.exited_pids.is_empty(), "the exits are used up");
        // The system gives pid 100 to a replacement: it is alive.
        assert_eq!(
            liveness.judge(&[(2, 200), (3, 100)], &[node(2, true), node(3, true)], t0),
            Vec::<WorkerId>::new()
        );
    }

    #[test]
    fn a_dead_node_is_gone_at_once_and_a_missing_one_after_the_grace() {
        let mut liveness = Liveness::default();
        let t0 = Instant::now();
        assert_eq!(liveness.judge(&[(1, 10)], &[node(1, false)], t0), vec![1]);
        assert_eq!(liveness.judge(&[(2, 20)], &[], t0), Vec::<WorkerId>::new());
        assert_eq!(
            liveness.judge(&[(2, 20)], &[], t0 + MISSING_GRACE / 2),
            Vec::<WorkerId>::new()
        );
        assert_eq!(liveness.judge(&[(2, 20)], &[], t0 + MISSING_GRACE * 2), vec![2]);
        // Seen again in time: the clock starts over.
        assert_eq!(liveness.judge(&[(4, 40)], &[], t0), Vec::<WorkerId>::new());
        assert_eq!(
            liveness.judge(&[(4, 40)], &[node(4, true)], t0 + MISSING_GRACE / 2),
            Vec::<WorkerId>::new()
        );
        assert_eq!(
            liveness.judge(&[(4, 40)], &[], t0 + MISSING_GRACE * 2),
            Vec::<WorkerId>::new()
        );
    }
}
