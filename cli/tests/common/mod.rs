//! What the tests of `pendubot` share: running it, and a fresh directory a test.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `pendubot` of this build with `args`.
pub fn pendubot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pendubot"))
        .args(args)
        .output()
        .expect("pendubot runs")
}

/// A path in the temporary directory, removed with all it holds when it is dropped,
/// so that a test leaves nothing behind.
pub struct TempPath(PathBuf);

impl std::ops::Deref for TempPath {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempPath {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// An empty path in the temporary directory for the test `suite`/`name` of this
/// process (removed if an earlier run left it; not created), removed again when
/// the returned guard is dropped.
pub fn temp_dir(suite: &str, name: &str) -> TempPath {
    let dir = std::env::temp_dir().join(format!("pendubot-{suite}-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    TempPath(dir)
}
