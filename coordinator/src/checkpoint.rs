//! Checkpoints: after every completed generation the run's whole state goes
//! to its output folder (bincode 2), so `robopt run --resume DIR` can
//! continue a killed run and end with the numbers an uninterrupted run gives.
//!
//! Two files, `checkpoint.a.bin` and `checkpoint.b.bin`, are rewritten in
//! place by turns, each behind a header with the generation and a checksum;
//! the loader takes the newest intact one. A kill or a full disk in the
//! middle of a write spoils at most the file being written, never the other
//! (the first write of a resumed run goes to the file it did not resume
//! from), and an in-place rewrite costs a fraction of the
//! create-write-rename of a fresh file (0.23 ms a generation on this
//! machine's disk, which with two workers on two cores cost 10 % of a run).

use std::path::Path;

use robopt_protocol::Problem;
use serde::{Deserialize, Serialize};

use crate::report::RESULT_FILE;
use crate::run::{GenerationRecord, RunObserver, RunState};
use crate::RunError;

/// The two checkpoint files of a run folder.
pub const CHECKPOINT_FILES: [&str; 2] = ["checkpoint.a.bin", "checkpoint.b.bin"];

const MAGIC: &[u8; 8] = b"ROBOPTCK";
const HEADER: usize = 32;

/// FNV-1a, 64 bit: enough to tell a torn write from a whole one.
fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

/// The payload of one checkpoint file with its generation, if intact.
fn read_intact(path: &Path) -> Option<(u64, Vec<u8>)> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return None;
    }
    let word = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap_or([0; 8]));
    let (generation, len, sum) = (word(8), word(16) as usize, word(24));
    let payload = bytes.get(HEADER..HEADER.checked_add(len)?)?;
    (checksum(payload) == sum).then(|| (generation, payload.to_vec()))
}

/// Whether `dir` holds a checkpoint file at all.
pub fn has_checkpoint(dir: &Path) -> bool {
    CHECKPOINT_FILES.iter().any(|f| dir.join(f).exists())
}

/// Removes the checkpoint files of `dir` (the result supersedes them).
pub fn remove_checkpoints(dir: &Path) {
    for file in CHECKPOINT_FILES {
        let _ = std::fs::remove_file(dir.join(file));
    }
}

/// Bumped when the checkpoint layout changes.
const FORMAT: u32 = 2;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u32,
    pub version: String,
    /// The task label and where the problem came from.
    pub label: String,
    pub source: String,
    /// The problem as the TOML of its file (read back and validated on
    /// resume, as a file would be).
    pub problem_toml: String,
    /// The pool the run used, when the user named one.
    pub pool: Option<String>,
    pub state: RunState,
}

impl Checkpoint {
    /// The run's problem, validated.
    pub fn problem(&self) -> Result<Problem, robopt_protocol::ProblemError> {
        Problem::from_toml(&self.problem_toml)
    }

    pub fn new(label: &str, source: &str, problem: &Problem, pool: Option<String>, state: RunState) -> Checkpoint {
        Checkpoint {
            format: FORMAT,
            version: env!("CARGO_PKG_VERSION").to_string(),
            label: label.to_string(),
            source: source.to_string(),
            problem_toml: problem.to_toml(),
            pool,
            state,
        }
    }

    /// Loads the checkpoint of `dir` for `--resume`: refused when the run
    /// already finished (its result is there) or the folder holds no
    /// (usable) checkpoint. A checkpoint of the last generation without a
    /// result is a run whose outputs could not be written (a full disk):
    /// resumed, it writes them.
    pub fn load(dir: &Path) -> Result<Checkpoint, RunError> {
        if dir.join(RESULT_FILE).exists() {
            return Err(RunError::bad_input(format!(
                "--resume {}: the run there already finished ({} exists); nothing to resume",
                dir.display(),
                RESULT_FILE
            )));
        }
        if !has_checkpoint(dir) {
            return Err(RunError::bad_input(format!(
                "--resume {}: no checkpoint to resume from (no {} there)",
                dir.display(),
                CHECKPOINT_FILES.join(" or ")
            )));
        }
        let newest = CHECKPOINT_FILES
            .iter()
            .filter_map(|f| read_intact(&dir.join(f)))
            .max_by_key(|(generation, _)| *generation);
        let Some((_, bytes)) = newest else {
            return Err(RunError::bad_input(format!(
                "--resume {}: its checkpoint files are damaged",
                dir.display()
            )));
        };
        let (checkpoint, _): (Checkpoint, usize) =
            bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).map_err(|e| {
                RunError::bad_input(format!("--resume {}: not a robopt checkpoint: {e}", dir.display()))
            })?;
        if checkpoint.format != FORMAT {
            return Err(RunError::bad_input(format!(
                "--resume {}: checkpoint format {} is not the {FORMAT} this robopt reads",
                dir.display(),
                checkpoint.format
            )));
        }
        checkpoint
            .problem()
            .map_err(|e| RunError::bad_input(format!("--resume {}: {e}", dir.display())))?;
        Ok(checkpoint)
    }
}

/// Writes a checkpoint after every generation. The state is encoded on the
/// run's thread and written by a thread of its own, which only ever writes
/// the newest state it has; [`Checkpointer::finish`] waits for the last one.
pub struct Checkpointer {
    template: Checkpoint,
    sender: Option<std::sync::mpsc::Sender<(u64, Vec<u8>)>>,
    writer: Option<std::thread::JoinHandle<Result<(), RunError>>>,
}

