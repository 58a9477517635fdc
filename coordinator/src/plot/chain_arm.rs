//! The figure of a DH chain's motion.

use robopt_protocol::dh::DhProblem;

use crate::RunError;

pub fn chain_motion_svg(_problem: &DhProblem, _design: &[f64], _seed: u64) -> Result<String, RunError> {
    Err(RunError::bad_input("kind = \"dh\": the chain model is not in this build yet"))
}
