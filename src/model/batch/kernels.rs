//! The batch kernels: poses go through in blocks of [`LANES`], each value of the chain a
//! [`Block`] of one number per pose. A block with an angle out of the polynomial's range,
//! or not finite, is computed pose by pose with the scalar model.

use super::block::{poly_sin_cos, Block};
use super::jacobian_index;
use crate::model::{model_angles, position_and_columns, position_lanes, Columns, V3};
use crate::params::{Joints, Params, N_JOINTS, N_PARAMS};

/// Poses per block: four AVX2 registers per value, enough independent work in flight for
/// the polynomials' latency (measured against 4 and 8 in `benches/batch_model.rs`).
const LANES: usize = 16;

/// Largest |angle| (rad) the polynomial `sin_cos` takes; beyond it the scalar model runs.
const MAX_ANGLE: f64 = 1e5;

type Chain = Block<LANES>;

/// The readings of poses `start ..` (at most [`LANES`]), padded with zeros, and how many
/// poses they are.
#[inline(always)]
fn load_block(q: &[&[f64]; N_JOINTS], start: usize) -> ([Chain; N_JOINTS], usize) {
    let m = (q[0].len() - start).min(LANES);
    let mut b = [Block([0.0; LANES]); N_JOINTS];
    for (dst, src) in b.iter_mut().zip(q) {
        let src = &src[start..start + m];
        if let Ok(full) = <&[f64; LANES]>::try_from(src) {
            dst.0 = *full;
        } else {
            dst.0[..m].copy_from_slice(src);
        }
    }
    (b, m)
}

/// Whether every model angle of the block is within the polynomial's range.
#[inline(always)]
fn in_range(p: &Params, q: &[Chain; N_JOINTS]) -> bool {
    // `<=` is false for NaN, so a NaN reading also takes the scalar path.
    model_angles(p, q)
        .iter()
        .flat_map(|a| a.0)
        .fold(true, |ok, v| ok & (v.abs() <= MAX_ANGLE))
}

/// Pose `l` of a block.
#[inline(always)]
fn pose(q: &[Chain; N_JOINTS], l: usize) -> Joints {
    std::array::from_fn(|k| q[k].0[l])
}

/// Copies the first `dst.len()` lanes of `v` into `dst`.
#[inline(always)]
fn put(dst: &mut [f64], v: &Chain) {
    if let Ok(full) = <&mut [f64; LANES]>::try_from(&mut *dst) {
        *full = v.0;
    } else {
        let m = dst.len();
        dst.copy_from_slice(&v.0[..m]);
    }
}

/// The three output columns.
struct Out<'a> {
    x: &'a mut [f64],
    y: &'a mut [f64],
    z: &'a mut [f64],
}

impl Out<'_> {
    /// Writes lanes `..m` of `v` at pose `start`.
    #[inline(always)]
    fn block(&mut self, v: &V3<Chain>, start: usize, m: usize) {
        put(&mut self.x[start..start + m], &v.x);
        put(&mut self.y[start..start + m], &v.y);
        put(&mut self.z[start..start + m], &v.z);
    }

    /// Writes one pose.
    #[inline(always)]
    fn pose(&mut self, v: V3<f64>, i: usize) {
        (self.x[i], self.y[i], self.z[i]) = (v.x, v.y, v.z);
    }
}

#[inline(always)]
pub(super) fn positions_kernel(
    p: &Params,
    q: &[&[f64]; N_JOINTS],
    x: &mut [f64],
    y: &mut [f64],
    z: &mut [f64],
) {
    let n = q[0].len();
    let mut out = Out { x, y, z };
    let mut start = 0;
    while start < n {
        let (b, m) = load_block(q, start);
        if in_range(p, &b) {
            out.block(&position_lanes(p, &b), start, m);
        } else {
            for l in 0..m {
                out.pose(position_lanes::<f64>(p, &pose(&b, l)), start + l);
            }
        }
        start += m;
    }
}

/// Jacobian columns of a full block written straight into the stacked slice.
struct Stacked<'a> {
    jac: &'a mut [f64],
    start: usize,
    n: usize,
}

impl Columns<Chain> for Stacked<'_> {
    #[inline(always)]
    fn set(&mut self, c: usize, v: V3<Chain>) {
        for (k, v) in [v.x, v.y, v.z].into_iter().enumerate() {
            let at = jacobian_index(c, k, self.start, self.n);
            if let Some(dst) = self.jac.get_mut(at..at + LANES) {
                put(dst, &v);
            }
        }
    }
}

