//! Identifiability: which parameter directions the control points determine.
//!
//! The stacked 3m×24 Jacobian over the control points is column-scaled (each column by its
//! norm, so lengths and angles compare) and decomposed by SVD. Singular values below
//! `tolerance · σ_max` span the unidentifiable directions. Those are reported in reduced
//! row-echelon form over the parameters in paper order, which is unique for the subspace:
//! a parameter that does not enter the position at all comes out alone (`d0`), a dependent
//! combination as a sum with coefficients (`r0 + d1`: moving both by the same amount leaves
//! every probe position unchanged to first order). Nothing here is a hard-coded list.

use super::problem::Subspace;
use crate::error::{Error, Result};
use crate::model::batch::{positions_and_jacobians, Jacobians, JointColumns, Positions};
use crate::observation::ControlPoint;
use crate::params::{Joints, Params, N_PARAMS, PARAM_NAMES};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};

/// Coefficients smaller than this (relative to the pivot's 1) are rounding noise.
const COEFF_EPS: f64 = 1e-8;

/// One unidentifiable direction in parameter space.
#[derive(Debug, Clone, PartialEq)]
pub struct NullDirection {
    /// Readable name: `d0`, or a combination such as `r0 + d1` or
    /// `theta_offset1 - 0.6*a0` (coefficients in m per m, m per rad, rad per m, ...).
    pub name: String,
    /// The direction's coefficients by parameter (paper order, non-zero ones only); the
    /// first (pivot) coefficient is 1.
    pub terms: Vec<(String, f64)>,
}

/// What the control points can and cannot determine.
#[derive(Debug, Clone)]
pub struct Identifiability {
    /// Number of identifiable directions (numerical rank of the scaled Jacobian).
    pub rank: usize,
    /// Singular values of the column-scaled Jacobian, descending (dimensionless).
    pub singular_values: Vec<f64>,
    /// σ_max / σ_rank: the condition number of the identifiable part.
    pub condition_number: f64,
    /// σ_rank: the smallest singular value kept (dimensionless, scaled Jacobian).
    pub smallest_singular_value: f64,
    /// The relative tolerance used for the rank.
    pub tolerance: f64,
    /// Norm of each Jacobian column over the points (m/m or m/rad); 0 for a parameter that
    /// does not enter the position.
    pub column_norms: [f64; N_PARAMS],
    /// The unidentifiable directions, held at nominal by the solvers.
    pub null_directions: Vec<NullDirection>,
    /// Orthonormal basis (scaled coordinates, 24×rank) of the identifiable directions
    /// (empty for a joint problem with set-up unknowns).
    pub(crate) identifiable: DMatrix<f64>,
}

impl Identifiability {
    /// Names of the unidentifiable directions.
    pub fn names(&self) -> Vec<String> {
        self.null_directions
            .iter()
            .map(|d| d.name.clone())
            .collect()
    }

    /// The affine subspace `nominal + span(identifiable directions)` in physical units,
    /// with the prior precision for standard deviations `prior_sd` (m, rad; a zero entry
    /// puts no prior on that parameter).
    pub(crate) fn subspace(&self, nominal: &Params, prior_sd: &[f64; N_PARAMS]) -> Subspace {
        let r = self.rank;
        let mut basis = DMatrix::zeros(N_PARAMS, r);
        let mut coords = DMatrix::zeros(r, N_PARAMS);
        for i in 0..N_PARAMS {
            let s = scale(self.column_norms[i]);
            for c in 0..r {
                basis[(i, c)] = self.identifiable[(i, c)] * s;
                coords[(c, i)] = self.identifiable[(i, c)] / s;
            }
        }
        let mut weighted = basis.clone();
        for i in 0..N_PARAMS {
            let w = if prior_sd[i] > 0.0 {
                1.0 / prior_sd[i]
            } else {
                0.0
            };
            weighted.row_mut(i).scale_mut(w);
        }
        let prior = weighted.transpose() * &weighted;
        Subspace {
            nominal: *nominal,
            basis,
            coords,
            prior,
        }
    }
}

