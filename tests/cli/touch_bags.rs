//! Calibration without a tracker from the shipped cone-seat and ball-bar bags
//! (`calibrate --touches`): judged frame-free against the truth and by the acceptance
//! figures of the independent verification bag; the bags are remade by the commands in
//! bags/README.md; a bag without touches is refused clearly.

use crate::support::common;
use armcmm::CalibrationFile;
use rand::{Rng, SeedableRng};
use std::path::PathBuf;

fn bag(name: &str) -> PathBuf {
    common::repo().join("bags").join(name)
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn the_shipped_seat_and_bar_bags_calibrate_the_arm_without_a_tracker() {
    let dir = common::temp_dir("touch-bags");
    let out = dir.join("cal.yaml");
    let o = common::armcmm()
        .args(["calibrate", "--nominal"])
        .arg(bag("nominal.yaml"))
        .arg("--touches")
        .arg(bag("seats.mcap"))
        .arg("--touches")
        .arg(bag("bars.mcap"))
        .arg("--output")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let kinds = j["kinds"].as_array().unwrap();
    assert_eq!(kinds.len(), 2, "{j}");
    assert_eq!(j["points_total"], 80 + 12);
    let cal = CalibrationFile::read(&out).unwrap();
    let truth = CalibrationFile::read(bag("seats.truth.yaml")).unwrap();
    assert_eq!(
        truth.params,
        CalibrationFile::read(bag("bars.truth.yaml"))
            .unwrap()
            .params,
        "one arm"
    );
    // Frame-free: positions at unseen poses against the truth after the best rigid fit.
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let poses: Vec<[f64; 6]> = (0..500)
        .map(|_| {
            [
                rng.gen_range(-2.9..2.9),
                rng.gen_range(-1.4..1.4),
                rng.gen_range(-2.9..2.9),
                rng.gen_range(0.5..2.8),
                rng.gen_range(-2.9..2.9),
                rng.gen_range(-2.0..2.0),
            ]
        })
        .collect();
    let rms = crate::support::calib::frame_free(&cal.params, &truth.params, &poses);
    eprintln!("seats + bars from bags: frame-free {rms:.3e} m");
    assert!(rms < 5e-6, "frame-free error {rms} m");
    // Both bags are in the file's provenance, with their hashes.
    let inputs = serde_json::to_string(&cal.metadata["calibration"]["inputs"]).unwrap();
    assert!(!inputs.contains("null"), "{inputs}");
    assert!(
        inputs.contains("seats.mcap") && inputs.contains("bars.mcap"),
        "{inputs}"
    );

    // The verification bag (other seats, bars and a sphere) judges it: close to the truth's
    // own figures (SPAT 7.6 µm, E 9.3 µm).
    let o = common::armcmm()
        .args(["verify", "--params"])
        .arg(&out)
        .arg("--bag")
        .arg(bag("verification.mcap"))
        .args([
            "--sphere-diameter",
            "0.025",
            "--probe-diameter",
            "0.006",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let spat = v["spat"]["max"].as_f64().unwrap();
    let e = v["e_uni"]["max_abs"].as_f64().unwrap();
    eprintln!("verified: SPAT {spat:.3e} m, E {e:.3e} m");
    assert!(spat < 12e-6 && e < 16e-6, "SPAT {spat}, E {e}");

    // A bag without touches.
    let o = common::armcmm()
        .args(["calibrate", "--nominal"])
        .arg(bag("nominal.yaml"))
        .arg("--touches")
        .arg(bag("calibration.mcap"))
        .arg("--output")
        .arg(dir.join("never.yaml"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("/verification/touch") && err.trim().lines().count() == 1,
        "{err}"
    );
    assert!(!dir.join("never.yaml").exists());
}

#[test]
fn the_seat_and_bar_bags_are_remade_by_the_commands_in_bags_readme() {
    let readme = std::fs::read_to_string(bag("README.md"))
        .unwrap()
        .replace("\\\n", " ");
    let dir = common::temp_dir("touch-bags-remake");
    for name in ["seats.mcap", "bars.mcap"] {
        let line = readme
            .lines()
            .find(|l| {
                l.trim_start()
                    .starts_with("target/release/armcmm simulate-verification")
                    && l.contains(&format!("bags/{name}"))
            })
            .unwrap_or_else(|| panic!("the command for {name} in bags/README.md"));
        let mut cmd = common::armcmm();
        cmd.current_dir(common::repo());
        for a in line.split_whitespace().skip(1) {
            if a == format!("bags/{name}") {
                cmd.arg(dir.join(name));
            } else {
                cmd.arg(a);
            }
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let read = |p: &std::path::Path| {
            armcmm::bag::BagReader::open(p)
                .unwrap()
                .read_topic::<armcmm::ros::msgs::JointState>(armcmm::verify::bag::TOUCH_TOPIC)
                .unwrap()
                .0
        };
        assert_eq!(read(&dir.join(name)), read(&bag(name)), "{name}");
    }
}
