//! The pair-unit forward kinematics of the arm and its analytic Jacobian (the paper's L).
//!
//! # Units and frames
//!
//! SI throughout (REP 103): lengths in metres, angles in radians, in files, messages and on
//! the command line (the paper's own figures are in millimetres). The base frame
//! (`base_link` in the node and the bags) has its Z axis up along the axis of joint 0 and
//! its origin where that axis meets the base plate. The probe position is the probe tip's
//! centre in that frame.
//!
//! # The pair unit
//!
//! Two neighbouring links, i-1 and i, are joined by joint i. Each link's centre line is
//! perpendicular to the joint axis but skew to it. Frame i has its origin on link i's
//! centre line at the foot of the common perpendicular with the next joint axis, X along
//! the centre line, Z along the next joint axis and Y = Z × X. Going from frame i-1 to
//! frame i takes six numbers: the two common-perpendicular lengths `r` and `s`, the joint
//! thickness `d`, the joint angle `theta`, the link length `a` and the link's own twist
//! about its centre line, `alpha`:
//!
//! ```text
//! T(i-1,i) = Trans(0, -r, d) · Rot(Z, theta) · Trans(a, -s, 0) · Rot(X, alpha)
//!
//!          | cθ  -sθ·cα   sθ·sα   a·cθ + s·sθ     |
//!        = | sθ   cθ·cα  -cθ·sα   a·sθ - s·cθ - r |
//!          | 0    sα      cα      d               |
//!          | 0    0       0       1               |
//! ```
//!
//! The base transform takes `theta0`, `r0` and `a0`:
//!
//! ```text
//!      | 0   sθ0   cθ0   -r0·cθ0 |
//! T0 = | 0  -cθ0   sθ0   -r0·sθ0 |
//!      | 1   0     0      a0     |
//!      | 0   0     0      1      |
//! ```
//!
//! and the probe is the origin of frame 3:
//! `P = T0 · T(0,1) · T(1,2) · T(2,3) · (0, 0, 0, 1)ᵀ`, with `alpha3 = 0` (the last link
//! has no twist encoder).
//!
//! # Corrections to the paper
//!
//! - The paper's product formula for the pair unit, printed above its matrix, writes the
//!   thickness shift as `Trans(0, 0, -d)` and applies the `s` shift before the rotation
//!   about Z. Its text and its matrix both disagree with that formula; this crate follows
//!   the matrix (the product written above), which is the one consistent reading.
//! - The paper's least-squares step `(LᵀL)⁻¹ Lᵀ ΔQ` is singular as printed, because the
//!   24 parameters are not all identifiable (below). The calibration engine
//!   ([`crate::calib`]) solves in the identifiable subspace instead.
//! - The paper simulates in millimetres; everything here is metres.
//!
//! # Parameters and encoders
//!
//! 24 parameters in the paper's order ([`crate::params::PARAM_NAMES`]): `d0..d3`,
//! `r0..r3`, `s0..s3`, `a0..a3`, `theta_offset0..3`, `alpha_offset0..3`. Six encoders, in
//! this order ([`crate::params::JOINT_NAMES`]): `theta0, theta1, alpha1, theta2, alpha2,
//! theta3`. Every angle of the model is its encoder reading plus that angle's zero
//! offset: `theta(i) = q + theta_offset(i)`, `alpha(i) = q + alpha_offset(i)`.
//!
//! # What the probe positions can determine
//!
//! - `d0`, `s0`, `alpha_offset0` and `alpha_offset3` do not enter the probe position at
//!   all: their Jacobian columns are exactly zero.
//! - Of the 20 that enter, only 18 combinations are identifiable from probe positions.
//!   `d1` and `r0` move the probe along the same line (joint 1's thickness and the base
//!   offset), so one direction in (`d1`, `r0`) is not seen; the engine names it
//!   `d1 + r0`. And the probe offset (`a3`, `s3`) and the zero of `theta3` enter only as
//!   the vector `(a3, -s3)` turned by `theta_offset3`, so turning that vector a little and
//!   changing its components to match is not seen either: the direction
//!   `δs3 = 1, δa3 = -s3/a3, δtheta_offset3 = 1/a3`, named
//!   `s3 - 0.166667*a3 + 6.666667*theta_offset3` for `a3 = 0.15 m`, `s3 = 0.025 m`.
//! - So the Jacobian stacked over generic poses has rank 18 of 24. The engine finds these
//!   directions numerically from the Jacobian ([`crate::calib::identifiability`]), with no
//!   list in the code, holds them at their nominal values and names them in its report
//!   and in every calibration file it writes (`unidentifiable_held_at_nominal`).
//!
//! # Accuracy and cost
//!
//! The position is built from the probe outwards (each unit maps a point of its own frame
//! into the previous one), so it costs six `sin_cos` calls and a few dozen flops. The
//! Jacobian is exact: each unit's parameters act on the point in its own frame, and the
//! derivative is rotated into the base frame by the product of the preceding rotations.
//! Tests check the position against [`position_by_matrices`] (the 4×4 product above) and
//! against forward-kinematics cases computed by an independent implementation
//! (`tests/data/fk.json`, to 1e-12 m), and the Jacobian against central differences.