/// Which file to write first: not the one holding the newest intact
/// checkpoint, so that a resumed run keeps the state it resumed from until
/// a newer one is whole. (`None`, no intact file, orders below any
/// generation.)
fn first_turn(dir: &Path) -> usize {
    let generation = |file: &str| read_intact(&dir.join(file)).map(|(generation, _)| generation);
    usize::from(generation(CHECKPOINT_FILES[0]) > generation(CHECKPOINT_FILES[1]))
}

/// Rewrites one file in place: header, payload, then the length.
fn write_in_place(file: &mut std::fs::File, generation: u64, payload: &[u8]) -> std::io::Result<()> {
    use std::io::{Seek, SeekFrom, Write};
    let mut bytes = Vec::with_capacity(HEADER + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&generation.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&checksum(payload).to_le_bytes());
    bytes.extend_from_slice(payload);
    file.seek(SeekFrom::Start(0))?;
    file.write_all(&bytes)?;
    file.set_len(bytes.len() as u64)
}

impl Checkpointer {
    pub fn new(dir: &Path, template: Checkpoint) -> Checkpointer {
        let (sender, receiver) = std::sync::mpsc::channel::<(u64, Vec<u8>)>();
        let dir = dir.to_path_buf();
        let writer = std::thread::spawn(move || {
            // Opened at their first write: a run that fails before its
            // first generation leaves no checkpoint behind.
            let mut files: [Option<std::fs::File>; 2] = [None, None];
            let mut turn = first_turn(&dir);
            while let Ok(mut latest) = receiver.recv() {
                // Skip to the newest state waiting.
                while let Ok(newer) = receiver.try_recv() {
                    latest = newer;
                }
                let path = dir.join(CHECKPOINT_FILES[turn]);
                let cannot_write = || RunError::io(format!("cannot write the checkpoint {}", path.display()));
                let file = match &mut files[turn] {
                    Some(file) => file,
                    slot => slot.insert(
                        std::fs::OpenOptions::new()
                            .create(true)
                            .write(true)
                            .truncate(false)
                            .open(&path)
                            .map_err(cannot_write())?,
                    ),
                };
                if let Err(error) = write_in_place(file, latest.0, &latest.1) {
                    // The file held the older checkpoint (or none) and is
                    // torn now: removed, it takes no room and leaves no
                    // damaged checkpoint; the other file stands.
                    let _ = std::fs::remove_file(&path);
                    return Err(cannot_write()(error));
                }
                turn = 1 - turn;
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
            .map_err(RunError::because("cannot encode the checkpoint"))?;
        match &self.sender {
            Some(sender) if sender.send((state.next_generation as u64, bytes)).is_ok() => Ok(()),
            // The writer stopped: it failed; finish() says why.
            _ => self.finish(),
        }
    }

    /// Waits until the last checkpoint is written.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newest_intact_file_wins_and_a_torn_one_is_ignored() {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let mut a = std::fs::File::create(dir.join(CHECKPOINT_FILES[0])).unwrap();
        let mut b = std::fs::File::create(dir.join(CHECKPOINT_FILES[1])).unwrap();
        write_in_place(&mut a, 7, b"seven").unwrap();
        write_in_place(&mut b, 8, b"eight, longer").unwrap();
        write_in_place(&mut a, 9, b"nine").unwrap(); // shorter than what it overwrites
        assert_eq!(read_intact(&dir.join(CHECKPOINT_FILES[0])), Some((9, b"nine".to_vec())));
        // Tear file a: its checksum no longer matches, b still stands.
        let mut torn = std::fs::read(dir.join(CHECKPOINT_FILES[0])).unwrap();
        *torn.last_mut().unwrap() ^= 1;
        std::fs::write(dir.join(CHECKPOINT_FILES[0]), torn).unwrap();
        assert_eq!(read_intact(&dir.join(CHECKPOINT_FILES[0])), None);
        assert_eq!(
            read_intact(&dir.join(CHECKPOINT_FILES[1])),
            Some((8, b"eight, longer".to_vec()))
        );
    }

    #[test]
    fn the_first_write_spares_the_newest_intact_file() {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        assert_eq!(first_turn(dir), 0, "no checkpoint: a first");
        let mut a = std::fs::File::create(dir.join(CHECKPOINT_FILES[0])).unwrap();
        write_in_place(&mut a, 7, b"seven").unwrap();
        assert_eq!(first_turn(dir), 1, "only a: b first");
        let mut b = std::fs::File::create(dir.join(CHECKPOINT_FILES[1])).unwrap();
        write_in_place(&mut b, 8, b"eight").unwrap();
        assert_eq!(first_turn(dir), 0, "b newer: a first");
        write_in_place(&mut a, 9, b"nine").unwrap();
        assert_eq!(first_turn(dir), 1, "a newer: b first");
        // A torn a counts as none: b, the newest intact, is spared.
        let mut torn = std::fs::read(dir.join(CHECKPOINT_FILES[0])).unwrap();
        *torn.last_mut().unwrap() ^= 1;
        std::fs::write(dir.join(CHECKPOINT_FILES[0]), torn).unwrap();
        assert_eq!(first_turn(dir), 0, "a torn: a first");
    }
}
