//! The live node's rules, in-process on the sans-io session (no DDS, no network namespace):
//! positions, the rejection catalogue and its counters, STALE inputs, capture verdicts,
//! clear, the calibration job (busy, gate, force, apply: false, a failed write), the order
//! of the files it writes, poisoning, resuming, and the clock-reset rule.

use crate::support::live::*;
use armcmm::ingest::CLOCK_RESET_AFTER;
use armcmm::live::persist::{self, HistoryEntry, Write};
use armcmm::live::session::{Input, Topic};
use armcmm::ros::args::ParamValue;
use armcmm::sim::{ReadingKind, SimConfig};
use armcmm::{model, CalibrationFile, ControlPoint, JOINT_NAMES};
use rand::{Rng, SeedableRng};

const MS: i64 = 1_000_000;
const S: i64 = 1_000_000_000;
/// A timeline start (ns since the epoch) for hand-made streams.
const T0: i64 = armcmm::sim::DEFAULT_START_NS;

fn q_at(k: usize) -> [f64; 6] {
    std::array::from_fn(|j| ((k as f64) * 0.001 + j as f64 * 0.37).sin() * 2.5)
}

/// `n` joint states at 100 Hz from `t`, still at `q`; returns the next stamp.
fn still(h: &mut Harness, t: i64, n: usize, q: &[f64; 6]) -> i64 {
    for i in 0..n as i64 {
        h.joints_at(t + i * 10 * MS, q, MS);
    }
    t + n as i64 * 10 * MS
}

