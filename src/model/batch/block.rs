//! The number the batch kernels compute on: one value for each of `N` poses at once
//! (`Block`), with the branchless polynomial `sin_cos` (`poly_sin_cos`) that lets the
//! whole chain vectorise.

use crate::model::Lanes;

/// `N` values the model is computed on at once, with the polynomial `sin_cos`.
#[derive(Clone, Copy)]
pub(super) struct Block<const N: usize>(pub(super) [f64; N]);

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> std::ops::$tr for Block<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Block(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);

impl<const N: usize> std::ops::Neg for Block<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Block(self.0.map(|v| -v))
    }
}

impl<const N: usize> Lanes for Block<N> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Block([v; N])
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let mut s = [0.0; N];
        let mut c = [0.0; N];
        for l in 0..N {
            (s[l], c[l]) = poly_sin_cos(self.0[l]);
        }
        (Block(s), Block(c))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Block(std::array::from_fn(|l| self.0[l].mul_add(a.0[l], b.0[l])))
    }
}

/// `(sin x, cos x)` for |x| ≤ `MAX_ANGLE`, without branches or calls.
///
/// `x = k·π/2 + r` with `k` the nearest integer to `x·2/π` (found by adding 1.5·2⁵²,
/// which also leaves `k mod 4` in the low bits); `r = x − k·P1 − k·P2` by two fused
/// multiply-adds with π/2 = P1 + P2 (Cody–Waite with FMA: the first is exact for
/// |x| ≥ 1 and rounded once below, the second adds k·1.5e-33 ≤ 1e-28 rad of error);
/// then Cephes' `sin.c` polynomials for |r| ≤ π/4 and the quadrant's swap and signs.
/// Every multiply-add is fused (one rounding): the kernels run only where the processor
/// has FMA.
#[inline(always)]
pub(super) fn poly_sin_cos(x: f64) -> (f64, f64) {
    const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
                                                // π/2 = P1 + P2 − 1.5e-33: P1 is π/2 rounded, P2 the rest rounded.
    const P1: f64 = std::f64::consts::FRAC_PI_2;
    const P2: f64 = 6.123_233_995_736_766e-17;
    const S: [f64; 6] = [
        1.589_623_015_765_465_680_60e-10,
        -2.505_074_776_285_780_728_66e-8,
        2.755_731_362_138_572_452_13e-6,
        -1.984_126_982_958_953_859_96e-4,
        8.333_333_333_322_118_588_78e-3,
        -1.666_666_666_666_663_072_95e-1,
    ];
    const C: [f64; 6] = [
        -1.135_853_652_138_768_173_00e-11,
        2.087_570_084_197_473_167_78e-9,
        -2.755_731_417_929_673_881_12e-7,
        2.480_158_728_885_170_453_48e-5,
        -1.388_888_888_887_305_641_16e-3,
        4.166_666_666_666_659_292_18e-2,
    ];
    let shifted = x.mul_add(TWO_OVER_PI, SHIFT);
    let k = shifted.to_bits();
    let kf = shifted - SHIFT;
    let r = (-kf).mul_add(P2, (-kf).mul_add(P1, x));
    let z = r * r;
    let horner = |p: &[f64; 6]| p[1..].iter().fold(p[0], |acc, &c| acc.mul_add(z, c));
    let (ps, pc) = (horner(&S), horner(&C));
    let sin_r = (r * z).mul_add(ps, r);
    let cos_r = (z * z).mul_add(pc, (-0.5f64).mul_add(z, 1.0));
    // Quadrant k mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s).
    let swap = k & 1 != 0;
    let (s, c) = if swap { (cos_r, sin_r) } else { (sin_r, cos_r) };
    let sin_sign = (k & 2) << 62;
    let cos_sign = (k.wrapping_add(1) & 2) << 62;
    (
        f64::from_bits(s.to_bits() ^ sin_sign),
        f64::from_bits(c.to_bits() ^ cos_sign),
    )
}
