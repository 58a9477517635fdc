//! What a hello's sender is told before a transport admits it: the same
//! rules on shared memory and over zenoh.

use robopt_protocol::messages::{ControlKind, PoolControl, WorkerHello};
use robopt_protocol::PROTOCOL_VERSION;
use robopt_worker::build_id::model_build_text;
use robopt_worker::MODEL_BUILD_ID;

use super::dispatcher::log_dropped;
use super::remote::REMOTE_ID_BIT;
use super::shm::TransportStats;

/// Refusals said on stderr; the rest are only counted.
const PRINTED_REFUSALS: u64 = 5;

#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Screened {
    /// Our protocol and model, a usable id.
    Admissible,
    /// Another protocol version or model build: this refusal goes to the
    /// worker, and the reason (for stderr) with it.
    Refuse(PoolControl, String),
    /// An id no worker chooses (0, or with the remote transport's bit).
    Malformed,
}

/// Screens the hello of `sender` ("a worker", "a remote worker") for the
/// coordinator of `run_id`.
pub(super) fn screen(hello: &WorkerHello, sender: &str, run_id: u64) -> Screened {
    if hello.protocol_version != PROTOCOL_VERSION {
        Screened::Refuse(
            PoolControl::new(ControlKind::Refuse, hello.worker_id, run_id),
            format!(
                "robopt: refused {sender} (pid {}): it speaks protocol version {}, this coordinator {PROTOCOL_VERSION}; rebuild it from the same source",
                hello.pid, hello.protocol_version
            ),
        )
    } else if hello.worker_id == 0 || hello.worker_id & REMOTE_ID_BIT != 0 {
        Screened::Malformed
    } else if hello.model_build() != MODEL_BUILD_ID {
        Screened::Refuse(
            PoolControl::new(ControlKind::RefuseBuild, hello.worker_id, MODEL_BUILD_ID),
            format!(
                "robopt: refused {sender} (pid {}): its model build is {}, this coordinator's {}: the two would compute different numbers; rebuild robopt-worker from the same source as robopt",
                hello.pid,
                model_build_text(hello.model_build()),
                model_build_text(MODEL_BUILD_ID)
            ),
        )
    } else {
        Screened::Admissible
    }
}

/// Screens `hello` and counts what is not admitted in `stats`: `Ok` to go
/// on admitting, `Err(Some(refusal))` to publish the refusal,
/// `Err(None)` to drop the hello.
pub(super) fn admissible(
    hello: &WorkerHello,
    sender: &str,
    run_id: u64,
    stats: &mut TransportStats,
) -> Result<(), Option<PoolControl>> {
    match screen(hello, sender, run_id) {
        Screened::Admissible => Ok(()),
        Screened::Refuse(refusal, reason) => {
            let id = hello.worker_id;
            if !stats.recently_refused.contains(&id) {
                let slot = (stats.refused_workers % stats.recently_refused.len() as u64) as usize;
                stats.recently_refused[slot] = id;
                stats.refused_workers += 1;
                // Said for the first few workers only: a flood of hellos
                // must not flood stderr (result.json counts them all).
                match stats.refused_workers {
                    1..=PRINTED_REFUSALS => eprintln!("{reason}"),
                    n if n == PRINTED_REFUSALS + 1 => {
                        eprintln!("robopt: refused more workers; result.json counts them all (pool.refused_workers)")
                    }
                    _ => {}
                }
            }
            Err(Some(refusal))
        }
        Screened::Malformed => {
            stats.dropped_messages += 1;
            log_dropped(
                stats.dropped_messages,
                &format!("a hello from {sender} with worker id {:016x}", hello.worker_id),
            );
            Err(None)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robopt_protocol::messages::HelloKind;

    fn hello(version: u32, id: u64, build: u64) -> WorkerHello {
        WorkerHello::new(version, HelloKind::Hello, id, 1, build)
    }

    #[test]
    fn a_hello_is_admitted_only_with_our_protocol_our_model_and_a_usable_id() {
        assert_eq!(
            screen(&hello(PROTOCOL_VERSION, 5, MODEL_BUILD_ID), "w", 9),
            Screened::Admissible
        );
        let Screened::Refuse(version, _) = screen(&hello(PROTOCOL_VERSION + 1, 5, MODEL_BUILD_ID), "w", 9) else {
            panic!("another protocol version must be refused")
        };
        assert_eq!(
            (version.kind(), version.worker_id, version.run_id),
            (Some(ControlKind::Refuse), 5, 9)
        );
        let Screened::Refuse(build, _) = screen(&hello(PROTOCOL_VERSION, 5, MODEL_BUILD_ID ^ 1), "w", 9) else {
            panic!("another model build must be refused")
        };
        assert_eq!(
            (build.kind(), build.worker_id, build.run_id),
            (Some(ControlKind::RefuseBuild), 5, MODEL_BUILD_ID)
        );
        assert_eq!(
            screen(&hello(PROTOCOL_VERSION, 0, MODEL_BUILD_ID), "w", 9),
            Screened::Malformed
        );
        assert_eq!(
            screen(&hello(PROTOCOL_VERSION, REMOTE_ID_BIT | 3, MODEL_BUILD_ID), "w", 9),
            Screened::Malformed
        );
    }

    #[test]
    fn a_worker_that_repeats_its_hello_is_refused_and_counted_once() {
        let mut stats = TransportStats::default();
        let alien = hello(PROTOCOL_VERSION + 1, 7, MODEL_BUILD_ID);
        for _ in 0..3 {
            assert!(matches!(admissible(&alien, "w", 9, &mut stats), Err(Some(_))));
        }
        assert_eq!(stats.refused_workers, 1);
        let other = hello(PROTOCOL_VERSION, 8, MODEL_BUILD_ID ^ 1);
        assert!(matches!(admissible(&other, "w", 9, &mut stats), Err(Some(_))));
        assert_eq!(stats.refused_workers, 2);
        assert_eq!(
            admissible(&hello(PROTOCOL_VERSION, 5, MODEL_BUILD_ID), "w", 9, &mut stats),
            Ok(())
        );
        assert_eq!(stats.refused_workers, 2);
    }
}
