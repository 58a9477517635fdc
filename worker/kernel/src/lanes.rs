//! `Lanes<W>`: W independent f64 values that every operation treats alike,
//! one per simulated run (W = 8 in the kernel, W = 1 for the scalar path).
//!
//! Every operation is the IEEE operation lane by lane (`+ − × ÷ √` and the
//! fused multiply-add written out as [`Lanes::mul_add`], which rounds once
//! whether the processor's FMA or libm's `fma` computes it), so lane l of a
//! W-lane computation has the bits of the same computation on one lane, on
//! every instruction set. The physics of this module is written once over
//! `Lanes<W>`; the compiler turns the lane loops into SIMD instructions.

// Every operation is an indexed loop over the lanes, the one shape the
// compiler reliably turns into SIMD instructions (and the same shape in each).
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// W values, one per run.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const W: usize>(pub [f64; W]);

impl<const W: usize> Default for Lanes<W> {
    #[inline(always)]
    fn default() -> Self {
        Lanes([0.0; W])
    }
}

impl<const W: usize> Lanes<W> {
    pub const ZERO: Lanes<W> = Lanes([0.0; W]);

    /// The same value in every lane.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        Lanes([x; W])
    }

    /// `self · a + b`, rounded once.
    #[inline(always)]
    pub fn mul_add(self, a: Self, b: Self) -> Self {
        let mut out = [0.0; W];
        for l in 0..W {
            out[l] = self.0[l].mul_add(a.0[l], b.0[l]);
        }
        Lanes(out)
    }

    /// `b − self · a`, rounded once.
    #[inline(always)]
    pub fn neg_mul_add(self, a: Self, b: Self) -> Self {
        let mut out = [0.0; W];
        for l in 0..W {
            out[l] = (-self.0[l]).mul_add(a.0[l], b.0[l]);
        }
        Lanes(out)
    }

    /// IEEE square root.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        let mut out = [0.0; W];
        for l in 0..W {
            out[l] = self.0[l].sqrt();
        }
        Lanes(out)
    }

    /// `self` clamped to `[−limit, limit]` (limit ≥ 0; a NaN stays NaN).
    #[inline(always)]
    pub fn clamp_magnitude(self, limit: Self) -> Self {
        let mut out = self.0;
        for l in 0..W {
            if out[l] > limit.0[l] {
                out[l] = limit.0[l];
            } else if out[l] < -limit.0[l] {
                out[l] = -limit.0[l];
            }
        }
        Lanes(out)
    }

    /// The larger of `self` and `x` in each lane, NaN where `x` is NaN (a
    /// NaN already in `self` stays: `x > NaN` is false).
    #[inline(always)]
    pub fn max_or_nan(self, x: Self) -> Self {
        let mut out = self.0;
        for l in 0..W {
            if x.0[l] > out[l] || x.0[l].is_nan() {
                out[l] = x.0[l];
            }
        }
        Lanes(out)
    }

    /// (sin, cos) by [`crate::trig::sincos`] in every lane.
    #[inline(always)]
    pub fn sincos(self) -> (Self, Self) {
        let (mut s, mut c) = ([0.0; W], [0.0; W]);
        for l in 0..W {
            (s[l], c[l]) = crate::trig::sincos(self.0[l]);
        }
        (Lanes(s), Lanes(c))
    }
}

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const W: usize> $trait for Lanes<W> {
            type Output = Lanes<W>;
            #[inline(always)]
            fn $method(self, rhs: Lanes<W>) -> Lanes<W> {
                let mut out = [0.0; W];
                for l in 0..W {
                    out[l] = self.0[l] $op rhs.0[l];
                }
                Lanes(out)
            }
        }
    };
}

lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl<const W: usize> AddAssign for Lanes<W> {
    #[inline(always)]
    fn add_assign(&mut self, rhs: Lanes<W>) {
        *self = *self + rhs;
    }
}

impl<const W: usize> SubAssign for Lanes<W> {
    #[inline(always)]
    fn sub_assign(&mut self, rhs: Lanes<W>) {
        *self = *self - rhs;
    }
}

impl<const W: usize> Neg for Lanes<W> {
    type Output = Lanes<W>;
    #[inline(always)]
    fn neg(self) -> Lanes<W> {
        let mut out = [0.0; W];
        for l in 0..W {
            out[l] = -self.0[l];
        }
        Lanes(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_lane_is_the_scalar_operation() {
        let a = Lanes([1.5, -2.0, 3.25, 1e-300]);
        let b = Lanes([0.1, 7.0, -0.3, 1e300]);
        let c = Lanes([2.0, 0.5, 1.0, -1.0]);
        for l in 0..4 {
            assert_eq!((a + b).0[l], a.0[l] + b.0[l]);
            assert_eq!((a - b).0[l], a.0[l] - b.0[l]);
            assert_eq!((a * b).0[l], a.0[l] * b.0[l]);
            assert_eq!((a / b).0[l], a.0[l] / b.0[l]);
            assert_eq!(a.mul_add(b, c).0[l], a.0[l].mul_add(b.0[l], c.0[l]));
            assert_eq!(a.neg_mul_add(b, c).0[l], (-a.0[l]).mul_add(b.0[l], c.0[l]));
            assert_eq!(b.sqrt().0[l].to_bits(), b.0[l].sqrt().to_bits());
        }
    }
}
