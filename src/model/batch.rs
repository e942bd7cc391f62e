//! The model for many poses at once: positions, and positions with the Jacobian, laid out
//! as structure of arrays so that the compiler vectorises the whole chain.
//!
//! Inputs are the six encoder columns of a [`JointColumns`] (rad); outputs are the three
//! coordinate columns of [`Positions`] (m) and, with the Jacobian, one column per
//! (parameter, coordinate) pair in a [`Jacobians`] (a flat slice laid out as
//! [`jacobian_index`] says). Nothing is allocated per pose: the caller keeps the columns
//! and reuses them.
//!
//! The arithmetic is that of [`super::position`] and [`super::position_and_jacobian`]
//! with two differences: `sin_cos` is a branchless polynomial (Cody–Waite reduction by
//! π/2, Cephes' minimax polynomials on [-π/4, π/4]) that vectorises, instead of the C
//! library's call; and each `a·b + c` of the chain is one fused multiply-add (one
//! rounding instead of two). `sin_cos` agrees with `f64::sin_cos` to within 2 ulp
//! (absolute 4.5e-16 on unit values), so a position agrees with [`super::position`] to
//! about 1e-15 m on a metre-sized arm. Angles beyond ±1e5 rad, or not finite, fall back
//! to the scalar model.
//!
//! On x86-64 the kernels are compiled for AVX-512 and for AVX2, both with FMA, and the
//! widest the processor has is picked at run time; both do the same operations in the
//! same order, so their results are bit-identical. A processor without AVX2 and FMA
//! (x86-64 before 2013) gets the scalar model pose by pose: same API, slower, results
//! within the same 1e-15 m. Other architectures run the kernels as compiled for them
//! (fused multiply-adds in hardware on aarch64).

mod block;
mod kernels;

use crate::model::CONSTANT_ENTRIES;
use crate::params::{Joints, Params, N_JOINTS, N_PARAMS};
#[cfg(not(target_arch = "x86_64"))]
use kernels::{jacobians_kernel, positions_kernel, sin_cos_kernel};
#[cfg(target_arch = "x86_64")]
use kernels::{jacobians_scalar, positions_scalar, sin_cos_scalar};

/// Calls `$f` compiled for the widest vector unit the processor has; on an x86-64
/// processor without AVX2 and FMA, `$fallback` (the scalar model) instead.
macro_rules! dispatch {
    ($f:ident($($a:expr),*) else $fallback:ident) => {{
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("fma") {
                // SAFETY: the processor has AVX-512F and FMA, the features the function adds.
                unsafe { wide::$f::avx512($($a),*) }
            } else if has!("avx2") && has!("fma") {
                // SAFETY: the processor has AVX2 and FMA, the features the function adds.
                unsafe { wide::$f::avx2($($a),*) }
            } else {
                $fallback($($a),*)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            $f($($a),*)
        }
    }};
}

/// Joint readings of many poses (rad), one column per encoder in [`crate::JOINT_NAMES`]
/// order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointColumns {
    cols: [Vec<f64>; N_JOINTS],
}

impl JointColumns {
    /// Empty columns.
    pub fn new() -> Self {
        Self::default()
    }

    /// Empty columns with room for `n` poses.
    pub fn with_capacity(n: usize) -> Self {
        JointColumns {
            cols: std::array::from_fn(|_| Vec::with_capacity(n)),
        }
    }

    /// The columns of `poses`.
    pub fn from_poses<'a>(poses: impl IntoIterator<Item = &'a Joints>) -> Self {
        let mut c = Self::new();
        c.extend(poses);
        c
    }

    /// Replaces the contents with `poses`, keeping the allocation.
    pub fn assign<'a>(&mut self, poses: impl IntoIterator<Item = &'a Joints>) {
        self.clear();
        self.extend(poses);
    }

    /// Appends `poses`.
    pub fn extend<'a>(&mut self, poses: impl IntoIterator<Item = &'a Joints>) {
        for q in poses {
            self.push(q);
        }
    }

    /// Appends one pose.
    #[inline]
    pub fn push(&mut self, q: &Joints) {
        for (c, v) in self.cols.iter_mut().zip(q) {
            c.push(*v);
        }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.cols[0].len()
    }

    /// Whether there are no poses.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Removes every pose, keeping the allocation.
    pub fn clear(&mut self) {
        for c in &mut self.cols {
            c.clear();
        }
    }

    /// The readings of encoder `k` (rad), one per pose.
    pub fn column(&self, k: usize) -> &[f64] {
        &self.cols[k]
    }

    /// Pose `i`.
    pub fn pose(&self, i: usize) -> Joints {
        std::array::from_fn(|k| self.cols[k][i])
    }

    /// The columns as slices, as the kernels take them.
    fn slices(&self) -> [&[f64]; N_JOINTS] {
        std::array::from_fn(|k| self.cols[k].as_slice())
    }
}

/// Probe positions of many poses (m), one column per coordinate.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Positions {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
}

impl Positions {
    /// Empty columns.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of positions.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Position `i` as `[x, y, z]` (m).
    pub fn get(&self, i: usize) -> [f64; 3] {
        [self.x[i], self.y[i], self.z[i]]
    }

    /// `n` positions (the kernels set every one; old values are not cleared).
    fn resize(&mut self, n: usize) {
        for c in [&mut self.x, &mut self.y, &mut self.z] {
            c.resize(n, 0.0);
        }
    }
}

