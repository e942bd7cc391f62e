//! The batch model API against the scalar model (itself checked against independent
//! vectors and central differences in `model.rs`), and its `sin_cos` against the C
//! library's.

use crate::support::common;

use armcmm::model::batch::{
    jacobian_index, positions, positions_and_jacobians, sin_cos_columns, Jacobians, JointColumns,
    Positions,
};
use armcmm::model::{position, position_and_jacobian};
use armcmm::{CalibrationFile, Joints, Params, N_PARAMS};
use rand::{Rng, SeedableRng};

fn nominal() -> Params {
    CalibrationFile::read(common::nominal_path())
        .expect("nominal")
        .params
}

fn random_poses(n: usize, seed: u64) -> Vec<Joints> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-7.0..7.0)))
        .collect()
}

/// Each of the two `sin_cos` is within 1 ulp of the true value, so they differ by at most
/// 2 ulp of 1: 2 · 2^-52 ≈ 4.4e-16.
const SIN_COS_TOL: f64 = 2.0 * f64::EPSILON;

/// A position is a sum of about a dozen terms `length · product of sines and cosines`,
/// lengths up to ~0.6 m (1.5 m in all): each unit-value difference of 4.4e-16 moves it by
/// at most 1.5 m · 4.4e-16 per angle, six angles: ~4e-15 m. Tolerance 2.5x that.
const POSITION_TOL: f64 = 1e-14;

#[test]
fn sin_cos_agrees_with_the_c_library_everywhere_it_is_used() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let mut x: Vec<f64> = (0..20_000).map(|_| rng.gen_range(-10.0..10.0)).collect();
    x.extend((0..2000).map(|_| rng.gen_range(-1e5..1e5)));
    // Quadrant boundaries and their neighbours, where the reduction matters most.
    for k in -200..=200 {
        let b = k as f64 * std::f64::consts::FRAC_PI_4;
        let up = f64::from_bits(b.to_bits() + 1);
        x.extend([b, up, b + 1e-9, b - 1e-9]);
    }
    x.extend([0.0, -0.0, 1e-300, -1e-300, 1e5, -1e5]);
    let (mut s, mut c) = (Vec::new(), Vec::new());
    sin_cos_columns(&x, &mut s, &mut c);
    for (i, v) in x.iter().enumerate() {
        let (ws, wc) = v.sin_cos();
        assert!(
            (s[i] - ws).abs() <= SIN_COS_TOL && (c[i] - wc).abs() <= SIN_COS_TOL,
            "sin_cos({v:e}) = ({:e}, {:e}), libm ({ws:e}, {wc:e})",
            s[i],
            c[i]
        );
    }
}

#[test]
fn sin_cos_beyond_the_polynomial_range_is_the_c_library_s() {
    let x = [
        1e6,
        -3.5e7,
        1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
    ];
    let (mut s, mut c) = (Vec::new(), Vec::new());
    sin_cos_columns(&x, &mut s, &mut c);
    for (i, v) in x.iter().enumerate() {
        let (ws, wc) = v.sin_cos();
        assert!(
            s[i].to_bits() == ws.to_bits() || (s[i].is_nan() && ws.is_nan()),
            "sin({v})"
        );
        assert!(
            c[i].to_bits() == wc.to_bits() || (c[i].is_nan() && wc.is_nan()),
            "cos({v})"
        );
    }
}

#[test]
fn positions_and_jacobians_match_the_scalar_model_for_every_batch_size() {
    let p = nominal();
    let mut out = Positions::new();
    let mut out_j = Positions::new();
    let mut jac = Jacobians::new();
    // Sizes around the block width, so full and partial blocks are both covered; the
    // buffers are reused from size to size, so stale values would show.
    for n in [1usize, 7, 8, 9, 16, 17, 1000, 3, 0] {
        let poses = random_poses(n, n as u64);
        let cols = JointColumns::from_poses(&poses);
        assert_eq!(cols.len(), n);
        positions(&p, &cols, &mut out);
        positions_and_jacobians(&p, &cols, &mut out_j, &mut jac);
        assert_eq!(out.len(), n);
        assert_eq!(jac.len(), 72 * n);
        for (i, q) in poses.iter().enumerate() {
            let (want, want_j) = position_and_jacobian(&p, q);
            assert_eq!(position(&p, q), want);
            for k in 0..3 {
                let got = out.get(i)[k];
                assert!(
                    (got - want[k]).abs() <= POSITION_TOL,
                    "n {n} pose {i} coordinate {k}: batch {got}, scalar {}",
                    want[k]
                );
                assert_eq!(
                    out_j.get(i)[k],
                    got,
                    "positions with and without the Jacobian"
                );
                for c in 0..N_PARAMS {
                    let g = jac[jacobian_index(c, k, i, n)];
                    assert!(
                        (g - want_j[(k, c)]).abs() <= POSITION_TOL,
                        "n {n} pose {i} d{k}/dp{c}: batch {g}, scalar {}",
                        want_j[(k, c)]
                    );
                }
            }
        }
    }
}

