//! Calibration from real set-ups: one weighted least-squares problem over the arm's
//! parameters and the unknowns of the set-up.
//!
//! The joint parameter vector `x` is laid out in blocks (`Layout` in the source):
//!
//! | block | size | meaning |
//! |---|---|---|
//! | arm | 24 | the model parameters, paper order (m, rad) |
//! | registration | 6 (with registration) | rotation vector ω (rad) and translation t (m): p_base = exp(ω)·R₀·p_instrument + t |
//! | seats | 3 per cone seat | each seat's position in the base frame (m) |
//!
//! Residual blocks, each divided by its kind's standard deviation σ:
//! - control points: `R·p_instrument + t − P(q)` (3 rows; without registration the
//!   reference is already in the base frame),
//! - cone-seat touches: `c_seat − P(q)` (3 rows),
//! - ball-bar placements: `L − |P(q_a) − P(q_b)|` (1 row).
//!
//! A new kind of observation adds a residual block (and, if it has unknowns, a parameter
//! block) to `Problem::evaluate`; the identifiability analysis, the solver, the noise
//! estimates and the covariance work on the stacked Jacobian and need no change.
//!
//! Starts: the nominal arm; the registration from the Kabsch fit of the instrument's
//! points onto the nominal model's positions (rotation parametrised minimally, as an
//! update ω of that start, so no null direction is added); every seat at the mean of the
//! nominal positions of its touches.
//!
//! Identifiability: SVD of the column-scaled joint Jacobian at the start. Directions below
//! the rank tolerance are held at their start values and named: the uniform scale of the
//! arm (with the seat positions) as `scale` when no control point or bar length fixes it,
//! the rest by reduced row echelon over the named columns (`a0 + registration.tz`: the
//! instrument's height trades against the base height); a direction that moves seat
//! positions without a point fixing the frame is a `base frame:` direction.
//!
//! Noise: each kind's σ is given or estimated from its own residuals,
//! σ_k² = Σ_k e² / (n_k − Σ_k h_ii) (h_ii the leverages of the weighted fit, so each kind
//! is charged its share of the fitted degrees of freedom), alternating with the fit until
//! the σ settle. The covariance of the estimate is (JᵀWJ)⁻¹ in the identifiable subspace.

use super::ident::{
    name_rows, right_singular, scale, scale_columns, Identifiability, NullDirection,
};
use super::{Method, Options, Progress, Stage};
use crate::error::{Error, Result};
use crate::model::batch::{jacobian_index, positions_and_jacobians, JointColumns, Positions};
use crate::observation::{BarPlacement, ControlPoint, SeatTouch};
use crate::params::{idx, Params, N_PARAMS, PARAM_NAMES};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The reference instrument's pose in the base frame: p_base = R·p_instrument + t.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// The instrument's frame id (the reference points' frame).
    pub frame_id: String,
    /// t (m).
    pub translation: Vector3<f64>,
    /// R as a unit quaternion.
    pub rotation: UnitQuaternion<f64>,
}

impl Registration {
    /// A point measured by the instrument, in the base frame.
    pub fn to_base(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// A base-frame point in the instrument's frame.
    pub fn to_instrument(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.inverse() * (p - self.translation)
    }
}

impl Registration {
    /// The `registration:` value of a calibration file: `frame_id`, `translation: [x, y,
    /// z]` (m), `rotation: [x, y, z, w]` (unit quaternion).
    pub fn to_yaml(&self) -> serde_norway::Value {
        use serde_norway::{Mapping, Value};
        let q = self.rotation.quaternion();
        let seq =
            |v: &[f64]| Value::Sequence(v.iter().map(|x| Value::Number((*x).into())).collect());
        let mut m = Mapping::new();
        m.insert("frame_id".into(), Value::String(self.frame_id.clone()));
        m.insert(
            "translation".into(),
            seq(&[self.translation.x, self.translation.y, self.translation.z]),
        );
        m.insert("rotation".into(), seq(&[q.i, q.j, q.k, q.w]));
        Value::Mapping(m)
    }

    /// Reads a `registration:` value.
    pub fn from_yaml(v: &serde_norway::Value) -> std::result::Result<Self, String> {
        use serde_norway::Value;
        let Value::Mapping(m) = v else {
            return Err(
                "`registration:` must be a mapping with frame_id, translation and rotation".into(),
            );
        };
        let frame_id = match m.get("frame_id") {
            Some(Value::String(s)) => s.clone(),
            _ => return Err("registration: `frame_id` must be a string".into()),
        };
        let nums = |key: &str, n: usize| -> std::result::Result<Vec<f64>, String> {
            match m.get(key) {
                Some(Value::Sequence(s)) if s.len() == n => s
                    .iter()
                    .map(|v| {
                        v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                            format!("registration: `{key}` must be {n} finite numbers")
                        })
                    })
                    .collect(),
                _ => Err(format!("registration: `{key}` must be {n} finite numbers")),
            }
        };
        let t = nums("translation", 3)?;
        let q = nums("rotation", 4)?;
        let quat = nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]);
        let norm = quat.norm();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(format!(
                "registration: `rotation` [x, y, z, w] must be a unit quaternion (its norm is {norm})"
            ));
        }
        Ok(Registration {
            frame_id,
            translation: Vector3::new(t[0], t[1], t[2]),
            rotation: UnitQuaternion::from_quaternion(quat),
        })
    }
}

