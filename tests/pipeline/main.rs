//! Integration tests of the top crate's pipelines: they run the `odemorph` binary.
//!
//! One short training run (5 Adam steps on Sshape, one attempt) is shared by every test that
//! needs a model. Choosing among attempts is tested in `train.rs` on a tiny field, in-process.

mod check;
mod compare;
mod configs;
mod demos;
mod errors;
mod goal;
mod invertibility;
mod kin;
mod reach;
mod tables;
mod train;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The binary under test.
pub fn odemorph() -> Command {
    Command::new(env!("CARGO_BIN_EXE_odemorph"))
}

/// A fresh, empty scratch directory for `name`.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("odemorph-pipeline-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the binary and returns its output.
pub fn run(args: &[&str]) -> Output {
    odemorph().args(args).output().expect("the binary runs")
}

/// Runs the binary with `args` and `--out dir`, and sends it SIGINT (Ctrl-C) `after` its
/// `config.toml` appears (written once the Ctrl-C handler is installed, before any training).
pub fn interrupted_run(args: &[&str], dir: &Path, after: std::time::Duration) -> Output {
    let child = odemorph()
        .args(args)
        .arg("--out")
        .arg(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !dir.join("config.toml").exists() {
        assert!(t0.elapsed().as_secs() < 30, "{args:?} never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(after);
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    child.wait_with_output().unwrap()
}

/// The arguments of the shared short training run.
pub const TRAIN_ARGS: [&str; 8] = [
    "train",
    "--shape",
    "Sshape",
    "--iters",
    "5",
    "--attempts",
    "1",
    "--seed",
];

/// Trains once (5 steps on Sshape, one attempt, seed 3) and returns the output directory.
pub fn trained() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = scratch("shared");
        let out = odemorph()
            .args(TRAIN_ARGS)
            .args(["3", "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "train failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    })
}
