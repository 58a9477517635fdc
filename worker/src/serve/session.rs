//! The exchange a worker has with its coordinator, written once for both
//! transports: hellos until welcomed (after 1, 2, 4 … ms, then every
//! [`LIVENESS_PERIOD`], so a worker started with its coordinator joins at
//! once and one waiting for a coordinator costs nothing), the welcome, a
//! refusal, the stop of the run, and the goodbye. The transports only carry
//! the messages and watch the coordinator's life.

use std::time::{Duration, Instant};

use robopt_protocol::messages::{ControlKind, HelloKind, PoolControl, WorkerHello};

use crate::build_id::model_build_text;

/// How often a worker looks for its coordinator, and the longest pause
/// between hellos until it is admitted.
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(250);

/// Why a worker stopped serving.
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
    /// After serving, no coordinator came for its join timeout.
    Idle,
    /// The coordinator refused this worker (another protocol version, or
    /// over zenoh, its credentials).
    Refused(String),
}

impl ServeEnd {
    /// Whether a worker that serves many runs waits for the next one after
    /// this end of a run.
    pub fn ends_a_run(&self) -> bool {
        matches!(self, ServeEnd::Stopped | ServeEnd::CoordinatorGone)
    }

    pub fn exit_code(&self) -> u8 {
        match self {
            ServeEnd::Stopped | ServeEnd::Signalled | ServeEnd::CoordinatorGone | ServeEnd::Idle => 0,
            ServeEnd::Refused(_) => 2,
            ServeEnd::NoCoordinator => 1,
        }
    }
}

/// A worker id: unique on a machine (the pid) and across hosts (32 random
/// bits), never 0, and without the top bit, which the coordinator sets on
/// the ids of remote workers. The one id maker of both transports.
pub fn new_worker_id() -> u64 {
    let random = u64::from(rand::random::<u32>());
    ((u64::from(std::process::id()) << 32) | random | 1) & !(1 << 63)
}

/// The run a worker was admitted to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Welcome {
    pub run_id: u64,
    pub coordinator_pid: u32,
}

/// What a worker says it is: its protocol version and its model build (ours
/// but in tests of the refusals).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    pub protocol_version: u32,
    pub model_build: u64,
}

impl Default for Identity {
    fn default() -> Self {
        Identity {
            protocol_version: robopt_protocol::PROTOCOL_VERSION,
            model_build: crate::MODEL_BUILD_ID,
        }
    }
}

/// How a worker joins, on either transport.
#[derive(Debug, Clone, Copy)]
pub struct Joining {
    /// What it says it is.
    pub identity: Identity,
    /// Cores (costing threads) it announces.
    pub cores: u32,
    /// It gives up when no coordinator admits it in this time.
    pub join_timeout: Duration,
    /// Report joins and leaves on stderr.
    pub verbose: bool,
}

/// One worker's side of the exchange.
#[derive(Debug)]
pub struct Session {
    id: u64,
    joining: Joining,
    /// Whom the worker serves, for messages: "the coordinator of pool
    /// NAME", "the coordinator at tcp/…".
    peer: String,
    started: Instant,
    hello_every: Duration,
    next_hello: Instant,
    welcome: Option<Welcome>,
    /// Runs this worker has served to their end.
    runs_served: u64,
    /// The last run it served: a welcome to it again (a stopping
    /// coordinator answering a hello) is not taken.
    finished_run: Option<u64>,
}

impl Session {
    pub fn new(id: u64, joining: Joining, peer: String) -> Session {
        let now = Instant::now();
        Session {
            id,
            joining,
            peer,
            started: now,
            hello_every: Duration::from_millis(1),
            next_hello: now,
            welcome: None,
            runs_served: 0,
            finished_run: None,
        }
    }

    /// After a run ended: wait for the next coordinator as if just started
    /// (hellos at once and then ever more rarely, the join timeout counted
    /// afresh, as the time a served worker may stay idle).
    pub fn next_run(&mut self) {
        let now = Instant::now();
        self.finished_run = self.welcome.map(|w| w.run_id).or(self.finished_run);
        self.welcome = None;
        self.started = now;
        self.next_hello = now;
        self.hello_every = Duration::from_millis(1);
        self.runs_served += 1;
        if self.joining.verbose {
            eprintln!(
                "robopt-worker {:016x}: waiting for the next run of {} (up to {:.0} s)",
                self.id,
                self.peer,
                self.joining.join_timeout.as_secs_f64()
            );
        }
    }

    pub fn id(&self) -> u64 {
        self.id
    }

    pub fn welcome(&self) -> Option<Welcome> {
        self.welcome
    }

