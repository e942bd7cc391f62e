//! What the node's documentation promises and no other test exercised, in-process on the
//! sans-io session: warnings about rejected messages throttled to one per topic and reason
//! per `warn_throttle_period` (counted exactly), the outliers flagged being exactly the
//! simulated gross readings, and at most a fifth of the points flagged.

use crate::support::live::*;
use armcmm::live::persist::{self, HistoryEntry};
use armcmm::live::session::Input;
use armcmm::ros::args::ParamValue;
use armcmm::sim::{ReadingKind, SimConfig};
use armcmm::{model, CalibrationFile, ControlPoint, JOINT_NAMES};
use rand::{Rng, SeedableRng};
use std::cell::RefCell;

const MS: i64 = 1_000_000;
const T0: i64 = armcmm::sim::DEFAULT_START_NS;

thread_local! {
    /// The warnings logged on this thread (each test drives its session on its own thread).
    static WARNINGS: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
}

struct Capture;

impl log::Log for Capture {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record) {
        if r.level() == log::Level::Warn {
            WARNINGS.with(|w| w.borrow_mut().push(r.args().to_string()));
        }
    }
    fn flush(&self) {}
}

static CAPTURE: Capture = Capture;

fn capture_warnings() {
    let _ = log::set_logger(&CAPTURE);
    log::set_max_level(log::LevelFilter::Warn);
    WARNINGS.with(|w| w.borrow_mut().clear());
}

fn warnings() -> Vec<String> {
    WARNINGS.with(|w| w.borrow().clone())
}

#[test]
fn rejection_warnings_are_one_per_topic_and_reason_per_period() {
    capture_warnings();
    let period = 2.0;
    let mut h = Harness::new(
        "promises-throttle",
        &[("warn_throttle_period", ParamValue::Double(period))],
    );
    // For 10 s, received every 100 ms: a joint state with a NaN and one missing a joint;
    // every 500 ms a reference reading in the wrong frame.
    let names: Vec<String> = JOINT_NAMES.iter().map(|s| s.to_string()).collect();
    let n = 100;
    for i in 0..n {
        let t = T0 + i * 100 * MS;
        h.now_ns = t;
        let mut js = joint_state(t, &[0.1; 6]);
        js.position[1] = f64::NAN;
        h.feed(Input::JointState(&js));
        let mut js = joint_state(t, &[0.1; 6]);
        js.name = names[..5].to_vec();
        js.position.truncate(5);
        h.feed(Input::JointState(&js));
        if i % 5 == 0 {
            let r = reference(t, "tracker", [0.5, 0.1, 0.2]);
            h.feed(Input::ReferencePoint(&r));
        }
    }
    let w = warnings();
    let of = |key: &str| -> Vec<&String> { w.iter().filter(|l| l.contains(key)).collect() };
    // Messages at 0, 0.1, .. 9.9 s; a warning may go out when 2 s have passed since the
    // last: at 0, 2, 4, 6, 8 s: 5 per reason, each after the first saying how many were
    // held back (19 joint states in 2 s at 10 Hz, 3 references at 2 Hz).
    for (key, held) in [
        ("joint_states: rejected (non_finite)", 19),
        ("joint_states: rejected (missing_joint)", 19),
        ("reference_point: rejected (wrong_frame)", 3),
    ] {
        let lines = of(key);
        assert_eq!(lines.len(), 5, "{key}: {lines:#?}");
        assert!(!lines[0].contains("more since"), "{}", lines[0]);
        for l in &lines[1..] {
            assert!(
                l.contains(&format!("({held} more since the last warning)")),
                "{key}: {l}"
            );
        }
    }
    assert_eq!(w.len(), 15, "{w:#?}");
    // Every one is still counted.
    let d = h.report();
    assert_eq!(
        value(&d, "armcmm: joint_states", "rejected_non_finite"),
        n.to_string()
    );
    assert_eq!(
        value(&d, "armcmm: joint_states", "rejected_missing_joint"),
        n.to_string()
    );
    assert_eq!(
        value(&d, "armcmm: reference_point", "rejected_wrong_frame"),
        (n / 5).to_string()
    );
}

fn history(h: &Harness) -> Vec<HistoryEntry> {
    persist::read_history(&h.cal_path).unwrap()
}

#[test]
fn the_outliers_flagged_are_exactly_the_simulated_gross_readings() {
    let nominal = CalibrationFile::read(crate::support::common::nominal_path()).unwrap();
    let sim = armcmm::sim::Session::new(
        &nominal.params,
        SimConfig {
            seed: 21,
            geometry_seed: 4,
            poses: 60,
            rate_hz: 100.0,
            outlier_probability: 0.08,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let mut h = Harness::new("promises-outliers", &[]);
    h.play(&sim);
    h.wait(1.0);
    // The points are the still readings in time order; the truth's outliers among them.
    let kinds: Vec<ReadingKind> = sim
        .readings()
        .iter()
        .map(|(_, k)| *k)
        .filter(|k| *k != ReadingKind::Moving)
        .collect();
    assert_eq!(h.session.control_points().len(), kinds.len());
    let truth: Vec<usize> = (0..kinds.len())
        .filter(|&i| kinds[i] == ReadingKind::Outlier)
        .collect();
    assert!(
        truth.len() >= 3,
        "the session has gross readings: {truth:?}"
    );
    let id = h.calibrate("lm", false);
    h.run_jobs();
    assert!(h.calibrated(id).success, "{:?}", h.calibrated(id));
    let e = history(&h);
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].outliers, truth, "flagged vs simulated");
    assert!(e[0].outliers_excluded);
    assert_eq!(e[0].points_used, kinds.len() - truth.len());
}

#[test]
fn at_most_a_fifth_of_the_points_are_flagged_the_largest_first() {
    let nominal = CalibrationFile::read(crate::support::common::nominal_path()).unwrap();
    let truth = armcmm::sim::true_geometry(&nominal.params, 5, 1e-3, 0.5f64.to_radians());
    let dir = crate::support::common::temp_dir("promises-cap");
    std::fs::copy(crate::support::common::nominal_path(), dir.join("cal.yaml")).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(12);
    // 50 points, 12 of them (24 %) off by 1, 2, .. 12 mm along a random axis: the cap
    // floor(0.2 * 50) = 10 flags the ten largest, 3..12 mm.
    let mut sizes = vec![0.0; 50];
    for (k, i) in (0..50).step_by(4).take(12).enumerate() {
        sizes[i] = (k + 1) as f64 * 1e-3;
    }
    let pts: Vec<ControlPoint> = sizes
        .iter()
        .map(|&size| {
            let joints: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-2.8..2.8));
            let mut reference = model::position(&truth, &joints);
            for k in 0..3 {
                reference[k] += rng.gen_range(-10e-6..10e-6);
            }
            reference[rng.gen_range(0..3)] += size;
            ControlPoint { joints, reference }
        })
        .collect();
    persist::record_points(&dir.join("cal.points.csv"), &pts).unwrap();
    let mut h = Harness::resume(dir, &[]);
    let id = h.calibrate("lm", false);
    h.run_jobs();
    let _ = h.calibrated(id);
    let e = history(&h);
    let want: Vec<usize> = (0..50).filter(|&i| sizes[i] >= 2.5e-3).collect();
    assert_eq!(want.len(), 10);
    assert_eq!(e[0].outliers, want, "capped at a fifth, the largest");
}
