//! The default method against an independent solver: scipy's `least_squares` on a numpy
//! implementation of the model (tests/scipy_fit.py, no shared code), same noisy file.
//! Needs the CI venv's interpreter in `ARMCMM_PYTHON` (set by `.ci/test`); fails without.

use crate::support::calib as calib_support;
use crate::support::common;

use armcmm::CalibrationFile;
use calib_support::{points, poses, truth, write_points};

#[test]
fn default_matches_scipy_least_squares_on_noisy_points() {
    let dir = common::temp_dir("cal-scipy");
    let nom = CalibrationFile::read(common::nominal_path()).expect("nominal");
    let nominal_path = common::nominal_path();
    for (seed, m) in [(61u64, 100usize), (62, 40)] {
        let t = truth(&nom, 0.5, seed);
        let train = dir.join(format!("train{seed}.csv"));
        let fresh = dir.join(format!("fresh{seed}.csv"));
        // The paper's noise: uniform in [-0.5, 0.5] mm per coordinate.
        write_points(&train, &points(&t, &poses(m, seed), 0.5e-3, seed));
        let holdout = points(&t, &poses(500, seed + 100), 0.0, 0);
        write_points(&fresh, &holdout);
        let run = |extra: &[&str]| {
            let out = dir.join(format!("cal{seed}{}.yaml", extra.len()));
            let o = common::armcmm()
                .args(["calibrate", "--json", "--nominal"])
                .arg(&nominal_path)
                .arg("--points")
                .arg(&train)
                .arg("--output")
                .arg(&out)
                .args(extra)
                .env("RUST_LOG", "warn")
                .output()
                .expect("armcmm");
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
            let cal = CalibrationFile::read(&out).expect("output");
            (j, armcmm::calib::rms(&cal.params, &holdout))
        };
        // The default (least squares + the search ranges read as a prior) and plain least
        // squares (--no-prior).
        let (ours, ours_held) = run(&[]);
        let (plain, plain_held) = run(&["--no-prior"]);

        let theirs = common::python_json(
            "scipy_fit.py",
            [
                nominal_path.as_os_str(),
                train.as_os_str(),
                "--holdout".as_ref(),
                fresh.as_os_str(),
            ],
        );
        let their_held = theirs["holdout_rms"].as_f64().expect("holdout_rms");
        let their_train = theirs["rms"].as_f64().expect("rms");
        let plain_train = plain["rms_after"].as_f64().expect("rms_after");
        assert!(ours["outliers"].as_array().is_some_and(|a| a.is_empty()));
        eprintln!(
            "m={m}: held-out default {ours_held:.6e}, plain LS {plain_held:.6e}, scipy {their_held:.6e} m; training plain {plain_train:.9e}, scipy {their_train:.9e} m"
        );
        // Plain least squares: the same minimum of the same objective as scipy, and the
        // same accuracy on fresh poses.
        assert!(
            (plain_train - their_train).abs() <= 1e-6 * their_train,
            "m={m}: training RMS {plain_train} vs scipy {their_train}"
        );
        let rel = (plain_held - their_held).abs() / their_held;
        assert!(
            rel < 0.02,
            "m={m}: plain LS held-out {plain_held} vs scipy {their_held}"
        );
        // The default: within 2 % of scipy with many points (the prior hardly matters
        // there), and never worse than 2 % beyond it with fewer.
        let rel = (ours_held - their_held) / their_held;
        if m >= 100 {
            assert!(
                rel.abs() < 0.02,
                "m={m}: held-out {ours_held} m vs scipy {their_held} m ({:.2} %)",
                100.0 * rel
            );
        }
        assert!(
            rel < 0.02,
            "m={m}: default held-out {ours_held} vs scipy {their_held}"
        );
        // And both far better than the nominal geometry.
        assert!(ours_held < 0.2 * armcmm::calib::rms(&nom.params, &holdout));
    }
}