/// Where `∂(coordinate)/∂(parameter)` of pose `pose` sits in the Jacobian slice of
/// [`positions_and_jacobians`] over `n` poses: `(3 · parameter + coordinate) · n + pose`.
///
/// The slice is therefore the column-major 3n × 24 stacked Jacobian whose rows are all
/// x coordinates, then all y, then all z (row `coordinate · n + pose`), ready for a
/// matrix product.
#[inline]
pub fn jacobian_index(parameter: usize, coordinate: usize, pose: usize, n: usize) -> usize {
    (3 * parameter + coordinate) * n + pose
}

/// Probe positions (m) of every pose of `q` into `out` (resized to the number of poses).
pub fn positions(p: &Params, q: &JointColumns, out: &mut Positions) {
    out.resize(q.len());
    let [x, y, z] = [&mut out.x, &mut out.y, &mut out.z];
    dispatch!(positions_kernel(p, &q.slices(), x, y, z) else positions_scalar);
}

/// The stacked Jacobian of many poses: 72 n entries laid out as [`jacobian_index`]
/// says, read-only outside this module (it dereferences to the slice).
///
/// It keeps the entries that are the same for every pose ([`CONSTANT_ENTRIES`]: the
/// columns of parameters that do not enter the position, a0's (0, 0, 1), and the z of
/// r0's and theta_offset0's columns): they are written once when the number of poses
/// changes, not on every call, so a buffer reused from call to call costs 55 stores per
/// pose instead of 72.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Jacobians {
    entries: Vec<f64>,
    /// Number of poses the entries, and their constants, are laid out for.
    poses: usize,
}

impl Jacobians {
    /// No poses.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of poses.
    pub fn poses(&self) -> usize {
        self.poses
    }

    /// `∂(coordinate)/∂(parameter)` of pose `pose` (m/m or m/rad); `None` if an index is
    /// out of range (parameter < 24, coordinate < 3, pose < [`Jacobians::poses`]).
    pub fn get(&self, parameter: usize, coordinate: usize, pose: usize) -> Option<f64> {
        if parameter >= N_PARAMS || coordinate >= 3 || pose >= self.poses {
            return None;
        }
        self.entries
            .get(jacobian_index(parameter, coordinate, pose, self.poses))
            .copied()
    }

    /// The entries laid out for `n` poses, the constant ones set: the kernels set the rest.
    fn prepare(&mut self, n: usize) -> &mut [f64] {
        if n != self.poses || self.entries.len() != 3 * N_PARAMS * n {
            self.entries.clear();
            self.entries.resize(3 * N_PARAMS * n, 0.0);
            for &(row, v) in &CONSTANT_ENTRIES {
                self.entries[row * n..(row + 1) * n].fill(v);
            }
            self.poses = n;
        }
        &mut self.entries
    }
}

impl std::ops::Deref for Jacobians {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.entries
    }
}

/// Probe positions (m) and Jacobians (m/m, m/rad; paper column order) of every pose of
/// `q`. `out` is resized; `jac` is laid out for the poses of `q` as [`jacobian_index`]
/// says. Columns of parameters that do not enter the position are exactly zero.
pub fn positions_and_jacobians(
    p: &Params,
    q: &JointColumns,
    out: &mut Positions,
    jac: &mut Jacobians,
) {
    let n = q.len();
    out.resize(n);
    // The kernel sets every entry but the constant ones.
    let jac = jac.prepare(n);
    let [x, y, z] = [&mut out.x, &mut out.y, &mut out.z];
    dispatch!(jacobians_kernel(p, &q.slices(), x, y, z, jac) else jacobians_scalar);
}

/// `(sin, cos)` of each value of `x` into `s` and `c` (resized): the polynomial the
/// batch kernels use, for comparison with the floor of six `sin_cos` calls per pose.
pub fn sin_cos_columns(x: &[f64], s: &mut Vec<f64>, c: &mut Vec<f64>) {
    s.resize(x.len(), 0.0);
    c.resize(x.len(), 0.0);
    dispatch!(sin_cos_kernel(x, s, c) else sin_cos_scalar);
}

/// The kernels compiled with wider vector units (x86-64).
#[cfg(target_arch = "x86_64")]
mod wide {
    macro_rules! variants {
        ($name:ident($($arg:ident: $ty:ty),*)) => {
            pub(super) mod $name {
                #[allow(unused_imports)]
                use super::super::*;
                use super::super::kernels::$name as kernel;
                #[target_feature(enable = "avx512f,fma")]
                pub(in super::super) unsafe fn avx512($($arg: $ty),*) {
                    kernel($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                pub(in super::super) unsafe fn avx2($($arg: $ty),*) {
                    kernel($($arg),*)
                }
            }
        };
    }
    variants!(positions_kernel(
        p: &Params,
        q: &[&[f64]; N_JOINTS],
        x: &mut [f64],
        y: &mut [f64],
        z: &mut [f64]
    ));
    variants!(jacobians_kernel(
        p: &Params,
        q: &[&[f64]; N_JOINTS],
        x: &mut [f64],
        y: &mut [f64],
        z: &mut [f64],
        jac: &mut [f64]
    ));
    variants!(sin_cos_kernel(x: &[f64], s: &mut [f64], c: &mut [f64]));
}