    /// The hello to send now, if one is due; [`ServeEnd::NoCoordinator`]
    /// once the join timeout has passed without a welcome.
    pub fn due_hello(&mut self) -> Result<Option<WorkerHello>, ServeEnd> {
        if self.welcome.is_some() {
            return Ok(None);
        }
        if self.started.elapsed() > self.joining.join_timeout {
            return Err(if self.runs_served > 0 {
                ServeEnd::Idle
            } else {
                ServeEnd::NoCoordinator
            });
        }
        let now = Instant::now();
        if now < self.next_hello {
            return Ok(None);
        }
        self.next_hello = now + self.hello_every;
        self.hello_every = (self.hello_every * 2).min(LIVENESS_PERIOD);
        Ok(Some(self.message(HelloKind::Hello, 0)))
    }

    /// How long the worker may wait for messages before it has something to
    /// do (the next hello, or a look at its coordinator).
    pub fn wait(&self) -> Duration {
        match self.welcome {
            Some(_) => LIVENESS_PERIOD,
            None => self.next_hello.saturating_duration_since(Instant::now()),
        }
    }

    /// Applies a control message; `Some` when it ends the worker's service.
    pub fn on_control(&mut self, message: &PoolControl) -> Option<ServeEnd> {
        if !message.addresses(self.id) {
            return None;
        }
        let to_me = message.worker_id == self.id;
        match message.kind() {
            Some(ControlKind::Welcome) if to_me && self.finished_run == Some(message.run_id) => None,
            Some(ControlKind::Welcome) if to_me => {
                if self.joining.verbose && self.welcome.is_none() {
                    eprintln!(
                        "robopt-worker {:016x}: joined {} (coordinator pid {}, {} cores)",
                        self.id, self.peer, message.coordinator_pid, self.joining.cores
                    );
                }
                self.welcome = Some(Welcome {
                    run_id: message.run_id,
                    coordinator_pid: message.coordinator_pid,
                });
                None
            }
            Some(ControlKind::Refuse) if to_me => Some(ServeEnd::Refused(format!(
                "{} speaks protocol version {}, this worker {}: rebuild robopt-worker from the same source as robopt",
                self.peer, message.protocol_version, self.joining.identity.protocol_version
            ))),
            Some(ControlKind::RefuseBuild) if to_me => Some(ServeEnd::Refused(format!(
                "{} runs model build {}, this worker {}: the two would compute different numbers; rebuild robopt-worker from the same source as robopt",
                self.peer,
                model_build_text(message.run_id),
                model_build_text(self.joining.identity.model_build)
            ))),
            Some(ControlKind::Stop) if self.serves(message.run_id) => Some(ServeEnd::Stopped),
            _ => None,
        }
    }

    /// Whether work of `run_id` is for this worker.
    pub fn serves(&self, run_id: u64) -> bool {
        self.welcome.is_some_and(|w| w.run_id == run_id)
    }

    /// The goodbye to send when leaving with `end`: none if never admitted
    /// or refused.
    pub fn goodbye(&self, end: &ServeEnd, items_costed: u64) -> Option<WorkerHello> {
        (self.welcome.is_some() && !matches!(end, ServeEnd::Refused(_)))
            .then(|| self.message(HelloKind::Goodbye, items_costed))
    }

    /// Says on stderr, with --verbose, how the worker left.
    pub fn report_leaving(&self, end: &ServeEnd, items_costed: u64) {
        if self.joining.verbose {
            eprintln!(
                "robopt-worker {:016x}: leaving {} ({end:?}, {items_costed} items costed)",
                self.id, self.peer
            );
        }
    }

