//! `armcmm verify` through the binary: every figure against an independent computation
//! (tests/verify_reference.py: numpy model, scipy least-squares spheres, no shared code)
//! on simulated sessions, the MPE verdicts and exit status on passing and failing arms, bad
//! input, and the HTML report as headless Chromium renders it.

use crate::support::calib as calib_support;
use crate::support::common;

use armcmm::observation::SphereTouch;
use armcmm::params::JointLimits;
use armcmm::sim::touch;
use armcmm::{CalibrationFile, Joints, Params};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::process::Output;

mod bag;
mod errors;
mod figures;
mod report;
mod verdicts;

/// The reference and armcmm agree to this (m).
const TOL: f64 = 1e-9;

fn limits() -> JointLimits {
    crate::support::calib::elbow_limits()
}

fn joints_csv(j: &Joints) -> String {
    j.iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn write_sphere(path: &Path, touches: &[SphereTouch]) {
    let mut s = String::from("group,theta0,theta1,alpha1,theta2,alpha2,theta3\n");
    for t in touches {
        s += &format!("{},{}\n", t.group, joints_csv(&t.joints));
    }
    std::fs::write(path, s).expect("write sphere");
}

/// The calibrated sphere (m) and the probe ball (m) of the simulated sessions.
const SPHERE_D: f64 = 0.025;
const PROBE_D: f64 = 0.006;

/// A simulated verification session of the arm `truth`, written to `dir`: 5 cone seats
/// touched in 8 articulations each (3 µm seating scatter), 7 placements of bars of 0.5 and
/// 0.8 m (2 µm), and a sphere touched in 5 articulations of 5 points plus one group of 3
/// (too few for its own centre; 1.5 µm). Returns the three CSV paths.
struct Session {
    seats: PathBuf,
    lengths: PathBuf,
    sphere: PathBuf,
}

fn session(dir: &Path, truth: &Params, seed: u64) -> Session {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let lim = limits();
    let at = touch::seat_positions(truth, 5, &lim, &mut rng);
    let seats = touch::seat_touches(truth, &at, 8, 3e-6, &lim, &mut rng).expect("seats");
    let (mut bars, _) = touch::bar_placements(truth, 0.8, 4, 2e-6, &lim, &mut rng).expect("bars");
    bars.extend(
        touch::bar_placements(truth, 0.5, 3, 2e-6, &lim, &mut rng)
            .expect("bars")
            .0,
    );
    let centre = touch::reachable_point(truth, &lim, 0.15, &mut rng);
    let r = 0.5 * (SPHERE_D + PROBE_D);
    let mut sphere =
        touch::sphere_touches(truth, &centre, r, 5, 5, 1.5e-6, &lim, &mut rng).expect("sphere");
    let mut short = touch::sphere_touches(truth, &centre, r, 1, 3, 1.5e-6, &lim, &mut rng)
        .expect("sphere, short group");
    for t in &mut short {
        t.group = "short".into();
    }
    sphere.extend(short);
    let s = Session {
        seats: dir.join("seats.csv"),
        lengths: dir.join("lengths.csv"),
        sphere: dir.join("sphere.csv"),
    };
    calib_support::write_seats(&s.seats, &seats);
    calib_support::write_bars(&s.lengths, &bars);
    write_sphere(&s.sphere, &sphere);
    s
}

fn nominal() -> CalibrationFile {
    CalibrationFile::read(common::nominal_path()).expect("nominal geometry")
}

/// A calibration file holding `params` (the nominal file's other keys kept).
fn write_cal(path: &Path, params: &Params) {
    let mut cal = nominal();
    cal.params = *params;
    cal.write_atomic(path).expect("write calibration");
}

fn verify(args: &[&std::ffi::OsStr]) -> Output {
    common::armcmm()
        .arg("verify")
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run armcmm")
}

fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "one JSON object expected ({e}): {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            stderr(o)
        )
    })
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("a number expected, got {v}"))
}

fn session_args<'a>(
    cal: &'a Path,
    s: &'a Session,
    d: &'a str,
    pd: &'a str,
) -> Vec<&'a std::ffi::OsStr> {
    vec![
        os("--params"),
        cal.as_os_str(),
        os("--seats"),
        s.seats.as_os_str(),
        os("--lengths"),
        s.lengths.as_os_str(),
        os("--sphere"),
        s.sphere.as_os_str(),
        os("--sphere-diameter"),
        os(d),
        os("--probe-diameter"),
        os(pd),
    ]
}

fn close(what: &str, ours: f64, theirs: f64) {
    assert!(
        (ours - theirs).abs() <= TOL,
        "{what}: armcmm {ours:.12e} m, reference {theirs:.12e} m (difference {:.3e})",
        (ours - theirs).abs()
    );
}
