//! Per-test scratch directories that are removed when the test passes.

use std::path::{Path, PathBuf};

/// A fresh, empty directory `lasa-bench-<suite>-<pid>-<name>` under the system's temporary
/// directory. Dropped at the end of a passing test, it is removed; a failing test leaves it
/// behind for inspection.
pub struct Scratch(PathBuf);

impl Scratch {
    /// Creates the directory, emptied of an earlier run's files.
    pub fn new(suite: &str, name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("lasa-bench-{suite}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