impl crate::calfile::CalibrationFile {
    /// The file's `registration:` (the reference instrument's pose), if it has one.
    pub fn registration(&self) -> Result<Option<Registration>> {
        match self.metadata.get("registration") {
            None => Ok(None),
            Some(v) => Registration::from_yaml(v)
                .map(Some)
                .map_err(Error::Calibration),
        }
    }
}

/// The observations of one calibration set-up; any non-empty combination.
#[derive(Debug, Clone, Copy, Default)]
pub struct Setup<'a> {
    /// Control points: joints with reference coordinates (in the base frame, or in the
    /// instrument's frame when `register` is set).
    pub points: &'a [ControlPoint],
    /// Estimate the instrument's pose; the instrument's frame id.
    pub register: Option<&'a str>,
    /// Cone-seat touches.
    pub seats: &'a [SeatTouch],
    /// Ball-bar placements.
    pub bars: &'a [BarPlacement],
}

/// A kind of observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// Control points (3 coordinates each).
    Points,
    /// Cone-seat touches (3 coordinates each).
    Seats,
    /// Ball-bar lengths (1 value each).
    Lengths,
}

impl Kind {
    /// All kinds, in row order.
    pub const ALL: [Kind; 3] = [Kind::Points, Kind::Seats, Kind::Lengths];

    /// `points`, `seats` or `lengths`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Points => "points",
            Kind::Seats => "seats",
            Kind::Lengths => "lengths",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// How one kind of observation entered the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct KindFit {
    /// The kind.
    pub kind: Kind,
    /// Observations (points, touches or placements).
    pub count: usize,
    /// Standard deviation used to weight it (m, per coordinate or per length).
    pub sigma: f64,
    /// Whether `sigma` was estimated from the residuals (else given).
    pub sigma_estimated: bool,
    /// RMS residual norm at the start (m).
    pub rms_before: f64,
    /// RMS residual norm of the result (m).
    pub rms_after: f64,
}

/// Default starting σ (m) for a kind whose σ is estimated: only their ratios matter for
/// the first fit.
const SIGMA_START: [f64; 3] = [1e-5, 5e-6, 5e-6];
/// Noise-estimation rounds (fit, re-estimate σ) at most.
const SIGMA_ROUNDS: usize = 8;

/// The columns of the joint parameter vector.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    /// Start of the registration block (6 columns) if registered.
    pub registration: Option<usize>,
    /// Start of the seat block (3 columns per seat).
    pub seats: usize,
    /// Total columns.
    pub n: usize,
}

/// The joint problem at hand.
pub(crate) struct Problem<'a> {
    setup: Setup<'a>,
    pub layout: Layout,
    /// Seat labels in order of first appearance, and the seat of every touch.
    pub seat_labels: Vec<String>,
    seat_of: Vec<usize>,
    /// Registration start R₀.
    r0: Rotation3<f64>,
    /// All poses: points, seat touches, bar ends a, bar ends b.
    poses: JointColumns,
    /// Rows per kind.
    pub rows: [usize; 3],
}

/// cross-product matrix [v]×.
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Left Jacobian of SO(3) at ω: exp(ω + δ) ≈ exp(J_l(ω)·δ)·exp(ω).
fn left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let th = w.norm();
    let k = skew(w);
    if th < 1e-8 {
        return Matrix3::identity() + 0.5 * k + (k * k) / 6.0;
    }
    let th2 = th * th;
    Matrix3::identity() + (1.0 - th.cos()) / th2 * k + (th - th.sin()) / (th2 * th) * (k * k)
}

