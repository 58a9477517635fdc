//! The joint-space time law of a point-to-point motion (docs/model.md §2):
//! `q(t) = qs + (qf − qs)·r(t/Tg)`.

/// The time law `r(s)` on s ∈ [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeLaw {
    /// `r(s) = 3s² − 2s³`: zero end velocities.
    Cubic,
    /// `r(s) = 10s³ − 15s⁴ + 6s⁵`: zero end velocities and accelerations.
    Quintic,
}

/// The time law r(s) on s ∈ [0, 1] and its first two derivatives.
#[inline(always)]
pub fn time_law(law: TimeLaw, s: f64) -> [f64; 3] {
    match law {
        // r = 3s² − 2s³, r' = 6s − 6s², r'' = 6 − 12s.
        TimeLaw::Cubic => [s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s), 6.0 - 12.0 * s],
        // r = 10s³ − 15s⁴ + 6s⁵, r' = 30s² − 60s³ + 30s⁴, r'' = 60s − 180s² + 120s³.
        TimeLaw::Quintic => {
            let s2 = s * s;
            [
                s2 * s * (10.0 + s * (-15.0 + 6.0 * s)),
                30.0 * s2 * (1.0 - s) * (1.0 - s),
                60.0 * s * (1.0 + s * (-3.0 + 2.0 * s)),
            ]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_laws_meet_their_end_conditions() {
        for law in [TimeLaw::Cubic, TimeLaw::Quintic] {
            let [r0, v0, a0] = time_law(law, 0.0);
            let [r1, v1, a1] = time_law(law, 1.0);
            assert_eq!((r0, v0, r1, v1), (0.0, 0.0, 1.0, 0.0), "{law:?}");
            if law == TimeLaw::Quintic {
                assert_eq!((a0, a1), (0.0, 0.0));
            } else {
                assert_eq!((a0, a1), (6.0, -6.0));
            }
            // Symmetric about the midpoint: r(1 − s) = 1 − r(s).
            for s in [0.1, 0.25, 0.4] {
                assert!((time_law(law, 1.0 - s)[0] - (1.0 - time_law(law, s)[0])).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn derivatives_agree_with_finite_differences() {
        let h = 1e-6;
        for law in [TimeLaw::Cubic, TimeLaw::Quintic] {
            for s in [0.05, 0.3, 0.5, 0.77, 0.95] {
                let [_, dr, ddr] = time_law(law, s);
                let rp = time_law(law, s + h);
                let rm = time_law(law, s - h);
                assert!(((rp[0] - rm[0]) / (2.0 * h) - dr).abs() < 1e-8, "{law:?} r' at {s}");
                assert!(((rp[1] - rm[1]) / (2.0 * h) - ddr).abs() < 1e-7, "{law:?} r'' at {s}");
            }
        }
    }
}
