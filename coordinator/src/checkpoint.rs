//! Checkpoints: after every completed generation the run's whole state goes
//! to `checkpoint.bin` in its output folder (bincode 2, written to a
//! temporary file and renamed), so `robopt run --resume DIR` can continue a
//! killed run and end with the numbers an uninterrupted run gives.

use std::path::{Path, PathBuf};

use robopt_protocol::Problem;
use serde::{Deserialize, Serialize};

use crate::input::write_atomically;
use crate::report::RESULT_FILE;
use crate::run::{GenerationRecord, RunObserver, RunState};
use crate::RunError;

pub const CHECKPOINT_FILE: &str = "checkpoint.bin";

/// Bumped when the checkpoint layout changes.
const FORMAT: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u32,
    pub version: String,
    /// The task label and where the problem came from.
    pub label: String,
    pub source: String,
    pub problem: Problem,
    /// The pool the run used, when the user named one.
    pub pool: Option<String>,
    pub state: RunState,
}

impl Checkpoint {
    pub fn new(label: &str, source: &str, problem: &Problem, pool: Option<String>, state: RunState) -> Checkpoint {
        Checkpoint {
            format: FORMAT,
            version: env!("CARGO_PKG_VERSION").to_string(),
            label: label.to_string(),
            source: source.to_string(),
            problem: problem.clone(),
            pool,
            state,
        }
    }

    /// Loads the checkpoint of `dir` for `--resume`: refused when the run
    /// already finished or the folder holds no (usable) checkpoint.
    pub fn load(dir: &Path) -> Result<Checkpoint, RunError> {
        if dir.join(RESULT_FILE).exists() {
            return Err(RunError::bad_input(format!(
                "--resume {}: the run there already finished ({} exists); nothing to resume",
                dir.display(),
                RESULT_FILE
            )));
        }
        let path = dir.join(CHECKPOINT_FILE);
        let bytes = std::fs::read(&path).map_err(|e| {
            RunError::bad_input(format!(
                "--resume {}: no checkpoint to resume from ({}: {e})",
                dir.display(),
                path.display()
            ))
        })?;
        let (checkpoint, _): (Checkpoint, usize) =
            bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).map_err(|e| {
                RunError::bad_input(format!(
                    "--resume {}: {} is not a robopt checkpoint: {e}",
                    dir.display(),
                    path.display()
                ))
            })?;
        if checkpoint.format != FORMAT {
            return Err(RunError::bad_input(format!(
                "--resume {}: checkpoint format {} is not the {FORMAT} this robopt reads",
                dir.display(),
                checkpoint.format
            )));
        }
        checkpoint
            .problem
            .validate()
            .map_err(|e| RunError::bad_input(format!("--resume {}: {e}", dir.display())))?;
        if checkpoint.state.is_finished() {
            return Err(RunError::bad_input(format!(
                "--resume {}: the checkpointed run has finished all its generations",
                dir.display()
            )));
        }
        Ok(checkpoint)
    }
}

/// Writes a checkpoint after every generation. The state is encoded on the
/// run's thread (cheap) and written by a thread of its own (the file system
/// is not: 0.3 ms a generation here with /tmp on disk), which only ever
/// writes the newest state it has; [`Checkpointer::finish`] waits for the
/// last one.
pub struct Checkpointer {
    template: Checkpoint,
    sender: Option<std::sync::mpsc::Sender<Vec<u8>>>,
    writer: Option<std::thread::JoinHandle<Result<(), RunError>>>,
}

impl Checkpointer {
    pub fn new(path: PathBuf, template: Checkpoint) -> Checkpointer {
        let (sender, receiver) = std::sync::mpsc::channel::<Vec<u8>>();
        let writer = std::thread::spawn(move || {
            while let Ok(mut bytes) = receiver.recv() {
                // Skip to the newest state waiting.
                while let Ok(newer) = receiver.try_recv() {
                    bytes = newer;
                }
                write_atomically(&path, &bytes)
                    .map_err(|e| RunError::failed(format!("cannot write the checkpoint {}: {e}", path.display())))?;
            }
            Ok(())
        });
        Checkpointer {
            template,
            sender: Some(sender),
            writer: Some(writer),
        }
    }

    pub fn write(&mut self, state: &RunState) -> Result<(), RunError> {
        self.template.state = state.clone();
        let bytes = bincode::serde::encode_to_vec(&self.template, bincode::config::standard())
            .map_err(|e| RunError::failed(format!("cannot encode the checkpoint: {e}")))?;
        match &self.sender {
            Some(sender) if sender.send(bytes).is_ok() => Ok(()),
            // The writer stopped: it failed; finish() says why.
            _ => self.finish(),
        }
    }

    /// Waits until the last checkpoint is on disk.
    pub fn finish(&mut self) -> Result<(), RunError> {
        self.sender = None;
        match self.writer.take().map(|w| w.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(RunError::failed("the checkpoint writer panicked")),
            None => Ok(()),
        }
    }
}

impl Drop for Checkpointer {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

impl RunObserver for Checkpointer {
    fn generation_done(&mut self, _record: &GenerationRecord, state: &RunState) -> Result<(), RunError> {
        self.write(state)
    }
}