/// Scale of a column: its norm, or 1 for a zero column (so the direction stays in the
/// basis, with a zero singular value).
pub(crate) fn scale(norm: f64) -> f64 {
    if norm > 0.0 {
        1.0 / norm
    } else {
        1.0
    }
}

/// Identifiability of the parameters at `params` from the poses of `points`.
///
/// `tolerance` is relative to the largest singular value of the column-scaled Jacobian
/// (1e-8 ≈ sqrt of machine epsilon is the engine's default: a direction weaker than that
/// is determined no better than rounding noise allows). Fails for no points or
/// non-finite readings.
pub fn identifiability(
    params: &Params,
    points: &[ControlPoint],
    tolerance: f64,
) -> Result<Identifiability> {
    let poses: Vec<Joints> = points.iter().map(|p| p.joints).collect();
    identifiability_of_poses(params, &poses, tolerance)
}

/// As [`identifiability`], from the joint readings alone.
pub fn identifiability_of_poses(
    params: &Params,
    poses: &[Joints],
    tolerance: f64,
) -> Result<Identifiability> {
    if poses.is_empty() {
        return Err(Error::Calibration("no control points".into()));
    }
    let rows = 3 * poses.len();
    let (mut pos, mut stacked) = (Positions::new(), Jacobians::new());
    positions_and_jacobians(
        params,
        &JointColumns::from_poses(poses),
        &mut pos,
        &mut stacked,
    );
    // Fewer rows than parameters are padded with zero rows.
    let mut jac = DMatrix::zeros(rows.max(N_PARAMS), N_PARAMS);
    for (c, col) in stacked.chunks_exact(rows).enumerate() {
        jac.view_mut((0, c), (rows, 1)).copy_from_slice(col);
    }
    if jac.iter().any(|v| !v.is_finite()) {
        return Err(Error::Calibration(
            "the Jacobian is not finite (non-finite joint readings or parameters)".into(),
        ));
    }
    let norms = scale_columns(&mut jac);
    let mut column_norms = [0.0; N_PARAMS];
    column_norms.copy_from_slice(&norms);
    let (sv, v_t, rank) = right_singular(jac, N_PARAMS, tolerance, "the control points")?;
    let smax = sv[0];
    // A parameter whose column is zero is exactly unidentifiable: its rounding-level
    // components in the identifiable directions are cleared, so it stays bit-exact.
    let mut identifiable = DMatrix::zeros(N_PARAMS, rank);
    for c in 0..rank {
        for i in 0..N_PARAMS {
            if column_norms[i] > 0.0 {
                identifiable[(i, c)] = v_t[(c, i)];
            }
        }
    }
    // Null directions in physical units, one per row.
    let k = N_PARAMS - rank;
    let mut null = DMatrix::zeros(k, N_PARAMS);
    for r in 0..k {
        for i in 0..N_PARAMS {
            null[(r, i)] = v_t[(rank + r, i)] * scale(column_norms[i]);
        }
    }
    let names: Vec<String> = PARAM_NAMES.iter().map(|s| s.to_string()).collect();
    let null_directions = name_rows(null, &names);
    Ok(Identifiability {
        rank,
        condition_number: smax / sv[rank - 1],
        smallest_singular_value: sv[rank - 1],
        singular_values: sv,
        tolerance,
        column_norms,
        null_directions,
        identifiable,
    })
}

/// Scales every column of `jac` to unit norm in place and returns the norms; a column
/// zero to rounding (at most 1e-14 of the largest) is set to zero and its norm reported as
/// 0 (a parameter that does not enter).
pub(crate) fn scale_columns(jac: &mut DMatrix<f64>) -> Vec<f64> {
    let mut norms: Vec<f64> = jac.column_iter().map(|c| c.norm()).collect();
    let max_norm = norms.iter().cloned().fold(0.0, f64::max);
    for v in norms.iter_mut() {
        if *v <= 1e-14 * max_norm {
            *v = 0.0;
        }
    }
    for (c, v) in norms.iter().enumerate() {
        let s = if *v > 0.0 { 1.0 / v } else { 0.0 };
        jac.column_mut(c).scale_mut(s);
    }
    norms
}