use crate::params::{idx, Joints, Params, N_PARAMS};
use nalgebra::{SMatrix, Vector3};

/// The 3×24 Jacobian of the probe position (m) with respect to the parameters
/// (m/m for lengths, m/rad for angles), columns in paper order.
pub type Jacobian = SMatrix<f64, 3, N_PARAMS>;

/// The number type the model is computed in: `f64` for one pose, a vector of poses for
/// [`batch`]. The same code, in the same order of operations, serves both.
pub(crate) trait Lanes:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Neg<Output = Self>
{
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// `(sin, cos)` of every lane (rad).
    fn sin_cos(self) -> (Self, Self);
    /// `self · a + b`: fused (one rounding) in the batch kernels, `self * a + b` for one
    /// pose, so the scalar model keeps its plain IEEE operations.
    fn mul_add(self, a: Self, b: Self) -> Self;
}

impl Lanes for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        self * a + b
    }
}

/// Where the Jacobian columns go as they are computed.
pub(crate) trait Columns<T> {
    /// Sets column `c` (paper order).
    fn set(&mut self, c: usize, v: V3<T>);
}

impl<T> Columns<T> for [V3<T>; N_PARAMS] {
    #[inline(always)]
    fn set(&mut self, c: usize, v: V3<T>) {
        self[c] = v;
    }
}

/// A 3-vector of lanes (m).
#[derive(Clone, Copy)]
pub(crate) struct V3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Lanes> V3<T> {
    #[inline(always)]
    fn new(x: T, y: T, z: T) -> Self {
        V3 { x, y, z }
    }
    #[inline(always)]
    fn constant(x: f64, y: f64, z: f64) -> Self {
        V3::new(T::splat(x), T::splat(y), T::splat(z))
    }
    #[inline(always)]
    fn zero() -> Self {
        Self::constant(0.0, 0.0, 0.0)
    }
    /// `self · k`, component by component.
    #[inline(always)]
    fn scale(self, k: T) -> Self {
        V3::new(self.x * k, self.y * k, self.z * k)
    }
    /// `self · k + o`, component by component (see [`Lanes::mul_add`]).
    #[inline(always)]
    fn scale_add(self, k: T, o: Self) -> Self {
        V3::new(
            self.x.mul_add(k, o.x),
            self.y.mul_add(k, o.y),
            self.z.mul_add(k, o.z),
        )
    }
}

impl<T: Lanes> std::ops::Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<T: Lanes> std::ops::Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<T: Lanes> std::ops::Neg for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3::new(-self.x, -self.y, -self.z)
    }
}

impl From<V3<f64>> for Vector3<f64> {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        Vector3::new(v.x, v.y, v.z)
    }
}

/// Sines and cosines of the six model angles of one pose.
#[derive(Clone, Copy)]
pub(crate) struct Angles<T> {
    /// (sin, cos) of theta0..theta3 (model angles, offsets included).
    theta: [(T, T); 4],
    /// (sin, cos) of alpha1, alpha2.
    alpha: [(T, T); 2],
}

/// The six model angles (rad) of encoder readings `q`, in [`Angles`] order: theta0..theta3,
/// then alpha1, alpha2.
#[inline(always)]
pub(crate) fn model_angles<T: Lanes>(p: &Params, q: &[T; 6]) -> [T; 6] {
    let off = angle_offsets(p);
    std::array::from_fn(|k| q[ANGLE_JOINTS[k]] + T::splat(off[k]))
}

/// The encoder behind each model angle, in [`model_angles`] order.
pub(crate) const ANGLE_JOINTS: [usize; 6] = [0, 1, 3, 5, 2, 4];

/// The offset (rad) added to each encoder reading, in [`model_angles`] order.
#[inline(always)]
pub(crate) fn angle_offsets(p: &Params) -> [f64; 6] {
    [
        p.theta_offset(0),
        p.theta_offset(1),
        p.theta_offset(2),
        p.theta_offset(3),
        p.alpha_offset(1),
        p.alpha_offset(2),
    ]
}