#[test]
fn every_good_joint_state_gives_its_exact_position_and_tf() {
    let mut h = Harness::new("session-positions", &[]);
    let cal = h.session.calibration().clone();
    for k in 0..50 {
        h.joints_at(T0 + k as i64 * MS, &q_at(k), 300_000);
    }
    assert_eq!(h.positions.len(), 50);
    assert_eq!(h.tfs.len(), 50);
    for (k, (p, tf)) in h.positions.iter().zip(&h.tfs).enumerate() {
        let want = model::position(&cal.params, &q_at(k));
        assert_eq!(p.header.stamp.to_nanos(), T0 + k as i64 * MS);
        assert_eq!(p.header.frame_id, "base_link");
        for (a, b) in [p.point.x, p.point.y, p.point.z].iter().zip(want.iter()) {
            assert_eq!(a.to_bits(), b.to_bits(), "message {k}");
        }
        let t = &tf.transforms[0];
        assert_eq!(
            (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
            ("base_link", "probe")
        );
        assert_eq!(t.transform.translation.x.to_bits(), want.x.to_bits());
        assert_eq!(t.transform.rotation.w, 1.0);
    }
    // Another frame, no TF.
    let mut h = Harness::new(
        "session-positions-notf",
        &[
            ("publish_tf", ParamValue::Bool(false)),
            ("base_frame", s("arm_base")),
        ],
    );
    h.joints_at(T0, &q_at(1), MS);
    assert_eq!(h.positions[0].header.frame_id, "arm_base");
    assert!(h.tfs.is_empty());
}

#[test]
fn bad_messages_are_rejected_by_reason_counted_and_never_published() {
    let mut h = Harness::new(
        "session-catalogue",
        &[("max_stamp_lead", ParamValue::Double(1.0))],
    );
    let names: Vec<String> = JOINT_NAMES.iter().map(|s| s.to_string()).collect();
    let mut t = T0;
    let mut good = 0;
    // Received at the harness's clock (set before each group).
    let send = |h: &mut Harness, names: Vec<String>, pos: Vec<f64>, stamp: i64| {
        let mut js = joint_state(stamp.max(1), &[0.0; 6]);
        if stamp == 0 {
            js.header.stamp = Default::default();
        }
        js.name = names;
        js.position = pos;
        h.feed(Input::JointState(&js));
    };
    // A reference before any joint data: never paired.
    h.reference_at(t, "base_link", [0.5, 0.1, 0.2], MS);
    for _ in 0..10 {
        t += MS;
        h.now_ns = t + MS;
        send(&mut h, names.clone(), q_at(good).to_vec(), t);
        good += 1;
    }
    let expected = [
        ("missing_joint", 3),
        ("duplicate_joint", 1),
        ("length_mismatch", 2),
        ("non_finite", 3),
        ("too_large", 1),
        ("zero_stamp", 1),
        ("future_stamp", 1),
        ("backward_stamp", 1),
    ];
    t += MS;
    h.now_ns = t + MS;
    send(&mut h, names[..5].to_vec(), vec![0.1; 5], t);
    send(
        &mut h,
        (0..6).map(|i| format!("j{i}")).collect(),
        vec![0.1; 6],
        t,
    );
    send(&mut h, vec![], vec![], t);
    let mut dup = names.clone();
    dup.push("theta2".into());
    send(&mut h, dup, vec![0.1; 7], t);
    send(&mut h, names.clone(), vec![0.1; 5], t);
    send(&mut h, names.clone(), vec![0.1; 9], t);
    for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut p = vec![0.2; 6];
        p[2] = v;
        send(&mut h, names.clone(), p, t);
    }
    let mut big: Vec<String> = (0..5000).map(|i| format!("joint_{i}")).collect();
    for (i, n) in names.iter().enumerate() {
        big[i * 700] = n.clone();
    }
    send(&mut h, big, vec![0.1; 5000], t);
    send(&mut h, names.clone(), vec![0.1; 6], 0);
    // An hour ahead of the receive clock (the lead allowed is 1 s).
    let future = h.now_ns + 3600 * S;
    send(&mut h, names.clone(), vec![0.1; 6], future);
    send(&mut h, names.clone(), vec![0.1; 6], t - 5 * MS);
    // Extra joints beside the six, in any order: fine.
    let mut shuffled: Vec<String> = names.iter().rev().cloned().collect();
    shuffled.insert(2, "gripper".into());
    for _ in 0..5 {
        t += MS;
        h.now_ns = t + MS;
        let q = q_at(good);
        let pos: Vec<f64> = shuffled
            .iter()
            .map(|n| {
                JOINT_NAMES
                    .iter()
                    .position(|j| j == n)
                    .map_or(0.5, |i| q[i])
            })
            .collect();
        send(&mut h, shuffled.clone(), pos, t);
        good += 1;
    }
    h.garbage(Topic::JointStates);
    h.garbage(Topic::ReferencePoint);
    h.reference_at(t, "base_link", [f64::NAN, 0.0, 0.0], MS);
    h.reference_at(t, "tracker", [0.5, 0.1, 0.2], MS);
    // The stream loops back before its start: CLOCK_RESET_AFTER - 1 rejected, then followed.
    let reset = CLOCK_RESET_AFTER as usize;
    for i in 0..reset + 9 {
        send(
            &mut h,
            names.clone(),
            q_at(good).to_vec(),
            T0 - S + i as i64 * MS,
        );
        if i >= reset - 1 {
            good += 1;
        }
    }
    assert_eq!(h.positions.len(), good, "one position per good message");
    assert!(h
        .positions
        .iter()
        .all(|p| p.point.x.is_finite() && p.point.y.is_finite() && p.point.z.is_finite()));
    h.wait(0.5);
    let d = h.report();
    let j = "armcmm: joint_states";
    for (key, n) in expected {
        let n = if key == "backward_stamp" {
            n + reset - 1
        } else {
            n
        };
        assert_eq!(
            value(&d, j, &format!("rejected_{key}")),
            n.to_string(),
            "{key}"
        );
    }
    assert_eq!(value(&d, j, "rejected_undecodable"), "1");
    assert_eq!(value(&d, j, "clock_resets"), "1");
    assert_eq!(value(&d, j, "accepted"), good.to_string());
    let r = "armcmm: reference_point";
    assert_eq!(value(&d, r, "rejected_non_finite"), "1");
    assert_eq!(value(&d, r, "rejected_wrong_frame"), "1");
    assert_eq!(value(&d, r, "rejected_undecodable"), "1");
    assert_eq!(value(&d, r, "unpaired_no_joint_data"), "1");
    assert_eq!(value(&d, r, "paired"), "0");
    assert_eq!(h.session.clock_resets(), 1);
}

