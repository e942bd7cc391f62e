//! The least-squares problem every method shares: residuals of the control points, their
//! normal equations, and the identifiable subspace the solvers move in.

use crate::model::batch::{positions, positions_and_jacobians, Jacobians, JointColumns, Positions};
use crate::observation::ControlPoint;
use crate::params::{Params, N_PARAMS};
use nalgebra::{DMatrix, DMatrixView, DVector, SMatrix, SVector};
use std::cell::RefCell;

/// 24×24 normal matrix JᵀJ (units of the parameters).
pub(crate) type Normal = SMatrix<f64, N_PARAMS, N_PARAMS>;
/// 24-vector Jᵀe.
pub(crate) type Gradient = SVector<f64, N_PARAMS>;

thread_local! {
    /// Columns for the batch model, reused from call to call (no allocation per
    /// evaluation once warm).
    static SCRATCH: RefCell<(JointColumns, Positions)> = RefCell::default();
}

/// Calls `f` with the model positions of `points` (batch model) and the points.
fn with_positions<R>(p: &Params, points: &[ControlPoint], f: impl FnOnce(&Positions) -> R) -> R {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let (q, pos) = &mut *s;
        q.assign(points.iter().map(|c| &c.joints));
        positions(p, q, pos);
        f(pos)
    })
}

/// Σ|P_A − P|² (m²) with the joint columns of `points` already filled (`cols` holds
/// exactly their poses, in order): for a caller evaluating many parameter vectors on the
/// same points (the GA), which fills the columns once.
pub(crate) fn sum_sq_columns(p: &Params, cols: &JointColumns, points: &[ControlPoint]) -> f64 {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let pos = &mut s.1;
        positions(p, cols, pos);
        points
            .iter()
            .enumerate()
            .map(|(i, c)| residual(c, pos, i).iter().map(|e| e * e).sum::<f64>())
            .sum()
    })
}

/// Residual `P_A − P` of point `i` (m).
#[inline]
fn residual(c: &ControlPoint, pos: &Positions, i: usize) -> [f64; 3] {
    [
        c.reference.x - pos.x[i],
        c.reference.y - pos.y[i],
        c.reference.z - pos.z[i],
    ]
}

/// Sum of squared residual norms Σ|P_A − P|² (m²).
pub(crate) fn sum_sq(p: &Params, points: &[ControlPoint]) -> f64 {
    with_positions(p, points, |pos| {
        points
            .iter()
            .enumerate()
            .map(|(i, c)| residual(c, pos, i).iter().map(|e| e * e).sum::<f64>())
            .sum()
    })
}

/// The RMS error E = sqrt((1/m) Σ|P_A − P|²) of `p` over `points` (m); NaN for no points.
pub fn rms(p: &Params, points: &[ControlPoint]) -> f64 {
    (sum_sq(p, points) / points.len() as f64).sqrt()
}

/// The residual norm |P_A − P| of each point (m).
pub fn residual_norms(p: &Params, points: &[ControlPoint]) -> Vec<f64> {
    residuals(p, points)
        .iter()
        .map(|e| e.iter().map(|v| v * v).sum::<f64>().sqrt())
        .collect()
}

/// The residual `P_A − P` of each point (m).
pub(crate) fn residuals(p: &Params, points: &[ControlPoint]) -> Vec<[f64; 3]> {
    with_positions(p, points, |pos| {
        points
            .iter()
            .enumerate()
            .map(|(i, c)| residual(c, pos, i))
            .collect()
    })
}

/// Points per block of [`normal_equations`]: a block's stacked Jacobian and its transpose
/// (1.2 MB each) stay in the processor's caches however many points there are.
const NORMAL_BLOCK: usize = 2048;

/// Reusable buffers for [`normal_equations`]: the stacked Jacobian and residuals of one
/// block of points.
#[derive(Default)]
pub(crate) struct Workspace {
    q: JointColumns,
    pos: Positions,
    /// The stacked Jacobian of a full block as the batch model lays it out: column-major
    /// 3m×24, rows all x, then all y, then all z; `tail` for the last, shorter block (each
    /// keeps its constant entries from call to call).
    jac: Jacobians,
    tail: Jacobians,
    jt: DMatrix<f64>,
    e: DVector<f64>,
    a: DMatrix<f64>,
    g: DVector<f64>,
}

/// The normal equations `A = JᵀJ`, `g = Jᵀe` (e = P_A − P, stacked over `points` in the
/// batch model's row order); returns Σ|e|² (m²). The points go in blocks of
/// [`NORMAL_BLOCK`]; each block's stacked Jacobian goes through one matrix product (SIMD
/// dgemm), several times faster than accumulating 3×24 blocks point by point, and the
/// blocks' products are summed.
pub(crate) fn normal_equations(
    p: &Params,
    points: &[ControlPoint],
    ws: &mut Workspace,
    a: &mut Normal,
    g: &mut Gradient,
) -> f64 {
    if ws.a.nrows() != N_PARAMS {
        ws.a = DMatrix::zeros(N_PARAMS, N_PARAMS);
        ws.g = DVector::zeros(N_PARAMS);
    }
    let mut cost = 0.0;
    for (k, block) in points.chunks(NORMAL_BLOCK).enumerate() {
        // The first block sets A and g, the others add to them.
        let beta = if k == 0 { 0.0 } else { 1.0 };
        cost += add_block(p, block, ws, beta);
    }
    if points.is_empty() {
        ws.a.fill(0.0);
        ws.g.fill(0.0);
    }
    a.copy_from(&ws.a);
    g.copy_from(&ws.g);
    cost
}

