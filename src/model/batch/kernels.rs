//! The batch kernels, in two passes over chunks of [`CHUNK`] poses: first the sines and
//! cosines of the chunk's six model angles, one angle at a time (simple loops that keep the
//! polynomials' constants in registers); then the chain in blocks of [`POSITION_LANES`] or
//! [`JACOBIAN_LANES`] poses, each value a [`Block`] of one number per pose, reading the
//! sines and cosines back from the L1 cache. A chunk with an angle out of the polynomial's
//! range, or not finite, is computed pose by pose with the scalar model.

use super::block::{poly_sin_cos, Block};
use crate::model::{
    angle_offsets, columns_of_angles, position_and_columns, position_lanes, position_of_angles,
    Angles, Columns, ANGLE_JOINTS, CONSTANT_ENTRIES, V3,
};
use crate::params::{Joints, Params, N_JOINTS, N_PARAMS};
use std::ops::Range;

/// Poses per block of the positions chain (four AVX2 registers per value).
const POSITION_LANES: usize = 16;

/// Poses per block of the Jacobian chain: narrower, as its 24 columns keep more values
/// alive (widths 4, 8, 16 measured in `benches/batch_model.rs`: 16 best for positions, 8
/// here).
const JACOBIAN_LANES: usize = 8;

/// Largest |angle| (rad) the polynomial `sin_cos` takes; beyond it the scalar model runs.
const MAX_ANGLE: f64 = 1e5;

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

/// Poses per chunk of the positions kernel: their sines and cosines (12 × 256 f64, 24 kB)
/// stay in the L1 cache between its two passes.
const CHUNK: usize = 256;

// Blocks tile a chunk exactly, so a block's lanes never run past its row.
const _: () = assert!(CHUNK % POSITION_LANES == 0 && CHUNK % JACOBIAN_LANES == 0);

/// Sines and cosines of the six model angles (rows, [`model_angles`] order) of a chunk
/// of poses (columns). Aligned to cache lines, so that a block's loads never straddle
/// two: on the stack's 8-byte alignment the positions kernel ran at 14 or 18 ns/pose
/// from one process to the next, depending on where the stack began.
#[repr(align(64))]
struct ChunkAngles {
    s: [[f64; CHUNK]; 6],
    c: [[f64; CHUNK]; 6],
}

impl ChunkAngles {
    fn new() -> Self {
        ChunkAngles {
            s: [[0.0; CHUNK]; 6],
            c: [[0.0; CHUNK]; 6],
        }
    }

    /// The angles of the chunk's poses `at .. at + N`.
    #[inline(always)]
    fn block<const N: usize>(&self, at: usize) -> Angles<Block<N>> {
        let sc = |k: usize| (lanes::<N>(&self.s[k], at), lanes::<N>(&self.c[k], at));
        Angles {
            theta: [sc(0), sc(1), sc(2), sc(3)],
            alpha: [sc(4), sc(5)],
        }
    }
}

/// Fills `sc` with the sines and cosines of poses `start .. start + m` (m ≤ [`CHUNK`]),
/// one angle at a time (one simple loop each, the polynomials' constants in registers);
/// false if an angle is out of the polynomial's range or not finite.
#[inline(always)]
fn chunk_angles(
    p: &Params,
    q: &[&[f64]; N_JOINTS],
    start: usize,
    m: usize,
    sc: &mut ChunkAngles,
) -> bool {
    let off = angle_offsets(p);
    let mut ok = true;
    for k in 0..6 {
        let src = &q[ANGLE_JOINTS[k]][start..start + m];
        for ((v, s), c) in src.iter().zip(&mut sc.s[k][..m]).zip(&mut sc.c[k][..m]) {
            let a = v + off[k];
            // `<=` is false for NaN, so a NaN reading also takes the scalar path.
            ok &= a.abs() <= MAX_ANGLE;
            (*s, *c) = poly_sin_cos(a);
        }
    }
    ok
}

/// Lanes `at .. at + N` of a row of a chunk (`at` a multiple of `N`, which divides
/// [`CHUNK`]), loaded straight from the row. Lanes past the chunk's last pose hold stale
/// values (zeros, or an earlier chunk's), whose results the caller drops.
#[inline(always)]
fn lanes<const N: usize>(row: &[f64; CHUNK], at: usize) -> Block<N> {
    match row[at..].first_chunk::<N>() {
        Some(b) => Block(*b),
        None => Block([0.0; N]),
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
    let mut sc = ChunkAngles::new();
    let mut start = 0;
    while start < n {
        let m = (n - start).min(CHUNK);
        if chunk_angles(p, q, start, m, &mut sc) {
            let mut at = 0;
            while at < m {
                let g = sc.block::<POSITION_LANES>(at);
                let k = (m - at).min(POSITION_LANES);
                out.block(&position_of_angles(p, &g), start + at, k);
                at += k;
            }
        } else {
            positions_one_by_one(p, q, start..start + m, &mut out);
        }
        start += m;
    }
}

/// The readings of pose `i`.
#[inline(always)]
fn pose_at(q: &[&[f64]; N_JOINTS], i: usize) -> Joints {
    std::array::from_fn(|k| q[k][i])
}

/// Positions of poses `range` with the scalar model, pose by pose.
fn positions_one_by_one(p: &Params, q: &[&[f64]; N_JOINTS], range: Range<usize>, out: &mut Out) {
    for i in range {
        out.pose(position_lanes::<f64>(p, &pose_at(q, i)), i);
    }
}

/// The rows of the stacked Jacobian (see [`jacobian_index`]) over `n` poses: row
/// `3 · parameter + coordinate`, one entry per pose.
type Rows<'a> = [&'a mut [f64]; 3 * N_PARAMS];