#[inline(always)]
fn angles<T: Lanes>(p: &Params, q: &[T; 6]) -> Angles<T> {
    let a = model_angles(p, q);
    Angles {
        theta: [
            a[0].sin_cos(),
            a[1].sin_cos(),
            a[2].sin_cos(),
            a[3].sin_cos(),
        ],
        alpha: [a[4].sin_cos(), a[5].sin_cos()],
    }
}

/// `Rot(X, alpha) · v` given (sin, cos) of alpha.
#[inline(always)]
fn rot_x<T: Lanes>((sa, ca): (T, T), v: V3<T>) -> V3<T> {
    V3::new(v.x, ca.mul_add(v.y, -(sa * v.z)), sa.mul_add(v.y, ca * v.z))
}

/// `Rot(Z, theta) · v` given (sin, cos) of theta.
#[inline(always)]
fn rot_z<T: Lanes>((st, ct): (T, T), v: V3<T>) -> V3<T> {
    V3::new(ct.mul_add(v.x, -(st * v.y)), st.mul_add(v.x, ct * v.y), v.z)
}

/// A pair unit applied to a point `q` of its own frame: returns the point in the previous
/// frame, and the intermediate vectors the Jacobian needs.
struct UnitStep<T> {
    /// The point in the previous frame (m).
    out: V3<T>,
    /// `Rot(X, alpha) · q` (m).
    u: V3<T>,
}

#[inline(always)]
fn unit_step<T: Lanes>(p: &Params, i: usize, th: (T, T), al: (T, T), q: V3<T>) -> UnitStep<T> {
    let u = rot_x(al, q);
    let w = rot_z(
        th,
        V3::new(T::splat(p.a(i)) + u.x, u.y - T::splat(p.s(i)), u.z),
    );
    let out = V3::new(w.x, w.y - T::splat(p.r(i)), w.z + T::splat(p.d(i)));
    UnitStep { out, u }
}

/// The probe tip in the frame of link 2 (the origin of frame 3 mapped by `T23`, alpha3 = 0).
#[inline(always)]
fn tip_in_frame2<T: Lanes>(p: &Params, (st, ct): (T, T)) -> V3<T> {
    let (a3, s3) = (T::splat(p.a(3)), T::splat(p.s(3)));
    V3::new(
        a3.mul_add(ct, s3 * st),
        a3.mul_add(st, -(s3 * ct)) - T::splat(p.r(3)),
        T::splat(p.d(3)),
    )
}

/// The base transform `T0` applied to a point of frame 0.
#[inline(always)]
fn base<T: Lanes>(p: &Params, (s0, c0): (T, T), q: V3<T>) -> V3<T> {
    let r0 = T::splat(p.r(0));
    V3::new(
        c0.mul_add(q.z, s0.mul_add(q.y, -r0 * c0)),
        s0.mul_add(q.z, (-c0).mul_add(q.y, -r0 * s0)),
        T::splat(p.a(0)) + q.x,
    )
}

/// Probe tip position in the base frame (m) for encoder readings `q` (rad).
#[inline]
pub fn position(p: &Params, q: &Joints) -> Vector3<f64> {
    position_lanes(p, q).into()
}

/// [`position`] in lanes.
#[inline(always)]
pub(crate) fn position_lanes<T: Lanes>(p: &Params, q: &[T; 6]) -> V3<T> {
    position_of_angles(p, &angles(p, q))
}

/// [`position_lanes`] from the sines and cosines of the model angles.
#[inline(always)]
pub(crate) fn position_of_angles<T: Lanes>(p: &Params, g: &Angles<T>) -> V3<T> {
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
    let mut cols = [V3::zero(); N_PARAMS];
    let pos = position_and_columns(p, q, &mut cols);
    for (c, v) in cols.into_iter().enumerate() {
        j.fixed_view_mut::<3, 1>(0, c).copy_from(&Vector3::from(v));
    }
    pos.into()
}

/// The probe position (m) and, into `cols`, the 24 Jacobian columns (every one set), in
/// lanes.
#[inline(always)]
pub(crate) fn position_and_columns<T: Lanes>(
    p: &Params,
    q: &[T; 6],
    cols: &mut impl Columns<T>,
) -> V3<T> {
    columns_of_angles(p, &angles(p, q), cols)
}

