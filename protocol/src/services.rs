//! The pool's iceoryx2 services: names, event ids, QoS, and the one function
//! each side uses to open them, so coordinator and worker can never disagree
//! on a setting.
//!
//! Every pool lives under its own iceoryx2 prefix and root folder, so two
//! pools never see each other's services or nodes.

use iceoryx2::node::NodeView;
use iceoryx2::port::event_id::EventId;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::messages::{PoolControl, ProblemMessage, ResultMessage, WorkMessage, WorkerHello};

/// Bumped whenever a message layout or meaning changes.
pub const PROTOCOL_VERSION: u32 = 3;

/// Messages each of a pool's topics queues per subscriber and publisher:
/// beyond them the oldest is overwritten, so the dispatcher keeps fewer in
/// flight to any worker.
pub const QUEUE_MESSAGES: usize = 64;

/// Most workers one pool admits.
pub const MAX_WORKERS: usize = 128;

/// Name of the coordinator's node (one per pool).
pub const COORDINATOR_NODE: &str = "robopt-coordinator";

fn uid() -> u32 {
    // SAFETY: getuid has no preconditions and cannot fail.
    unsafe { libc::getuid() }
}

/// Where a user's pools keep their iceoryx2 records and sockets:
/// `/dev/shm/rbp-<uid>`, readable by that user only. In memory, because
/// iceoryx2 syncs its records to disk (22 fsyncs for one worker's start, a
/// 55 ms pool start-up with /tmp on disk); short, because a unix socket path
/// has at most 107 bytes.
pub fn pool_root() -> String {
    format!("/dev/shm/rbp-{}", uid())
}

/// The longest pool name: with it the longest socket path iceoryx2 makes
/// (root, pool, prefix, a 30-digit id) stays within the 107-byte limit.
pub const MAX_POOL_NAME: usize = 18;

/// The name of a worker's node.
pub fn worker_node_name(worker_id: u64) -> String {
    format!("robopt-worker-{worker_id:016x}")
}

/// What each event id means; explicit numbers, as they cross processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum PoolEvent {
    /// Worker → coordinator: a hello or goodbye was published.
    Hello = 1,
    /// Worker → coordinator: results were published.
    Results = 2,
    /// Coordinator → worker: work was published on its topic.
    Work = 3,
    /// Coordinator → workers: a control message was published.
    Control = 4,
}

impl From<PoolEvent> for EventId {
    fn from(value: PoolEvent) -> Self {
        EventId::new(value as usize)
    }
}

/// A validated pool name: 1–18 of `A–Z a–z 0–9 _ -`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PoolName(String);

