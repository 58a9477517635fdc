//! Coordinator → workers: admission and shutdown.

use iceoryx2::prelude::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlKind {
    /// The worker is admitted; work follows on its own topic.
    Welcome = 1,
    /// The worker is refused (another protocol version); it must exit.
    Refuse = 2,
    /// The run is over: the worker (or every worker, for id 0) must exit.
    Stop = 3,
    /// The worker is refused: its model build differs from the
    /// coordinator's (same protocol, other numbers); `run_id` carries the
    /// coordinator's model build identity instead of a run.
    RefuseBuild = 4,
}

/// Layout frozen across protocol versions: never reorder or resize.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.PoolControl")]
#[repr(C)]
pub struct PoolControl {
    /// The coordinator's [`crate::PROTOCOL_VERSION`].
    pub protocol_version: u32,
    /// A [`ControlKind`] as u32.
    pub kind: u32,
    /// The worker addressed; 0 addresses every worker.
    pub worker_id: u64,
    /// The run the coordinator is serving (in a
    /// [`ControlKind::RefuseBuild`], the coordinator's model build).
    pub run_id: u64,
    pub coordinator_pid: u32,
    pub _reserved: u32,
}

impl PoolControl {
    pub fn kind(&self) -> Option<ControlKind> {
        match self.kind {
            1 => Some(ControlKind::Welcome),
            2 => Some(ControlKind::Refuse),
            3 => Some(ControlKind::Stop),
            4 => Some(ControlKind::RefuseBuild),
            _ => None,
        }
    }

    /// A message of this process, the coordinator of `run_id`.
    pub fn new(kind: ControlKind, worker_id: u64, run_id: u64) -> PoolControl {
        PoolControl {
            protocol_version: crate::PROTOCOL_VERSION,
            kind: kind as u32,
            worker_id,
            run_id,
            coordinator_pid: std::process::id(),
            _reserved: 0,
        }
    }

    pub fn addresses(&self, worker_id: u64) -> bool {
        self.worker_id == 0 || self.worker_id == worker_id
    }
}
