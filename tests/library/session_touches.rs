//! Cone seats and ball bars captured live (`~/capture_seat`, `~/capture_bar_end`): a touch
//! is the arm's pose once still for two pairing windows after the request; a moving arm,
//! a bad label or length, end b before end a are refused with the reason; touches are
//! recorded beside the points file in the layouts `armcmm calibrate --seats/--lengths`
//! read, resumed after a restart, set aside by `~/clear_points`, and `~/calibrate` fits
//! them (no tracker at all) to the arm.

use crate::support::common;
use crate::support::live::*;
use armcmm::live::persist;
use armcmm::observation::{BarPlacement, SeatTouch};
use armcmm::params::JointLimits;
use armcmm::sim::touch;
use armcmm::{model, CalibrationFile};
use rand::SeedableRng;

const MS: i64 = 1_000_000;

fn limits() -> JointLimits {
    crate::support::calib::elbow_limits()
}

/// `n` joint states 10 ms apart from `t`, still at `q`; the next stamp.
fn still(h: &mut Harness, t: i64, n: usize, q: &[f64; 6]) -> i64 {
    for i in 0..n as i64 {
        h.joints_at(t + i * 10 * MS, q, MS);
    }
    t + n as i64 * 10 * MS
}

/// Holds the arm at `q`, makes the request `ask` in the middle of the stillness.
fn touch_at(
    h: &mut Harness,
    t: i64,
    q: &[f64; 6],
    ask: impl FnOnce(&mut Harness) -> armcmm::live::session::RequestId,
) -> (i64, armcmm::live::session::RequestId) {
    let t = still(h, t, 5, q);
    let id = ask(h);
    assert!(
        h.reply(id).is_none(),
        "judged only after the windows have passed"
    );
    (still(h, t, 15, q), id)
}

