//! The main job, offline: calibrate the shipped calibration bag, then judge the result on
//! the shipped measurement bag (other poses, same arm) against the truth files.

use crate::support::common;

use armcmm::bag::{pair_bag, BagReader, PairingTopics};
use armcmm::calib::{calibrate, Options};
use armcmm::ingest::AdmitOptions;
use armcmm::pairing::{control_points, PairingConfig};
use armcmm::sim::POSE_RANGES;
use armcmm::{model, CalibrationFile, ControlPoint, Params, N_PARAMS};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};

fn bag(name: &str) -> std::path::PathBuf {
    common::repo().join("bags").join(name)
}

fn points(name: &str) -> Vec<ControlPoint> {
    let reader = BagReader::open(bag(name)).unwrap();
    let p = pair_bag(
        &reader,
        &PairingTopics::default(),
        &PairingConfig::default(),
        &AdmitOptions::offline(),
    )
    .unwrap();
    assert!(p.scan.damage.is_empty());
    control_points(&p.outcomes)
}

/// RMS over the points of |model(params, q) - truth(q)| (m): the model's own error,
/// without the tracker's noise.
fn rms_vs_truth(params: &Params, truth: &Params, pts: &[ControlPoint]) -> f64 {
    let s: f64 = pts
        .iter()
        .map(|p| {
            (model::position(params, &p.joints) - model::position(truth, &p.joints)).norm_squared()
        })
        .sum();
    (s / pts.len() as f64).sqrt()
}

/// RMS over the points of |model(params, q) - tracker reading| (m), gross outliers
/// (over 0.3 mm from the truth) left out as the truth file lists them.
fn rms_vs_tracker(params: &Params, truth: &Params, pts: &[ControlPoint]) -> (f64, usize) {
    let good: Vec<_> = pts
        .iter()
        .filter(|p| (model::position(truth, &p.joints) - p.reference).norm() < 0.3e-3)
        .collect();
    let s: f64 = good
        .iter()
        .map(|p| (model::position(params, &p.joints) - p.reference).norm_squared())
        .sum();
    ((s / good.len() as f64).sqrt(), pts.len() - good.len())
}

#[test]
fn calibrating_the_calibration_bag_brings_the_measurement_error_to_the_tracker_noise() {
    let nominal = CalibrationFile::read(common::nominal_path()).unwrap();
    let truth = CalibrationFile::read(bag("calibration.truth.yaml")).unwrap();
    let truth_meas = CalibrationFile::read(bag("measurement.truth.yaml")).unwrap();
    assert_eq!(
        truth.params, truth_meas.params,
        "both sessions are of one arm"
    );
    let sigma = truth.metadata["simulation"]["tracker_noise_m"]
        .as_f64()
        .unwrap();
    let outliers = truth.metadata["session"]["outlier_stamps_ns"]
        .as_sequence()
        .unwrap()
        .len();

    let cal_pts = points("calibration.mcap");
    let meas_pts = points("measurement.mcap");
    let report = calibrate(&nominal, &cal_pts, &Options::default(), &mut |_| true).unwrap();
    assert!(report.outliers.len() >= outliers, "{:?}", report.outliers);
    let cal = report.params;

    // Held-out: the measurement session's poses, against the truth and the tracker.
    let before = rms_vs_truth(&nominal.params, &truth.params, &meas_pts);
    let after = rms_vs_truth(&cal, &truth.params, &meas_pts);
    let (tracker_before, _) = rms_vs_tracker(&nominal.params, &truth.params, &meas_pts);
    let (tracker_after, n_out) = rms_vs_tracker(&cal, &truth.params, &meas_pts);
    // 3D noise floor of a tracker reading.
    let floor = sigma * 3f64.sqrt();
    eprintln!(
        "measurement bag: nominal {:.1} um vs truth ({:.1} um vs tracker); calibrated {:.2} um vs truth, \
         {:.2} um vs tracker (floor {:.1} um, {n_out} outliers left out)",
        before * 1e6, tracker_before * 1e6, after * 1e6, tracker_after * 1e6, floor * 1e6
    );
    assert!(
        before > 1e-3,
        "the nominal model is millimetres off: {before}"
    );
    assert!(
        after < 0.5 * floor,
        "calibrated model error {after} vs tracker floor {floor}"
    );
    assert!(tracker_after < 1.3 * floor && tracker_after > 0.7 * floor);

    // Over the whole joint space (poses of neither session), positions agree.
    let mut rng = rand::rngs::StdRng::seed_from_u64(99);
    let mut s2 = 0.0;
    let n = 2000;
    for _ in 0..n {
        let q = std::array::from_fn(|j| rng.gen_range(POSE_RANGES[j].0..POSE_RANGES[j].1));
        s2 += (model::position(&cal, &q) - model::position(&truth.params, &q)).norm_squared();
    }
    let workspace = (s2 / n as f64).sqrt();
    eprintln!(
        "random poses: calibrated vs truth {:.2} um RMS",
        workspace * 1e6
    );
    assert!(workspace < floor, "{workspace}");

    // Identifiable combinations within their expected uncertainty: for a least-squares
    // estimate, (p - p_true)' J'J (p - p_true) / sigma^2 ~ chi^2(rank) over the fitted
    // points; J'J is blind to the unidentifiable directions, which are not compared.
    let used: Vec<&ControlPoint> = cal_pts
        .iter()
        .enumerate()
        .filter(|(i, _)| !report.outliers.contains(i))
        .map(|(_, p)| p)
        .collect();
    let mut j = DMatrix::<f64>::zeros(3 * used.len(), N_PARAMS);
    for (k, p) in used.iter().enumerate() {
        let (_, jk) = model::position_and_jacobian(&truth.params, &p.joints);
        j.view_mut((3 * k, 0), (3, N_PARAMS)).copy_from(&jk);
    }
    let delta = DVector::from_iterator(
        N_PARAMS,
        (0..N_PARAMS).map(|i| cal.0[i] - truth.params.0[i]),
    );
    let chi2 = (&j * &delta).norm_squared() / (sigma * sigma);
    let rank = report.identifiability.rank;
    eprintln!("identifiable combinations: chi2 {chi2:.1} on {rank} dof");
    assert_eq!(rank, 18);
    // chi^2(18): 99.9% quantile 42.3.
    assert!(chi2 < 42.3, "chi2 {chi2}");
}
