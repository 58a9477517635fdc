//! Joint-space point-to-point trajectories (docs/model.md §2):
//! `q(t) = qs + (qf − qs)·r(t/Tg)`.

use nalgebra::Vector2;
use robopt_kernel::time_law::{time_law, TimeLaw};
use robopt_protocol::Trajectory;

/// The kernel's time law of a problem's trajectory.
pub fn time_law_of(trajectory: Trajectory) -> TimeLaw {
    match trajectory {
        Trajectory::Cubic => TimeLaw::Cubic,
        Trajectory::Quintic => TimeLaw::Quintic,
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

impl Default for JointTrajectory {
    /// A motion of one second that stays at 0.
    fn default() -> Self {
        JointTrajectory {
            start: Vector2::zeros(),
            end: Vector2::zeros(),
            duration_s: 1.0,
            law: Trajectory::Cubic,
        }
    }
}

impl JointTrajectory {
    /// (q, q̇, q̈) at time t: `q̇ = (qf − qs) r'(s)/Tg`, `q̈ = (qf − qs) r''(s)/Tg²`.
    #[inline(always)]
    pub fn sample(&self, t: f64) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let [r, dr, ddr] = time_law(time_law_of(self.law), t / self.duration_s);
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
