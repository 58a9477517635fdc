//! A worker on this host: joins a pool by name over iceoryx2 shared memory,
//! costs the work items it is sent and publishes their corner errors.
//! Leaves on SIGINT/SIGTERM, on the coordinator's stop, or by itself when
//! its coordinator is gone.

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use robopt_protocol::messages::{WorkMessage, WorkerHello};
use robopt_protocol::services::{self, PoolEvent, PoolName, COORDINATOR_NODE};

use super::batch::Costing;
use super::session::{new_worker_id, Joining, ServeEnd, Session, LIVENESS_PERIOD};
use super::ServeError;

/// How a worker on this host was started.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub pool: PoolName,
    /// How it joins (it costs on one thread, so it announces one core).
    pub joining: Joining,
    /// Open the pool's shared services only once stdin has a byte or ends.
    pub start_on_stdin: bool,
    /// Serve one run and leave (spawned workers); else wait for the next
    /// run after each, up to the join timeout.
    pub once: bool,
}

/// Serves one coordinator until the run ends; returns how it ended and the
/// items this worker costed.
pub fn serve(options: &ServeOptions) -> Result<(ServeEnd, u64), ServeError> {
    let id = new_worker_id();
    let node = services::create_node(
        &options.pool,
        &services::worker_node_name(id),
        services::Signals::Iceoryx,
    )?;
    // This worker's own channel, which no other process creates.
    let channel = services::open_worker_channel(&node, id)?;
    // The work subscriber exists before the hello, so nothing sent after the
    // welcome can be missed.
    let work = channel
        .work
        .subscriber_builder()
        .create()
        .map_err(ServeError::port("create the worker's work port"))?;
    let problems = channel
        .problem
        .subscriber_builder()
        .create()
        .map_err(ServeError::port("create the worker's problem port"))?;
    let work_wakeup = channel
        .events
        .listener_builder()
        .create()
        .map_err(ServeError::port("create the worker's work event port"))?;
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
        .map_err(ServeError::port("create the worker's control port"))?;
    let control_wakeup = pool
        .control_events
        .listener_builder()
        .create()
        .map_err(ServeError::port("create the worker's control event port"))?;
    let hello = pool
        .hello
        .publisher_builder()
        .create()
        .map_err(ServeError::port("create the worker's hello port"))?;
    let results = pool
        .results
        .publisher_builder()
        .create()
        .map_err(ServeError::port("create the worker's results port"))?;
    let coordinator = pool
        .coordinator_events
        .notifier_builder()
        .create()
        .map_err(ServeError::port("create the worker's coordinator event port"))?;

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(ServeError::port("create the worker's wait set"))?;
    let _work_guard = waitset
        .attach_notification(&work_wakeup)
        .map_err(ServeError::port("attach the work events to the wait set"))?;
    let _control_guard = waitset
        .attach_notification(&control_wakeup)
        .map_err(ServeError::port("attach the control events to the wait set"))?;

    let announce = |message: WorkerHello| {
        if let Ok(sample) = hello.loan_uninit() {
            let _ = sample.write_payload(message).send();
        }
        let _ = coordinator.notify_with_custom_event_id(PoolEvent::Hello.into());
    };

    let mut session = Session::new(
        id,
        options.joining,
        format!("the coordinator of pool {}", options.pool.as_str()),
    );
    let mut last_look = std::time::Instant::now();
    let mut costing = Costing::new();
    // Work whose problem has not arrived yet (it was published first, but
    // on another topic).
    let mut waiting: Vec<WorkMessage> = Vec::new();
    let mut items_costed = 0u64;

    let end = loop {
        match session.due_hello() {
            Ok(Some(message)) => announce(message),
            Ok(None) => {}
            Err(end) => break end,
        }
        if let Some(welcome) = session.welcome() {
            if last_look.elapsed() >= LIVENESS_PERIOD {
                last_look = std::time::Instant::now();
                let alive = services::pool_nodes(&options.pool)
                    .map(|nodes| {
                        nodes
                            .iter()
                            .any(|n| n.alive && n.name == COORDINATOR_NODE && n.pid == welcome.coordinator_pid)
                    })
                    .unwrap_or(true);
                if !alive {
                    if options.once {
                        break ServeEnd::CoordinatorGone;
                    }
                    session.report_leaving(&ServeEnd::CoordinatorGone, items_costed);
                    items_costed = 0;
                    waiting.clear();
                    node.try_cleanup_dead_nodes();
                    session.next_run();
                    continue;
                }
            }
        }
        let waited = waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, session.wait());
        match waited {
            Ok(WaitSetRunResult::TerminationRequest) | Ok(WaitSetRunResult::Interrupt) => break ServeEnd::Signalled,
            Ok(_) => {}
            Err(e) => return Err(ServeError::port("wait for work")(e)),
        }
        let _ = work_wakeup.try_wait(|_| {});
        let _ = control_wakeup.try_wait(|_| {});

        let mut stop = None;
        while let Ok(Some(sample)) = control.receive() {
            if let Some(end) = session.on_control(sample.payload()) {
                stop.get_or_insert(end);
            }
        }
        match stop {
            Some(end) if end.ends_a_run() && !options.once => {
                if let Some(goodbye) = session.goodbye(&end, items_costed) {
                    announce(goodbye);
                }
                session.report_leaving(&end, items_costed);
                items_costed = 0;
                waiting.clear();
                node.try_cleanup_dead_nodes();
                session.next_run();
                continue;
            }
            Some(end) => break end,
            None => {}
        }

        let learn = |costing: &mut Costing| {
            // Kept whatever run they name: a problem comes before the
            // welcome to its run.
            while let Ok(Some(sample)) = problems.receive() {
                costing.learn(sample.payload());
            }
        };
        learn(&mut costing);
        while let Ok(Some(sample)) = work.receive() {
            let message: &WorkMessage = sample.payload();
            if session.serves(message.run_id) {
                waiting.push(*message);
            }
        }
        if waiting.iter().any(|m| !costing.knows(m.problem_digest)) {
            learn(&mut costing);
        }
        let mut ready = Vec::new();
        waiting.retain(|m| {
            let known = costing.knows(m.problem_digest);
            if known {
                ready.push(*m);
            }
            !known
        });
        for message in &ready {
            let reply = costing.cost(message, id);
            items_costed += u64::from(reply.count);
            let sample = results.loan_uninit().map_err(ServeError::port("publish results"))?;
            sample
                .write_payload(reply)
                .send()
                .map_err(ServeError::port("publish results"))?;
            let _ = coordinator.notify_with_custom_event_id(PoolEvent::Results.into());
        }
    };

    if let Some(goodbye) = session.goodbye(&end, items_costed) {
        announce(goodbye);
    }
    session.report_leaving(&end, items_costed);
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
