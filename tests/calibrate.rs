//! The calibration engine through the library: recovery, identifiability, GA, outliers,
//! reproducibility.

mod common;

use armcmm::calib::{calibrate, identifiability, Method, Options};
use armcmm::{model, CalibrationFile, ControlPoint, Joints, Params};
use rand::{Rng, SeedableRng};

fn nominal() -> CalibrationFile {
    CalibrationFile::read(common::nominal_path()).expect("nominal geometry")
}

/// A true geometry: nominal plus errors uniform in `fraction` of each search half-width.
fn truth(nom: &CalibrationFile, fraction: f64, seed: u64) -> Params {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut p = nom.params;
    for (v, r) in p.0.iter_mut().zip(nom.search_range.iter()) {
        *v += r * fraction * rng.gen_range(-1.0..1.0);
    }
    p
}

fn poses(n: usize, seed: u64) -> Vec<Joints> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-3.1..3.1)))
        .collect()
}

fn points(truth: &Params, poses: &[Joints]) -> Vec<ControlPoint> {
    poses
        .iter()
        .map(|q| ControlPoint {
            joints: *q,
            reference: model::position(truth, q),
        })
        .collect()
}

fn held_out_rms(p: &Params, truth: &Params) -> f64 {
    armcmm::calib::rms(p, &points(truth, &poses(200, 999)))
}

#[test]
fn lm_recovers_noise_free_100() {
    let nom = nominal();
    let t = truth(&nom, 0.5, 1);
    let pts = points(&t, &poses(100, 2));
    let opts = Options {
        method: Method::Lm,
        ..Options::default()
    };
    let r = calibrate(&nom, &pts, &opts, &mut |_| true).expect("calibrates");
    assert!(r.rms_before > 1e-3, "nominal is off: {}", r.rms_before);
    assert!(r.rms_after < 1e-9, "training {}", r.rms_after);
    assert!(r.rms_validation < 1e-9, "cv {}", r.rms_validation);
    assert!(held_out_rms(&r.params, &t) < 1e-9);
    let id = identifiability(&nom.params, &pts, 1e-8).expect("svd");
    assert_eq!(id.rank, r.identifiability.rank);
}
