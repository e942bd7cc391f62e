//! The bag subcommands through the binary: the README's main job (calibrate the shipped
//! calibration bag, evaluate on the measurement bag), bag-info, simulate, replay.

use crate::support::common;

use armcmm::CalibrationFile;
use std::process::Command;

fn run_ok(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().expect("run armcmm");
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn bags() -> std::path::PathBuf {
    common::repo().join("bags")
}

fn evaluate(params: &std::path::Path) -> serde_json::Value {
    let out = run_ok(
        common::armcmm()
            .args(["evaluate", "--json", "--params"])
            .arg(params)
            .arg("--bag")
            .arg(bags().join("measurement.mcap"))
            .arg("--truth")
            .arg(bags().join("measurement.truth.yaml")),
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn calibrate_the_calibration_bag_then_evaluate_on_the_measurement_bag() {
    let dir = common::temp_dir("cli-main-job");
    let cal = dir.join("cal.yaml");
    let out = run_ok(
        common::armcmm()
            .args(["calibrate", "--bag"])
            .arg(bags().join("calibration.mcap"))
            .arg("--nominal")
            .arg(common::nominal_path())
            .arg("--output")
            .arg(&cal),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("52 reference points, 50 paired, 2 rejected (arm_moving)"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("2 outlier(s)"), "{stdout}");
    let before = evaluate(&common::nominal_path());
    let after = evaluate(&cal);
    let floor = 15e-6 * 3f64.sqrt();
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    assert_eq!(after["points"], 25);
    assert!(f(&before, "rms_truth") > 3e-3, "{before}");
    assert!(f(&after, "rms_truth") < 0.5 * floor, "{after}");
    assert!(
        f(&after, "rms_reference_without_gross") < 1.3 * floor,
        "{after}"
    );
    assert_eq!(
        after["gross"], 1,
        "the measurement session has one gross reading"
    );
    // The calibrated file records its source.
    let c = CalibrationFile::read(&cal).unwrap();
    assert_ne!(
        c.params,
        CalibrationFile::read(common::nominal_path())
            .unwrap()
            .params
    );
}

#[test]
fn bag_info_lists_topics_types_counts_and_span() {
    let out = run_ok(
        common::armcmm()
            .arg("bag-info")
            .arg(bags().join("calibration.mcap")),
    );
    let s = String::from_utf8_lossy(&out.stdout);
    let truth = CalibrationFile::read(bags().join("calibration.truth.yaml")).unwrap();
    let joints = truth.metadata["session"]["joint_messages"]
        .as_u64()
        .unwrap();
    let total = truth.metadata["session"]["messages"].as_u64().unwrap();
    assert!(s.contains("profile:   ros2"), "{s}");
    assert!(s.contains(&format!("messages:  {total}")), "{s}");
    let line = s.lines().find(|l| l.contains("/joint_states")).unwrap();
    assert!(
        line.contains("sensor_msgs/msg/JointState")
            && line.contains(&format!(" {joints} msgs"))
            && line.contains("500.0 Hz")
            && line.contains("[cdr / ros2msg]"),
        "{line}"
    );
    let line = s.lines().find(|l| l.contains("/reference_point")).unwrap();
    assert!(
        line.contains("geometry_msgs/msg/PointStamped") && line.contains(" 52 msgs"),
        "{line}"
    );
    assert!(
        s.contains("time span: 2026-01-01T00:00:00.000300000Z ..") && s.contains("damage:    none"),
        "{s}"
    );
}

#[test]
fn simulate_writes_the_truth_beside_the_bag_and_replay_summarises() {
    let dir = common::temp_dir("cli-sim");
    let bag = dir.join("s.mcap");
    let out = run_ok(
        common::armcmm()
            .args([
                "simulate",
                "--poses",
                "5",
                "--seed",
                "3",
                "--geometry-seed",
                "8",
                "--nominal",
            ])
            .arg(common::nominal_path())
            .arg("--output")
            .arg(&bag),
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("s.truth.yaml"));
    let truth = CalibrationFile::read(dir.join("s.truth.yaml")).unwrap();
    let nominal = CalibrationFile::read(common::nominal_path()).unwrap();
    let d = truth
        .params
        .0
        .iter()
        .zip(nominal.params.0.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d > 1e-4 && d < 0.01, "manufacturing errors {d}");
    assert_eq!(
        truth.metadata["simulation"]["geometry_seed"].as_u64(),
        Some(8)
    );
    assert_eq!(truth.metadata["session"]["bag"].as_str(), Some("s.mcap"));
    // --truth elsewhere, same geometry seed -> same truth.
    let other = dir.join("elsewhere.yaml");
    run_ok(
        common::armcmm()
            .args([
                "simulate",
                "--poses",
                "2",
                "--seed",
                "4",
                "--geometry-seed",
                "8",
                "--nominal",
            ])
            .arg(common::nominal_path())
            .arg("--output")
            .arg(dir.join("t.mcap"))
            .arg("--truth")
            .arg(&other),
    );
    assert_eq!(CalibrationFile::read(&other).unwrap().params, truth.params);

    let out = run_ok(
        common::armcmm()
            .arg("replay")
            .arg(&bag)
            .arg("--params")
            .arg(common::nominal_path()),
    );
    let s = String::from_utf8_lossy(&out.stdout);
    let n = truth.metadata["session"]["joint_messages"]
        .as_u64()
        .unwrap();
    assert!(
        s.contains(&format!("joint states: {n} replayed, 0 refused")),
        "{s}"
    );
    assert!(!s.contains("output:"));
}

/// Every message (topic, times, payload) of a bag.
fn messages(path: &std::path::Path) -> Vec<(String, u64, u64, Vec<u8>)> {
    let mut v = Vec::new();
    armcmm::bag::BagReader::open(path)
        .unwrap()
        .scan(|m| {
            v.push((
                m.channel.topic.clone(),
                m.log_time_ns,
                m.publish_time_ns,
                m.data.to_vec(),
            ));
            Ok(())
        })
        .unwrap();
    v
}

#[test]
fn the_commands_in_bags_readme_remake_the_shipped_bags() {
    let readme = std::fs::read_to_string(bags().join("README.md")).unwrap();
    let dir = common::temp_dir("cli-remake");
    let mut made = 0;
    // Each command: `target/release/armcmm simulate ... --output bags/X.mcap`, possibly
    // continued over lines with `\`.
    let text = readme.replace("\\\n", " ");
    for line in text.lines().filter(|l| {
        l.trim_start()
            .starts_with("target/release/armcmm simulate ")
    }) {
        let args: Vec<&str> = line.split_whitespace().skip(1).collect();
        let out_pos = args.iter().position(|a| *a == "--output").unwrap() + 1;
        let name = std::path::Path::new(args[out_pos])
            .file_name()
            .unwrap()
            .to_owned();
        let mut cmd = common::armcmm();
        cmd.current_dir(common::repo());
        for (i, a) in args.iter().enumerate() {
            if i == out_pos {
                cmd.arg(dir.join(&name));
            } else {
                cmd.arg(a);
            }
        }
        run_ok(&mut cmd);
        let shipped = bags().join(&name);
        assert_eq!(messages(&dir.join(&name)), messages(&shipped), "{name:?}");
        let t =
            |p: std::path::PathBuf| CalibrationFile::read(p.with_extension("truth.yaml")).unwrap();
        let (a, b) = (t(dir.join(&name)), t(shipped));
        assert_eq!(a.params, b.params);
        assert_eq!(a.metadata["session"], b.metadata["session"]);
        made += 1;
    }
    assert_eq!(made, 2, "bags/README.md should give both commands");
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll), written out (fixed-axis roll, pitch, yaw).
fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> nalgebra::Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let rx = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = nalgebra::Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = nalgebra::Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

#[test]
fn simulate_places_the_tracker_and_calibrate_register_recovers_its_pose() {
    let dir = common::temp_dir("cli-sim-tracker");
    let bag = dir.join("t.mcap");
    // 2 m away, turned 30° about the vertical, tilted a little; a negative first value.
    let pose = [-2.0, 0.4, -0.3, 0.05, -0.03, 30f64.to_radians()];
    let pose_arg = pose.map(|v| format!("{v:?}")).join(",");
    run_ok(
        common::armcmm()
            .args([
                "simulate",
                "--poses",
                "60",
                "--seed",
                "5",
                "--geometry-seed",
                "9",
            ])
            .args([
                "--outlier-probability",
                "0",
                "--tracker-pose",
                &pose_arg,
                "--nominal",
            ])
            .arg(common::nominal_path())
            .arg("--output")
            .arg(&bag),
    );
    // The truth records the pose as its registration, p_base = R·p_tracker + t.
    let truth = CalibrationFile::read(dir.join("t.truth.yaml")).unwrap();
    let reg = truth
        .registration()
        .unwrap()
        .expect("registration: in the truth");
    assert_eq!(reg.frame_id, "tracker");
    assert!((reg.translation - nalgebra::Vector3::new(pose[0], pose[1], pose[2])).norm() < 1e-12);
    let r = reg.rotation.to_rotation_matrix().into_inner();
    assert!(
        (r - rpy_matrix(pose[3], pose[4], pose[5])).norm() < 1e-12,
        "{r}"
    );
    let recorded: Vec<f64> = truth.metadata["simulation"]["tracker_pose_xyz_rpy"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (a, b) in recorded.iter().zip(pose) {
        assert!((a - b).abs() < 1e-12, "{recorded:?}");
    }
    assert_eq!(
        truth.metadata["simulation"]["frame"].as_str(),
        Some("tracker")
    );

    // The readings are the tracker's: mapped back with the truth's registration they are
    // the true arm's positions at the paired joints (tracker noise 15 µm).
    let out = run_ok(
        common::armcmm()
            .args(["points", "--frame", "tracker", "--bag"])
            .arg(&bag),
    );
    let pts = armcmm::csv::read_control_points(&out.stdout[..], "points").unwrap();
    assert!(pts.len() >= 50, "{} points", pts.len());
    let near = pts
        .iter()
        .filter(|c| {
            (reg.to_base(&c.reference) - armcmm::model::position(&truth.params, &c.joints)).norm()
                < 2e-4
        })
        .count();
    assert_eq!(near, pts.len(), "{near} of {} near the truth", pts.len());
    let far_in_base = pts
        .iter()
        .filter(|c| (c.reference - armcmm::model::position(&truth.params, &c.joints)).norm() < 0.1)
        .count();
    assert_eq!(far_in_base, 0, "the readings are not in the base frame");

    // `calibrate --register` from the bag finds the pose (the base height and heading are
    // held at nominal against the tracker's, so to within the arm's errors) and the arm.
    let cal = dir.join("cal.yaml");
    run_ok(
        common::armcmm()
            .args(["calibrate", "--register", "--nominal"])
            .arg(common::nominal_path())
            .arg("--bag")
            .arg(&bag)
            .arg("--output")
            .arg(&cal),
    );
    let cal = CalibrationFile::read(&cal).unwrap();
    let got = cal.registration().unwrap().unwrap();
    assert_eq!(got.frame_id, "tracker");
    assert!((got.translation - reg.translation).norm() < 0.05, "{got:?}");
    assert!(
        got.rotation.angle_to(&reg.rotation) < 1f64.to_radians(),
        "{got:?}"
    );
    // Held-out positions against the truth after the best rigid alignment.
    let nominal = CalibrationFile::read(common::nominal_path()).unwrap();
    let poses: Vec<armcmm::Joints> = (0..200)
        .map(|i| std::array::from_fn(|j| ((i * 6 + j) as f64 * 0.737).sin() * 1.3))
        .collect();
    let frame_free =
        |p: &armcmm::Params| crate::support::calib::frame_free(p, &truth.params, &poses);
    let (ff, ff_nom) = (frame_free(&cal.params), frame_free(&nominal.params));
    assert!(
        ff < 30e-6 && ff < 0.05 * ff_nom,
        "frame-free {ff} m, nominal {ff_nom} m"
    );

    // Bad poses: one clear line each.
    for (args, says) in [
        (vec!["--tracker-pose", "1,2,3"], "six numbers"),
        (vec!["--tracker-pose", "1,2,3,0,0,x"], "six numbers"),
        (
            vec!["--tracker-pose", "1,2,3,0,0,inf"],
            "yaw must be a finite number",
        ),
        (
            vec![
                "--tracker-pose",
                "1,2,3,0,0,0",
                "--tracker-frame",
                "base_link",
            ],
            "its own frame",
        ),
        (vec!["--tracker-frame", "laser"], "--tracker-pose"),
    ] {
        let o = common::armcmm()
            .args(["simulate", "--poses", "2", "--nominal"])
            .arg(common::nominal_path())
            .arg("--output")
            .arg(dir.join("bad.mcap"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}
