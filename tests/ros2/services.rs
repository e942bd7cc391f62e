//! `~/capture_point`, `~/clear_points` and `~/calibrate` called from rclpy, the last with the
//! colcon-generated `armcmm_interfaces/srv/Calibrate`: `armcmm demo` feeds the node, rclpy
//! calibrates, and the applied file recovers the demo arm. `robot_description` reaches
//! rclpy as a late joiner, and again after the calibration is applied, each time the URDF
//! `armcmm urdf` writes for the calibration in use.

use crate::harness::run_rclpy;
use crate::support::common;
use crate::support::node::{f, js_line, ref_line, start_node};
use armcmm::sim::POSE_RANGES;
use armcmm::{model, CalibrationFile, JOINT_NAMES};
use rand::{Rng, SeedableRng};
use serde_json::json;
use std::io::Write;
use std::time::Duration;

/// Runs `armcmm demo` on `domain` to its end, writing its true geometry to `truth`.
fn run_demo(dir: &std::path::Path, domain: u16, poses: usize, truth: &std::path::Path) {
    crate::support::node::run_demo(dir, domain, Duration::from_secs(120), |c| {
        c.arg("--nominal")
            .arg(common::nominal_path())
            .args([
                "--poses",
                &poses.to_string(),
                "--rate",
                "200",
                "--speed",
                "20",
            ])
            .args(["--seed", "8", "--truth"])
            .arg(truth)
    });
}

