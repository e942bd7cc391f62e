//! Pairing of reference points with joint readings: still vs moving arm, windows,
//! frames, streaming order, and the counts of rejections.

use armcmm::ingest::Reject;
use armcmm::pairing::{
    pair_all, JointSample, Outcome, Pairer, PairingConfig, ReferenceSample, Unpaired,
};
use nalgebra::Vector3;

const MS: i64 = 1_000_000;
const T0: i64 = 1_700_000_000_000_000_000;

fn cfg() -> PairingConfig {
    PairingConfig {
        window: 0.05,
        speed_limit: 0.002,
        ..PairingConfig::default()
    }
}

fn reference(t_ns: i64) -> ReferenceSample {
    ReferenceSample {
        stamp_ns: t_ns,
        point: Vector3::new(0.5, -0.25, 0.75),
        frame_id: "base_link".into(),
    }
}

/// Joint samples every 2 ms over [from, to) ms, each joint = base_k + rate * t(s).
fn ramp(from_ms: i64, to_ms: i64, rate: f64) -> Vec<JointSample> {
    (from_ms / 2..to_ms / 2)
        .map(|i| {
            let t = T0 + i * 2 * MS;
            let ts = (i * 2) as f64 * 1e-3;
            JointSample {
                stamp_ns: t,
                joints: std::array::from_fn(|k| 0.1 * k as f64 - 0.2 + rate * ts),
            }
        })
        .collect()
}

fn only_outcome(out: &[Outcome]) -> &Outcome {
    assert_eq!(out.len(), 1, "{out:?}");
    &out[0]
}

#[test]
fn still_arm_pairs_with_interpolated_joints() {
    // A slow drift (below the limit) makes interpolation observable: the expected joints
    // are the drift line evaluated at the reference stamp, between two samples.
    let rate = 0.001;
    let t_ref = T0 + 501 * MS + 300_000; // between samples at 500 and 502 ms
    let (out, rep) = pair_all(cfg(), ramp(0, 1000, rate), vec![reference(t_ref)]).unwrap();
    let Outcome::Paired(p) = only_outcome(&out) else {
        panic!("not paired: {out:?}")
    };
    let ts = 0.5013;
    for k in 0..6 {
        let want = 0.1 * k as f64 - 0.2 + rate * ts;
        assert!((p.point.joints[k] - want).abs() < 1e-12, "joint {k}");
    }
    assert_eq!(p.point.reference, Vector3::new(0.5, -0.25, 0.75));
    assert!((p.speed - rate).abs() < 1e-9, "speed {}", p.speed);
    assert_eq!(p.samples, 50); // 452..=550 ms every 2 ms (window 451.3..551.3)
    assert_eq!((rep.references, rep.paired, rep.pending()), (1, 1, 0));
}

#[test]
fn moving_arm_is_rejected_and_counted() {
    let (out, rep) = pair_all(
        cfg(),
        ramp(0, 1000, 0.01),
        vec![reference(T0 + 300 * MS), reference(T0 + 600 * MS)],
    )
    .unwrap();
    assert_eq!(out.len(), 2);
    for o in &out {
        match o {
            Outcome::Rejected { reason, speed, .. } => {
                assert_eq!(*reason, Unpaired::ArmMoving);
                assert!((speed - 0.01).abs() < 1e-9);
            }
            o => panic!("{o:?}"),
        }
    }
    assert_eq!(rep.unpaired_for(Unpaired::ArmMoving), 2);
    assert_eq!(rep.paired, 0);
}

#[test]
fn motion_inside_the_window_but_not_at_the_stamp_is_caught() {
    // Still except a 0.01 rad step 30 ms after the stamp: the window sees it.
    let mut js = ramp(0, 1000, 0.0);
    for s in js.iter_mut().filter(|s| s.stamp_ns > T0 + 530 * MS) {
        s.joints[3] += 0.01;
    }
    let (out, _) = pair_all(cfg(), js.clone(), vec![reference(T0 + 500 * MS)]).unwrap();
    assert!(matches!(
        only_outcome(&out),
        Outcome::Rejected {
            reason: Unpaired::ArmMoving,
            ..
        }
    ));
    // With a 20 ms window the step is outside and the point pairs.
    let narrow = PairingConfig {
        window: 0.02,
        ..cfg()
    };
    let (out, _) = pair_all(narrow, js, vec![reference(T0 + 500 * MS)]).unwrap();
    assert!(matches!(only_outcome(&out), Outcome::Paired(_)));
}

#[test]
fn out_of_window_references_have_no_joint_data() {
    let mut js = ramp(0, 400, 0.0);
    js.extend(ramp(800, 1200, 0.0)); // a 400 ms gap in the joint stream
    let refs = vec![
        reference(T0 - 100 * MS),  // before any joint data
        reference(T0 + 600 * MS),  // in the gap
        reference(T0 + 1300 * MS), // after the end
        reference(T0 + 1000 * MS), // fine
        reference(T0 + 420 * MS),  // 22 ms after the last sample before the gap: one side only
    ];
    let (out, rep) = pair_all(cfg(), js, refs).unwrap();
    assert_eq!(out.len(), 5);
    assert_eq!(rep.unpaired_for(Unpaired::NoJointData), 4);
    assert_eq!(rep.paired, 1);
    let Outcome::Paired(p) = &out[3] else {
        panic!("{:?}", out[3])
    };
    assert_eq!(p.stamp_ns, T0 + 1000 * MS);
}