/// Best rigid transform (R, t) with R·a_i + t ≈ b_i in least squares (Kabsch).
pub fn kabsch(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Option<(Rotation3<f64>, Vector3<f64>)> {
    let n = a.len();
    if n < 3 || b.len() != n {
        return None;
    }
    let ca = a.iter().sum::<Vector3<f64>>() / n as f64;
    let cb = b.iter().sum::<Vector3<f64>>() / n as f64;
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p - ca) * (q - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (v_t.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = v_t.transpose() * d * u.transpose();
    let r = Rotation3::from_matrix_unchecked(r);
    Some((r, cb - r * ca))
}

impl<'a> Problem<'a> {
    /// Checks the set-up and lays out the problem.
    pub fn new(setup: Setup<'a>) -> Result<Self> {
        let bad = |m: String| Err(Error::Calibration(m));
        if setup.points.is_empty() && setup.seats.is_empty() && setup.bars.is_empty() {
            return bad(
                "no observations: give control points, cone-seat touches or ball-bar placements"
                    .into(),
            );
        }
        if setup.register.is_some() && setup.points.len() < 3 {
            return bad(format!(
                "registration needs control points: {} given, at least 3 (many more for a calibration)",
                setup.points.len()
            ));
        }
        for (i, p) in setup.points.iter().enumerate() {
            if p.joints.iter().any(|v| !v.is_finite()) || p.reference.iter().any(|v| !v.is_finite())
            {
                return bad(format!(
                    "control point {i} has a non-finite joint reading or coordinate"
                ));
            }
        }
        let mut seat_labels: Vec<String> = Vec::new();
        let mut seat_of = Vec::with_capacity(setup.seats.len());
        let mut counts: Vec<(usize, usize)> = Vec::new(); // (touches, first line)
        for t in setup.seats {
            if t.joints.iter().any(|v| !v.is_finite()) {
                return bad(format!(
                    "cone-seat touch of seat `{}` (line {}) has a non-finite joint reading",
                    t.seat, t.line
                ));
            }
            let k = match seat_labels.iter().position(|l| *l == t.seat) {
                Some(k) => k,
                None => {
                    seat_labels.push(t.seat.clone());
                    counts.push((0, t.line));
                    seat_labels.len() - 1
                }
            };
            counts[k].0 += 1;
            seat_of.push(k);
        }
        if seat_labels.len() == 1 && setup.points.is_empty() && setup.bars.is_empty() {
            return bad(format!(
                "one cone seat (`{}`) alone cannot calibrate the arm: touch several seats spread over the working volume, or add ball-bar lengths or control points",
                seat_labels[0]
            ));
        }
        for (label, (n, line)) in seat_labels.iter().zip(&counts) {
            if *n < 2 {
                return bad(format!(
                    "seat `{label}` (line {line}) has only one touch: a seat's position is unknown, so it needs at least 2 articulations (8 or more for a calibration)"
                ));
            }
        }
        for b in setup.bars {
            if !(b.length.is_finite() && b.length > 0.0) {
                return bad(format!(
                    "ball-bar placement (line {}) has length {}: expected a positive calibrated length in metres",
                    b.line, b.length
                ));
            }
            if b.a.iter().chain(b.b.iter()).any(|v| !v.is_finite()) {
                return bad(format!(
                    "ball-bar placement (line {}) has a non-finite joint reading",
                    b.line
                ));
            }
        }
        let registration = setup.register.map(|_| N_PARAMS);
        let seats = N_PARAMS + if registration.is_some() { 6 } else { 0 };
        let n = seats + 3 * seat_labels.len();
        let mut poses = JointColumns::new();
        poses.extend(setup.points.iter().map(|p| &p.joints));
        poses.extend(setup.seats.iter().map(|t| &t.joints));
        poses.extend(setup.bars.iter().map(|b| &b.a));
        poses.extend(setup.bars.iter().map(|b| &b.b));
        Ok(Problem {
            rows: [
                3 * setup.points.len(),
                3 * setup.seats.len(),
                setup.bars.len(),
            ],
            setup,
            layout: Layout {
                registration,
                seats,
                n,
            },
            seat_labels,
            seat_of,
            r0: Rotation3::identity(),
            poses,
        })
    }

    /// Which kinds are present.
    pub fn present(&self, k: Kind) -> bool {
        self.rows[k.index()] > 0
    }

    /// Names of the columns of `x`.
    pub fn column_names(&self) -> Vec<String> {
        let mut names: Vec<String> = PARAM_NAMES.iter().map(|s| s.to_string()).collect();
        if self.layout.registration.is_some() {
            for c in ["rx", "ry", "rz", "tx", "ty", "tz"] {
                names.push(format!("registration.{c}"));
            }
        }
        for l in &self.seat_labels {
            for c in ["x", "y", "z"] {
                names.push(format!("seat {l}.{c}"));
            }
        }
        names
    }

    /// The start: nominal arm, Kabsch registration, seats at the mean nominal positions.
    pub fn start(&mut self, nominal: &Params) -> Result<DVector<f64>> {
        let mut x = DVector::zeros(self.layout.n);
        x.rows_mut(0, N_PARAMS).copy_from_slice(&nominal.0);
        let mut pos = Positions::new();
        crate::model::batch::positions(nominal, &self.poses, &mut pos);
        let m = self.setup.points.len();
        if let Some(r) = self.layout.registration {
            let inst: Vec<Vector3<f64>> = self.setup.points.iter().map(|p| p.reference).collect();
            let model: Vec<Vector3<f64>> = (0..m).map(|i| Vector3::from(pos.get(i))).collect();
            let (rot, t) = kabsch(&inst, &model).ok_or_else(|| {
                Error::Calibration("registration: the control points are degenerate".into())
            })?;
            let spread = inst
                .iter()
                .map(|p| (p - inst[0]).norm())
                .fold(0.0, f64::max);
            if !(spread > 0.0) {
                return Err(Error::Calibration(
                    "registration: all control points are at one position".into(),
                ));
            }
            self.r0 = rot;
            x.rows_mut(r + 3, 3).copy_from(&t);
        }
        let mut sums = vec![(Vector3::zeros(), 0usize); self.seat_labels.len()];
        for (j, &k) in self.seat_of.iter().enumerate() {
            sums[k].0 += Vector3::from(pos.get(m + j));
            sums[k].1 += 1;
        }
        for (k, (s, n)) in sums.iter().enumerate() {
            x.rows_mut(self.layout.seats + 3 * k, 3)
                .copy_from(&(s / *n as f64));
        }
        Ok(x)
    }

    /// The arm parameters of `x`.
    pub fn params(x: &DVector<f64>) -> Params {
        let mut p = [0.0; N_PARAMS];
        p.copy_from_slice(x.rows(0, N_PARAMS).as_slice());
        Params(p)
    }

    /// The registration of `x`, if registered.
    pub fn registration(&self, x: &DVector<f64>) -> Option<Registration> {
        let r = self.layout.registration?;
        let w = Vector3::new(x[r], x[r + 1], x[r + 2]);
        let rot = Rotation3::new(w) * self.r0;
        Some(Registration {
            frame_id: self.setup.register.unwrap_or_default().to_string(),
            translation: Vector3::new(x[r + 3], x[r + 4], x[r + 5]),
            rotation: UnitQuaternion::from_rotation_matrix(&rot),
        })
    }

    /// Seat positions of `x` (m), in label order.
    pub fn seat_positions(&self, x: &DVector<f64>) -> Vec<Vector3<f64>> {
        (0..self.seat_labels.len())
            .map(|k| {
                let o = self.layout.seats + 3 * k;
                Vector3::new(x[o], x[o + 1], x[o + 2])
            })
            .collect()
    }

    /// Unweighted residuals (m) in row order; with `jac`, the Jacobian ∂e/∂x into it
    /// (rows × n).
    pub fn evaluate(&self, x: &DVector<f64>, jac: Option<&mut DMatrix<f64>>) -> DVector<f64> {
        let p = Self::params(x);
        let n_poses = self.poses.len();
        let mut pos = Positions::new();
        let mut pj = Vec::new();
        let want = jac.is_some();
        if want {
            positions_and_jacobians(&p, &self.poses, &mut pos, &mut pj);
        } else {
            crate::model::batch::positions(&p, &self.poses, &mut pos);
        }
        let rows: usize = self.rows.iter().sum();
        let mut e = DVector::zeros(rows);
        let mut dummy = DMatrix::zeros(0, 0);
        let j = match jac {
            Some(j) => {
                if j.shape() != (rows, self.layout.n) {
                    *j = DMatrix::zeros(rows, self.layout.n);
                } else {
                    j.fill(0.0);
                }
                j
            }
            None => &mut dummy,
        };
        let arm = |j: &mut DMatrix<f64>, row: usize, c: usize, pose: usize, sign: f64| {
            for k in 0..N_PARAMS {
                j[(row, k)] += sign * pj[jacobian_index(k, c, pose, n_poses)];
            }
        };
        let m = self.setup.points.len();
        let (rot, t, jl) = match self.layout.registration {
            Some(r) => {
                let w = Vector3::new(x[r], x[r + 1], x[r + 2]);
                (
                    Rotation3::new(w) * self.r0,
                    Vector3::new(x[r + 3], x[r + 4], x[r + 5]),
                    left_jacobian(&w),
                )
            }
            None => (Rotation3::identity(), Vector3::zeros(), Matrix3::identity()),
        };
        for (i, cp) in self.setup.points.iter().enumerate() {
            let rp = rot * cp.reference;
            let model = Vector3::from(pos.get(i));
            let res = rp + t - model;
            let dw = -skew(&rp) * jl;
            for c in 0..3 {
                let row = 3 * i + c;
                e[row] = res[c];
                if want {
                    arm(j, row, c, i, -1.0);
                    if let Some(r) = self.layout.registration {
                        for k in 0..3 {
                            j[(row, r + k)] = dw[(c, k)];
                        }
                        j[(row, r + 3 + c)] = 1.0;
                    }
                }
            }
        }
        let base = 3 * m;
        for (k, &s) in self.seat_of.iter().enumerate() {
            let pose = m + k;
            let o = self.layout.seats + 3 * s;
            let model = pos.get(pose);
            for c in 0..3 {
                let row = base + 3 * k + c;
                e[row] = x[o + c] - model[c];
                if want {
                    arm(j, row, c, pose, -1.0);
                    j[(row, o + c)] = 1.0;
                }
            }
        }
        let base = base + 3 * self.setup.seats.len();
        let nb = self.setup.bars.len();
        let first_a = m + self.setup.seats.len();
        for (k, b) in self.setup.bars.iter().enumerate() {
            let (ia, ib) = (first_a + k, first_a + nb + k);
            let d = Vector3::from(pos.get(ia)) - Vector3::from(pos.get(ib));
            let len = d.norm();
            let row = base + k;
            e[row] = b.length - len;
            if want && len > 0.0 {
                let u = d / len;
                for c in 0..3 {
                    arm(j, row, c, ia, -u[c]);
                    arm(j, row, c, ib, u[c]);
                }
            }
        }
        e
    }

    /// The kind of each row.
    fn kind_ranges(&self) -> [std::ops::Range<usize>; 3] {
        let a = self.rows[0];
        let b = a + self.rows[1];
        let c = b + self.rows[2];
        [0..a, a..b, b..c]
    }

    /// Residual norms per observation (m), in order points, touches, placements.
    pub fn norms(&self, e: &DVector<f64>) -> Vec<f64> {
        let [_, _, l] = self.kind_ranges();
        let mut out: Vec<f64> = e
            .rows(0, l.start)
            .as_slice()
            .chunks_exact(3)
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .collect();
        out.extend(e.rows(l.start, l.len()).iter().map(|v| v.abs()));
        out
    }

    /// RMS residual norm per kind (m; NaN for an absent kind).
    fn kind_rms(&self, e: &DVector<f64>) -> [f64; 3] {
        let ranges = self.kind_ranges();
        std::array::from_fn(|k| {
            let r = &ranges[k];
            let per = if k == 2 { 1 } else { 3 };
            let n = r.len() / per;
            (e.rows(r.start, r.len()).norm_squared() / n as f64).sqrt()
        })
    }

    /// Row weights 1/σ.
    fn weights(&self, sigma: &[f64; 3]) -> DVector<f64> {
        let ranges = self.kind_ranges();
        let mut w = DVector::zeros(ranges[2].end);
        for (k, r) in ranges.iter().enumerate() {
            for i in r.clone() {
                w[i] = 1.0 / sigma[k];
            }
        }
        w
    }
}

/// The identifiable subspace of the joint problem: `x = x0 + basis·z`.
pub(crate) struct JointSubspace {
    pub x0: DVector<f64>,
    pub basis: DMatrix<f64>,
    /// When the scale is unidentifiable: Σ of the squared arm lengths to hold, and the
    /// first column that scales with the arm beyond the lengths (the seats).
    pub scale_gauge: Option<(f64, usize)>,
}

impl JointSubspace {
    /// Σ|c_k − c̄|² over the seats of `x` (m²) and the mean seat c̄.
    fn spread(x: &DVector<f64>, seats: usize) -> (f64, Vector3<f64>) {
        let k = (x.len() - seats) / 3;
        let c =
            |j: usize| Vector3::new(x[seats + 3 * j], x[seats + 3 * j + 1], x[seats + 3 * j + 2]);
        let mean = (0..k).map(c).sum::<Vector3<f64>>() / k.max(1) as f64;
        ((0..k).map(|j| (c(j) - mean).norm_squared()).sum(), mean)
    }

    /// Raw point `x0 + W·z`, and the factor k that restores the held scale (1 without).
    fn raw(&self, z: &DVector<f64>) -> (DVector<f64>, f64) {
        let x = &self.x0 + &self.basis * z;
        match self.scale_gauge {
            Some((s0, seats)) => {
                let (s, _) = Self::spread(&x, seats);
                (x, (s0 / s).sqrt())
            }
            None => (x, 1.0),
        }
    }

    /// Whether column `i` scales with the arm.
    fn scales(&self, i: usize) -> bool {
        matches!(self.scale_gauge, Some((_, s)) if i < idx::THETA || i >= s)
    }

    /// The point at subspace coordinates `z`: `x0 + W·z`, then (scale held) every length
    /// of the arm and every seat position times k = sqrt(S0 / Σ|c_k − c̄|²), so the seats'
    /// spread stays the start's and the arm cannot shrink towards a point (which fits
    /// cone seats ever better and means nothing).
    pub fn x(&self, z: &DVector<f64>) -> DVector<f64> {
        let (mut x, k) = self.raw(z);
        if self.scale_gauge.is_some() {
            for i in 0..x.len() {
                if self.scales(i) {
                    x[i] *= k;
                }
            }
        }
        x
    }

    /// ∂x/∂z at `z` (n × r): W, or through the scale normalisation
    /// dN/dx = diag(k on scaled columns) + s·∇kᵀ with ∇k = −k·(c_j − c̄)/S on the seats.
    pub fn tangent(&self, z: &DVector<f64>) -> DMatrix<f64> {
        let Some((_, seats)) = self.scale_gauge else {
            return self.basis.clone();
        };
        let (x, k) = self.raw(z);
        let n = x.len();
        let (s, mean) = Self::spread(&x, seats);
        let mut grad = DVector::zeros(n);
        for j in seats..n {
            grad[j] = -k * (x[j] - mean[(j - seats) % 3]) / s;
        }
        let mut d = DMatrix::identity(n, n);
        for i in 0..n {
            if self.scales(i) {
                d[(i, i)] = k;
                for j in seats..n {
                    d[(i, j)] += x[i] * grad[j];
                }
            }
        }
        d * &self.basis
    }
}

/// Identifiability of the joint problem at `x0` (weighted Jacobian `jw`): the subspace
/// and the named null directions.
fn analyse(
    problem: &Problem<'_>,
    x0: &DVector<f64>,
    jw: &DMatrix<f64>,
    tolerance: f64,
) -> Result<(JointSubspace, Identifiability)> {
    let n = problem.layout.n;
    let mut j = jw.clone();
    if j.iter().any(|v| !v.is_finite()) {
        return Err(Error::Calibration(
            "the Jacobian is not finite (non-finite joint readings or parameters)".into(),
        ));
    }
    let norms = scale_columns(&mut j);
    // The exact symmetries of the set-up, which the linearisation at a start with
    // millimetre residuals does not show as null directions (a rotated or scaled residual
    // has the same norm but is not zero): they are projected out of the Jacobian, so they
    // are held and named.
    let generators = symmetries(problem, x0);
    if !generators.is_empty() {
        let mut g = DMatrix::zeros(n, generators.len());
        for (c, v) in generators.iter().enumerate() {
            for i in 0..n {
                g[(i, c)] = v[i] * norms[i];
            }
        }
        let q = g.qr().q();
        let jq = &j * &q;
        j -= jq * q.transpose();
    }
    if j.nrows() < n {
        j = j.resize_vertically(n, 0.0);
    }
    let (sv, v_t, rank) = right_singular(j, n, tolerance, "the observations")?;
    let smax = sv[0];
    let mut basis = DMatrix::zeros(n, rank);
    for c in 0..rank {
        for i in 0..n {
            if norms[i] > 0.0 {
                basis[(i, c)] = v_t[(c, i)] * scale(norms[i]);
            }
        }
    }
    // Null space (scaled coordinates), rows.
    let k = n - rank;
    let mut null_scaled = DMatrix::zeros(k, n);
    for r in 0..k {
        for i in 0..n {
            null_scaled[(r, i)] = v_t[(rank + r, i)];
        }
    }
    let mut named: Vec<NullDirection> = Vec::new();
    let mut scale_held = false;
    // The uniform scale: every length of the arm and every seat position times (1 + ε).
    if k > 0 && !problem.present(Kind::Points) {
        let mut v = DVector::zeros(n);
        for i in 0..idx::THETA {
            v[i] = x0[i] * norms[i];
        }
        for i in problem.layout.seats..n {
            v[i] = x0[i] * norms[i];
        }
        let vn = v.norm();
        if vn > 0.0 {
            let v = v / vn;
            let coef = &null_scaled * &v;
            if coef.norm() > 1.0 - 1e-6 {
                scale_held = true;
                named.push(NullDirection {
                    name: "scale".into(),
                    terms: vec![("scale".into(), 1.0)],
                });
                // Remove it from the null space: the rest, orthonormalised.
                let rest = &null_scaled - &coef * v.transpose();
                let svd = rest.svd(false, true);
                if let Some(vt) = svd.v_t {
                    let mut m = DMatrix::zeros(k - 1, n);
                    for r in 0..(k - 1).min(vt.nrows()) {
                        m.row_mut(r).copy_from(&vt.row(r));
                    }
                    null_scaled = m;
                }
            }
        }
    }
    let mut null = null_scaled.clone();
    for r in 0..null.nrows() {
        for i in 0..n {
            null[(r, i)] *= scale(norms[i]);
        }
    }
    let names = problem.column_names();
    let absolute = problem.present(Kind::Points);
    for d in name_rows(null, &names) {
        let arm: Vec<(String, f64)> = d
            .terms
            .iter()
            .filter(|(n, _)| !n.starts_with("seat "))
            .cloned()
            .collect();
        let moves_seats = arm.len() < d.terms.len();
        let mut name = super::ident::combination_name(&arm);
        if moves_seats {
            name = if arm.is_empty() {
                "seat positions".into()
            } else {
                format!("{name} (with the seat positions)")
            };
            if !absolute {
                name = format!("base frame: {name}");
            }
        }
        named.push(NullDirection {
            name,
            terms: d.terms,
        });
    }
    let mut column_norms = [0.0; N_PARAMS];
    column_norms.copy_from_slice(&norms[..N_PARAMS]);
    let ident = Identifiability {
        rank,
        condition_number: smax / sv[rank - 1],
        smallest_singular_value: sv[rank - 1],
        singular_values: sv,
        tolerance,
        column_norms,
        null_directions: named,
        identifiable: DMatrix::zeros(N_PARAMS, 0),
    };
    Ok((
        JointSubspace {
            x0: x0.clone(),
            basis,
            scale_gauge: scale_held.then(|| {
                (
                    JointSubspace::spread(x0, problem.layout.seats).0,
                    problem.layout.seats,
                )
            }),
        },
        ident,
    ))
}

/// Directions (physical units, at `x0`) along which the cost of the set-up is exactly
/// invariant: without control points in the base frame, a rotation about and a
/// translation along the base Z axis (joint 0's axis) of the arm together with the seats
/// (or the instrument); without control points and bar lengths, also the uniform scale.
fn symmetries(problem: &Problem<'_>, x0: &DVector<f64>) -> Vec<DVector<f64>> {
    let n = problem.layout.n;
    let mut out = Vec::new();
    let base_frame_fixed = problem.present(Kind::Points) && problem.layout.registration.is_none();
    if base_frame_fixed {
        return out;
    }
    let seats = problem.layout.seats;
    let mut rot = DVector::zeros(n);
    let mut trans = DVector::zeros(n);
    rot[idx::THETA] = 1.0;
    trans[idx::A] = 1.0;
    for k in 0..problem.seat_labels.len() {
        let o = seats + 3 * k;
        rot[o] = -x0[o + 1];
        rot[o + 1] = x0[o];
        trans[o + 2] = 1.0;
    }
    if let Some(r) = problem.layout.registration {
        // R' = Rz(δ)·R, t' = Rz(δ)·t; ω is an update at the start (ω = 0 there).
        rot[r + 2] = 1.0;
        rot[r + 3] = -x0[r + 4];
        rot[r + 4] = x0[r + 3];
        trans[r + 5] = 1.0;
    }
    out.push(rot);
    out.push(trans);
    if !problem.present(Kind::Points) && !problem.present(Kind::Lengths) {
        let mut scale = DVector::zeros(n);
        for i in 0..idx::THETA {
            scale[i] = x0[i];
        }
        for i in seats..n {
            scale[i] = x0[i];
        }
        out.push(scale);
    }
    out
}

/// The outcome of [`solve`].
pub(crate) struct JointFit {
    pub x: DVector<f64>,
    /// Unweighted residuals at the start and at the result (m).
    pub e_before: DVector<f64>,
    pub e_after: DVector<f64>,
    pub kinds: Vec<KindFit>,
    pub identifiability: Identifiability,
    pub iterations: usize,
    pub evaluations: u64,
    pub converged: bool,
    /// Covariance of the arm parameters (24×24; m², m·rad, rad²).
    pub arm_covariance: DMatrix<f64>,
    /// Degrees of freedom of the fit (rows − rank).
    pub dof: usize,
    pub history: Vec<super::HistoryPoint>,
}

/// Levenberg–Marquardt in the subspace with row weights `w`; returns x, weighted cost,
/// iterations, evaluations, converged.
#[allow(clippy::too_many_arguments)]
fn lm(
    problem: &Problem<'_>,
    sub: &JointSubspace,
    z0: DVector<f64>,
    w: &DVector<f64>,
    max_iterations: usize,
    progress: &mut dyn FnMut(&Progress) -> bool,
    evals_before: u64,
    history: &mut Vec<super::HistoryPoint>,
) -> Result<(DVector<f64>, f64, usize, u64, bool)> {
    let r = sub.basis.ncols();
    let mut jac = DMatrix::zeros(0, 0);
    let eval = |z: &DVector<f64>, jac: Option<&mut DMatrix<f64>>| {
        let x = sub.x(z);
        let e = problem.evaluate(&x, jac).component_mul(w);
        (x, e)
    };
    let mut z = z0;
    let (_, mut e) = eval(&z, Some(&mut jac));
    let mut evals = 1u64;
    let mut cost = e.norm_squared();
    if !cost.is_finite() {
        return Err(Error::Calibration(
            "the residuals are not finite at the starting point".into(),
        ));
    }
    let weigh = |jac: &DMatrix<f64>, z: &DVector<f64>| {
        let mut jw = jac.clone();
        for (i, mut row) in jw.row_iter_mut().enumerate() {
            row *= w[i];
        }
        &jw * sub.tangent(z)
    };
    let mut jz = weigh(&jac, &z);
    let mut b = jz.transpose() * &jz;
    let mut g = jz.transpose() * &e;
    let mut mu = 1e-3 * (0..r).map(|i| b[(i, i)]).fold(0.0, f64::max);
    let mut nu = 2.0;
    let mut converged = false;
    let mut it = 0;
    let rms_of = |e: &DVector<f64>| (e.norm_squared() / e.len().max(1) as f64).sqrt();
    while it < max_iterations {
        if cost == 0.0 {
            converged = true;
            break;
        }
        it += 1;
        let mut lhs = b.clone();
        for i in 0..r {
            lhs[(i, i)] += mu;
        }
        let step = match lhs.clone().cholesky() {
            Some(ch) => -ch.solve(&g),
            None => {
                let svd = lhs.svd(true, true);
                let smax = svd.singular_values.max();
                -svd.solve(&g, smax * 1e-12)
                    .unwrap_or_else(|_| DVector::zeros(r))
            }
        };
        let predicted = -(2.0 * step.dot(&g) + (step.transpose() * &b * &step)[(0, 0)]);
        if predicted <= 1e-14 * cost && mu <= 1e-3 * (0..r).map(|i| b[(i, i)]).fold(0.0, f64::max) {
            converged = true;
            break;
        }
        let z_new = &z + &step;
        let mut jac_new = DMatrix::zeros(0, 0);
        let (_, e_new) = eval(&z_new, Some(&mut jac_new));
        evals += 1;
        let cost_new = e_new.norm_squared();
        let rho = if predicted > 0.0 {
            (cost - cost_new) / predicted
        } else {
            -1.0
        };
        if cost_new.is_finite() && cost_new < cost && rho > 0.0 {
            let rel = (cost - cost_new) / cost;
            z = z_new;
            e = e_new;
            cost = cost_new;
            jz = weigh(&jac_new, &z);
            b = jz.transpose() * &jz;
            g = jz.transpose() * &e;
            mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            if rel <= 1e-15 || step.norm() <= 1e-14 * (1.0 + z.norm()) {
                converged = true;
            }
        } else {
            mu *= nu;
            nu *= 2.0;
            if !mu.is_finite() || step.norm() <= 1e-14 * (1.0 + z.norm()) {
                converged = true;
            }
        }
        history.push(super::HistoryPoint {
            step: history.len(),
            evaluations: evals_before + evals,
            rms: rms_of(&e),
        });
        let rep = Progress {
            stage: Stage::Fit,
            step: it,
            max_steps: max_iterations,
            rms: rms_of(&e),
            evaluations: evals_before + evals,
        };
        if !progress(&rep) {
            return Err(Error::Cancelled);
        }
        if converged {
            break;
        }
    }
    Ok((z, cost, it, evals, converged))
}

/// Calibrates the arm and the set-up's unknowns; see the module documentation.
pub(crate) fn solve(
    nominal: &Params,
    problem: &mut Problem<'_>,
    opts: &Options,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<JointFit> {
    if opts.method == Method::Ga {
        return Err(Error::Invalid(
            "the ga method calibrates from control points in the base frame only; use default, gn or lm with registration, cone seats or ball bars".into(),
        ));
    }
    let given = [opts.sigma.points, opts.sigma.seats, opts.sigma.lengths];
    for (k, s) in given.iter().enumerate() {
        if let Some(s) = s {
            if !(s.is_finite() && *s > 0.0) {
                return Err(Error::Invalid(format!(
                    "the standard deviation of the {} must be a positive number of metres (is {s})",
                    Kind::ALL[k].name()
                )));
            }
        }
    }
    let mut sigma: [f64; 3] = std::array::from_fn(|k| given[k].unwrap_or(SIGMA_START[k]));
    let x0 = problem.start(nominal)?;
    let mut jac = DMatrix::zeros(0, 0);
    let e_before = problem.evaluate(&x0, Some(&mut jac));
    let mut jw = jac.clone();
    let w0 = problem.weights(&sigma);
    for (i, mut row) in jw.row_iter_mut().enumerate() {
        row *= w0[i];
    }
    let (sub, identifiability) = analyse(problem, &x0, &jw, opts.rank_tolerance)?;
    let rows = e_before.len();
    let rank = sub.basis.ncols();
    if rows <= rank {
        return Err(Error::Calibration(format!(
            "too few observations: {rows} equations for {rank} identifiable parameter combinations; add points, touches or placements"
        )));
    }
    let mut z = DVector::zeros(rank);
    let mut history = vec![super::HistoryPoint {
        step: 0,
        evaluations: 1,
        rms: (e_before.component_mul(&w0).norm_squared() / rows as f64).sqrt(),
    }];
    let (mut iterations, mut evaluations, mut converged) = (0usize, 1u64, false);
    let estimate: Vec<usize> = (0..3)
        .filter(|&k| given[k].is_none() && problem.rows[k] > 0)
        .collect();
    let ranges = problem.kind_ranges();
    for round in 0..SIGMA_ROUNDS {
        let w = problem.weights(&sigma);
        let (zn, _, it, ev, conv) = lm(
            problem,
            &sub,
            z.clone(),
            &w,
            opts.max_iterations,
            progress,
            evaluations,
            &mut history,
        )?;
        z = zn;
        iterations += it;
        evaluations += ev;
        converged = conv;
        if estimate.is_empty() {
            break;
        }
        // Leverages of the weighted fit.
        let x = sub.x(&z);
        let e = problem.evaluate(&x, Some(&mut jac));
        let mut jz = jac.clone();
        for (i, mut row) in jz.row_iter_mut().enumerate() {
            row *= w[i];
        }
        let jz = jz * sub.tangent(&z);
        let b = jz.transpose() * &jz;
        let Some(ch) = b.cholesky() else { break };
        let l_inv_jt = ch.l().solve_lower_triangular(&jz.transpose());
        let Some(l_inv_jt) = l_inv_jt else { break };
        let mut changed = 0.0f64;
        for &k in &estimate {
            let r = &ranges[k];
            let ss = e.rows(r.start, r.len()).norm_squared();
            let lev: f64 = r.clone().map(|i| l_inv_jt.column(i).norm_squared()).sum();
            let dof = r.len() as f64 - lev;
            if dof < 0.5 {
                log::warn!(
                    "{}: too few observations to estimate their standard deviation; keeping {:.3e} m",
                    Kind::ALL[k].name(),
                    sigma[k]
                );
                continue;
            }
            let s = (ss / dof).sqrt().max(1e-12);
            changed = changed.max((s / sigma[k] - 1.0).abs());
            sigma[k] = s;
        }
        log::info!("noise round {round}: sigma {sigma:?} m");
        if estimate.len() == 1 && problem.rows.iter().filter(|r| **r > 0).count() == 1 {
            // One kind alone: its σ does not change the fit.
            break;
        }
        if changed < 1e-3 {
            break;
        }
    }
    let x = sub.x(&z);
    let e_after = problem.evaluate(&x, Some(&mut jac));
    // Covariance at the final weights.
    let w = problem.weights(&sigma);
    let mut jz = jac.clone();
    for (i, mut row) in jz.row_iter_mut().enumerate() {
        row *= w[i];
    }
    let tangent = sub.tangent(&z);
    let jz = jz * &tangent;
    let b = jz.transpose() * &jz;
    let cz = match b.clone().cholesky() {
        Some(ch) => ch.inverse(),
        None => b
            .pseudo_inverse(1e-12)
            .map_err(|e| Error::Calibration(format!("covariance: {e}")))?,
    };
    let wa = tangent.rows(0, N_PARAMS).into_owned();
    let arm_covariance = &wa * cz * wa.transpose();
    let before = problem.kind_rms(&e_before);
    let after = problem.kind_rms(&e_after);
    let counts = [
        problem.setup.points.len(),
        problem.setup.seats.len(),
        problem.setup.bars.len(),
    ];
    let kinds = (0..3)
        .filter(|&k| problem.rows[k] > 0)
        .map(|k| KindFit {
            kind: Kind::ALL[k],
            count: counts[k],
            sigma: sigma[k],
            sigma_estimated: given[k].is_none(),
            rms_before: before[k],
            rms_after: after[k],
        })
        .collect();
    Ok(JointFit {
        x,
        e_before,
        e_after,
        kinds,
        identifiability,
        iterations,
        evaluations,
        converged,
        arm_covariance,
        dof: rows - rank,
        history,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_jacobian_matches_finite_differences() {
        let w = Vector3::new(0.3, -0.2, 0.5);
        let jl = left_jacobian(&w);
        let p = Vector3::new(0.4, 1.0, -0.7);
        let f = |w: &Vector3<f64>| Rotation3::new(*w) * p;
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = 1e-6;
            let num = (f(&(w + d)) - f(&(w - d))) / 2e-6;
            let ana = -skew(&f(&w)) * jl.column(k);
            assert!((num - ana).norm() < 1e-8, "{k}: {num} vs {ana}");
        }
    }

    #[test]
    fn kabsch_recovers_a_rigid_transform() {
        let r = Rotation3::from_euler_angles(0.1, -0.4, 0.5);
        let t = Vector3::new(2.0, -1.0, 0.3);
        let a: Vec<Vector3<f64>> = (0..6)
            .map(|i| Vector3::new(i as f64, (i * i) as f64 * 0.1, (i as f64).sin()))
            .collect();
        let b: Vec<Vector3<f64>> = a.iter().map(|p| r * p + t).collect();
        let (rr, tt) = kabsch(&a, &b).unwrap();
        assert!((rr.matrix() - r.matrix()).norm() < 1e-12);
        assert!((tt - t).norm() < 1e-12);
    }
}
