//! sin and cos of our own, branch-free, so that the simulation gives the same
//! bits on every machine (no dependence on the platform's libm) and in every
//! lane width (scalar, AVX2, AVX-512: only IEEE additions, multiplications,
//! bit operations and the fused multiply-adds written out as `mul_add`, which
//! round once whether the processor's FMA or libm's `fma` computes them, in a
//! fixed order).
//!
//! Range reduction by Cody–Waite with π/2 split in two (fdlibm's
//! `pio2_1`, `pio2_1t`), valid for |x| < 2⁵⁰; on the reduced argument
//! r ∈ [−π/4, π/4] the minimax polynomials of fdlibm's `__kernel_sin` and
//! `__kernel_cos`. Error within about 1 ulp for the angles a manipulator
//! reaches (the tests bound it against libm).
//!
//! **What is portable, exactly.** The time loop — commanded torque, forward
//! dynamics, Euler steps, the final forward kinematics and distance — uses
//! only this sincos and IEEE operations: the same bits on any IEEE-754
//! machine. Three places call the platform's libm and are the same bits only
//! where its functions are (every x86-64 Linux with glibc ≥ 2.28, where
//! robopt is built and tested): the closed-form inverse kinematics of the
//! planar arm's two task points (`acos`, `atan2`, `sin`, `cos`), the reach
//! check (`hypot`) and the GA's SBX and polynomial mutation (`pow`); and the
//! standard normal draws of the disturbance and the Monte Carlo come from
//! `rand_distr`'s ziggurat, whose rare wedge and tail steps call `exp` and
//! `ln`. Measured against the `libm` crate (musl's), glibc differs in the
//! last bit for 7.6 % of `acos` and 18 % of `atan2` arguments: a build on
//! musl or macOS would start its trajectories one ulp elsewhere, and every
//! number after differs. Swapping them for a portable library here would
//! have moved every result of the study (the golden test), so they stay.

// fdlibm's constants, written as it publishes them (more digits than an f64
// holds, which is how they are quoted and checked).
#![allow(clippy::excessive_precision)]

const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
/// First 33 bits of π/2, so `n · PIO2_1` is exact for |n| < 2²⁰.
const PIO2_1: f64 = 1.57079632673412561417e+00;
/// π/2 − PIO2_1.
const PIO2_1T: f64 = 6.07710050650619224932e-11;
/// 1.5 · 2⁵²: adding and subtracting it rounds to the nearest integer.
const ROUNDER: f64 = 6755399441055744.0;

const S1: f64 = -1.66666666666666324348e-01;
const S2: f64 = 8.33333333332248946124e-03;
const S3: f64 = -1.98412698298579493134e-04;
const S4: f64 = 2.75573137070700676789e-06;
const S5: f64 = -2.50507602534068634195e-08;
const S6: f64 = 1.58969099521155010221e-10;

const C1: f64 = 4.16666666666666019037e-02;
const C2: f64 = -1.38888888888741095749e-03;
const C3: f64 = 2.48015872894767294178e-05;
const C4: f64 = -2.75573143513906633035e-07;
const C5: f64 = 2.08757232129817482790e-09;
const C6: f64 = -1.13596475577881948265e-11;

/// (sin x, cos x).
#[inline(always)]
pub fn sincos(x: f64) -> (f64, f64) {
    // n = round(x · 2/π); its two low bits are the quadrant.
    let shifted = x.mul_add(TWO_OVER_PI, ROUNDER);
    let quadrant = shifted.to_bits();
    let n = shifted - ROUNDER;
    // Cody–Waite with fused steps: x − n·PIO2_1 is exact, then − n·PIO2_1T.
    let r = (-n).mul_add(PIO2_1T, (-n).mul_add(PIO2_1, x));

    let z = r * r;
    // sin r = r + r³ (S1 + z (S2 + … )).
    let sin_poly = z.mul_add(z.mul_add(z.mul_add(z.mul_add(S6, S5), S4), S3), S2);
    let sin_r = (z * r).mul_add(z.mul_add(sin_poly, S1), r);
    // cos r = w + (((1 − w) − z/2) + z² (C1 + z (C2 + …))), w = 1 − z/2.
    let cos_poly = z * z.mul_add(z.mul_add(z.mul_add(z.mul_add(z.mul_add(C6, C5), C4), C3), C2), C1);
    let half_z = 0.5 * z;
    let w = 1.0 - half_z;
    let cos_r = w + z.mul_add(cos_poly, (1.0 - w) - half_z);

    // Quadrant q: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s).
    let odd = quadrant & 1;
    let select = 0u64.wrapping_sub(odd); // all ones when odd
    let (s_bits, c_bits) = (sin_r.to_bits(), cos_r.to_bits());
    let sin_bits = (s_bits & !select) | (c_bits & select);
    let cos_bits = (c_bits & !select) | (s_bits & select);
    let sin_sign = (quadrant & 2) << 62;
    let cos_sign = (quadrant.wrapping_add(1) & 2) << 62;
    (f64::from_bits(sin_bits ^ sin_sign), f64::from_bits(cos_bits ^ cos_sign))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        let spacing = f64::EPSILON * b.abs().max(f64::MIN_POSITIVE);
        (a - b).abs() / spacing
    }

    #[test]
    fn sincos_agrees_with_libm_within_about_an_ulp() {
        let mut worst = (0.0f64, 0.0f64);
        let mut worst_abs = 0.0f64;
        for i in 0..2_000_001 {
            let x = -30.0 + 60.0 * i as f64 / 2_000_000.0;
            let (s, c) = sincos(x);
            // Relative to the value, except near zeros of sin/cos where the
            // absolute error (what the dynamics feel) is the measure.
            if x.sin().abs() > 1e-3 {
                worst.0 = worst.0.max(ulps(s, x.sin()));
            }
            if x.cos().abs() > 1e-3 {
                worst.1 = worst.1.max(ulps(c, x.cos()));
            }
            worst_abs = worst_abs.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst.0 <= 2.0 && worst.1 <= 2.0, "worst ulps (sin, cos): {worst:?}");
        assert!(worst_abs <= 2.3e-16, "worst absolute error {worst_abs:e}");
    }

    #[test]
    fn sincos_is_exact_at_the_special_points() {
        assert_eq!(sincos(0.0), (0.0, 1.0));
        let (s, c) = sincos(std::f64::consts::FRAC_PI_2);
        assert!((s - 1.0).abs() <= f64::EPSILON && c.abs() < 1e-16);
        let (s, c) = sincos(-std::f64::consts::PI);
        assert!(s.abs() < 1e-15 && (c + 1.0).abs() <= f64::EPSILON);
    }
}
