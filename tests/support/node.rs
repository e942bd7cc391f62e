//! Running the node binary beside the Python Cyclone DDS peer (`tests/peer/ros_peer.py`).
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub use super::common;

pub use super::common::python;

/// Runs `armcmm demo` with the arguments `args` adds, on `domain`, to its end, logging to
/// `dir/demo.log`. Fails the test if the demo fails or runs longer than `limit` (it is
/// killed then). Returns the log.
pub fn run_demo(
    dir: &Path,
    domain: u16,
    limit: Duration,
    args: impl FnOnce(&mut Command) -> &mut Command,
) -> String {
    let log = dir.join("demo.log");
    let mut cmd = common::armcmm();
    cmd.arg("demo");
    let mut demo = args(&mut cmd)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).expect("create demo log"))
        .spawn()
        .expect("spawn armcmm demo");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = demo.try_wait().expect("wait for the demo") {
            break s;
        }
        if t0.elapsed() > limit {
            let _ = demo.kill();
            panic!("demo did not finish in {} s", limit.as_secs());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = std::fs::read_to_string(&log).expect("demo log");
    assert!(status.success(), "{text}");
    text
}

/// A running `armcmm node`.
pub struct NodeProc {
    pub child: Child,
    pub log: PathBuf,
}

/// Starts `armcmm node --ros-args ARGS` on `domain`, logging to `dir/node.log`.
pub fn start_node(dir: &Path, domain: u16, ros_args: &[&str]) -> NodeProc {
    let log = dir.join("node.log");
    let f = std::fs::File::create(&log).expect("create node log");
    let mut cmd = common::armcmm();
    cmd.arg("node")
        .arg("--ros-args")
        .args(ros_args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(f);
    NodeProc {
        child: cmd.spawn().expect("spawn armcmm node"),
        log,
    }
}

/// As [`start_node`], with extra environment variables (fault-injection hooks).
pub fn start_node_env(
    dir: &Path,
    domain: u16,
    ros_args: &[&str],
    env: &[(&str, &str)],
) -> NodeProc {
    let log = dir.join("node.log");
    let f = std::fs::File::create(&log).expect("create node log");
    let mut cmd = common::armcmm();
    cmd.arg("node")
        .arg("--ros-args")
        .args(ros_args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("RUST_LOG")
        .envs(env.iter().copied())
        .stdout(Stdio::null())
        .stderr(f);
    NodeProc {
        child: cmd.spawn().expect("spawn armcmm node"),
        log,
    }
}

impl NodeProc {
    /// Sends SIGINT and returns how long the node took to exit, and its success.
    pub fn interrupt(mut self) -> (Duration, bool, String) {
        let pid = self.child.id().to_string();
        let t0 = Instant::now();
        let _ = Command::new("kill").args(["-INT", &pid]).status();
        let deadline = t0 + Duration::from_secs(10);
        let status = loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                break Some(s);
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                break None;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let elapsed = t0.elapsed();
        let mut log = String::new();
        if let Ok(mut f) = std::fs::File::open(&self.log) {
            let _ = f.read_to_string(&mut log);
        }
        (elapsed, status.map(|s| s.success()).unwrap_or(false), log)
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for NodeProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs the peer with `scenario` (JSON) and returns its result JSON. Panics with the
/// peer's stderr on failure.
pub fn run_peer(dir: &Path, scenario: &serde_json::Value) -> serde_json::Value {
    let sc = dir.join("scenario.json");
    let res = dir.join("result.json");
    std::fs::write(&sc, serde_json::to_vec_pretty(scenario).unwrap()).unwrap();
    let out = Command::new(python())
        .arg(common::repo().join("tests/peer/ros_peer.py"))
        .arg(&sc)
        .arg(&res)
        .output()
        .expect("run the Python peer");
    assert!(
        out.status.success(),
        "peer failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_slice(&std::fs::read(&res).unwrap()).unwrap()
}

/// A JSON line for a JointState.
pub fn js_line(sec: i32, nanosec: u32, names: &[&str], pos: &[f64]) -> String {
    serde_json::json!({"t": "js", "sec": sec, "nanosec": nanosec, "name": names,
        "position": pos.iter().map(|v| if v.is_nan() { serde_json::json!("nan") } else { serde_json::json!(v) }).collect::<Vec<_>>()})
    .to_string()
}

/// A JSON line for a reference PointStamped.
pub fn ref_line(sec: i32, nanosec: u32, frame: &str, p: [f64; 3]) -> String {
    serde_json::json!({"t": "ref", "sec": sec, "nanosec": nanosec, "frame": frame,
        "x": p[0], "y": p[1], "z": p[2]})
    .to_string()
}

/// Parses a float the peer wrote with Python's `repr` (shortest round trip).
pub fn f(v: &serde_json::Value) -> f64 {
    v.as_str()
        .expect("float as repr string")
        .parse()
        .expect("float")
}
