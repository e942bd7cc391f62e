//! `launch-notes/armcmm.launch.py`: its default calibration file is the one the README's
//! tour makes, and with `demo:=true` it starts the simulated arm too; the commands it gives
//! (read through stand-ins for ROS 2's `launch` classes, `tests/ros2/launch_check.py`) run:
//! the demo feeds the node, whose gathered points land beside that calibration file.

use crate::support::common;
use crate::support::node::{python, NodeProc};
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn launch(dir: &Path, args: &[String]) -> Value {
    let res = dir.join("launch.json");
    let out = Command::new(python())
        .arg(common::repo().join("tests/ros2/launch_check.py"))
        .arg(common::repo().join("launch-notes/armcmm.launch.py"))
        .arg(&res)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&std::fs::read(&res).unwrap()).unwrap()
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn launch_file_names_the_tour_calibration_and_starts_the_demo() {
    // The documented steps: the README's tour copies the nominal geometry into its working
    // directory before starting the node; the launch file's default is that copy.
    let readme = std::fs::read_to_string(common::repo().join("README.md")).unwrap();
    for step in [
        "cp bags/nominal.yaml /tmp/armcmm-tour/nominal.yaml",
        "cp bags/nominal.yaml /tmp/armcmm-tour/arm.yaml",
    ] {
        assert!(readme.contains(step), "README lacks the step `{step}`");
    }
    let dir = common::temp_dir("ros2-launch");
    let defaults = launch(&dir, &[])["defaults"].clone();
    assert_eq!(defaults["calibration_file"], "/tmp/armcmm-tour/arm.yaml");
    assert_eq!(defaults["demo"], "false");

    // The same steps in a directory of the test's own.
    let tour = dir.join("tour");
    std::fs::create_dir_all(&tour).unwrap();
    let cal = tour.join("arm.yaml");
    let missing = launch(&dir, &[format!("calibration_file:={}", cal.display())]);
    let err = missing["error"].as_str().unwrap();
    assert!(
        err.contains("does not exist") && err.contains("cp bags/nominal.yaml"),
        "{err}"
    );
    std::fs::copy(common::nominal_path(), tour.join("nominal.yaml")).unwrap();
    std::fs::copy(common::nominal_path(), &cal).unwrap();
    let bin = common::repo().join("target/release/armcmm");
    let got = launch(
        &dir,
        &[
            format!("calibration_file:={}", cal.display()),
            "demo:=true".into(),
            format!("armcmm:={}", bin.display()),
        ],
    );
    let procs = got["processes"].as_array().unwrap();
    assert_eq!(procs.len(), 2, "{got}");
    let node_cmd = strings(&procs[0]["cmd"]);
    let demo_cmd = strings(&procs[1]["cmd"]);
    assert!(
        node_cmd.contains(&format!("calibration_file:={}", cal.display())),
        "{node_cmd:?}"
    );
    assert_eq!(demo_cmd[1], "demo", "{demo_cmd:?}");
    assert!(demo_cmd.contains(&tour.join("nominal.yaml").display().to_string()));
    assert_eq!(procs[1]["cwd"], tour.display().to_string().as_str());

    // Run them as launch would (a short demo): the node gathers the demo's points beside
    // its calibration file.
    let domain = "29";
    let log = std::fs::File::create(dir.join("node.log")).unwrap();
    let child = Command::new(&node_cmd[0])
        .args(&node_cmd[1..])
        // The short demo below runs at --speed 20 on the clock: stillness judged to match
        // (window / 20, speed limit x 20), as `armcmm demo --help` says.
        .args([
            "-p",
            "pairing.window:=0.0025",
            "-p",
            "pairing.speed_limit:=0.04",
        ])
        .current_dir(&tour)
        .env("ROS_DOMAIN_ID", domain)
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap();
    let node = NodeProc {
        child,
        log: dir.join("node.log"),
    };
    std::thread::sleep(Duration::from_millis(500));
    let demo = Command::new(&demo_cmd[0])
        .args(&demo_cmd[1..])
        .args(["--poses", "6", "--rate", "200", "--speed", "20"])
        .current_dir(&tour)
        .env("ROS_DOMAIN_ID", domain)
        .output()
        .unwrap();
    let points = tour.join("arm.points.csv");
    let t0 = Instant::now();
    while !points.exists() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let (_, ok, node_log) = node.interrupt();
    assert!(
        demo.status.success(),
        "{}",
        String::from_utf8_lossy(&demo.stderr)
    );
    assert!(ok, "{node_log}");
    assert!(tour.join("truth.yaml").exists(), "the demo's truth");
    let text = std::fs::read_to_string(&points)
        .unwrap_or_else(|e| panic!("{}: {e}\n{node_log}", points.display()));
    assert!(
        text.lines().filter(|l| !l.starts_with('#')).count() >= 2,
        "{text}"
    );
}