/// Jacobian columns of one pose into the stacked slice.
struct OnePose<'a> {
    jac: &'a mut [f64],
    i: usize,
    n: usize,
}

impl Columns<f64> for OnePose<'_> {
    #[inline(always)]
    fn set(&mut self, c: usize, v: V3<f64>) {
        for (k, v) in [v.x, v.y, v.z].into_iter().enumerate() {
            self.jac[jacobian_index(c, k, self.i, self.n)] = v;
        }
    }
}

#[inline(always)]
pub(super) fn jacobians_kernel(
    p: &Params,
    q: &[&[f64]; N_JOINTS],
    x: &mut [f64],
    y: &mut [f64],
    z: &mut [f64],
    jac: &mut [f64],
) {
    let n = q[0].len();
    let mut out = Out { x, y, z };
    let mut start = 0;
    while start < n {
        let (b, m) = load_block(q, start);
        if !in_range(p, &b) {
            for l in 0..m {
                let i = start + l;
                let mut sink = OnePose {
                    jac: &mut *jac,
                    i,
                    n,
                };
                out.pose(position_and_columns::<f64>(p, &pose(&b, l), &mut sink), i);
            }
        } else if m == LANES {
            let mut sink = Stacked {
                jac: &mut *jac,
                start,
                n,
            };
            out.block(&position_and_columns(p, &b, &mut sink), start, m);
        } else {
            // The last, partial block.
            let mut cols = [V3::zero(); N_PARAMS];
            let v = position_and_columns(p, &b, &mut cols);
            for (c, col) in cols.iter().enumerate() {
                for (k, v) in [&col.x, &col.y, &col.z].into_iter().enumerate() {
                    let i = jacobian_index(c, k, start, n);
                    put(&mut jac[i..i + m], v);
                }
            }
            out.block(&v, start, m);
        }
        start += m;
    }
}

#[inline(always)]
pub(super) fn sin_cos_kernel(x: &[f64], s: &mut [f64], c: &mut [f64]) {
    for ((x, s), c) in x.iter().zip(s.iter_mut()).zip(c.iter_mut()) {
        (*s, *c) = poly_sin_cos(*x);
    }
    let ok = x.iter().fold(true, |ok, v| ok & (v.abs() <= MAX_ANGLE));
    if !ok {
        for ((x, s), c) in x.iter().zip(s.iter_mut()).zip(c.iter_mut()) {
            if !(x.abs() <= MAX_ANGLE) {
                (*s, *c) = x.sin_cos();
            }
        }
    }
}

/// [`positions_kernel`] pose by pose with the scalar model (no FMA).
#[cfg(target_arch = "x86_64")]
pub(super) fn positions_scalar(
    p: &Params,
    q: &[&[f64]; N_JOINTS],
    x: &mut [f64],
    y: &mut [f64],
    z: &mut [f64],
) {
    let mut out = Out { x, y, z };
    for i in 0..q[0].len() {
        out.pose(
            position_lanes::<f64>(p, &std::array::from_fn(|k| q[k][i])),
            i,
        );
    }
}

/// [`jacobians_kernel`] pose by pose with the scalar model (no FMA).
#[cfg(target_arch = "x86_64")]
pub(super) fn jacobians_scalar(
    p: &Params,
    q: &[&[f64]; N_JOINTS],
    x: &mut [f64],
    y: &mut [f64],
    z: &mut [f64],
    jac: &mut [f64],
) {
    let n = q[0].len();
    let mut out = Out { x, y, z };
    for i in 0..n {
        let mut sink = OnePose {
            jac: &mut *jac,
            i,
            n,
        };
        let v = position_and_columns::<f64>(p, &std::array::from_fn(|k| q[k][i]), &mut sink);
        out.pose(v, i);
    }
}

/// [`sin_cos_kernel`] with the C library's `sin_cos` (no FMA).
#[cfg(target_arch = "x86_64")]
pub(super) fn sin_cos_scalar(x: &[f64], s: &mut [f64], c: &mut [f64]) {
    for ((x, s), c) in x.iter().zip(s.iter_mut()).zip(c.iter_mut()) {
        (*s, *c) = x.sin_cos();
    }
}