/// `ws.a = JᵀJ + beta · ws.a` and `ws.g = Jᵀe + beta · ws.g` over `points`; returns
/// their Σ|e|² (m²).
fn add_block(p: &Params, points: &[ControlPoint], ws: &mut Workspace, beta: f64) -> f64 {
    let m = points.len();
    let rows = 3 * m;
    let jac = if m == NORMAL_BLOCK {
        &mut ws.jac
    } else {
        &mut ws.tail
    };
    ws.q.assign(points.iter().map(|c| &c.joints));
    positions_and_jacobians(p, &ws.q, &mut ws.pos, jac);
    if ws.e.nrows() != rows {
        ws.jt = DMatrix::zeros(N_PARAMS, rows);
        ws.e = DVector::zeros(rows);
    }
    let mut cost = 0.0;
    for (i, c) in points.iter().enumerate() {
        let e = residual(c, &ws.pos, i);
        for (k, v) in e.iter().enumerate() {
            ws.e[k * m + i] = *v;
            cost += v * v;
        }
    }
    let jac = DMatrixView::from_slice(jac, rows, N_PARAMS);
    // An explicit transpose makes this a plain product, which nalgebra hands to the SIMD
    // dgemm kernel (its transposed products are dot-product loops).
    jac.transpose_to(&mut ws.jt);
    ws.a.gemm(1.0, &ws.jt, &jac, beta);
    ws.g.gemm(1.0, &ws.jt, &ws.e, beta);
    cost
}

/// The affine subspace the solvers move in: `p = nominal + basis · z`, with `basis` the
/// identifiable directions (24×r, physical units per unit of z) and `coords` its
/// left inverse (r×24), so that unidentifiable directions stay at their nominal values.
#[derive(Debug, Clone)]
pub(crate) struct Subspace {
    pub nominal: Params,
    pub basis: DMatrix<f64>,
    pub coords: DMatrix<f64>,
    /// Prior precision in subspace coordinates, `Wᵀ diag(1/sd²) W` (r×r, per m² or rad²
    /// of the parameters): the term Σ((p − nominal)/sd)² = zᵀ·prior·z.
    pub prior: DMatrix<f64>,
}

impl Subspace {
    /// Dimension r.
    pub fn dim(&self) -> usize {
        self.basis.ncols()
    }

    /// The parameters at subspace coordinates `z`.
    pub fn params(&self, z: &DVector<f64>) -> Params {
        let d = &self.basis * z;
        let mut p = self.nominal;
        for (v, dv) in p.0.iter_mut().zip(d.iter()) {
            *v += dv;
        }
        p
    }

    /// The coordinates of the projection of `p` onto the subspace (its unidentifiable
    /// components reset to nominal).
    pub fn project(&self, p: &Params) -> DVector<f64> {
        let d = DVector::from_iterator(
            N_PARAMS,
            p.0.iter().zip(self.nominal.0.iter()).map(|(a, b)| a - b),
        );
        &self.coords * d
    }

    /// Reduced normal equations `B = WᵀAW`, `h = Wᵀg`.
    pub fn reduce(&self, a: &Normal, g: &Gradient) -> (DMatrix<f64>, DVector<f64>) {
        let w = &self.basis;
        let r = w.ncols();
        let mut aw = DMatrix::zeros(N_PARAMS, r);
        for c in 0..r {
            for i in 0..N_PARAMS {
                let mut s = 0.0;
                for k in 0..N_PARAMS {
                    s += a[(i, k)] * w[(k, c)];
                }
                aw[(i, c)] = s;
            }
        }
        let b = w.transpose() * aw;
        let mut h = DVector::zeros(r);
        for c in 0..r {
            let mut s = 0.0;
            for k in 0..N_PARAMS {
                s += w[(k, c)] * g[k];
            }
            h[c] = s;
        }
        (b, h)
    }
}

#[cfg(test)]
mod tests {
    //! The blocked normal equations against a plain sum over the points with the scalar
    //! model's Jacobian.
    use super::*;
    use crate::model::position_and_jacobian;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};

    #[test]
    fn blocked_normal_equations_are_the_sum_over_every_point() {
        let p = Params::example();
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let mut ws = Workspace::default();
        // One point, one block exactly, a block and a tail, several blocks: the same
        // workspace throughout, so stale buffers would show.
        for m in [1, NORMAL_BLOCK, NORMAL_BLOCK + 1, 2 * NORMAL_BLOCK + 77, 5] {
            let points: Vec<ControlPoint> = (0..m)
                .map(|_| ControlPoint {
                    joints: std::array::from_fn(|_| rng.gen_range(-3.0..3.0)),
                    reference: Vector3::from_fn(|_, _| rng.gen_range(-0.8..0.8)),
                })
                .collect();
            let (mut a, mut g) = (Normal::zeros(), Gradient::zeros());
            let cost = normal_equations(&p, &points, &mut ws, &mut a, &mut g);
            let (mut a0, mut g0, mut cost0) = (Normal::zeros(), Gradient::zeros(), 0.0);
            for c in &points {
                let (pos, j) = position_and_jacobian(&p, &c.joints);
                let e = c.reference - pos;
                a0 += j.transpose() * j;
                g0 += j.transpose() * e;
                cost0 += e.norm_squared();
            }
            let scale = a0.amax();
            assert!((a - a0).amax() <= 1e-12 * scale, "{m} points: A");
            // |g_k| ≤ (A_kk · cost)^½ (Cauchy–Schwarz): the scale of g.
            assert!(
                (g - g0).amax() <= 1e-12 * (scale * cost0).sqrt(),
                "{m} points: g"
            );
            assert!((cost - cost0).abs() <= 1e-12 * cost0, "{m} points: cost");
        }
    }
}
