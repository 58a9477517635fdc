//! Joint-space point-to-point trajectories (SPEC §2):
//! `q(t) = qs + (qf − qs)·r(t/Tg)`.

use nalgebra::Vector2;
use robopt_protocol::Trajectory;

/// The time law r(s) on s ∈ [0, 1] and its first two derivatives.
#[inline(always)]
pub fn time_law(law: Trajectory, s: f64) -> [f64; 3] {
    match law {
        // r = 3s² − 2s³, r' = 6s − 6s², r'' = 6 − 12s.
        Trajectory::Cubic => [s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s), 6.0 - 12.0 * s],
        // r = 10s³ − 15s⁴ + 6s⁵, r' = 30s² − 60s³ + 30s⁴, r'' = 60s − 180s² + 120s³.
        Trajectory::Quintic => {
            let s2 = s * s;
            [
                s2 * s * (10.0 + s * (-15.0 + 6.0 * s)),
                30.0 * s2 * (1.0 - s) * (1.0 - s),
                60.0 * s * (1.0 + s * (-3.0 + 2.0 * s)),
            ]
        }
    }
}

/// A joint-space motion from `start` to `end` in `duration_s` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTrajectory {
    /// qs, rad.
    pub start: Vector2<f64>,
    /// qf, rad.
    pub end: Vector2<f64>,
    /// Tg, s.
    pub duration_s: f64,
    pub law: Trajectory,
}

impl JointTrajectory {
    /// (q, q̇, q̈) at time t: `q̇ = (qf − qs) r'(s)/Tg`, `q̈ = (qf − qs) r''(s)/Tg²`.
    #[inline(always)]
    pub fn sample(&self, t: f64) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let [r, dr, ddr] = time_law(self.law, t / self.duration_s);
        let delta = self.end - self.start;
        let inv_t = 1.0 / self.duration_s;
        (
            self.start + delta * r,
            delta * (dr * inv_t),
            delta * (ddr * inv_t * inv_t),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_laws_meet_their_end_conditions() {
        for law in [Trajectory::Cubic, Trajectory::Quintic] {
            let [r0, v0, a0] = time_law(law, 0.0);
            let [r1, v1, a1] = time_law(law, 1.0);
            assert_eq!((r0, v0, r1, v1), (0.0, 0.0, 1.0, 0.0), "{law}");
            if law == Trajectory::Quintic {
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
        for law in [Trajectory::Cubic, Trajectory::Quintic] {
            for s in [0.05, 0.3, 0.5, 0.77, 0.95] {
                let [_, dr, ddr] = time_law(law, s);
                let rp = time_law(law, s + h);
                let rm = time_law(law, s - h);
                assert!(((rp[0] - rm[0]) / (2.0 * h) - dr).abs() < 1e-8, "{law} r' at {s}");
                assert!(((rp[1] - rm[1]) / (2.0 * h) - ddr).abs() < 1e-7, "{law} r'' at {s}");
            }
        }
    }

    #[test]
    fn a_trajectory_runs_from_start_to_end() {
        let traj = JointTrajectory {
            start: Vector2::new(0.1, 1.2),
            end: Vector2::new(1.0, -0.4),
            duration_s: 1.5,
            law: Trajectory::Quintic,
        };
        assert_eq!(traj.sample(0.0).0, traj.start);
        assert!((traj.sample(1.5).0 - traj.end).norm() < 1e-15);
        assert!(traj.sample(1.5).1.norm() < 1e-15);
    }
}