    /// A hello (carrying the model build) or a goodbye (carrying the items
    /// costed).
    fn message(&self, kind: HelloKind, items_costed: u64) -> WorkerHello {
        let detail = match kind {
            HelloKind::Hello => self.joining.identity.model_build,
            HelloKind::Goodbye => items_costed,
        };
        WorkerHello::new(
            self.joining.identity.protocol_version,
            kind,
            self.id,
            self.joining.cores,
            detail,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session(timeout_ms: u64) -> Session {
        let joining = Joining {
            identity: Identity::default(),
            cores: 2,
            join_timeout: Duration::from_millis(timeout_ms),
            verbose: false,
        };
        Session::new(7, joining, "the coordinator of pool p".into())
    }

    fn control(kind: ControlKind, worker_id: u64, run_id: u64) -> PoolControl {
        PoolControl::new(kind, worker_id, run_id)
    }

    #[test]
    fn hellos_go_out_at_once_then_ever_more_rarely_until_welcomed() {
        let mut s = session(10_000);
        let first = s.due_hello().unwrap().expect("a hello at once");
        assert_eq!(
            (first.kind(), first.worker_id, first.cores),
            (Some(HelloKind::Hello), 7, 2)
        );
        assert_eq!(first.model_build(), crate::MODEL_BUILD_ID);
        assert!(s.due_hello().unwrap().is_none(), "not again within a millisecond");
        std::thread::sleep(Duration::from_millis(2));
        assert!(s.due_hello().unwrap().is_some());
        assert!(s.wait() > Duration::from_millis(1), "the pause doubles");
        assert_eq!(s.on_control(&control(ControlKind::Welcome, 7, 33)), None);
        assert!(s.serves(33) && !s.serves(34));
        assert!(s.due_hello().unwrap().is_none(), "no hello once welcomed");
        assert_eq!(s.wait(), LIVENESS_PERIOD);
    }

    #[test]
    fn a_worker_nobody_welcomes_gives_up_after_its_join_timeout() {
        let mut s = session(5);
        std::thread::sleep(Duration::from_millis(10));
        assert_eq!(s.due_hello(), Err(ServeEnd::NoCoordinator));
    }

    #[test]
    fn after_a_run_a_worker_greets_the_next_coordinator_and_may_then_idle_out() {
        let mut s = session(30);
        s.on_control(&control(ControlKind::Welcome, 7, 33));
        assert_eq!(
            s.on_control(&control(ControlKind::Stop, 0, 33)),
            Some(ServeEnd::Stopped)
        );
        s.next_run();
        assert!(!s.serves(33), "the old run is over");
        s.on_control(&control(ControlKind::Welcome, 7, 33));
        assert!(!s.serves(33), "a stopping coordinator's welcome is not taken");
        assert!(
            s.due_hello().unwrap().is_some(),
            "a hello at once for the next coordinator"
        );
        s.on_control(&control(ControlKind::Welcome, 7, 34));
        assert!(s.serves(34));
        s.on_control(&control(ControlKind::Stop, 0, 34));
        s.next_run();
        std::thread::sleep(Duration::from_millis(40));
        assert_eq!(
            s.due_hello(),
            Err(ServeEnd::Idle),
            "served, then nobody came: an orderly end"
        );
    }

    #[test]
    fn only_messages_to_this_worker_or_its_run_count() {
        let mut s = session(10_000);
        // A welcome, refusal or stop for another worker or run does nothing.
        assert_eq!(s.on_control(&control(ControlKind::Welcome, 8, 33)), None);
        assert!(!s.serves(33));
        assert_eq!(s.on_control(&control(ControlKind::Refuse, 8, 33)), None);
        assert_eq!(
            s.on_control(&control(ControlKind::Stop, 0, 33)),
            None,
            "not admitted yet"
        );
        s.on_control(&control(ControlKind::Welcome, 7, 33));
        assert_eq!(s.on_control(&control(ControlKind::Stop, 0, 34)), None, "another run");
        assert_eq!(
            s.on_control(&control(ControlKind::Stop, 0, 33)),
            Some(ServeEnd::Stopped)
        );
        let goodbye = s.goodbye(&ServeEnd::Stopped, 12).expect("a goodbye");
        assert_eq!((goodbye.kind(), goodbye.items_costed()), (Some(HelloKind::Goodbye), 12));
    }

    #[test]
    fn a_refused_worker_is_told_why_and_says_no_goodbye() {
        let mut s = session(10_000);
        let end = s.on_control(&control(ControlKind::Refuse, 7, 1)).expect("refused");
        let ServeEnd::Refused(message) = &end else {
            panic!("{end:?}")
        };
        assert!(
            message.contains("pool p") && message.contains("protocol version"),
            "{message}"
        );
        assert!(s.goodbye(&end, 0).is_none());
        let mut s = session(10_000);
        let end = s
            .on_control(&control(ControlKind::RefuseBuild, 7, 0xabc))
            .expect("refused");
        let ServeEnd::Refused(message) = &end else {
            panic!("{end:?}")
        };
        assert!(
            message.contains("0000000000000abc") && message.contains(&model_build_text(crate::MODEL_BUILD_ID)),
            "both builds named: {message}"
        );
        assert!(session(1).goodbye(&ServeEnd::Stopped, 0).is_none(), "never admitted");
    }

    #[test]
    fn worker_ids_are_never_zero_and_never_carry_the_remote_bit() {
        for _ in 0..100 {
            let id = new_worker_id();
            assert!(id != 0 && id & (1 << 63) == 0);
            assert_eq!(id >> 32, u64::from(std::process::id()));
        }
    }
}
