//! The batch kernels: poses go through in blocks of [`POSITION_LANES`] or
//! [`JACOBIAN_LANES`], each value of the chain a [`Block`] of one number per pose. A block with an angle out of the polynomial's range,
//! or not finite, is computed pose by pose with the scalar model.

use super::block::{poly_sin_cos, Block};
use super::jacobian_index;
use crate::model::{model_angles, position_and_columns, position_lanes, Columns, V3};
use crate::params::{Joints, Params, N_JOINTS, N_PARAMS};

/// Poses per block of the positions kernel: four AVX2 registers per value, enough
/// independent polynomials in flight for their latency.
const POSITION_LANES: usize = 16;

/// Poses per block of the Jacobian kernel: narrower, as its 24 columns keep more values
/// alive (widths measured in `benches/batch_model.rs`: 16 for positions, 8 here).
const JACOBIAN_LANES: usize = 8;

/// Largest |angle| (rad) the polynomial `sin_cos` takes; beyond it the scalar model runs.
const MAX_ANGLE: f64 = 1e5;

/// The readings of poses `start ..` (at most `N`), padded with zeros, and how many poses
/// they are.
#[inline(always)]
fn load_block<const N: usize>(
    q: &[&[f64]; N_JOINTS],
    start: usize,
) -> ([Block<N>; N_JOINTS], usize) {
    let m = (q[0].len() - start).min(N);
    let mut b = [Block([0.0; N]); N_JOINTS];
    for (dst, src) in b.iter_mut().zip(q) {
        let src = &src[start..start + m];
        if let Ok(full) = <&[f64; N]>::try_from(src) {
            dst.0 = *full;
        } else {
            dst.0[..m].copy_from_slice(src);
        }
    }
    (b, m)
}

/// Whether every model angle of the block is within the polynomial's range.
#[inline(always)]
fn in_range<const N: usize>(p: &Params, q: &[Block<N>; N_JOINTS]) -> bool {
    // `<=` is false for NaN, so a NaN reading also takes the scalar path.
    model_angles(p, q)
        .iter()
        .flat_map(|a| a.0)
        .fold(true, |ok, v| ok & (v.abs() <= MAX_ANGLE))
}

/// Pose `l` of a block.
#[inline(always)]
fn pose<const N: usize>(q: &[Block<N>; N_JOINTS], l: usize) -> Joints {
    std::array::from_fn(|k| q[k].0[l])
}

/// Copies the first `dst.len()` lanes of `v` into `dst`.
#[inline(always)]
fn put<const N: usize>(dst: &mut [f64], v: &Block<N>) {
    if let Ok(full) = <&mut [f64; N]>::try_from(&mut *dst) {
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
    fn block<const N: usize>(&mut self, v: &V3<Block<N>>, start: usize, m: usize) {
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
        let (b, m) = load_block::<POSITION_LANES>(q, start);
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

impl<const N: usize> Columns<Block<N>> for Stacked<'_> {
    #[inline(always)]
    fn set(&mut self, c: usize, v: V3<Block<N>>) {
        for (k, v) in [v.x, v.y, v.z].into_iter().enumerate() {
            let at = jacobian_index(c, k, self.start, self.n);
            if let Some(dst) = self.jac.get_mut(at..at + N) {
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
        let (b, m) = load_block::<JACOBIAN_LANES>(q, start);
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
        } else if m == JACOBIAN_LANES {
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

#[cfg(test)]
mod tests {
    //! The fallback for processors without FMA against the kernels (run here as compiled
    //! for the baseline: fused multiply-adds from the C library, same results).
    use super::*;
    use rand::{Rng, SeedableRng};

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_scalar_fallback_agrees_with_the_kernels() {
        let p = Params([
            0.0, 0.06, 0.05, 0.04, 0.03, 0.045, 0.035, 0.025, 0.0, 0.04, 0.04, 0.025, 0.2, 0.6,
            0.55, 0.15, 0.01, -0.02, 0.03, 0.0, 0.0, 0.02, -0.01, 0.0,
        ]);
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let n = 37;
        let cols: [Vec<f64>; N_JOINTS] =
            std::array::from_fn(|_| (0..n).map(|_| rng.gen_range(-7.0..7.0)).collect());
        let q: [&[f64]; N_JOINTS] = std::array::from_fn(|k| cols[k].as_slice());
        let run = |jacobians: bool, scalar: bool| {
            let (mut x, mut y, mut z) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let mut jac = vec![f64::NAN; 72 * n];
            match (jacobians, scalar) {
                (false, false) => positions_kernel(&p, &q, &mut x, &mut y, &mut z),
                (false, true) => positions_scalar(&p, &q, &mut x, &mut y, &mut z),
                (true, false) => jacobians_kernel(&p, &q, &mut x, &mut y, &mut z, &mut jac),
                (true, true) => jacobians_scalar(&p, &q, &mut x, &mut y, &mut z, &mut jac),
            }
            [x, y, z, jac].concat()
        };
        for jacobians in [false, true] {
            // Positions, then (with the Jacobian) its 72 n entries.
            let len = if jacobians { 75 * n } else { 3 * n };
            let (a, b) = (run(jacobians, false), run(jacobians, true));
            for (i, (a, b)) in a[..len].iter().zip(&b[..len]).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-14,
                    "entry {i} (jacobians {jacobians}): kernel {a}, scalar {b}"
                );
            }
        }
        let x: Vec<f64> = cols.concat();
        let (mut s, mut c, mut s2, mut c2) = (
            vec![0.0; 6 * n],
            vec![0.0; 6 * n],
            vec![0.0; 6 * n],
            vec![0.0; 6 * n],
        );
        sin_cos_kernel(&x, &mut s, &mut c);
        sin_cos_scalar(&x, &mut s2, &mut c2);
        for i in 0..6 * n {
            assert!(
                (s[i] - s2[i]).abs() <= 2.0 * f64::EPSILON
                    && (c[i] - c2[i]).abs() <= 2.0 * f64::EPSILON
            );
        }
    }
}