#[test]
fn silent_inputs_go_stale_with_their_age_and_recover() {
    let mut h = Harness::new(
        "session-stale",
        &[
            ("diagnostics_period", ParamValue::Double(0.5)),
            ("joint_timeout", ParamValue::Double(1.0)),
            ("reference_timeout", ParamValue::Double(3.0)),
        ],
    );
    let q = q_at(3);
    let t = still(&mut h, T0, 100, &q);
    h.reference_at(t - 500 * MS, "base_link", [0.5, 0.1, 0.2], MS);
    // The last message came at 0.991 s; ticks every 100 ms from 1.091 s to 2.991 s. The
    // first report is due at 0.5 s (so at the first tick), then every 0.5 s: 1.091, 1.591,
    // 2.091 and 2.591 s.
    assert!(h.diagnostics.is_empty());
    h.wait(2.0);
    assert_eq!(h.diagnostics.len(), 4, "one report per diagnostics_period");
    let d = h.diagnostics.last().unwrap().clone();
    assert_eq!(level(&d, "armcmm: joint_states"), 3, "STALE after 1 s");
    let age: f64 = value(&d, "armcmm: joint_states", "age_s").parse().unwrap();
    assert_eq!(age, 1.6, "2.591 s - 0.991 s");
    assert_eq!(level(&d, "armcmm: reference_point"), 0, "not yet 3 s");
    h.wait(1.5);
    let d = h.diagnostics.last().unwrap().clone();
    assert_eq!(level(&d, "armcmm: reference_point"), 3);
    // Data back: OK.
    let now = h.now_ns;
    still(&mut h, now, 50, &q);
    h.reference_at(h.now_ns, "base_link", [0.5, 0.1, 0.2], MS);
    let d = h.report();
    assert_eq!(level(&d, "armcmm: joint_states"), 0);
    assert_eq!(level(&d, "armcmm: reference_point"), 0);
    // 50 messages since the report at 4.091 s, the last at 4.982 s.
    let rate: f64 = value(&d, "armcmm: joint_states", "rate_hz")
        .parse()
        .unwrap();
    assert!((50.0..60.0).contains(&rate), "{rate} Hz");
    h.feed(Input::PublishFailed(Topic::ProbePosition));
    let d = h.report();
    assert_eq!(value(&d, "armcmm: joint_states", "publish_failures"), "1");
}

