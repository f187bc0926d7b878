//! What the tests of `pendubot` share: running it, and a fresh directory a test.

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs the `pendubot` of this build with `args`.
pub fn pendubot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pendubot"))
        .args(args)
        .output()
        .expect("pendubot runs")
}

/// An empty path in the temporary directory for the test `suite`/`name` of this
/// process (removed if an earlier run left it; not created).
pub fn temp_dir(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pendubot-{suite}-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}