#[test]
fn demo_then_rclpy_calibrate_recovers_the_demo_arm() {
    let dir = common::temp_dir("ros2-calibrate");
    let cal_path = dir.join("arm.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let nominal = CalibrationFile::read(&cal_path).unwrap();
    let truth_path = dir.join("truth.yaml");
    let domain = 22;
    let node = start_node(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal_path.display()),
            // The demo runs at --speed 20 on the clock: stillness judged to match.
            "-p",
            "pairing.window:=0.0025",
            "-p",
            "pairing.speed_limit:=0.04",
        ],
    );
    let poses = 40;
    std::thread::sleep(Duration::from_millis(500));
    run_demo(&dir, domain, poses, &truth_path);
    let srv = |s: &str| format!("/armcmm/{s}");
    let res = run_rclpy(
        &dir,
        domain,
        &json!({"steps": [
            {"op": "wait_node", "timeout": 30},
            // Late joiner: the node has published its URDF long before.
            {"op": "subscribe", "key": "description", "topic": "/robot_description",
             "type": "string", "reliability": "reliable", "durability": "transient_local",
             "depth": 1},
            {"op": "wait_count", "key": "description", "expect": 1, "timeout": 20},
            {"op": "sleep", "s": 1.2},
            {"op": "diagnostics", "timeout": 5},
            {"op": "subscribe", "key": "progress", "topic": srv("calibration_progress"),
             "type": "string", "reliability": "reliable", "durability": "volatile",
             "depth": 10},
            {"op": "sleep", "s": 0.5},
            {"op": "call", "service": srv("capture_point"), "type": "trigger", "key": "capture"},
            {"op": "call", "service": srv("calibrate"), "type": "calibrate",
             "request": {"method": "", "apply": true}, "key": "calibrate", "timeout": 120},
            {"op": "wait_count", "key": "description", "expect": 2, "timeout": 20},
            {"op": "call", "service": srv("clear_points"), "type": "trigger", "key": "clear"},
            {"op": "sleep", "s": 1.2},
            {"op": "diagnostics", "timeout": 5},
        ]}),
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    // robot_description: the URDF of the file in use, before and after the calibration.
    let urdf_of = |path: &std::path::Path| {
        let out = common::armcmm()
            .args(["urdf", "--params"])
            .arg(path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let descriptions = res["description"].as_array().unwrap();
    assert_eq!(descriptions.len(), 2, "robot_description messages");
    let applied_urdf = urdf_of(&cal_path);
    assert_eq!(descriptions[1], applied_urdf.as_str(), "after ~/calibrate");
    let backup = dir.join("arm.yaml.bak");
    assert_eq!(
        descriptions[0],
        urdf_of(&backup)
            .replace("arm.yaml.bak", "arm.yaml")
            .as_str()
    );
    assert_ne!(descriptions[0], descriptions[1]);
    let paired: usize = res["diagnostics"][0]["armcmm: reference_point"]["values"]["paired"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    // A few of the demo's readings are gross outliers or taken while moving (unpaired); at
    // --speed 20 on a loaded machine a few more arrive late enough to be judged moving.
    assert!(
        paired >= poses - 10,
        "control points from the demo: {paired}"
    );
    let capture = &res["capture"][0];
    assert_eq!(capture["success"], false, "{capture}");
    assert!(
        capture["message"]
            .as_str()
            .unwrap()
            .contains("auto_capture is on"),
        "{capture}"
    );
    let r = &res["calibrate"][0];
    assert_eq!(r["success"], true, "{r}\n{log}");
    assert!(r["message"].as_str().unwrap().contains("applied"), "{r}");
    let rms_after = f(&r["rms_after"]);
    let rms_validation = f(&r["rms_validation"]);
    assert!(rms_after.is_finite() && rms_validation >= rms_after, "{r}");
    // ~/calibration_progress: step lines while it runs, then the reply's own message.
    let progress: Vec<&str> = res["progress"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        progress.len() >= 2
            && progress[..progress.len() - 1]
                .iter()
                .all(|l| l.contains(": step ")),
        "{progress:?}"
    );
    assert_eq!(
        progress.last().copied(),
        Some(format!("done: {}", r["message"].as_str().unwrap()).as_str())
    );
    // /diagnostics after the demo has ended: joint input STALE (no message for more than
    // joint_timeout = 1 s), rate 0 and no lag in the window.
    let joints = &res["diagnostics"][0]["armcmm: joint_states"];
    assert_eq!(joints["level"], 3, "{joints}");
    assert_eq!(joints["values"]["rate_hz"], "0.0", "{joints}");
    assert_eq!(joints["values"]["lag_mean_s"], "n/a", "{joints}");
    assert!(
        joints["values"]["accepted"]
            .as_str()
            .unwrap()
            .parse::<u64>()
            .unwrap()
            > 1000,
        "{joints}"
    );
    let refs = &res["diagnostics"][0]["armcmm: reference_point"];
    assert_eq!(refs["level"], 0, "{refs}");
    let clear = &res["clear"][0];
    assert_eq!(clear["success"], true, "{clear}");
    assert!(
        clear["message"]
            .as_str()
            .unwrap()
            .starts_with(&format!("cleared {paired} control points")),
        "{clear}"
    );
    // The gathered points were persisted (points_file, default <calibration>.points.csv) and
    // ~/clear_points set that recording aside rather than deleting it: it holds every point,
    // and the RMS in use that /diagnostics reported before the calibration is the nominal's
    // over exactly those points.
    let message = clear["message"].as_str().unwrap();
    let aside = std::path::PathBuf::from(
        message
            .split_once("recording kept as ")
            .and_then(|(_, p)| p.strip_suffix(')'))
            .unwrap_or_else(|| panic!("no recording named: {clear}")),
    );
    assert_eq!(aside.parent(), Some(dir.as_path()), "{clear}");
    let name = aside.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("arm.points.cleared") && name.ends_with(".csv"),
        "{clear}"
    );
    assert!(
        !dir.join("arm.points.csv").exists(),
        "the recording was moved aside"
    );
    let kept = armcmm::csv::read_control_points(
        std::io::BufReader::new(std::fs::File::open(&aside).unwrap()),
        "kept",
    )
    .unwrap();
    assert_eq!(kept.len(), paired);
    let cal0 = &res["diagnostics"][0]["armcmm: calibration"]["values"];
    let rms_in_use: f64 = cal0["rms_in_use_m"].as_str().unwrap().parse().unwrap();
    let rms_nominal = armcmm::calib::rms(&nominal.params, &kept);
    assert!(
        (rms_in_use - rms_nominal).abs() <= 1e-6 * rms_nominal,
        "rms_in_use_m {rms_in_use} vs the nominal over the recorded points {rms_nominal}"
    );
    let after = &res["diagnostics"][1]["armcmm: calibration"]["values"];
    assert_eq!(after["control_points"], "0", "{after}");
    assert_eq!(after["last_applied"], "true", "{after}");
    let last_after: f64 = after["last_rms_after_m"].as_str().unwrap().parse().unwrap();
    assert!(
        (last_after - rms_after).abs() <= 1e-9 * rms_after,
        "{after}"
    );

    // The applied file against the demo's true arm over random poses in the demo's ranges.
    // Expected RMS 3D error of a least-squares fit at poses like those it was fitted on:
    // sigma * sqrt(3 p / n) with the tracker's sigma = 15 um per coordinate, p = 24
    // parameters and n = 3 x paired observations: 15 * sqrt(3 * 24 / (3 * 35)) = 12.4 um at
    // 35 points (encoder noise, 2 urad x ~1 m, adds ~2 um). Tolerance 3x: 40 um.
    let truth = CalibrationFile::read(&truth_path).unwrap();
    let applied = CalibrationFile::read(&cal_path).unwrap();
    let expected = 15e-6 * (3.0 * 24.0 / (3.0 * paired as f64)).sqrt();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (mut s_nom, mut s_cal, n) = (0.0f64, 0.0f64, 2000);
    for _ in 0..n {
        let q: [f64; 6] =
            std::array::from_fn(|j| rng.gen_range(POSE_RANGES[j].0..POSE_RANGES[j].1));
        let t = model::position(&truth.params, &q);
        s_nom += (model::position(&nominal.params, &q) - t).norm_squared();
        s_cal += (model::position(&applied.params, &q) - t).norm_squared();
    }
    let (rms_nom, rms_cal) = ((s_nom / n as f64).sqrt(), (s_cal / n as f64).sqrt());
    eprintln!(
        "RMS vs the demo arm over {n} poses: nominal {:.1} um, calibrated {:.1} um (expected {:.1} um)",
        rms_nom * 1e6,
        rms_cal * 1e6,
        expected * 1e6
    );
    assert!(
        rms_cal < 3.0 * expected,
        "RMS error vs the demo arm: calibrated {:.1} um (expected about {:.1} um), nominal {:.1} um",
        rms_cal * 1e6,
        expected * 1e6,
        rms_nom * 1e6
    );
}

#[test]
fn capture_point_on_demand() {
    let dir = common::temp_dir("ros2-capture");
    let cal_path = dir.join("arm.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let cal = CalibrationFile::read(&cal_path).unwrap();
    // The arm still for 1 s at 200 Hz, a reference reading in the middle.
    let q = [0.3, -0.4, 0.5, 1.1, -0.7, 0.2];
    let p = model::position(&cal.params, &q);
    let reference = [p.x + 20e-6, p.y, p.z];
    let msgs = dir.join("still.jsonl");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&msgs).unwrap());
    for i in 0..200u32 {
        writeln!(
            out,
            "{}",
            js_line(1_766_100_000, i * 5_000_000, &JOINT_NAMES, &q)
        )
        .unwrap();
        if i == 100 {
            writeln!(
                out,
                "{}",
                ref_line(1_766_100_000, i * 5_000_000, "base_link", reference)
            )
            .unwrap();
        }
    }
    drop(out);
    let domain = 23;
    let node = start_node(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal_path.display()),
            "-p",
            "auto_capture:=false",
        ],
    );
    let res = run_rclpy(
        &dir,
        domain,
        &json!({"steps": [
            {"op": "wait_node", "timeout": 30},
            {"op": "subscribe", "key": "positions", "topic": "/probe/position"},
            {"op": "stream", "file": msgs, "reliability": "reliable", "rate": 200,
             "wait_key": "positions", "expect": 200, "timeout": 30},
            {"op": "call", "service": "/armcmm/capture_point", "type": "trigger", "key": "capture"},
            {"op": "call", "service": "/armcmm/capture_point", "type": "trigger", "key": "capture"},
        ]}),
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    let c = &res["capture"];
    assert_eq!(c[0]["success"], true, "{c}");
    // The reading is 20 um off the model along x: the residual the node reports.
    assert!(
        c[0]["message"]
            .as_str()
            .unwrap()
            .contains("control point 1 captured (residual 20.0 um"),
        "{c}"
    );
    assert_eq!(c[1]["success"], false, "{c}");
    assert!(
        c[1]["message"]
            .as_str()
            .unwrap()
            .contains("no reference reading"),
        "{c}"
    );
    let points = std::fs::read_to_string(dir.join("arm.points.csv")).unwrap();
    assert_eq!(
        points.lines().filter(|l| !l.starts_with('#')).count(),
        2,
        "{points}"
    );
}
