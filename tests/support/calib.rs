//! A simulated arm for the calibration tests (and the calibration benchmark): a true
//! geometry near the nominal one, random poses, noise, the files of a set-up, and the
//! frame-free comparison of two arms.
#![allow(dead_code)]

use armcmm::{model, CalibrationFile, ControlPoint, Joints, Params};
use rand::{Rng, SeedableRng};

/// A true geometry: nominal plus errors uniform in `fraction` of each search half-width.
pub fn truth(nom: &CalibrationFile, fraction: f64, seed: u64) -> Params {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut p = nom.params;
    for (v, r) in p.0.iter_mut().zip(nom.search_range.iter()) {
        *v += r * fraction * rng.gen_range(-1.0..1.0);
    }
    p
}

/// `n` poses uniform over (almost) every joint's full circle.
pub fn poses(n: usize, seed: u64) -> Vec<Joints> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-3.1..3.1)))
        .collect()
}

/// Control points of `truth` at `poses`, with uniform noise of half-width `noise` (m).
pub fn points(truth: &Params, poses: &[Joints], noise: f64, seed: u64) -> Vec<ControlPoint> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    poses
        .iter()
        .map(|q| {
            let mut p = model::position(truth, q);
            if noise > 0.0 {
                for k in 0..3 {
                    p[k] += rng.gen_range(-noise..noise);
                }
            }
            ControlPoint {
                joints: *q,
                reference: p,
            }
        })
        .collect()
}

/// Writes control points as CSV.
pub fn write_points(path: &std::path::Path, pts: &[ControlPoint]) {
    let f = std::fs::File::create(path).expect("create csv");
    armcmm::csv::write_control_points(std::io::BufWriter::new(f), pts).expect("write csv");
}

/// Joint limits with the elbow (joint 4) on one side, as an operator holds an arm whose
/// elbow cannot pass straight, and as the reference's pose sampler keeps it.
pub fn elbow_limits() -> armcmm::params::JointLimits {
    armcmm::params::JointLimits([
        (-2.9, 2.9),
        (-1.4, 1.4),
        (-2.9, 2.9),
        (0.15 * std::f64::consts::PI, 0.9 * std::f64::consts::PI),
        (-2.9, 2.9),
        (-2.0, 2.0),
    ])
}

/// RMS distance (m) between two arms' predictions at `poses` after the best rigid
/// alignment.
pub fn frame_free(a: &Params, b: &Params, poses: &[Joints]) -> f64 {
    let pa: Vec<_> = poses.iter().map(|q| model::position(a, q)).collect();
    let pb: Vec<_> = poses.iter().map(|q| model::position(b, q)).collect();
    let (r, t) = armcmm::calib::setup::kabsch(&pa, &pb).expect("kabsch");
    let ss: f64 = pa
        .iter()
        .zip(&pb)
        .map(|(p, q)| (r * p + t - q).norm_squared())
        .sum();
    (ss / pa.len() as f64).sqrt()
}

/// Writes cone-seat touches as the CSV `armcmm calibrate --seats` reads.
pub fn write_seats(path: &std::path::Path, touches: &[armcmm::observation::SeatTouch]) {
    let f = std::fs::File::create(path).expect("create seats csv");
    armcmm::csv::write_seat_touches(f, touches).expect("write seats csv");
}

/// Writes ball-bar placements as the CSV `armcmm calibrate --lengths` reads.
pub fn write_bars(path: &std::path::Path, bars: &[armcmm::observation::BarPlacement]) {
    let f = std::fs::File::create(path).expect("create lengths csv");
    armcmm::csv::write_bar_placements(f, bars).expect("write lengths csv");
}
