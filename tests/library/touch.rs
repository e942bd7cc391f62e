//! Touch simulation: inverse kinematics puts the probe centre on cone seats and ball-bar
//! ends in many articulations within the joint limits.

use crate::support::common;

use armcmm::sim::touch::{self, IK_TOLERANCE};
use armcmm::{model, CalibrationFile};
use nalgebra::Vector3;
use rand::SeedableRng;

#[test]
fn seat_touches_share_their_seat_within_the_scatter() {
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let limits = crate::support::calib::elbow_limits();
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    let seats = touch::seat_positions(&nom.params, 6, &limits, &mut rng);
    for (i, a) in seats.iter().enumerate() {
        for b in &seats[i + 1..] {
            assert!((a - b).norm() >= 0.1);
        }
    }
    // Exact touches: every probe centre on its seat.
    let exact = touch::seat_touches(&nom.params, &seats, 10, 0.0, &limits, &mut rng).unwrap();
    assert_eq!(exact.len(), 60);
    for t in &exact {
        let k: usize = t.seat[1..].parse::<usize>().unwrap() - 1;
        assert!((model::position(&nom.params, &t.joints) - seats[k]).norm() <= IK_TOLERANCE);
        assert!(limits.contains(&t.joints), "{:?}", t.joints);
    }
    // With a 3 µm scatter: the spread about the seat is the scatter (RMS distance of a 3D
    // normal is sqrt(3)·3 µm = 5.2 µm; 60 touches estimate it to about ±10 %).
    let noisy = touch::seat_touches(&nom.params, &seats, 10, 3e-6, &limits, &mut rng).unwrap();
    let ms: f64 = noisy
        .iter()
        .map(|t| {
            let k: usize = t.seat[1..].parse::<usize>().unwrap() - 1;
            (model::position(&nom.params, &t.joints) - seats[k]).norm_squared()
        })
        .sum::<f64>()
        / noisy.len() as f64;
    let rms = ms.sqrt();
    assert!((3.5e-6..7.5e-6).contains(&rms), "{rms}");
}

#[test]
fn bar_ends_are_the_length_apart() {
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let limits = nom.limits();
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let (obs, bars) = touch::bar_placements(&nom.params, 0.8, 8, 0.0, &limits, &mut rng).unwrap();
    assert_eq!(obs.len(), 8);
    let mut dirs: Vec<Vector3<f64>> = Vec::new();
    for (o, b) in obs.iter().zip(&bars) {
        let pa = model::position(&nom.params, &o.a);
        let pb = model::position(&nom.params, &o.b);
        assert!(((pa - pb).norm() - 0.8).abs() <= 3.0 * IK_TOLERANCE);
        assert!((pa - b.a).norm() <= IK_TOLERANCE && (pb - b.b).norm() <= IK_TOLERANCE);
        assert!(limits.contains(&o.a) && limits.contains(&o.b));
        dirs.push((b.b - b.a).normalize());
    }
    // Placements in different orientations.
    let least = dirs
        .iter()
        .skip(1)
        .map(|d| d.dot(&dirs[0]).abs())
        .fold(1.0, f64::min);
    assert!(least < 0.9, "{least}");
    assert!(touch::bar_placement(&nom.params, f64::NAN, &limits, &mut rng).is_err());
}
