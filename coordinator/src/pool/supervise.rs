//! The pool's spawned workers under supervision: a child that exits counts
//! as a death, and a dead local worker is replaced while the replacement
//! budget lasts.

use std::process::Child;
use std::time::Duration;

use robopt_protocol::messages::WorkItem;

use super::dispatcher::{Transport, TransportEvent, WorkerId};
use super::remote::{self, RemoteTransport};
use super::shm::ShmTransport;
use super::spawn;
use crate::RunError;

use super::poll::poll_both;

/// Both transports behind one, with the pool's spawned workers under
/// supervision: exits of children count as deaths, and a dead local worker
/// is replaced while the replacement budget lasts.
pub(super) struct Supervised<'a> {
    pub(super) shm: &'a mut ShmTransport,
    pub(super) remote: Option<&'a mut RemoteTransport>,
    pub(super) children: &'a mut Vec<Child>,
    pub(super) target: usize,
    pub(super) replacements: &'a mut spawn::Replacements,
    pub(super) owed: &'a mut usize,
}

impl Supervised<'_> {
    /// Forgets spawned workers that exited, and tells the shared-memory side.
    fn reap(&mut self) {
        let exited = spawn::exited(self.children);
        if !exited.is_empty() {
            self.children.retain(|c| !exited.contains(&c.id()));
            self.shm.children_exited(exited);
        }
    }
}

impl Transport for Supervised<'_> {
    fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), RunError> {
        match self.remote.as_deref_mut() {
            Some(remote) if remote::is_remote(worker) => remote.send(worker, items),
            _ => self.shm.send(worker, items),
        }
    }

    fn poll(&mut self, timeout: Duration) -> Result<Vec<TransportEvent>, RunError> {
        self.reap();
        let events = poll_both(self.shm, self.remote.as_deref_mut(), timeout)?;
        // Remote workers are the remote hosts' to restart.
        *self.owed += events
            .iter()
            .filter(|e| matches!(e, TransportEvent::Left { died: true, worker } if !remote::is_remote(*worker)))
            .count();
        // A death may be reported before its process is reaped: the debt
        // waits until the child count shows the gap.
        self.reap();
        while *self.owed > 0 && self.children.len() < self.target {
            *self.owed -= 1;
            match self.replacements.replace_one(&self.shm.pool, self.children) {
                Ok(true) => {}
                Ok(false) => *self.owed = 0,
                Err(e) => eprintln!(
                    "robopt: cannot start a replacement worker: {}",
                    robopt_protocol::error::cause_chain(&e)
                ),
            }
        }
        Ok(events)
    }
}
