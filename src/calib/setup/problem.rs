//! The joint problem: the set-up's observations checked and laid out as one parameter
//! vector (arm, registration, seats), its start, and its residuals and Jacobian.

use super::registration::{kabsch, left_jacobian, skew, Registration};
use super::{Kind, Setup};
use crate::error::{Error, Result};
use crate::model::batch::{
    jacobian_index, positions_and_jacobians, Jacobians, JointColumns, Positions,
};
use crate::params::{Params, N_PARAMS, PARAM_NAMES};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, UnitQuaternion, Vector3};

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
    pub(super) setup: Setup<'a>,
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
        for t in setup.seats {
            if t.joints.iter().any(|v| !v.is_finite()) {
                return bad(format!(
                    "cone-seat touch of seat `{}` (line {}) has a non-finite joint reading",
                    t.seat, t.line
                ));
            }
        }
        let (labels, seat_of) = crate::observation::seats_of(setup.seats);
        let seat_labels: Vec<String> = labels.into_iter().map(str::to_owned).collect();
        // (touches, line of the first) per seat.
        let mut counts = vec![(0usize, 0usize); seat_labels.len()];
        for (t, &k) in setup.seats.iter().zip(&seat_of).rev() {
            counts[k] = (counts[k].0 + 1, t.line);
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
        let mut pj = Jacobians::new();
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
    pub(crate) fn kind_ranges(&self) -> [std::ops::Range<usize>; 3] {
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
    pub(super) fn kind_rms(&self, e: &DVector<f64>) -> [f64; 3] {
        let ranges = self.kind_ranges();
        std::array::from_fn(|k| {
            let r = &ranges[k];
            let per = if k == 2 { 1 } else { 3 };
            let n = r.len() / per;
            (e.rows(r.start, r.len()).norm_squared() / n as f64).sqrt()
        })
    }

    /// Row weights 1/σ.
    pub(super) fn weights(&self, sigma: &[f64; 3]) -> DVector<f64> {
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