/// Singular values (descending), right singular vectors (rows of Vᵀ, `n` of them) and
/// the rank at `tolerance` (relative to the largest singular value) of a column-scaled
/// Jacobian with at least `n` rows. Householder QR first, then the SVD of the small
/// triangular factor: the same singular values and right vectors, several times cheaper
/// than an SVD of the tall matrix. `what` names the data in the error for rank 0.
pub(crate) fn right_singular(
    jac: DMatrix<f64>,
    n: usize,
    tolerance: f64,
    what: &str,
) -> Result<(Vec<f64>, DMatrix<f64>, usize)> {
    let r_factor = if jac.nrows() > n { jac.qr().r() } else { jac };
    let svd = r_factor.svd(false, true);
    let v_t = svd
        .v_t
        .ok_or_else(|| Error::Calibration("SVD of the Jacobian failed".into()))?;
    let sv: Vec<f64> = svd.singular_values.iter().cloned().collect();
    let smax = sv.first().cloned().unwrap_or(0.0);
    let rank = sv.iter().filter(|&&s| s > tolerance * smax).count();
    if rank == 0 {
        return Err(Error::Calibration(format!(
            "{what} determine no parameter at all"
        )));
    }
    Ok((sv, v_t, rank))
}

/// The rank the model supports at `params` for generic poses: the identifiability rank on
/// 32 poses drawn uniformly (fixed seed) over the full circle of every joint.
pub fn generic_rank(params: &Params, tolerance: f64) -> Result<usize> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x5eed_a7c3);
    let poses: Vec<Joints> = (0..32)
        .map(|_| {
            std::array::from_fn(|_| rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI))
        })
        .collect();
    Ok(identifiability_of_poses(params, &poses, tolerance)?.rank)
}

/// Reduced row-echelon form of the rows of `m` (pivots in column order), as directions
/// named after the columns `names`.
pub(crate) fn name_rows(mut m: DMatrix<f64>, names: &[String]) -> Vec<NullDirection> {
    let (k, n) = m.shape();
    let mut row = 0;
    let mut pivots = Vec::new();
    for col in 0..n {
        if row == k {
            break;
        }
        // Partial pivoting within the column.
        let (best, val) = (row..k)
            .map(|r| (r, m[(r, col)].abs()))
            .fold((row, 0.0), |acc, x| if x.1 > acc.1 { x } else { acc });
        let col_scale = (0..k).map(|r| m[(r, col)].abs()).fold(0.0, f64::max);
        if val <= COEFF_EPS || val <= COEFF_EPS * col_scale {
            continue;
        }
        m.swap_rows(row, best);
        let p = m[(row, col)];
        for c in 0..n {
            m[(row, c)] /= p;
        }
        for r in 0..k {
            if r != row {
                let f = m[(r, col)];
                if f != 0.0 {
                    for c in 0..n {
                        m[(r, c)] -= f * m[(row, c)];
                    }
                }
            }
        }
        pivots.push(col);
        row += 1;
    }
    (0..row)
        .map(|r| {
            let terms: Vec<(String, f64)> = (0..n)
                .filter(|&c| m[(r, c)].abs() > COEFF_EPS)
                .map(|c| (names[c].clone(), m[(r, c)]))
                .collect();
            NullDirection {
                name: combination_name(&terms),
                terms,
            }
        })
        .collect()
}

/// `a + b - 0.5*c`.
pub(crate) fn combination_name(terms: &[(String, f64)]) -> String {
    let mut s = String::new();
    for (i, (name, c)) in terms.iter().enumerate() {
        let mag = c.abs();
        let sign = if *c < 0.0 { "-" } else { "+" };
        if i == 0 {
            if *c < 0.0 {
                s.push('-');
            }
        } else {
            s.push_str(&format!(" {sign} "));
        }
        if (mag - 1.0).abs() > 1e-6 {
            s.push_str(&format!("{}*", short(mag)));
        }
        s.push_str(name);
    }
    s
}

/// A coefficient with 6 significant digits and no trailing zeros.
fn short(x: f64) -> String {
    let t = format!("{:.6}", x);
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t.is_empty() || t == "0" {
        format!("{x:.3e}")
    } else {
        t.to_string()
    }
}