#[test]
fn capture_verdicts() {
    let cal = CalibrationFile::read(crate::support::common::nominal_path()).unwrap();
    let q = [0.3, -0.4, 0.5, 0.6, -0.7, 0.8];
    let p = model::position(&cal.params, &q);
    // auto_capture on: every reading is captured, a capture request is refused.
    let mut h = Harness::new("session-capture-auto", &[]);
    let id = h.capture();
    assert!(!h.trigger(id).success);
    assert!(h.trigger(id).message.contains("auto_capture is on"));

    let mut h = Harness::new(
        "session-capture",
        &[("auto_capture", ParamValue::Bool(false))],
    );
    let id = h.capture();
    assert!(!h.trigger(id).success, "nothing to capture yet");
    assert!(h.trigger(id).message.contains("no reference reading"));
    // Still for 1 s, a reading in the middle: captured on request.
    let t = still(&mut h, T0, 50, &q);
    h.reference_at(t - 250 * MS, "base_link", [p.x, p.y, p.z], 4 * MS);
    let t = still(&mut h, t, 50, &q);
    assert!(h.session.control_points().is_empty(), "held until captured");
    let id = h.capture();
    let r = h.trigger(id);
    assert!(r.success, "{r:?}");
    assert!(r.message.contains("control point 1"), "{r:?}");
    assert!(r.message.contains("residual 0.0 um"), "{r:?}");
    let id = h.capture();
    assert!(!h.trigger(id).success, "the reading was used");
    // Moving: refused as arm_moving. The reading's window is not complete yet, so the
    // reply comes when it is.
    let mut qm = q;
    for i in 0..100i64 {
        qm[0] += 0.01;
        h.joints_at(t + i * 10 * MS, &qm, MS);
        if i == 50 {
            h.reference_at(t + 500 * MS, "base_link", [p.x, p.y, p.z], 4 * MS);
        }
    }
    let id = h.capture();
    let r = h.trigger(id);
    assert!(!r.success && r.message.contains("arm_moving"), "{r:?}");
    // A reading after the newest joint data, captured: answered on a later tick, when its
    // window has passed on the joints' clock without joint data after it.
    let t = h.now_ns + 5 * S;
    h.joints_at(t, &q, MS);
    h.reference_at(t + 5 * MS, "base_link", [p.x, p.y, p.z], MS);
    let id = h.capture();
    assert!(h.reply(id).is_none(), "judged when the window has passed");
    h.wait(0.2);
    let r = h.trigger(id);
    assert!(!r.success && r.message.contains("no_joint_data"), "{r:?}");
    assert_eq!(h.session.control_points().len(), 1);
}

/// A session with `n` control points recorded from `truth`.
fn with_points(
    tag: &str,
    truth: &armcmm::Params,
    n: usize,
    seed: u64,
    params: &[(&str, ParamValue)],
) -> Harness {
    let dir = crate::support::common::temp_dir(tag);
    std::fs::copy(crate::support::common::nominal_path(), dir.join("cal.yaml")).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let pts: Vec<ControlPoint> = (0..n)
        .map(|_| {
            let joints: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-2.8..2.8));
            let mut reference = model::position(truth, &joints);
            for k in 0..3 {
                reference[k] += rng.gen_range(-10e-6..10e-6);
            }
            ControlPoint { joints, reference }
        })
        .collect();
    persist::record_points(&dir.join("cal.points.csv"), &pts).unwrap();
    Harness::resume(dir, params)
}

fn truth() -> armcmm::Params {
    let nominal = CalibrationFile::read(crate::support::common::nominal_path()).unwrap();
    armcmm::sim::true_geometry(&nominal.params, 5, 1e-3, 0.5f64.to_radians())
}