impl PoolName {
    pub fn parse(text: &str) -> Result<PoolName, PoolError> {
        let ok = !text.is_empty()
            && text.len() <= MAX_POOL_NAME
            && text.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if ok {
            Ok(PoolName(text.to_string()))
        } else {
            Err(PoolError::BadName { text: text.to_string() })
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The prefix of every file the pool creates in /dev/shm; it holds the
    /// user id, so pools of the same name of two users never meet.
    pub fn file_prefix(&self) -> String {
        format!("robopt{}_{}_", uid(), self.0)
    }

    /// The folder of the pool's node and service records.
    pub fn root_path(&self) -> String {
        format!("{}/{}/", pool_root(), self.0)
    }

    /// The iceoryx2 configuration of this pool.
    pub fn config(&self) -> Result<Config, PoolError> {
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(self.file_prefix().as_bytes()).map_err(iceoryx("use the pool's prefix"))?;
        let root = Path::new(self.root_path().as_bytes()).map_err(iceoryx("use the pool's root folder"))?;
        config.global.set_root_path(&root);
        Ok(config)
    }
}

type PubSub<T> = publish_subscribe::PortFactory<ipc::Service, T, ()>;

/// The services every member of a pool shares.
#[derive(Debug)]
pub struct PoolServices {
    /// Workers → coordinator: [`WorkerHello`].
    pub hello: PubSub<WorkerHello>,
    /// Coordinator → workers: [`PoolControl`].
    pub control: PubSub<PoolControl>,
    /// Workers → coordinator: [`ResultMessage`].
    pub results: PubSub<ResultMessage>,
    /// Wakes the coordinator.
    pub coordinator_events: event::PortFactory<ipc::Service>,
    /// Wakes the workers for control messages.
    pub control_events: event::PortFactory<ipc::Service>,
}

/// One worker's own services.
#[derive(Debug)]
pub struct WorkerChannel {
    /// Coordinator → this worker: [`WorkMessage`].
    pub work: PubSub<WorkMessage>,
    /// Coordinator → this worker: the [`ProblemMessage`] of each run, before
    /// its work.
    pub problem: PubSub<ProblemMessage>,
    /// Wakes this worker.
    pub events: event::PortFactory<ipc::Service>,
}

/// Why a pool could not be joined or used.
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    #[error("--pool {text:?}: a pool name is 1 to {MAX_POOL_NAME} letters, digits, '_' or '-'")]
    BadName { text: String },
    /// An iceoryx2 call failed; `action` says what robopt was doing.
    #[error("cannot {action}")]
    Iceoryx {
        action: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("the pool already has a coordinator")]
    HasCoordinator {
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Wraps an iceoryx2 error with what was being done.
pub fn iceoryx<E: std::error::Error + Send + Sync + 'static>(action: impl Into<String>) -> impl FnOnce(E) -> PoolError {
    let action = action.into();
    move |source| PoolError::Iceoryx {
        action,
        source: Box::new(source),
    }
}

fn service_name(name: &str) -> Result<ServiceName, PoolError> {
    ServiceName::new(name).map_err(iceoryx(format!("use the service name {name:?}")))
}

/// Ports a service may have on its coordinator's side: the coordinator's
/// own, and those left by coordinators that died, until their nodes are
/// cleaned up (a resumed run may meet them).
const COORDINATOR_PORTS: usize = 4;
/// Ports a service may have on the workers' side.
const WORKER_PORTS: usize = MAX_WORKERS + 2;

/// A publish-subscribe service of the pool. Each publisher's shared memory
/// holds `subscribers × buffer` samples, so both are kept to what the
/// service needs: a topic written by workers and read by the coordinator has
/// few subscribers, one written by the coordinator few publishers.
fn pubsub<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &str,
    (publishers, subscribers): (usize, usize),
    buffer: usize,
) -> Result<PubSub<T>, PoolError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(publishers)
        .max_subscribers(subscribers)
        .max_nodes(MAX_WORKERS + 4)
        .subscriber_max_buffer_size(buffer)
        .history_size(0)
        .open_or_create()
        .map_err(iceoryx(format!("open the pool service {name}")))
}

fn events(node: &Node<ipc::Service>, name: &str) -> Result<event::PortFactory<ipc::Service>, PoolError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(MAX_WORKERS + 2)
        .max_listeners(MAX_WORKERS + 2)
        .max_nodes(MAX_WORKERS + 4)
        .open_or_create()
        .map_err(iceoryx(format!("open the pool service {name}")))
}

/// Opens (or creates) the shared services of the pool `node` belongs to.
/// Buffers hold more messages than can be in flight (the dispatcher's
/// credits bound them), so nothing is overwritten in normal operation.
pub fn open_pool(node: &Node<ipc::Service>) -> Result<PoolServices, PoolError> {
    Ok(PoolServices {
        hello: pubsub(node, "robopt/hello", (WORKER_PORTS, COORDINATOR_PORTS), QUEUE_MESSAGES)?,
        control: pubsub(
            node,
            "robopt/control",
            (COORDINATOR_PORTS, WORKER_PORTS),
            QUEUE_MESSAGES,
        )?,
        results: pubsub(
            node,
            &format!("robopt/v{PROTOCOL_VERSION}/results"),
            (WORKER_PORTS, COORDINATOR_PORTS),
            QUEUE_MESSAGES,
        )?,
        coordinator_events: events(node, "robopt/coordinator-events")?,
        control_events: events(node, "robopt/control-events")?,
    })
}

/// Claims the pool for one coordinator: creates (never opens) the pool's
/// coordinator lock, so of two coordinators started at once only one wins.
/// A lock left by a dead coordinator goes with its node's cleanup.
pub fn claim_coordinator(node: &Node<ipc::Service>) -> Result<event::PortFactory<ipc::Service>, PoolError> {
    node.service_builder(&service_name("robopt/coordinator-lock")?)
        .event()
        .create()
        .map_err(|e| PoolError::HasCoordinator { source: Box::new(e) })
}

