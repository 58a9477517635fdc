//! Forward and inverse kinematics of the planar RR arm (docs/model.md §2). Joint
//! angles are measured from +x, θ2 relative to link 1.

use nalgebra::Vector2;

/// `x = l1 cos θ1 + l2 cos(θ1+θ2)`, `y = l1 sin θ1 + l2 sin(θ1+θ2)`, with
/// `cos(θ1+θ2) = c1 c2 − s1 s2` and `sin(θ1+θ2) = s1 c2 + c1 s2` (as the
/// kernel computes them).
#[inline(always)]
pub fn forward_kinematics(l1: f64, l2: f64, q: Vector2<f64>) -> [f64; 2] {
    let (s1, c1) = crate::trig::sincos(q[0]);
    let (s2, c2) = crate::trig::sincos(q[1]);
    let c12 = c1 * c2 - s1 * s2;
    let s12 = s1 * c2 + c1 * s2;
    [l1 * c1 + l2 * c12, l1 * s1 + l2 * s12]
}

/// ‖point − target‖ as `sqrt(dx² + dy²)` (IEEE square root: the same bits
/// everywhere, unlike a libm `hypot`).
#[inline(always)]
pub fn distance(point: [f64; 2], target: [f64; 2]) -> f64 {
    let (dx, dy) = (point[0] - target[0], point[1] - target[1]);
    (dx * dx + dy * dy).sqrt()
}

/// `(l1−l2)² ≤ x²+y² ≤ (l1+l2)²`, evaluated as the distance outside that
/// annulus in m (0 when the point is reachable).
pub fn reach_violation(l1: f64, l2: f64, point: [f64; 2]) -> f64 {
    let r = point[0].hypot(point[1]);
    (r - (l1 + l2)).max(0.0) + ((l1 - l2).abs() - r).max(0.0)
}

/// `D = (x²+y²−l1²−l2²)/(2 l1 l2)`, `θ2 = s·acos(D)`,
/// `θ1 = atan2(y, x) − atan2(l2 sin θ2, l1 + l2 cos θ2)`.
/// None when the point lies outside the reachable annulus; D is clamped to
/// [−1, 1] only against rounding on its boundary.
pub fn inverse_kinematics(l1: f64, l2: f64, point: [f64; 2], elbow_sign: i32) -> Option<Vector2<f64>> {
    if reach_violation(l1, l2, point) > 0.0 {
        return None;
    }
    let [x, y] = point;
    let d = ((x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let theta2 = f64::from(elbow_sign.signum()) * d.acos();
    let theta1 = y.atan2(x) - (l2 * theta2.sin()).atan2(l1 + l2 * theta2.cos());
    Some(Vector2::new(theta1, theta2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_then_forward_kinematics_returns_the_point_for_both_elbows() {
        let arms = [(0.4, 0.4), (0.3, 0.5), (0.55, 0.25)];
        let points = [[0.45, 0.15], [0.15, 0.45], [-0.3, 0.2], [0.1, -0.5], [0.0, 0.35]];
        for (l1, l2) in arms {
            for p in points {
                for elbow in [1, -1] {
                    let Some(q) = inverse_kinematics(l1, l2, p, elbow) else {
                        assert!(reach_violation(l1, l2, p) > 0.0);
                        continue;
                    };
                    assert_eq!(q[1].signum(), f64::from(elbow), "elbow sign of {p:?}");
                    let back = forward_kinematics(l1, l2, q);
                    assert!(
                        (back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12,
                        "{p:?} -> {back:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn points_outside_the_annulus_have_no_inverse() {
        assert!(inverse_kinematics(0.3, 0.3, [0.7, 0.0], 1).is_none());
        assert!(inverse_kinematics(0.5, 0.2, [0.1, 0.1], 1).is_none());
        assert!((reach_violation(0.3, 0.3, [0.7, 0.0]) - 0.1).abs() < 1e-12);
        assert_eq!(reach_violation(0.3, 0.3, [0.6, 0.0]), 0.0);
    }
}
