//! Which model this is: [`MODEL_BUILD_ID`], a hash of the source that
//! decides the numbers (worker model files, problem definition, locked
//! dependency versions; `build.rs` makes it). A worker and a coordinator
//! with different ids would compute different numbers from the same
//! problem, so the pool's handshake refuses the pair.

include!(concat!(env!("OUT_DIR"), "/model_build.rs"));

/// The id as it is shown to people: 16 hex digits.
pub fn model_build_text(id: u64) -> String {
    format!("{id:016x}")
}