/// Opens (or creates) the work topic and wake-up events of one worker.
pub fn open_worker_channel(node: &Node<ipc::Service>, worker_id: u64) -> Result<WorkerChannel, PoolError> {
    Ok(WorkerChannel {
        work: pubsub(
            node,
            &format!("robopt/v{PROTOCOL_VERSION}/work/{worker_id:016x}"),
            (COORDINATOR_PORTS, COORDINATOR_PORTS),
            QUEUE_MESSAGES,
        )?,
        // A problem per run: a few in flight at most (a study retargets
        // between runs, never mid-generation).
        problem: pubsub(
            node,
            &format!("robopt/v{PROTOCOL_VERSION}/problem/{worker_id:016x}"),
            (COORDINATOR_PORTS, COORDINATOR_PORTS),
            4,
        )?,
        events: events(node, &format!("robopt/worker-events/{worker_id:016x}"))?,
    })
}

/// Who handles SIGINT and SIGTERM in a process with a pool node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signals {
    /// iceoryx2 turns them into termination requests its waits report (a
    /// worker).
    Iceoryx,
    /// The process has its own handler and checks it itself (the
    /// coordinator, which must stop also while it is not waiting).
    Own,
}

/// Creates a node of the pool; `name` is [`COORDINATOR_NODE`] or
/// [`worker_node_name`]. Termination signals become requests that the
/// process checks, so it always shuts down cleanly.
pub fn create_node(pool: &PoolName, name: &str, signals: Signals) -> Result<Node<ipc::Service>, PoolError> {
    // iceoryx2 logs warnings (e.g. that no config file was found) on stderr;
    // ours says what went wrong in words a user can act on.
    set_log_level(LogLevel::Error);
    let config = pool.config()?;
    let node_name = NodeName::new(name).map_err(iceoryx(format!("use the node name {name:?}")))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(match signals {
            Signals::Iceoryx => SignalHandlingMode::HandleTerminationRequests,
            Signals::Own => SignalHandlingMode::Disabled,
        })
        .create::<ipc::Service>()
        .map_err(iceoryx(format!("join pool {}", pool.as_str())))?;
    restrict_pool_files(pool);
    Ok(node)
}

/// iceoryx2 makes the shared memory of services and its sockets owner-only,
/// but its folders group-readable and a node's management segment readable
/// and writable by all; those become owner-only too.
pub fn restrict_pool_files(pool: &PoolName) {
    use std::os::unix::fs::PermissionsExt;
    for dir in [pool_root(), pool.root_path()] {
        let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
    }
    let prefix = pool.file_prefix();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            let open_to_others = entry.metadata().is_ok_and(|m| m.permissions().mode() & 0o077 != 0);
            if open_to_others && entry.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
            }
        }
    }
}

/// One node of a pool, as iceoryx2 lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PoolNode {
    pub name: String,
    pub pid: u32,
    /// false: the process died without cleaning up.
    pub alive: bool,
}

/// Every node of the pool, alive or dead (nodes of no known state are left
/// out).
pub fn pool_nodes(pool: &PoolName) -> Result<Vec<PoolNode>, PoolError> {
    let config = pool.config()?;
    let mut nodes = Vec::new();
    Node::<ipc::Service>::list(&config, |state| {
        let (view_details, alive) = match &state {
            NodeState::Alive(view) => (view.details().clone(), true),
            NodeState::Dead(view) => (view.details().clone(), false),
            _ => (None, false),
        };
        if let Some(d) = view_details {
            nodes.push(PoolNode {
                name: d.name().as_str().to_string(),
                pid: d.process_id().value() as u32,
                alive,
            });
        }
        CallbackProgression::Continue
    })
    .map_err(iceoryx(format!("list the nodes of pool {}", pool.as_str())))?;
    Ok(nodes)
}

/// Removes what a pool left in /dev/shm and under [`pool_root`]: to be
/// called when no member of the pool is alive any more.
pub fn remove_pool_files(pool: &PoolName) -> usize {
    let prefix = pool.file_prefix();
    let mut removed = 0;
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix) && std::fs::remove_file(entry.path()).is_ok() {
                removed += 1;
            }
        }
    }
    if std::fs::remove_dir_all(pool.root_path()).is_ok() {
        removed += 1;
    }
    // The user's folder of pools goes too once no pool is left in it.
    let _ = std::fs::remove_dir(pool_root());
    removed
}
