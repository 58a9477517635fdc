//! The identity of the model this crate builds: a hash of the source that
//! decides the numbers (the kernel crate, the worker's model files, the
//! problem definition in protocol/, and the locked dependency versions),
//! written to `$OUT_DIR/model_build.rs`. A worker and a coordinator built
//! from other model code would compute other numbers; the pool's handshake
//! compares this identity and refuses a mismatch. Lines that are only a
//! comment do not count: editing a comment or a doc line leaves the id.

use std::path::{Path, PathBuf};

/// FNV-1a, 64 bits: enough to tell two sources apart, no dependency.
fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &byte in bytes {
        *hash ^= u64::from(byte);
        *hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
}

/// Every `.rs` file under `dir`, sorted, except the folders `skip` names.
fn sources(dir: &Path, skip: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            if !skip.contains(&name.as_str()) {
                sources(&path, skip, out);
            }
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
}

/// The text without its comment-only lines (`//`, `///`, `//!`): what
/// the compiler sees, but for comments at the end of a line of code.
fn code_of(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len());
    for line in bytes.split(|&b| b == b'\n') {
        let trimmed = line
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .map_or(&[][..], |i| &line[i..]);
        if !trimmed.starts_with(b"//") {
            out.extend_from_slice(line);
            out.push(b'\n');
        }
    }
    out
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    // The worker's model: everything but the process around it.
    sources(&manifest.join("src"), &["serve", "bin"], &mut files);
    // The kernel it runs.
    sources(&manifest.join("kernel/src"), &[], &mut files);
    // The problem definition it reads.
    for name in ["problem.rs", "planar.rs", "dh.rs", "robust.rs", "design.rs", "paper.rs"] {
        files.push(manifest.join("../protocol/src").join(name));
    }
    files.push(manifest.join("../Cargo.lock"));
    files.sort();
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for file in &files {
        // A file that is not there (the crate built outside its workspace)
        // counts as empty, under its name.
        let relative = file.strip_prefix(&manifest).unwrap_or(file);
        fnv1a(&mut hash, relative.to_string_lossy().as_bytes());
        fnv1a(&mut hash, &code_of(&std::fs::read(file).unwrap_or_default()));
        println!("cargo:rerun-if-changed={}", file.display());
    }
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=kernel/src");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("model_build.rs");
    let code =
        format!("/// A hash of the model's source (see build.rs).\npub const MODEL_BUILD_ID: u64 = {hash:#018x};\n");
    std::fs::write(out, code).expect("OUT_DIR is writable");
}
