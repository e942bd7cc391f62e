//! `armcmm demo` feeds `armcmm node` over DDS: the newcomer's path without hardware. The
//! node gathers the demo's still readings; `~/calibrate` (called by the Python Cyclone DDS
//! peer) recovers the demo arm's true geometry, which the demo wrote with `--truth`.

use crate::support::node as node_support;

use armcmm::{model, CalibrationFile};
use node_support::*;
use rand::{Rng, SeedableRng};
use std::time::Duration;

#[test]
fn demo_feeds_the_node_and_calibration_recovers_the_demo_arm() {
    let dir = common::temp_dir("node-demo");
    let cal_path = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let nominal = CalibrationFile::read(&cal_path).unwrap();
    let truth_path = dir.join("truth.yaml");
    let domain = 65;
    let node = start_node(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal_path.display()),
            "-p",
            "service_mapping:=cyclone",
            // The demo stamps at publication time: no stamp is ahead of the clock.
            "-p",
            "max_stamp_lead:=0.25",
            // At --speed 20 the arm moves twenty times faster on its stamps' clock: the
            // stillness test scaled to match (window / 20, speed limit x 20).
            "-p",
            "pairing.window:=0.0025",
            "-p",
            "pairing.speed_limit:=0.04",
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    // Two runs, one after the other: the second's stamps follow the first's on the clock.
    for seed in ["8", "9"] {
        let log = run_demo(&dir, domain, Duration::from_secs(60), |c| {
            c.arg("--nominal")
                .arg(common::nominal_path())
                .args([
                    "--poses", "25", "--rate", "200", "--speed", "20", "--seed", seed, "--truth",
                ])
                .arg(&truth_path)
        });
        assert!(log.contains("reference reading 1 ("), "{log}");
        assert!(
            !log.contains("Some("),
            "no Rust debug text in the log: {log}"
        );
    }
    let scenario = serde_json::json!({
        "domain": domain, "ns": "/", "node": "armcmm",
        "steps": [
            {"op": "wait_node", "timeout": 20},
            {"op": "sleep", "s": 1.2},
            {"op": "diagnostics", "timeout": 5},
            {"op": "call", "service": "calibrate", "type": "calibrate", "method": "", "apply": true, "timeout": 60},
        ]
    });
    let res = run_peer(&dir, &scenario);
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    let refs = &res["diagnostics"][0]["armcmm: reference_point"]["values"];
    let paired: usize = refs["paired"].as_str().unwrap().parse().unwrap();
    assert!(
        paired >= 48,
        "both runs' still readings became control points: {refs}"
    );
    let joints = &res["diagnostics"][0]["armcmm: joint_states"]["values"];
    for (what, v) in [("joint_states", joints), ("reference_point", refs)] {
        for key in ["rejected_backward_stamp", "rejected_future_stamp"] {
            assert!(
                v[key].is_null() || v[key] == "0",
                "{what}: {key} = {}: {v}",
                v[key]
            );
        }
    }
    let r = &res["calls"][0];
    assert_eq!(r["success"], true, "{r}\n{log}");
    let truth = CalibrationFile::read(&truth_path).unwrap();
    let applied = CalibrationFile::read(&cal_path).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let (mut e_nom, mut e_cal) = (0.0f64, 0.0f64);
    for _ in 0..300 {
        let q: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-2.5..2.5));
        let t = model::position(&truth.params, &q);
        e_nom = e_nom.max((model::position(&nominal.params, &q) - t).norm());
        e_cal = e_cal.max((model::position(&applied.params, &q) - t).norm());
    }
    assert!(
        e_cal < 0.05 * e_nom,
        "max error vs the demo arm: nominal {e_nom:e} m, calibrated {e_cal:e} m"
    );
}

/// `armcmm demo --tracker-pose`: the tracker stands 2 m away, turned 30°, and publishes in
/// its own frame; a node taking that frame as its reference records the readings, which the
/// truth's `registration:` maps onto the demo arm's positions.
#[test]
fn demo_places_the_tracker_where_asked_and_its_readings_are_in_the_tracker_frame() {
    let dir = common::temp_dir("node-demo-tracker");
    let cal_path = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let points = dir.join("points.csv");
    let truth_path = dir.join("truth.yaml");
    let domain = 146;
    let node = start_node(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal_path.display()),
            "-p",
            &format!("points_file:={}", points.display()),
            "-p",
            "reference_frame:=laser",
            "-p",
            "max_stamp_lead:=0.25",
            "-p",
            "pairing.window:=0.0025",
            "-p",
            "pairing.speed_limit:=0.04",
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    run_demo(&dir, domain, Duration::from_secs(60), |c| {
        c.arg("--nominal")
            .arg(common::nominal_path())
            .args([
                "--poses", "20", "--rate", "200", "--speed", "20", "--seed", "4",
            ])
            .args([
                "--tracker-pose=-2,0.4,-0.3,0.05,-0.03,0.5236",
                "--tracker-frame",
                "laser",
            ])
            .arg("--truth")
            .arg(&truth_path)
    });
    std::thread::sleep(Duration::from_millis(300));
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    let truth = CalibrationFile::read(&truth_path).unwrap();
    let reg = truth
        .registration()
        .unwrap()
        .expect("registration: in the truth");
    assert_eq!(reg.frame_id, "laser");
    assert!((reg.translation - nalgebra::Vector3::new(-2.0, 0.4, -0.3)).norm() < 1e-12);
    let f = std::fs::File::open(&points).unwrap_or_else(|e| panic!("{e}\n{log}"));
    let pts = armcmm::csv::read_control_points(std::io::BufReader::new(f), "points").unwrap();
    assert!(pts.len() >= 15, "{} points\n{log}", pts.len());
    // Gross outliers (3 % of the readings) aside, each maps onto the demo arm.
    let near = pts
        .iter()
        .filter(|c| {
            (reg.to_base(&c.reference) - model::position(&truth.params, &c.joints)).norm() < 2e-4
        })
        .count();
    assert!(
        near + 3 >= pts.len(),
        "{near} of {} near the truth",
        pts.len()
    );
    let as_base = pts
        .iter()
        .filter(|c| (c.reference - model::position(&truth.params, &c.joints)).norm() < 0.1)
        .count();
    assert_eq!(as_base, 0, "readings in the base frame");
}