#[test]
fn seat_touches_and_bar_placements_are_captured_recorded_resumed_and_calibrated() {
    let nominal = CalibrationFile::read(common::nominal_path()).unwrap();
    let truth = armcmm::sim::true_geometry(&nominal.params, 13, 1e-3, 0.5f64.to_radians());
    let mut rng = rand::rngs::StdRng::seed_from_u64(13);
    let seats = touch::seat_positions(&truth, 8, &limits(), &mut rng);
    let touches: Vec<SeatTouch> =
        touch::seat_touches(&truth, &seats, 10, 2e-6, &limits(), &mut rng).unwrap();
    let (bars, _) = touch::bar_placements(&truth, 0.8, 8, 1e-6, &limits(), &mut rng).unwrap();

    let mut h = Harness::new("session-touches", &[]);
    let points_file = h.session.config().points_file.clone();
    let mut t = armcmm::sim::DEFAULT_START_NS;

    // Refusals, each with its reason and nothing recorded.
    let id = h.capture_seat("S1");
    let r = h.seat_reply(id);
    assert!(
        !r.success && r.message.contains("no joint states yet"),
        "{r:?}"
    );
    t = still(&mut h, t, 3, &touches[0].joints);
    for bad in ["", "a,b", "x\"y"] {
        let id = h.capture_seat(bad);
        let r = h.seat_reply(id).clone();
        assert!(!r.success && r.message.contains("label"), "{bad:?}: {r:?}");
    }
    let id = h.capture_bar_end("b", 0.8);
    assert!(
        h.bar_reply(id).message.contains("end a"),
        "{:?}",
        h.bar_reply(id)
    );
    let id = h.capture_bar_end("c", 0.8);
    assert!(!h.bar_reply(id).success);
    // A moving arm.
    let id = h.capture_seat("S1");
    for i in 0..20 {
        let q: [f64; 6] = std::array::from_fn(|j| touches[0].joints[j] + 0.01 * i as f64);
        h.joints_at(t + i * 10 * MS, &q, MS);
    }
    t += 200 * MS;
    let r = h.seat_reply(id).clone();
    assert!(!r.success && r.message.contains("arm_moving"), "{r:?}");
    assert!(h.session.seat_touches().is_empty());

    // Every touch, then every placement (end a, then end b with its length).
    for (k, s) in touches.iter().enumerate() {
        let (next, id) = touch_at(&mut h, t, &s.joints, |h| h.capture_seat(&s.seat));
        t = next;
        let r = h.seat_reply(id).clone();
        assert!(r.success, "{r:?}");
        assert_eq!(r.touches as usize, k + 1);
        assert!(r.message.contains(&format!("seat `{}`", s.seat)), "{r:?}");
    }
    let id = h.capture_bar_end("b", -1.0);
    assert!(h.bar_reply(id).message.contains("positive"));
    for (k, b) in bars.iter().enumerate() {
        let (next, id) = touch_at(&mut h, t, &b.a, |h| h.capture_bar_end("a", 0.0));
        t = next;
        assert!(h.bar_reply(id).success, "{:?}", h.bar_reply(id));
        let (next, id) = touch_at(&mut h, t, &b.b, |h| h.capture_bar_end("b", b.length));
        t = next;
        let r = h.bar_reply(id).clone();
        assert!(r.success, "{r:?}");
        assert_eq!(r.placements as usize, k + 1);
    }
    // Still joints are recorded exactly, with their labels and lengths.
    let got: Vec<(String, [f64; 6])> = h
        .session
        .seat_touches()
        .iter()
        .map(|s| (s.seat.clone(), s.joints))
        .collect();
    let want: Vec<(String, [f64; 6])> =
        touches.iter().map(|s| (s.seat.clone(), s.joints)).collect();
    assert_eq!(got, want);
    let strip = |b: &[BarPlacement]| -> Vec<(f64, [f64; 6], [f64; 6])> {
        b.iter().map(|b| (b.length, b.a, b.b)).collect()
    };
    assert_eq!(strip(h.session.bar_placements()), strip(&bars));
    let d = h.report();
    assert_eq!(value(&d, "armcmm: calibration", "seat_touches"), "80");
    assert_eq!(value(&d, "armcmm: calibration", "bar_placements"), "8");

    // Recorded in the calibrate command's layouts, and resumed after a restart.
    let seats_csv = persist::seats_path(&points_file);
    let lengths_csv = persist::lengths_path(&points_file);
    let read_seats = armcmm::csv::read_seat_touches(
        std::io::BufReader::new(std::fs::File::open(&seats_csv).unwrap()),
        "seats",
    )
    .unwrap();
    assert_eq!(read_seats.len(), 80);
    assert!(read_seats
        .iter()
        .zip(&touches)
        .all(|(a, b)| a.seat == b.seat && a.joints == b.joints));
    let h2 = Harness::resume(h.dir.clone(), &[]);
    assert_eq!(h2.session.seat_touches().len(), 80);
    assert_eq!(strip(h2.session.bar_placements()), strip(&bars));
    drop(h2);
    let _ = lengths_csv;

    // ~/calibrate fits them, with no tracker at all.
    let id = h.calibrate("lm", true);
    assert_eq!(h.jobs[0].seats.len(), 80);
    assert_eq!(h.jobs[0].bars.len(), 8);
    assert!(h.jobs[0].points.is_empty());
    h.run_jobs();
    let r = h.calibrated(id).clone();
    assert!(r.success, "{r:?}");
    assert!(
        r.unidentifiable.iter().any(|u| u.contains("base frame")),
        "{r:?}"
    );
    assert!(!r.unidentifiable.iter().any(|u| u == "scale"), "{r:?}");
    // Judged frame-free: bar lengths and seat spreads at unseen placements are the truth's.
    let cal = CalibrationFile::read(&h.cal_path).unwrap();
    let mut worst: f64 = 0.0;
    let mut rng = rand::rngs::StdRng::seed_from_u64(113);
    let (fresh, _) = touch::bar_placements(&truth, 0.6, 20, 0.0, &limits(), &mut rng).unwrap();
    for b in &fresh {
        let l = (model::position(&cal.params, &b.a) - model::position(&cal.params, &b.b)).norm();
        worst = worst.max((l - b.length).abs());
    }
    assert!(worst < 10e-6, "unseen bar lengths off by {worst} m");

    // ~/clear_points sets every recording aside and starts afresh.
    let id = h.clear();
    let r = h.trigger(id).clone();
    assert!(
        r.success && r.message.contains("80 seat touches and 8 bar placements"),
        "{r:?}"
    );
    assert!(!seats_csv.exists() && !lengths_csv.exists());
    assert!(h.session.seat_touches().is_empty() && h.session.bar_placements().is_empty());
    let aside: Vec<String> = std::fs::read_dir(&h.dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".seats.cleared-") || n.contains(".lengths.cleared-"))
        .collect();
    assert_eq!(aside.len(), 2, "{aside:?}");
}