#[test]
fn the_pairer_refuses_non_finite_samples_and_stamps_going_back_but_not_equal_stamps() {
    let mut p = Pairer::new(cfg()).unwrap();
    let mut nan = reference(T0 + 510 * MS);
    nan.point.y = f64::NAN;
    assert_eq!(p.push_reference(nan), Err(Reject::NonFinite));
    assert_eq!(
        p.push_joints(T0, [0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0]),
        Err(Reject::NonFinite)
    );
    p.push_joints(T0 + 10 * MS, [0.0; 6]).unwrap();
    p.push_joints(T0 + 10 * MS, [0.0; 6]).unwrap();
    assert_eq!(
        p.push_joints(T0 + 9 * MS, [0.0; 6]),
        Err(Reject::BackwardStamp)
    );
    assert_eq!(p.report().joint_samples, 2);
    assert_eq!(p.report().references, 0);
    // A reference exactly at the doubled stamp pairs.
    p.push_reference(reference(T0 + 10 * MS)).unwrap();
    p.finish();
    assert!(matches!(p.poll(), Some(Outcome::Paired(_))));
}

#[test]
fn streaming_reference_waits_for_joint_data_then_settles() {
    let mut p = Pairer::new(cfg()).unwrap();
    let js = ramp(0, 1000, 0.0);
    // Live order: joints up to 500 ms, then the tracker reading for 495 ms arrives.
    for s in js.iter().filter(|s| s.stamp_ns <= T0 + 500 * MS) {
        p.push_joints(s.stamp_ns, s.joints).unwrap();
    }
    p.push_reference(reference(T0 + 495 * MS)).unwrap();
    assert!(
        p.poll().is_none(),
        "must wait for the window after the stamp"
    );
    assert_eq!(p.report().pending(), 1);
    for s in js
        .iter()
        .filter(|s| s.stamp_ns > T0 + 500 * MS && s.stamp_ns <= T0 + 545 * MS)
    {
        p.push_joints(s.stamp_ns, s.joints).unwrap();
    }
    assert!(p.poll().is_none(), "window ends at 545 ms");
    p.push_joints(T0 + 546 * MS, js[0].joints).unwrap();
    assert!(matches!(p.poll(), Some(Outcome::Paired(_))));
    // The joint stream stops; expire() settles what is left with the data there is.
    p.push_reference(reference(T0 + 530 * MS)).unwrap();
    p.expire(T0 + 560 * MS);
    assert!(p.poll().is_none(), "530 + 50 ms not over yet");
    p.expire(T0 + 600 * MS);
    assert!(matches!(p.poll(), Some(Outcome::Paired(_))));
    p.push_reference(reference(T0 + 700 * MS)).unwrap();
    p.finish();
    assert!(matches!(
        p.poll(),
        Some(Outcome::Rejected {
            reason: Unpaired::NoJointData,
            ..
        })
    ));
    assert_eq!(p.report().paired, 2);
    assert_eq!(p.report().pending(), 0);
}

#[test]
fn references_older_than_the_history_expire() {
    let small = PairingConfig {
        history: 0.2,
        ..cfg()
    };
    let mut p = Pairer::new(small).unwrap();
    for s in ramp(0, 1000, 0.0) {
        p.push_joints(s.stamp_ns, s.joints).unwrap();
    }
    p.push_reference(reference(T0 + 300 * MS)).unwrap(); // history now covers 800..1000 ms
    p.push_reference(reference(T0 + 900 * MS)).unwrap();
    p.finish();
    let out = p.drain();
    assert!(matches!(
        out[0],
        Outcome::Rejected {
            reason: Unpaired::Expired,
            ..
        }
    ));
    assert!(matches!(out[1], Outcome::Paired(_)));
}

#[test]
fn joints_wrapping_across_pi_interpolate_the_short_way() {
    let a = std::f64::consts::PI - 0.0005;
    let js: Vec<JointSample> = (0..500)
        .map(|i| {
            // 0.001 rad/s on theta0 through +pi -> -pi.
            let mut v = a + 0.001 * (i as f64 * 0.002);
            if v >= std::f64::consts::PI {
                v -= 2.0 * std::f64::consts::PI;
            }
            JointSample {
                stamp_ns: T0 + i * 2 * MS,
                joints: [v, 0.0, 0.0, 0.0, 0.0, 0.0],
            }
        })
        .collect();
    let (out, _) = pair_all(cfg(), js, vec![reference(T0 + 501 * MS)]).unwrap();
    let Outcome::Paired(p) = only_outcome(&out) else {
        panic!("{out:?}")
    };
    let want = a + 0.001 * 0.501 - 2.0 * std::f64::consts::PI;
    assert!(
        (p.point.joints[0] - want).abs() < 1e-12,
        "{}",
        p.point.joints[0]
    );
    assert!(p.speed < 0.0011, "wrap is no motion: {}", p.speed);
}
#[test]
fn the_report_counts_admission_refusals_and_pending_references() {
    let mut p = Pairer::new(cfg()).unwrap();
    p.push_joints(T0, [0.0; 6]).unwrap();
    p.push_reference(reference(T0)).unwrap();
    let mut r = p.report().clone();
    r.references_refused.add(Reject::WrongFrame);
    r.joints_refused.add(Reject::MissingJoint);
    assert_eq!((r.joint_samples, r.references, r.pending()), (1, 1, 1));
    let text = r.to_string();
    assert!(
        text.contains("2 reference points, 0 paired, 1 rejected (wrong_frame), 1 pending")
            && text.contains("1 joint samples, 1 refused (missing_joint)"),
        "{text}"
    );
}

#[test]
fn bad_parameters_are_refused() {
    for c in [
        PairingConfig {
            window: 0.0,
            ..cfg()
        },
        PairingConfig {
            speed_limit: f64::NAN,
            ..cfg()
        },
        PairingConfig {
            history: 0.01,
            ..cfg()
        },
    ] {
        assert!(Pairer::new(c).is_err());
    }
}