#[test]
fn parameters_that_do_not_enter_have_exactly_zero_columns() {
    let p = nominal();
    let n = 37;
    let cols = JointColumns::from_poses(&random_poses(n, 5));
    let mut out = Positions::new();
    let mut jac = Jacobians::new();
    positions_and_jacobians(&p, &cols, &mut out, &mut jac);
    assert_eq!(jac.poses(), n);
    assert_eq!(jac.get(0, 0, n), None, "a pose past the last");
    assert_eq!(jac.get(24, 0, 0), None, "a parameter past the last");
    assert_eq!(jac.get(0, 3, 0), None, "a coordinate past z");
    assert!(jac.iter().all(|v| v.is_finite()));
    for c in [0usize, 8, 20, 23] {
        for k in 0..3 {
            for i in 0..n {
                assert_eq!(jac.get(c, k, i).map(f64::to_bits), Some(0), "column {c}");
            }
        }
    }
}

#[test]
fn a_reused_jacobian_is_the_same_as_a_fresh_one() {
    // The constant entries are kept from call to call while the number of poses stays
    // the same; every other entry is rewritten. Sizes cover full and partial blocks,
    // chunks, and a chunk that goes scalar.
    let p = nominal();
    let (mut out, mut reused) = (Positions::new(), Jacobians::new());
    for (n, seed) in [
        (37usize, 1u64),
        (37, 2),
        (300, 3),
        (300, 4),
        (9, 5),
        (0, 6),
        (37, 7),
    ] {
        let mut poses = random_poses(n, seed);
        if seed == 4 {
            poses[10][1] = 3e6; // the first chunk of 256 poses goes pose by pose
        }
        let cols = JointColumns::from_poses(&poses);
        positions_and_jacobians(&p, &cols, &mut out, &mut reused);
        let mut fresh = Jacobians::new();
        positions_and_jacobians(&p, &cols, &mut Positions::new(), &mut fresh);
        assert_eq!(reused.poses(), n);
        assert_eq!(reused.len(), 72 * n);
        for (i, (a, b)) in reused.iter().zip(fresh.iter()).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "n {n}, seed {seed}, entry {i}");
        }
    }
}

#[test]
fn angles_out_of_range_fall_back_to_the_scalar_model_exactly() {
    let p = nominal();
    // Kernels work in chunks of 256 poses: the first holds both bad poses and goes scalar.
    let n = 300;
    let mut poses = random_poses(n, 9);
    poses[3][2] = 2e6; // far beyond the polynomial's range
    poses[12][0] = f64::NAN;
    let cols = JointColumns::from_poses(&poses);
    let (mut out, mut out_j, mut jac) = (Positions::new(), Positions::new(), Jacobians::new());
    positions(&p, &cols, &mut out);
    positions_and_jacobians(&p, &cols, &mut out_j, &mut jac);
    for i in 0..8 {
        let (want, want_j) = position_and_jacobian(&p, &poses[i]);
        for k in 0..3 {
            assert_eq!(out.get(i)[k].to_bits(), want[k].to_bits(), "pose {i}");
            assert_eq!(out_j.get(i)[k].to_bits(), want[k].to_bits(), "pose {i}");
            for c in 0..N_PARAMS {
                assert_eq!(
                    jac[jacobian_index(c, k, i, n)].to_bits(),
                    want_j[(k, c)].to_bits()
                );
            }
        }
    }
    // theta0 = NaN: x and y are NaN (z does not depend on theta0), as in the scalar model.
    let want = position(&p, &poses[12]);
    assert!(out.get(12)[0].is_nan() && out.get(12)[1].is_nan() && want.x.is_nan());
    assert_eq!(out.get(12)[2].to_bits(), want.z.to_bits());
    // The chunk without such angles is unaffected.
    let want = position(&p, &poses[n - 1]);
    assert!((out.get(n - 1)[0] - want.x).abs() <= POSITION_TOL);
}

#[test]
fn joint_columns_round_trip_poses() {
    let poses = random_poses(11, 3);
    let mut cols = JointColumns::with_capacity(4);
    cols.extend(&poses);
    for (i, q) in poses.iter().enumerate() {
        assert_eq!(cols.pose(i), *q);
    }
    assert_eq!(cols.column(2)[5], poses[5][2]);
    cols.assign(&poses[..2]);
    assert_eq!(cols.len(), 2);
    cols.clear();
    assert!(cols.is_empty());
}
