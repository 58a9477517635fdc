//! Coordinator → one worker: the problem of a run, once (`ProblemMessage`),
//! and then designs to cost (`WorkMessage`), which name the problem by its
//! digest. A work item carries a design vector and the runs (tolerance
//! corners) to simulate, at most 8 of them: a candidate of a large array
//! (L16 … L64) is several items.

use iceoryx2::prelude::*;

use crate::Problem;

/// Design variables a work item carries at most: five parameters of seven
/// links (a problem with more, counting its gains, is refused).
pub const MAX_DESIGN: usize = crate::problem::MAX_DESIGN_VARIABLES;

/// Runs one work item asks for at most (one lane-kernel call).
pub const RUNS_PER_ITEM: usize = 8;

/// Bytes of problem text a problem message carries at most.
pub const MAX_PROBLEM_BYTES: usize = 16 * 1024;

/// FNV-1a of a problem's text: the name work messages give it.
pub fn problem_digest(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The problem of a run as the TOML text of its file schema (defaults
/// filled in); a worker reads and validates it as if from a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.ProblemMessage.v3")]
#[repr(C)]
pub struct ProblemMessage {
    pub run_id: u64,
    /// [`problem_digest`] of the text.
    pub digest: u64,
    /// Valid bytes of `text`.
    pub len: u32,
    pub _reserved: u32,
    pub text: [u8; MAX_PROBLEM_BYTES],
}

impl ProblemMessage {
    /// The message of `problem`; None when its text is too long (a problem
    /// that validated is never near the limit).
    pub fn new(run_id: u64, problem: &Problem) -> Option<ProblemMessage> {
        let text = problem.to_toml();
        let bytes = text.as_bytes();
        if bytes.len() > MAX_PROBLEM_BYTES {
            return None;
        }
        let mut message = ProblemMessage {
            run_id,
            digest: problem_digest(&text),
            len: bytes.len() as u32,
            _reserved: 0,
            text: [0; MAX_PROBLEM_BYTES],
        };
        message.text[..bytes.len()].copy_from_slice(bytes);
        Some(message)
    }

    /// The problem, validated like one read from a file, if the text is
    /// whole (its digest matches): a peer's message is never trusted.
    pub fn problem(&self) -> Result<Problem, crate::ProblemError> {
        let bytes = &self.text[..(self.len as usize).min(MAX_PROBLEM_BYTES)];
        let text = std::str::from_utf8(bytes)
            .map_err(|_| crate::ProblemError::invalid("problem message", "its text", "is not UTF-8"))?;
        if problem_digest(text) != self.digest {
            return Err(crate::ProblemError::invalid(
                "problem message",
                format!("digest {:016x}", self.digest),
                "does not match its text",
            ));
        }
        Problem::from_toml(text)
    }
}

/// One design to cost, on the runs its mask names.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.WorkItem.v3")]
#[repr(C)]
pub struct WorkItem {
    /// Unique within the run.
    pub item_id: u64,
    /// The design vector in the problem's order; past `design_len`, zeros.
    pub design: [f64; MAX_DESIGN],
    pub design_len: u32,
    /// The disturbance realisation, when each evaluation draws its own.
    pub replicate: u32,
    /// Bit r set: simulate run `first_run + r` (r < 8).
    pub run_mask: u32,
    pub first_run: u32,
}

impl WorkItem {
    pub const EMPTY: WorkItem = WorkItem {
        item_id: 0,
        design: [0.0; MAX_DESIGN],
        design_len: 0,
        replicate: 0,
        run_mask: 0,
        first_run: 0,
    };

    /// An item for `design` (at most [`MAX_DESIGN`] values).
    pub fn new(design: &[f64], replicate: u32, first_run: u32, run_mask: u32) -> WorkItem {
        let mut item = WorkItem {
            design_len: design.len().min(MAX_DESIGN) as u32,
            replicate,
            first_run,
            run_mask,
            ..WorkItem::EMPTY
        };
        let n = item.design_len as usize;
        item.design[..n].copy_from_slice(&design[..n]);
        item
    }

    /// The design vector, bounded by the array whatever `design_len` claims.
    pub fn design(&self) -> &[f64] {
        &self.design[..(self.design_len as usize).min(MAX_DESIGN)]
    }
}

/// A batch of work for one worker.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.WorkMessage.v3")]
#[repr(C)]
pub struct WorkMessage {
    pub run_id: u64,
    /// Seed of the disturbance streams.
    pub seed: u64,
    /// The problem, by its [`problem_digest`] (sent before as a
    /// [`ProblemMessage`]).
    pub problem_digest: u64,
    /// Valid entries of `items`.
    pub count: u32,
    pub _reserved: u32,
    pub items: [WorkItem; super::MAX_BATCH_ITEMS],
}

impl WorkMessage {
    /// `items` for `run_id` as messages of at most [`super::MAX_BATCH_ITEMS`].
    pub fn batches(
        run_id: u64,
        seed: u64,
        problem_digest: u64,
        items: &[WorkItem],
    ) -> impl Iterator<Item = WorkMessage> + '_ {
        items.chunks(super::MAX_BATCH_ITEMS).map(move |chunk| {
            let mut message = WorkMessage {
                run_id,
                seed,
                problem_digest,
                count: chunk.len() as u32,
                _reserved: 0,
                items: [WorkItem::EMPTY; super::MAX_BATCH_ITEMS],
            };
            message.items[..chunk.len()].copy_from_slice(chunk);
            message
        })
    }

    /// The valid items, bounded by the array whatever `count` claims.
    pub fn items(&self) -> &[WorkItem] {
        &self.items[..(self.count as usize).min(super::MAX_BATCH_ITEMS)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_problem_survives_the_wire() {
        for name in crate::paper::case_names() {
            let p = crate::paper::case(&name).unwrap();
            let message = ProblemMessage::new(7, &p).unwrap();
            assert_eq!(message.problem().unwrap(), p, "{name}");
        }
    }

    #[test]
    fn a_corrupt_problem_from_a_peer_is_refused() {
        let mut message = ProblemMessage::new(7, &Problem::default()).unwrap();
        message.text[3] ^= 1;
        assert!(message.problem().unwrap_err().to_string().contains("digest"));
        let mut message = ProblemMessage::new(7, &Problem::default()).unwrap();
        message.len = MAX_PROBLEM_BYTES as u32 + 9;
        assert!(message.problem().is_err());
    }

    #[test]
    fn an_item_carries_its_design_and_no_more() {
        let item = WorkItem::new(&[0.4, 0.3, 2.0, 1.5], 3, 8, 0xff);
        assert_eq!(item.design(), &[0.4, 0.3, 2.0, 1.5]);
        let mut lying = item;
        lying.design_len = 1000;
        assert_eq!(lying.design().len(), MAX_DESIGN);
    }
}
