//! The pair-unit forward kinematics of MODEL.md and its analytic Jacobian (the paper's L).
//!
//! Pair unit (frame i-1 to frame i):
//! `T = Trans(0, -r, d) · Rot(Z, theta) · Trans(a, -s, 0) · Rot(X, alpha)`;
//! base: `T0` with `theta0`, `r0`, `a0`; probe `P = T0 · T01 · T12 · T23 · (0,0,0,1)`,
//! with `alpha3 = 0`. Each model angle is its encoder reading plus its zero offset.
//!
//! The position is built from the probe outwards (each unit maps a point of its own frame
//! into the previous one), so it costs six `sin_cos` calls and a few dozen flops. The
//! Jacobian is exact: each unit's parameters act on the point in its own frame, and the
//! derivative is rotated into the base frame by the product of the preceding rotations.

use crate::params::{idx, Joints, Params, N_PARAMS};
use nalgebra::{SMatrix, Vector3};

/// The 3×24 Jacobian of the probe position (m) with respect to the parameters
/// (m/m for lengths, m/rad for angles), columns in paper order.
pub type Jacobian = SMatrix<f64, 3, N_PARAMS>;

/// Sines and cosines of the six model angles of one pose.
#[derive(Clone, Copy)]
struct Angles {
    /// (sin, cos) of theta0..theta3 (model angles, offsets included).
    theta: [(f64, f64); 4],
    /// (sin, cos) of alpha1, alpha2.
    alpha: [(f64, f64); 2],
}

#[inline(always)]
fn angles(p: &Params, q: &Joints) -> Angles {
    Angles {
        theta: [
            (q[0] + p.theta_offset(0)).sin_cos(),
            (q[1] + p.theta_offset(1)).sin_cos(),
            (q[3] + p.theta_offset(2)).sin_cos(),
            (q[5] + p.theta_offset(3)).sin_cos(),
        ],
        alpha: [
            (q[2] + p.alpha_offset(1)).sin_cos(),
            (q[4] + p.alpha_offset(2)).sin_cos(),
        ],
    }
}

/// `Rot(X, alpha) · v` given (sin, cos) of alpha.
#[inline(always)]
fn rot_x((sa, ca): (f64, f64), v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, ca * v.y - sa * v.z, sa * v.y + ca * v.z)
}

/// `Rot(Z, theta) · v` given (sin, cos) of theta.
#[inline(always)]
fn rot_z((st, ct): (f64, f64), v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(ct * v.x - st * v.y, st * v.x + ct * v.y, v.z)
}

/// A pair unit applied to a point `q` of its own frame: returns the point in the previous
/// frame, and the intermediate vectors the Jacobian needs.
struct UnitStep {
    /// The point in the previous frame (m).
    out: Vector3<f64>,
    /// `Rot(X, alpha) · q` (m).
    u: Vector3<f64>,
}

#[inline(always)]
fn unit_step(p: &Params, i: usize, th: (f64, f64), al: (f64, f64), q: Vector3<f64>) -> UnitStep {
    let u = rot_x(al, q);
    let w = rot_z(th, Vector3::new(p.a(i) + u.x, u.y - p.s(i), u.z));
    let out = Vector3::new(w.x, w.y - p.r(i), w.z + p.d(i));
    UnitStep { out, u }
}

/// The probe tip in the frame of link 2 (the origin of frame 3 mapped by `T23`, alpha3 = 0).
#[inline(always)]
fn tip_in_frame2(p: &Params, (st, ct): (f64, f64)) -> Vector3<f64> {
    Vector3::new(
        p.a(3) * ct + p.s(3) * st,
        p.a(3) * st - p.s(3) * ct - p.r(3),
        p.d(3),
    )
}

/// The base transform `T0` applied to a point of frame 0.
#[inline(always)]
fn base(p: &Params, (s0, c0): (f64, f64), q: Vector3<f64>) -> Vector3<f64> {
    let r0 = p.r(0);
    Vector3::new(
        -r0 * c0 + s0 * q.y + c0 * q.z,
        -r0 * s0 - c0 * q.y + s0 * q.z,
        p.a(0) + q.x,
    )
}

/// Probe tip position in the base frame (m) for encoder readings `q` (rad).
#[inline]
pub fn position(p: &Params, q: &Joints) -> Vector3<f64> {
    let g = angles(p, q);
    let p2 = tip_in_frame2(p, g.theta[3]);
    let p1 = unit_step(p, 2, g.theta[2], g.alpha[1], p2).out;
    let p0 = unit_step(p, 1, g.theta[1], g.alpha[0], p1).out;
    base(p, g.theta[0], p0)
}