fn history(h: &Harness) -> Vec<HistoryEntry> {
    std::fs::read_to_string(persist::history_path(&h.cal_path))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn clear_sets_the_recording_aside_first_and_is_refused_while_calibrating() {
    let mut h = with_points("session-clear", &truth(), 30, 1, &[]);
    assert_eq!(h.session.control_points().len(), 30);
    let points_file = h.dir.join("cal.points.csv");
    // A failed set-aside keeps the points and the file.
    h.fail_write = |w| matches!(w, Write::SetAsidePoints { .. });
    let id = h.clear();
    let r = h.trigger(id).clone();
    assert!(!r.success && r.message.contains("cannot clear"), "{r:?}");
    assert_eq!(h.session.control_points().len(), 30);
    h.fail_write = |_| false;
    // Busy while a job runs.
    let cal_id = h.calibrate("lm", false);
    assert!(h.session.is_calibrating());
    let id = h.clear();
    let r = h.trigger(id).clone();
    assert!(!r.success && r.message.starts_with("busy"), "{r:?}");
    h.run_jobs();
    assert!(h.calibrated(cal_id).success);
    let id = h.clear();
    let r = h.trigger(id).clone();
    assert!(r.success, "{r:?}");
    assert!(
        r.message
            .contains("cleared 30 control points (recording kept as"),
        "{r:?}"
    );
    assert!(!points_file.exists());
    let aside: Vec<_> = std::fs::read_dir(&h.dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with("cal.points.cleared-"))
        .collect();
    assert_eq!(aside.len(), 1, "{aside:?}");
    assert_eq!(
        persist::load_points(&h.dir.join(&aside[0])).unwrap().len(),
        30,
        "nothing deleted"
    );
    assert!(h.session.control_points().is_empty());
}

#[test]
fn calibrate_refusals_and_busy() {
    let mut h = Harness::new("session-refusals", &[]);
    let id = h.calibrate("simplex", true);
    let r = h.calibrated(id).clone();
    assert!(
        !r.success && r.message.contains("unknown calibration method `simplex`"),
        "{r:?}"
    );
    let id = h.calibrate("lm", true);
    let r = h.calibrated(id).clone();
    assert!(
        !r.success && r.message.contains("no control points"),
        "{r:?}"
    );
    assert!(h.jobs.is_empty());
    let mut h = with_points(
        "session-busy",
        &truth(),
        30,
        2,
        &[
            ("calibration.method", s("gn")),
            ("calibration.seed", ParamValue::Integer(9)),
        ],
    );
    let first = h.calibrate("", true);
    let second = h.calibrate("lm", true);
    let r = h.calibrated(second).clone();
    assert!(
        !r.success && r.message.starts_with("busy: a gn calibration"),
        "{r:?}"
    );
    assert_eq!(h.jobs.len(), 1);
    assert_eq!(
        h.jobs[0].options.method,
        armcmm::calib::Method::Gn,
        "calibration.method"
    );
    assert_eq!(h.jobs[0].options.seed, 9, "calibration.seed");
    assert_eq!(h.jobs[0].points.len(), 30, "a snapshot of the points");
    assert!(h.reply(first).is_none(), "answered when the job ends");
    h.run_jobs();
    assert!(h.calibrated(first).success);
    assert!(!h.session.is_calibrating());
    assert!(
        h.progress.last().unwrap().starts_with("done: "),
        "{:?}",
        h.progress
    );
}

#[test]
fn an_applied_calibration_is_written_backup_file_history_then_replied_and_used() {
    let truth = truth();
    let mut h = with_points("session-apply", &truth, 40, 3, &[]);
    let nominal = h.session.calibration().clone();
    let id = h.calibrate("lm", true);
    h.run_jobs();
    let r = h.calibrated(id).clone();
    assert!(r.success, "{r:?}");
    assert!(r.message.contains("applied and written to"), "{r:?}");
    assert!(r.message.contains("previous kept as"), "{r:?}");
    assert!(r.rms_validation < r.rms_before, "{r:?}");
    // One write made the calibration in use, and it came before the reply.
    let applied: Vec<_> = h
        .writes
        .iter()
        .filter(|(w, _)| matches!(w, Write::ApplyCalibration { .. }))
        .collect();
    assert_eq!(applied.len(), 1);
    let on_disk = CalibrationFile::read(&h.cal_path).unwrap();
    let backup = CalibrationFile::read(persist::backup_path(&h.cal_path)).unwrap();
    assert_eq!(backup.params, nominal.params, "previous kept");
    assert_eq!(
        &on_disk,
        h.session.calibration(),
        "the file is the calibration in use"
    );
    let e = history(&h);
    assert_eq!(e.len(), 1);
    assert!(e[0].applied && e[0].apply && !e[0].forced);
    assert_eq!(e[0].gate, "passed");
    assert_eq!(e[0].previous, nominal.params.0.to_vec());
    assert_eq!(e[0].new, on_disk.params.0.to_vec());
    // The in-use figure is the calibration in use over the points the result was fitted
    // to (the outliers excluded).
    let used: Vec<ControlPoint> = h
        .session
        .control_points()
        .iter()
        .enumerate()
        .filter(|(i, _)| !(e[0].outliers_excluded && e[0].outliers.contains(i)))
        .map(|(_, p)| *p)
        .collect();
    let in_use = armcmm::calib::rms(&nominal.params, &used);
    assert!(
        (e[0].rms_in_use - in_use).abs() < 1e-9 * in_use,
        "{} vs {in_use}",
        e[0].rms_in_use
    );
    assert_eq!(r.rms_before, e[0].rms_in_use);
    // Positions switch to the new calibration.
    let q = q_at(7);
    h.joints_at(T0 + 100 * S, &q, MS);
    let p = h.positions.last().unwrap();
    assert_eq!(
        p.point.x.to_bits(),
        model::position(&on_disk.params, &q).x.to_bits()
    );
    let d = h.report();
    assert_eq!(value(&d, "armcmm: calibration", "last_applied"), "true");
}

#[test]
fn apply_false_and_the_gate_write_only_the_history() {
    let mut h = with_points("session-gate", &truth(), 40, 4, &[]);
    let nominal_bytes = std::fs::read(&h.cal_path).unwrap();
    let id = h.calibrate("lm", false);
    h.run_jobs();
    let r = h.calibrated(id).clone();
    assert!(
        r.success && r.message.contains("validates, not applied (apply: false)"),
        "{r:?}"
    );
    // A result that predicts worse than the calibration in use: refused, not written.
    let id = h.calibrate("lm", true);
    h.run_jobs_with(|r| r.rms_validation = 2.0 * r.rms_before);
    let r = h.calibrated(id).clone();
    assert!(!r.success, "{r:?}");
    assert!(
        r.message.contains("NOT applied: cross-validated RMS"),
        "{r:?}"
    );
    assert_eq!(
        std::fs::read(&h.cal_path).unwrap(),
        nominal_bytes,
        "file untouched"
    );
    assert!(!persist::backup_path(&h.cal_path).exists());
    // apply: false with the same result: told it would not be applied.
    let id = h.calibrate("lm", false);
    h.run_jobs_with(|r| r.rms_validation = 2.0 * r.rms_before);
    let r = h.calibrated(id).clone();
    assert!(
        r.success && r.message.contains("would not be applied"),
        "{r:?}"
    );
    // Forced past the gate: applied, and the history says so.
    let id = h.calibrate("lm+force", true);
    h.run_jobs_with(|r| r.rms_validation = 2.0 * r.rms_before);
    let r = h.calibrated(id).clone();
    assert!(
        r.success && r.message.contains("applied and written"),
        "{r:?}"
    );
    let e = history(&h);
    assert_eq!(e.len(), 4);
    assert_eq!(
        e.iter()
            .map(|e| (e.apply, e.applied, e.forced))
            .collect::<Vec<_>>(),
        [
            (false, false, false),
            (true, false, false),
            (false, false, false),
            (true, true, true)
        ]
    );
    assert_eq!(e[0].gate, "passed");
    assert!(
        e[1].gate.contains("worse than the calibration in use"),
        "{}",
        e[1].gate
    );
    assert!(
        e[3].gate.contains("worse"),
        "the forced one records the gate's verdict"
    );
    assert_ne!(std::fs::read(&h.cal_path).unwrap(), nominal_bytes);
}

#[test]
fn a_failed_write_never_replaces_the_calibration_in_use() {
    let mut h = with_points("session-failed-write", &truth(), 40, 5, &[]);
    let nominal = h.session.calibration().clone();
    let bytes = std::fs::read(&h.cal_path).unwrap();
    h.fail_write = |w| matches!(w, Write::ApplyCalibration { .. });
    let id = h.calibrate("lm", true);
    h.run_jobs();
    let r = h.calibrated(id).clone();
    assert!(!r.success, "{r:?}");
    assert!(
        r.message
            .contains("NOT applied: cannot write the calibration file"),
        "{r:?}"
    );
    assert!(r.message.contains("no space left on device"), "{r:?}");
    assert_eq!(h.session.calibration(), &nominal);
    assert_eq!(std::fs::read(&h.cal_path).unwrap(), bytes);
    let e = history(&h);
    assert_eq!(e.len(), 1, "the outcome is still recorded");
    assert!(e[0].apply && !e[0].applied);
    let q = q_at(9);
    h.joints_at(T0 + S, &q, MS);
    let x = h.positions.last().unwrap().point.x;
    assert_eq!(
        x.to_bits(),
        model::position(&nominal.params, &q).x.to_bits()
    );
    // A failed calibration: a clear failure, nothing written.
    let id = h.calibrate("lm", true);
    assert_eq!(h.jobs.len(), 1);
    h.jobs.clear();
    let writes = h.writes.len();
    h.feed(Input::CalibrationFinished(Err(armcmm::Error::Cancelled)));
    let r = h.calibrated(id).clone();
    assert!(
        !r.success && r.message == "calibration failed: cancelled",
        "{r:?}"
    );
    assert_eq!(h.writes.len(), writes);
}

#[test]
fn every_new_control_point_is_recorded_and_a_restart_resumes_them() {
    let nominal = CalibrationFile::read(crate::support::common::nominal_path()).unwrap();
    let session = armcmm::sim::Session::new(
        &nominal.params,
        SimConfig {
            seed: 11,
            geometry_seed: 3,
            poses: 40,
            rate_hz: 100.0,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let mut h = Harness::new("session-record", &[]);
    h.play(&session);
    h.wait(1.0);
    let moving = session
        .readings()
        .iter()
        .filter(|(_, k)| *k == ReadingKind::Moving)
        .count();
    let paired = session.readings().len() - moving;
    assert_eq!(h.session.control_points().len(), paired);
    let recorded: Vec<usize> = h
        .writes
        .iter()
        .filter_map(|(w, _)| match w {
            Write::ControlPoints { points, .. } => Some(points.len()),
            _ => None,
        })
        .collect();
    assert_eq!(
        recorded,
        (1..=paired).collect::<Vec<_>>(),
        "one write per new point"
    );
    let d = h.report();
    let r = "armcmm: reference_point";
    assert_eq!(value(&d, r, "paired"), paired.to_string());
    assert_eq!(value(&d, r, "unpaired_arm_moving"), moving.to_string());
    assert_eq!(
        value(&d, r, "accepted"),
        session.readings().len().to_string()
    );
    assert_eq!(
        value(&d, "armcmm: calibration", "control_points"),
        paired.to_string()
    );
    let rms: f64 = value(&d, "armcmm: calibration", "rms_in_use_m")
        .parse()
        .unwrap();
    let want = armcmm::calib::rms(&nominal.params, h.session.control_points());
    assert_eq!(rms, want);
    let points = h.session.control_points().to_vec();
    let again = Harness::resume(h.dir.clone(), &[]);
    assert_eq!(again.session.control_points(), &points[..]);
}

#[test]
fn spoofed_points_are_excluded_and_the_refit_passes_the_held_out_gate() {
    let truth = truth();
    let mut h = with_points("session-poisoning", &truth, 60, 6, &[]);
    let id = h.calibrate("lm", true);
    h.run_jobs();
    assert!(h.calibrated(id).success, "{:?}", h.calibrated(id));
    // Three readings off by 3 mm (a fooled tracker), added to the recording; restart.
    let mut pts = h.session.control_points().to_vec();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for k in 0..3 {
        let joints: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-2.8..2.8));
        let mut reference = model::position(&truth, &joints);
        reference[k] += 3e-3;
        pts.push(ControlPoint { joints, reference });
    }
    persist::record_points(&h.dir.join("cal.points.csv"), &pts).unwrap();
    let mut h = Harness::resume(h.dir.clone(), &[]);
    let id = h.calibrate("lm", true);
    h.run_jobs();
    let r = h.calibrated(id).clone();
    let e = history(&h);
    assert_eq!(e.len(), 2);
    for s in [60, 61, 62] {
        assert!(
            e[1].outliers.contains(&s),
            "spoofed point {s}: {:?}",
            e[1].outliers
        );
    }
    assert!(e[1].outliers_excluded);
    // Judged held-out against the held-out RMS that validated the file in use.
    assert!(r.success && e[1].applied && e[1].gate == "passed", "{r:?}");
}

#[test]
fn a_second_demo_run_back_in_time_keeps_its_reference_readings() {
    let nominal = CalibrationFile::read(crate::support::common::nominal_path()).unwrap();
    let run = |start_ns: i64, seed: u64| {
        armcmm::sim::Session::new(
            &nominal.params,
            SimConfig {
                seed,
                poses: 8,
                rate_hz: 100.0,
                moving_reading_probability: 0.0,
                start_ns,
                ..SimConfig::default()
            },
        )
        .unwrap()
    };
    let first = run(T0 + 3600 * S, 1);
    let second = run(T0, 2);
    let mut h = Harness::new("session-demo-again", &[]);
    h.play(&first);
    h.wait(1.0);
    let after_first = h.session.control_points().len();
    assert_eq!(after_first, first.readings().len());
    // The second run's receive times follow the first's; its stamps are an hour earlier.
    let offset = h.now_ns - T0 + S;
    for s in second.samples() {
        h.now_ns = s.log_time_ns + offset;
        match &s.message {
            armcmm::sim::SimMessage::Joints(js) => h.feed(Input::JointState(js)),
            armcmm::sim::SimMessage::Reference(p) => h.feed(Input::ReferencePoint(p)),
        }
    }
    h.wait(1.0);
    let d = h.report();
    assert_eq!(value(&d, "armcmm: joint_states", "clock_resets"), "1");
    assert_eq!(
        value(&d, "armcmm: reference_point", "rejected_backward_stamp"),
        "0"
    );
    assert_eq!(
        h.session.control_points().len() - after_first,
        second.readings().len(),
        "every still reading of the second run became a control point"
    );
}

#[test]
fn a_reference_clock_reset_takes_the_joint_input_with_it() {
    let mut h = Harness::new("session-ref-reset", &[]);
    let q = q_at(3);
    let p = model::position(&h.session.calibration().params, &q);
    let xyz = [p.x, p.y, p.z];
    // An hour of the first timeline: joints, and one still reading among them.
    let late = T0 + 3600 * S;
    let t = still(&mut h, late, 20, &q);
    h.reference_at(late + 100 * MS, "base_link", xyz, MS);
    still(&mut h, t, 20, &q);
    h.wait(1.0);
    assert_eq!(h.session.control_points().len(), 1);
    // The tracker's readings go back an hour and stay ordered there: the reset is
    // followed on the reference input at the CLOCK_RESET_AFTER-th of them.
    let reset = CLOCK_RESET_AFTER as i64;
    for k in 0..reset {
        h.reference_at(T0 + k * MS, "base_link", xyz, MS);
    }
    let d = h.report();
    assert_eq!(value(&d, "armcmm: joint_states", "clock_resets"), "1");
    // The joints on the earlier timeline are then accepted from the first one: none is
    // rejected as going backward, and a still reading on it pairs with them.
    let t = still(&mut h, T0 + S, 20, &q);
    h.reference_at(T0 + S + 100 * MS, "base_link", xyz, MS);
    still(&mut h, t, 20, &q);
    h.wait(1.0);
    let d = h.report();
    assert_eq!(
        value(&d, "armcmm: joint_states", "rejected_backward_stamp"),
        "0"
    );
    assert_eq!(
        h.session.control_points().len(),
        2,
        "the reading on the new timeline paired with the joints"
    );
}
