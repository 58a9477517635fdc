//! One wait for both transports: the events of shared memory and, with
//! --listen, of zenoh (zenoh's arrivals wake the same wait).

use std::time::Duration;

use super::dispatcher::TransportEvent;
use super::remote::RemoteTransport;
use super::shm::ShmTransport;
use crate::RunError;

/// The events of the shared-memory transport and, with --listen, of the
/// zenoh one: one wait for both (zenoh's arrivals wake the wait set).
pub(super) fn poll_both(
    shm: &mut ShmTransport,
    mut remote: Option<&mut RemoteTransport>,
    timeout: Duration,
) -> Result<Vec<TransportEvent>, RunError> {
    let mut events = shm.drain()?;
    if let Some(remote) = remote.as_deref_mut() {
        events.extend(remote.drain()?);
    }
    if events.is_empty() {
        shm.wait(timeout, remote.as_deref().map(|r| &r.wake))?;
        events = shm.drain()?;
        if let Some(remote) = remote {
            events.extend(remote.drain()?);
        }
    }
    events.extend(shm.liveness_events());
    Ok(events)
}
