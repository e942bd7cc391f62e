//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::Output;

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Reference data the tests compare against (`tests/data`).
pub fn data() -> PathBuf {
    repo().join("tests").join("data")
}

/// The nominal geometry shipped with the bags.
pub fn nominal_path() -> PathBuf {
    repo().join("bags").join("nominal.yaml")
}

/// A fresh temporary directory for one test.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armcmm-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

/// The built `armcmm` binary.
pub fn armcmm() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_armcmm"))
}

/// The Python interpreter of the CI venv (`ARMCMM_PYTHON`, which `.ci/test` sets), with
/// the reference peers: numpy, scipy, mcap, mcap-ros2-support, rosbags, zstandard, lz4,
/// rclpy. The test fails (never skips) without it.
pub fn python() -> PathBuf {
    let p = std::env::var_os("ARMCMM_PYTHON").map(PathBuf::from).expect(
        "ARMCMM_PYTHON is not set: run the tests with .ci/test (it sets the venv's python)",
    );
    assert!(p.exists(), "ARMCMM_PYTHON {} does not exist", p.display());
    p
}

/// Runs the repository's Python script `script` (a path under `tests/`) with `args`;
/// fails the test with the script's stderr if it fails. Returns its output.
pub fn run_python<A: AsRef<OsStr>>(script: &str, args: impl IntoIterator<Item = A>) -> Output {
    let out = std::process::Command::new(python())
        .arg(repo().join("tests").join(script))
        .args(args)
        .output()
        .expect("run the Python reference (ARMCMM_PYTHON)");
    assert!(
        out.status.success(),
        "tests/{script} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// [`run_python`], its stdout read as JSON.
pub fn python_json<A: AsRef<OsStr>>(
    script: &str,
    args: impl IntoIterator<Item = A>,
) -> serde_json::Value {
    serde_json::from_slice(&run_python(script, args).stdout).expect("the script's JSON")
}