/// Probe tip position (m) and its Jacobian with respect to the 24 parameters.
///
/// Columns of parameters that do not enter the position (d0, s0, alpha_offset0,
/// alpha_offset3) are exactly zero.
#[inline]
pub fn position_and_jacobian(p: &Params, q: &Joints) -> (Vector3<f64>, Jacobian) {
    let mut j = Jacobian::zeros();
    let pos = position_and_jacobian_into(p, q, &mut j);
    (pos, j)
}

/// As [`position_and_jacobian`], writing the Jacobian into `j` (every entry is set).
#[inline]
pub fn position_and_jacobian_into(p: &Params, q: &Joints, j: &mut Jacobian) -> Vector3<f64> {
    let g = angles(p, q);
    let p2 = tip_in_frame2(p, g.theta[3]);
    let step2 = unit_step(p, 2, g.theta[2], g.alpha[1], p2);
    let step1 = unit_step(p, 1, g.theta[1], g.alpha[0], step2.out);
    let pos = base(p, g.theta[0], step1.out);

    let mut cols = [Vector3::zeros(); N_PARAMS];
    // Base: r0, a0, theta_offset0 (a rotation about the base Z axis). d0, s0 and
    // alpha_offset0 do not enter and stay zero.
    let (s0, c0) = g.theta[0];
    cols[idx::R] = Vector3::new(-c0, -s0, 0.0);
    cols[idx::A] = Vector3::new(0.0, 0.0, 1.0);
    cols[idx::THETA] = Vector3::new(-pos.y, pos.x, 0.0);

    // Columns of the rotation from frame 0 to the base frame.
    let mut rot = [
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(s0, -c0, 0.0),
        Vector3::new(c0, s0, 0.0),
    ];
    // Units 1..3. With R the rotation of the unit's starting frame and M = R·Rot(Z, theta)
    // (columns m0, m1, m2): d moves along m2, r along -R·y, a along m0, s along -m1;
    // theta turns v = (a, -s, 0) + u about Z: M·(-v_y, v_x, 0); alpha turns
    // u = Rot(X, alpha)·q about X: M·(0, -u_z, u_y).
    let units = [
        (1usize, g.theta[1], Some((g.alpha[0], step1.u))),
        (2usize, g.theta[2], Some((g.alpha[1], step2.u))),
        (3usize, g.theta[3], None),
    ];
    for (i, (st, ct), twist) in units {
        let m0 = rot[0] * ct + rot[1] * st;
        let m1 = rot[1] * ct - rot[0] * st;
        let m2 = rot[2];
        let u = twist.map_or(Vector3::zeros(), |(_, u)| u);
        let (vx, vy) = (p.a(i) + u.x, u.y - p.s(i));
        cols[idx::D + i] = m2;
        cols[idx::R + i] = -rot[1];
        cols[idx::A + i] = m0;
        cols[idx::S + i] = -m1;
        cols[idx::THETA + i] = m1 * vx - m0 * vy;
        if let Some(((sa, ca), u)) = twist {
            cols[idx::ALPHA + i] = m2 * u.y - m1 * u.z;
            rot = [m0, m1 * ca + m2 * sa, m2 * ca - m1 * sa];
        }
        // Unit 3: the probe is its frame's origin, so alpha3 does not enter.
    }
    for (c, v) in cols.iter().enumerate() {
        j.fixed_view_mut::<3, 1>(0, c).copy_from(v);
    }
    pos
}

/// The full homogeneous chain by 4×4 matrix products, exactly as MODEL.md prints it.
///
/// Slow; kept as an independent reference for tests of [`position`].
#[rustfmt::skip]
pub fn position_by_matrices(p: &Params, q: &Joints) -> Vector3<f64> {
    use nalgebra::Matrix4;
    let unit = |r: f64, d: f64, th: f64, a: f64, s: f64, al: f64| {
        let (st, ct) = th.sin_cos();
        let (sa, ca) = al.sin_cos();
        Matrix4::new(
            ct, -st * ca, st * sa, a * ct + s * st,
            st, ct * ca, -ct * sa, a * st - s * ct - r,
            0.0, sa, ca, d,
            0.0, 0.0, 0.0, 1.0,
        )
    };
    let t0 = q[0] + p.theta_offset(0);
    let (s0, c0) = t0.sin_cos();
    let base = Matrix4::new(
        0.0, s0, c0, -p.r(0) * c0,
        0.0, -c0, s0, -p.r(0) * s0,
        1.0, 0.0, 0.0, p.a(0),
        0.0, 0.0, 0.0, 1.0,
    );
    let m = base
        * unit(p.r(1), p.d(1), q[1] + p.theta_offset(1), p.a(1), p.s(1), q[2] + p.alpha_offset(1))
        * unit(p.r(2), p.d(2), q[3] + p.theta_offset(2), p.a(2), p.s(2), q[4] + p.alpha_offset(2))
        * unit(p.r(3), p.d(3), q[5] + p.theta_offset(3), p.a(3), p.s(3), 0.0);
    Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)])
}
