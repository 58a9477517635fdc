//! Worker → coordinator: joining, staying alive, leaving.

use iceoryx2::prelude::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum HelloKind {
    /// A worker asks to join the pool.
    Hello = 1,
    /// A worker leaves on its own (signal, stop, lost coordinator).
    Goodbye = 2,
}

/// Layout frozen across protocol versions: never reorder or resize.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.WorkerHello")]
#[repr(C)]
pub struct WorkerHello {
    /// The sender's [`crate::PROTOCOL_VERSION`].
    pub protocol_version: u32,
    /// A [`HelloKind`] as u32.
    pub kind: u32,
    /// Chosen by the worker, unique on the machine (pid and start time).
    pub worker_id: u64,
    pub pid: u32,
    /// Cores the worker will use.
    pub cores: u32,
    /// In a hello: the identity of the worker's model build (a hash of the
    /// source that decides the numbers); in a goodbye: the work items the
    /// worker costed.
    pub detail: u64,
}

impl WorkerHello {
    /// A message of this process, worker `worker_id`, speaking
    /// `protocol_version` (ours but in tests of the refusal); `detail` as
    /// the kind says.
    pub fn new(protocol_version: u32, kind: HelloKind, worker_id: u64, cores: u32, detail: u64) -> WorkerHello {
        WorkerHello {
            protocol_version,
            kind: kind as u32,
            worker_id,
            pid: std::process::id(),
            cores,
            detail,
        }
    }

    /// A hello's model build identity.
    pub fn model_build(&self) -> u64 {
        self.detail
    }

    /// A goodbye's count of items costed.
    pub fn items_costed(&self) -> u64 {
        self.detail
    }

    pub fn kind(&self) -> Option<HelloKind> {
        match self.kind {
            1 => Some(HelloKind::Hello),
            2 => Some(HelloKind::Goodbye),
            _ => None,
        }
    }
}
