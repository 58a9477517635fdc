//! `robopt simulate` of a DH chain.

use super::common::Subject;
use crate::cli::SimulateArgs;
use crate::RunError;

pub fn simulate(_args: &SimulateArgs, _subject: Subject) -> Result<String, RunError> {
    Err(RunError::bad_input("kind = \"dh\": the chain model is not in this build yet"))
}
