//! The simulated session: determinism, timing, encoder quantisation, tracker noise, and
//! that pairing its messages recovers the still poses and rejects the moving readings.

use crate::support::common;

use armcmm::ingest::{Admission, AdmitOptions};
use armcmm::pairing::{Outcome, Pairer, PairingConfig, Unpaired};
use armcmm::params::ParamKind;
use armcmm::sim::{ReadingKind, Session, SimConfig, SimMessage};
use armcmm::{model, CalibrationFile, N_PARAMS};

fn session(poses: usize, seed: u64) -> Session {
    let nominal = CalibrationFile::read(common::nominal_path())
        .unwrap()
        .params;
    Session::new(
        &nominal,
        SimConfig {
            poses,
            seed,
            geometry_seed: 11,
            outlier_probability: 0.1,
            moving_reading_probability: 0.2,
            ..SimConfig::default()
        },
    )
    .unwrap()
}

#[test]
fn sessions_are_deterministic_and_time_ordered() {
    let a: Vec<_> = session(6, 3).samples().collect();
    let b: Vec<_> = session(6, 3).samples().collect();
    assert_eq!(a, b);
    let c: Vec<_> = session(6, 4).samples().take(2000).collect();
    assert_ne!(&a[..2000], &c[..]);
    assert!(a.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
    let joints: Vec<_> = a
        .iter()
        .filter(|s| matches!(s.message, SimMessage::Joints(_)))
        .collect();
    // 500 Hz: consecutive stamps 2 ms apart.
    assert!(joints
        .windows(2)
        .all(|w| w[1].stamp_ns - w[0].stamp_ns == 2_000_000));
    let s = session(6, 3);
    let expect = (s.duration() * 500.0).floor() as usize + 1;
    assert_eq!(joints.len(), expect);
}

#[test]
fn true_geometry_errors_are_within_their_bounds() {
    let nominal = CalibrationFile::read(common::nominal_path())
        .unwrap()
        .params;
    let s = session(3, 1);
    let cfg = SimConfig::default();
    let mut max_len: f64 = 0.0;
    for i in 0..N_PARAMS {
        let e = (s.truth().0[i] - nominal.0[i]).abs();
        let h = match ParamKind::of(i) {
            ParamKind::Length => {
                max_len = max_len.max(e);
                cfg.length_error
            }
            ParamKind::Angle => cfg.angle_error,
        };
        assert!(e <= h && e > 0.0, "param {i}: error {e}");
    }
    assert!(max_len > 0.3e-3, "errors of about 1 mm: {max_len}");
}

#[test]
fn encoder_readings_are_quantised_noisy_and_close_to_truth() {
    let s = session(4, 5);
    let step = 2.0 * std::f64::consts::PI / f64::from(s.config().counts_per_rev);
    let mut n = 0usize;
    let mut sum2 = 0.0;
    for smp in s.samples().take(20_000) {
        if let SimMessage::Joints(js) = &smp.message {
            assert_eq!(js.name, armcmm::JOINT_NAMES);
            for (k, q) in js.position.iter().enumerate() {
                let counts = q / step;
                assert!((counts - counts.round()).abs() < 1e-6, "not quantised");
                let e = q - smp.true_joints[k];
                sum2 += e * e;
                n += 1;
            }
        }
    }
    let rms = (sum2 / n as f64).sqrt();
    // Noise 2 urad + quantisation step/sqrt(12).
    let expect = (2e-6f64.powi(2) + step * step / 12.0).sqrt();
    assert!((rms / expect - 1.0).abs() < 0.1, "rms {rms} vs {expect}");
}

#[test]
fn pairing_a_session_keeps_still_readings_and_rejects_moving_ones() {
    let s = session(40, 9);
    let mut still = 0;
    let mut moving = 0;
    let mut outliers = 0;
    let mut noise2 = 0.0;
    let mut truths = Vec::new();
    let mut p = Pairer::new(PairingConfig::default()).unwrap();
    let mut admit = Admission::new(&AdmitOptions::default()).unwrap();
    for smp in s.samples() {
        match &smp.message {
            SimMessage::Joints(js) => {
                let r = admit.joint_state(js, js.header.stamp).unwrap();
                p.push_joints(r.stamp.to_nanos(), r.joints).unwrap()
            }
            SimMessage::Reference(ps) => {
                let (kind, truth) = smp.reference.unwrap();
                let meas = nalgebra::Vector3::new(ps.point.x, ps.point.y, ps.point.z);
                match kind {
                    ReadingKind::Still => {
                        still += 1;
                        noise2 += (meas - truth).norm_squared();
                    }
                    ReadingKind::Outlier => {
                        outliers += 1;
                        assert!((meas - truth).norm() > 0.4e-3);
                    }
                    ReadingKind::Moving => moving += 1,
                }
                assert_eq!(ps.header.frame_id, "base_link");
                truths.push((smp.stamp_ns, kind, smp.true_joints));
                let r = admit.reference(ps, ps.header.stamp).unwrap();
                p.push_reference(r.sample(&ps.header.frame_id)).unwrap();
            }
        }
    }
    p.finish();
    assert!(moving > 0 && outliers > 0, "seed should exercise both");
    let sigma = (noise2 / (3.0 * still as f64)).sqrt();
    assert!((sigma / 15e-6 - 1.0).abs() < 0.25, "tracker sigma {sigma}");
    let r = p.report().clone();
    assert_eq!(r.paired as usize, still + outliers);
    assert_eq!(r.unpaired_for(Unpaired::ArmMoving) as usize, moving);
    assert_eq!(r.pending(), 0);
    let truth = *s.truth();
    for o in p.drain() {
        let (_, kind, q_true) = *truths
            .iter()
            .find(|(t, _, _)| {
                *t == match &o {
                    Outcome::Paired(pp) => pp.stamp_ns,
                    Outcome::Rejected { reference, .. } => reference.stamp_ns,
                }
            })
            .unwrap();
        match o {
            Outcome::Paired(pp) => {
                assert_ne!(kind, ReadingKind::Moving);
                for k in 0..6 {
                    assert!((pp.point.joints[k] - q_true[k]).abs() < 2e-5);
                }
                // The paired joints through the true model land near the true tip.
                let tip = model::position(&truth, &q_true);
                assert!((model::position(&truth, &pp.point.joints) - tip).norm() < 50e-6);
            }
            Outcome::Rejected { reason, .. } => {
                assert_eq!(kind, ReadingKind::Moving);
                assert_eq!(reason, Unpaired::ArmMoving);
            }
        }
    }
}

#[test]
fn poses_are_spread_and_above_the_table() {
    let s = session(50, 2);
    for q in s.poses() {
        assert!(model::position(s.truth(), q).z >= armcmm::sim::MIN_HEIGHT);
    }
    // Latin hypercube: every joint's range is covered in each decile.
    for j in 0..6 {
        let (lo, hi) = armcmm::sim::POSE_RANGES[j];
        let mut bins = [0; 10];
        for q in s.poses() {
            bins[(((q[j] - lo) / (hi - lo)) * 10.0).min(9.0) as usize] += 1;
        }
        assert!(bins.iter().all(|&b| b >= 2), "joint {j}: {bins:?}");
    }
}

#[test]
fn bad_configurations_are_refused() {
    let nominal = CalibrationFile::read(common::nominal_path())
        .unwrap()
        .params;
    for c in [
        SimConfig {
            poses: 0,
            ..SimConfig::default()
        },
        SimConfig {
            rate_hz: -1.0,
            ..SimConfig::default()
        },
        SimConfig {
            outlier_probability: 2.0,
            ..SimConfig::default()
        },
    ] {
        assert!(Session::new(&nominal, c).is_err());
    }
}