/// `jac` (72 n entries) cut into its [`Rows`].
fn stacked_rows(jac: &mut [f64], n: usize) -> Rows<'_> {
    let mut rows = jac.chunks_mut(n.max(1));
    std::array::from_fn(|_| rows.next().unwrap_or_default())
}

/// Positions and Jacobians of poses `range` with the scalar model, pose by pose.
fn jacobians_one_by_one(
    p: &Params,
    q: &[&[f64]; N_JOINTS],
    range: Range<usize>,
    out: &mut Out,
    rows: &mut Rows,
) {
    for i in range {
        let mut sink = OnePose { rows, i };
        out.pose(position_and_columns::<f64>(p, &pose_at(q, i), &mut sink), i);
    }
}

/// Rows of the stacked Jacobian that are the same for every pose
/// ([`CONSTANT_ENTRIES`]), set once by [`super::Jacobians`]: full blocks skip them.
const CONSTANT_ROW: [bool; 3 * N_PARAMS] = {
    let mut t = [false; 3 * N_PARAMS];
    let mut i = 0;
    while i < CONSTANT_ENTRIES.len() {
        t[CONSTANT_ENTRIES[i].0] = true;
        i += 1;
    }
    t
};

/// Jacobian columns of a full block of poses from `start` written straight into the
/// stacked Jacobian's rows, but for the constant ones. (Rows rather than one slice: a
/// bounds check per row costs a third of the instructions of one on the whole slice at
/// a computed index.)
struct Stacked<'r, 'a> {
    rows: &'r mut Rows<'a>,
    start: usize,
}

impl<const N: usize> Columns<Block<N>> for Stacked<'_, '_> {
    #[inline(always)]
    fn set(&mut self, c: usize, v: V3<Block<N>>) {
        for (k, v) in [v.x, v.y, v.z].into_iter().enumerate() {
            if CONSTANT_ROW.get(3 * c + k) == Some(&true) {
                continue;
            }
            if let Some(row) = self.rows.get_mut(3 * c + k) {
                if let Some(dst) = row.get_mut(self.start..self.start + N) {
                    put(dst, &v);
                }
            }
        }
    }
}

/// Jacobian columns of pose `i` into the stacked Jacobian's rows.
struct OnePose<'r, 'a> {
    rows: &'r mut Rows<'a>,
    i: usize,
}

impl Columns<f64> for OnePose<'_, '_> {
    #[inline(always)]
    fn set(&mut self, c: usize, v: V3<f64>) {
        for (k, v) in [v.x, v.y, v.z].into_iter().enumerate() {
            self.rows[3 * c + k][self.i] = v;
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
    const L: usize = JACOBIAN_LANES;
    let n = q[0].len();
    let mut out = Out { x, y, z };
    let mut rows = stacked_rows(jac, n);
    let mut sc = ChunkAngles::new();
    let mut start = 0;
    while start < n {
        let m = (n - start).min(CHUNK);
        if chunk_angles(p, q, start, m, &mut sc) {
            let mut at = 0;
            while at < m {
                let g = sc.block::<L>(at);
                let k = (m - at).min(L);
                let first = start + at;
                let v = if k == L {
                    let mut sink = Stacked {
                        rows: &mut rows,
                        start: first,
                    };
                    columns_of_angles(p, &g, &mut sink)
                } else {
                    // The last, partial block. (A sink taking the block's length at run
                    // time would serve both, but made every full block 8 ns/pose slower.)
                    let mut cols = [V3::zero(); N_PARAMS];
                    let v = columns_of_angles(p, &g, &mut cols);
                    for (c, col) in cols.iter().enumerate() {
                        for (j, v) in [&col.x, &col.y, &col.z].into_iter().enumerate() {
                            put(&mut rows[3 * c + j][first..first + k], v);
                        }
                    }
                    v
                };
                out.block(&v, first, k);
                at += k;
            }
        } else {
            jacobians_one_by_one(p, q, start..start + m, &mut out, &mut rows);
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
    positions_one_by_one(p, q, 0..q[0].len(), &mut Out { x, y, z });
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
    jacobians_one_by_one(p, q, 0..n, &mut Out { x, y, z }, &mut stacked_rows(jac, n));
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
        let p = Params::example();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let n = 37;
        let cols: [Vec<f64>; N_JOINTS] =
            std::array::from_fn(|_| (0..n).map(|_| rng.gen_range(-7.0..7.0)).collect());
        let q: [&[f64]; N_JOINTS] = std::array::from_fn(|k| cols[k].as_slice());
        let run = |jacobians: bool, scalar: bool| {
            let (mut x, mut y, mut z) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            // As `Jacobians` lays it out: the constant entries set, the others NaN.
            let mut stacked = super::super::Jacobians::new();
            let jac = stacked.prepare(n);
            for (r, _) in CONSTANT_ROW.iter().enumerate().filter(|(_, c)| !**c) {
                jac[r * n..(r + 1) * n].fill(f64::NAN);
            }
            match (jacobians, scalar) {
                (false, false) => positions_kernel(&p, &q, &mut x, &mut y, &mut z),
                (false, true) => positions_scalar(&p, &q, &mut x, &mut y, &mut z),
                (true, false) => jacobians_kernel(&p, &q, &mut x, &mut y, &mut z, jac),
                (true, true) => jacobians_scalar(&p, &q, &mut x, &mut y, &mut z, jac),
            }
            [&x[..], &y[..], &z[..], &jac[..]].concat()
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
