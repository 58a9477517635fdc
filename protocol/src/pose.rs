//! A rigid pose, as URDF writes one: a translation `xyz` (m) and fixed-axis
//! roll, pitch, yaw `rpy` (rad), `R = Rz(yaw) · Ry(pitch) · Rx(roll)`; a
//! point p of the posed frame is `R p + xyz` in the frame it is posed in.

/// `[arm] base`: where frame 0 of a DH arm is in the world.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// m.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw about the fixed x, y, z axes, rad.
    pub rpy: [f64; 3],
}

impl Pose {
    /// No translation, no rotation: frame 0 is the world.
    pub fn is_identity(&self) -> bool {
        self.xyz == [0.0; 3] && self.rpy == [0.0; 3]
    }

    /// `R = Rz(yaw) · Ry(pitch) · Rx(roll)`, row-major.
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        let [r, p, y] = self.rpy;
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        let (sy, cy) = y.sin_cos();
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    }

    /// A point of the posed frame in the outer one: `R p + xyz`.
    pub fn point_out(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotation();
        std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.xyz[i])
    }

    /// A point of the outer frame in the posed one: `Rᵀ (p − xyz)`.
    pub fn point_in(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotation();
        let d = [p[0] - self.xyz[0], p[1] - self.xyz[1], p[2] - self.xyz[2]];
        std::array::from_fn(|j| r[0][j] * d[0] + r[1][j] * d[1] + r[2][j] * d[2])
    }

    /// A direction (a vector) of the outer frame in the posed one: `Rᵀ v`.
    pub fn vector_in(&self, v: [f64; 3]) -> [f64; 3] {
        let r = self.rotation();
        std::array::from_fn(|j| r[0][j] * v[0] + r[1][j] * v[1] + r[2][j] * v[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_and_out_are_inverses_and_the_rotation_is_urdfs() {
        let pose = Pose {
            xyz: [0.1, -0.2, 0.3],
            rpy: [0.3, -0.7, 1.9],
        };
        let p = [0.4, 0.5, -0.6];
        let back = pose.point_in(pose.point_out(p));
        for k in 0..3 {
            assert!((back[k] - p[k]).abs() < 1e-15);
        }
        // Yaw alone turns x into y.
        let yaw = Pose {
            xyz: [0.0; 3],
            rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        };
        let x = yaw.point_out([1.0, 0.0, 0.0]);
        assert!((x[0]).abs() < 1e-15 && (x[1] - 1.0).abs() < 1e-15);
        // R is a rotation: RᵀR = I, det 1; and the fixed-axis order.
        let r = pose.rotation();
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
                assert!((dot - f64::from(u8::from(i == j))).abs() < 1e-15);
            }
        }
        let roll_then_pitch = Pose {
            xyz: [0.0; 3],
            rpy: [std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2, 0.0],
        };
        // Rx(90°) takes y to z, then Ry(90°) takes z to x.
        let y = roll_then_pitch.point_out([0.0, 1.0, 0.0]);
        assert!((y[0] - 1.0).abs() < 1e-15, "{y:?}");
    }
}