/// The Jacobian entries that are the same for every pose, as `(3 · parameter +
/// coordinate, value)`: the columns of d0, s0, alpha_offset0 and alpha_offset3 (zero),
/// a0's (0, 0, 1), and the z of r0's and theta_offset0's (zero), as
/// the model sets them (checked against [`position_and_jacobian`] in the tests).
pub const CONSTANT_ENTRIES: [(usize, f64); 17] = {
    let mut e = [(0, 0.0); 17];
    let mut n = 0;
    let mut c = 0;
    while c < N_PARAMS {
        let mut k = 0;
        while k < 3 {
            let v = if c == idx::A && k == 2 { 1.0 } else { 0.0 };
            let whole =
                c == idx::D || c == idx::S || c == idx::ALPHA || c == idx::ALPHA + 3 || c == idx::A;
            if whole || (k == 2 && (c == idx::R || c == idx::THETA)) {
                e[n] = (3 * c + k, v);
                n += 1;
            }
            k += 1;
        }
        c += 1;
    }
    e
};

/// [`position_and_columns`] from the sines and cosines of the model angles.
#[inline(always)]
pub(crate) fn columns_of_angles<T: Lanes>(
    p: &Params,
    g: &Angles<T>,
    cols: &mut impl Columns<T>,
) -> V3<T> {
    let p2 = tip_in_frame2(p, g.theta[3]);
    let step2 = unit_step(p, 2, g.theta[2], g.alpha[1], p2);
    let step1 = unit_step(p, 1, g.theta[1], g.alpha[0], step2.out);
    let pos = base(p, g.theta[0], step1.out);

    let zero = T::splat(0.0);
    // Base: r0, a0, theta_offset0 (a rotation about the base Z axis). d0, s0,
    // alpha_offset0 do not enter; nor does alpha_offset3 (the probe is the origin of
    // frame 3).
    let (s0, c0) = g.theta[0];
    for c in [idx::D, idx::S, idx::ALPHA, idx::ALPHA + 3] {
        cols.set(c, V3::zero());
    }
    cols.set(idx::R, V3::new(-c0, -s0, zero));
    cols.set(idx::A, V3::constant(0.0, 0.0, 1.0));
    cols.set(idx::THETA, V3::new(-pos.y, pos.x, zero));

    // Columns of the rotation from frame 0 to the base frame.
    let rot = [
        V3::constant(0.0, 0.0, 1.0),
        V3::new(s0, -c0, zero),
        V3::new(c0, s0, zero),
    ];
    let rot = unit_columns(p, 1, g.theta[1], Some((g.alpha[0], step1.u)), &rot, cols);
    let rot = unit_columns(p, 2, g.theta[2], Some((g.alpha[1], step2.u)), &rot, cols);
    unit_columns(p, 3, g.theta[3], None, &rot, cols);
    pos
}

/// The Jacobian columns of unit `i` (1..3) into `cols`; returns the rotation of its end
/// frame into the base frame.
///
/// With R the rotation of the unit's starting frame and M = R·Rot(Z, theta) (columns m0,
/// m1, m2): d moves along m2, r along -R·y, a along m0, s along -m1; theta turns
/// v = (a, -s, 0) + u about Z: M·(-v_y, v_x, 0); alpha turns u = Rot(X, alpha)·q about
/// X: M·(0, -u_z, u_y). `twist` is `((sin, cos) of alpha, u)`, `None` for unit 3, whose
/// alpha does not enter.
#[inline(always)]
fn unit_columns<T: Lanes>(
    p: &Params,
    i: usize,
    (st, ct): (T, T),
    twist: Option<((T, T), V3<T>)>,
    rot: &[V3<T>; 3],
    cols: &mut impl Columns<T>,
) -> [V3<T>; 3] {
    let m0 = rot[0].scale_add(ct, rot[1].scale(st));
    let m1 = rot[1].scale_add(ct, -rot[0].scale(st));
    let m2 = rot[2];
    let u = match twist {
        Some((_, u)) => u,
        None => V3::zero(),
    };
    let (vx, vy) = (T::splat(p.a(i)) + u.x, u.y - T::splat(p.s(i)));
    cols.set(idx::D + i, m2);
    cols.set(idx::R + i, -rot[1]);
    cols.set(idx::A + i, m0);
    cols.set(idx::S + i, -m1);
    cols.set(idx::THETA + i, m1.scale_add(vx, -m0.scale(vy)));
    match twist {
        Some(((sa, ca), u)) => {
            cols.set(idx::ALPHA + i, m2.scale_add(u.y, -m1.scale(u.z)));
            [
                m0,
                m1.scale_add(ca, m2.scale(sa)),
                m2.scale_add(ca, -m1.scale(sa)),
            ]
        }
        None => [m0, m1, m2],
    }
}

/// The full homogeneous chain by 4×4 matrix products, as the module documentation writes it.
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

pub mod batch;
