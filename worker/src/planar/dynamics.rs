//! Lagrange–Euler dynamics of the planar RR arm with uniform thin-rod links
//! (centre of mass at li/2, inertia mi·li²/12) and viscous friction (docs/model.md §2).

use nalgebra::{Matrix2, Vector2};
use robopt_protocol::{Design, SimulationSettings};

use crate::trig::sincos;

/// sin and cos of both joint angles, from [`sincos`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct JointTrig {
    pub s1: f64,
    pub c1: f64,
    pub s2: f64,
    pub c2: f64,
}

impl JointTrig {
    #[inline(always)]
    pub fn of(q: Vector2<f64>) -> JointTrig {
        let (s1, c1) = sincos(q[0]);
        let (s2, c2) = sincos(q[1]);
        JointTrig { s1, c1, s2, c2 }
    }
}

/// The constants of the equations of motion of one built arm, computed once
/// so a time step does only the state-dependent work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// Link lengths, m.
    pub l1: f64,
    pub l2: f64,
    /// `m1 l1²/3 + m2 l1² + m2 l2²/3`: the constant part of M11, kg·m².
    pub(crate) inertia_11: f64,
    /// `m2 l1 l2`: the coefficient of cos θ2 in M11, kg·m².
    pub(crate) coupling: f64,
    /// `m2 l1 l2 / 2`: the coefficient of cos θ2 in M12 and of sin θ2 in h
    /// (halving is exact), kg·m².
    pub(crate) half_coupling: f64,
    /// `m2 l2²/3` = M22, kg·m².
    pub(crate) inertia_22: f64,
    /// `(m1/2 + m2) g l1`, N·m.
    pub(crate) gravity_1: f64,
    /// `m2 g l2 / 2`, N·m.
    pub(crate) gravity_2: f64,
    /// Viscous friction B, N·m·s/rad.
    pub(crate) friction: [f64; 2],
    /// g along −y, m/s² (kept for the potential energy).
    gravity: f64,
    m1: f64,
    m2: f64,
    /// The PD gains of its drives (docs/model.md §8), per joint: Kp in
    /// N·m/rad, Kd in N·m·s/rad; 0 unless given.
    pub kp: [f64; 2],
    pub kd: [f64; 2],
}

impl Arm {
    pub fn new(design: Design, settings: &SimulationSettings) -> Arm {
        let Design { l1, l2, m1, m2 } = design;
        let g = settings.gravity;
        Arm {
            l1,
            l2,
            inertia_11: m1 * l1 * l1 / 3.0 + m2 * l1 * l1 + m2 * l2 * l2 / 3.0,
            coupling: m2 * l1 * l2,
            half_coupling: 0.5 * (m2 * l1 * l2),
            inertia_22: m2 * l2 * l2 / 3.0,
            gravity_1: (m1 / 2.0 + m2) * g * l1,
            gravity_2: m2 * g * l2 / 2.0,
            friction: settings.friction,
            gravity: g,
            m1,
            m2,
            kp: [0.0; 2],
            kd: [0.0; 2],
        }
    }

    /// The same arm as a DH chain (docs/model.md §7: n = 2, a = (l1, l2),
    /// d = α = θ = 0, thin rods, gravity [0, −g, 0]), its friction and
    /// gains: for the checks the chain has (its dynamics agree with this
    /// arm's to rounding, not bit for bit).
    pub fn chain(&self) -> Result<robopt_kernel::Chain, robopt_kernel::ChainError> {
        use robopt_kernel::Link;
        let link = |l: f64, m: f64, j: usize| {
            Link::new(l, 0.0, 0.0, 0.0, m)
                .with_friction(self.friction[j])
                .with_gains(self.kp[j], self.kd[j])
        };
        robopt_kernel::Chain::new(&[link(self.l1, self.m1, 0), link(self.l2, self.m2, 1)])
            .map(|chain| chain.with_gravity([0.0, -self.gravity, 0.0]))
    }

    /// The arm with these PD gains.
    pub fn with_gains(mut self, kp: [f64; 2], kd: [f64; 2]) -> Arm {
        self.kp = kp;
        self.kd = kd;
        self
    }

    /// `M11 = m1 l1²/3 + m2 l1² + m2 l2²/3 + m2 l1 l2 cos θ2`,
    /// `M12 = M21 = m2 l2²/3 + m2 l1 l2 cos θ2 / 2`, `M22 = m2 l2²/3`.
    #[inline(always)]
    pub fn mass_matrix(&self, cos_theta2: f64) -> Matrix2<f64> {
        let m11 = self.coupling.mul_add(cos_theta2, self.inertia_11);
        let m12 = self.half_coupling.mul_add(cos_theta2, self.inertia_22);
        Matrix2::new(m11, m12, m12, self.inertia_22)
    }

    /// Everything in τ but the inertial term M q̈:
    /// `c1 = −2h θ̇1 θ̇2 − h θ̇2² + G1 + B1 θ̇1`, `c2 = h θ̇1² + G2 + B2 θ̇2`, with
    /// `h = m2 l1 l2 sin θ2 / 2`, `G2 = m2 g l2 cos(θ1+θ2)/2`,
    /// `G1 = (m1/2 + m2) g l1 cos θ1 + G2`, and
    /// `cos(θ1+θ2) = cos θ1 cos θ2 − sin θ1 sin θ2`.
    /// The kernel (`kernel.rs`) evaluates exactly these expressions in this
    /// order, with the same fused multiply-adds, lane by lane, so both give
    /// the same bits.
    #[inline(always)]
    fn bias_torque(&self, qd: Vector2<f64>, angles: &JointTrig) -> Vector2<f64> {
        let h = self.half_coupling * angles.s2;
        let c12 = angles.c1.mul_add(angles.c2, -(angles.s1 * angles.s2));
        let g2 = self.gravity_2 * c12;
        let g1 = self.gravity_1.mul_add(angles.c1, g2);
        let coriolis = (-2.0 * h * qd[0]).mul_add(qd[1], -(h * qd[1]) * qd[1]);
        Vector2::new(
            self.friction[0].mul_add(qd[0], coriolis + g1),
            self.friction[1].mul_add(qd[1], (h * qd[0]).mul_add(qd[0], g2)),
        )
    }

    /// Inverse dynamics: `τ = M(q) q̈ + c(q, q̇)`.
    #[inline(always)]
    pub fn inverse_dynamics(&self, q: Vector2<f64>, qd: Vector2<f64>, qdd: Vector2<f64>) -> Vector2<f64> {
        let angles = JointTrig::of(q);
        self.mass_matrix(angles.c2) * qdd + self.bias_torque(qd, &angles)
    }

    /// Forward dynamics: solves `M(q) q̈ = τ − c(q, q̇)` by Cramer's rule
    /// (M is symmetric positive definite for positive lengths and masses).
    #[inline(always)]
    pub fn forward_dynamics(&self, q: Vector2<f64>, qd: Vector2<f64>, tau: Vector2<f64>) -> Vector2<f64> {
        let angles = JointTrig::of(q);
        let m = self.mass_matrix(angles.c2);
        let rhs = tau - self.bias_torque(qd, &angles);
        let det = m[(0, 0)].mul_add(m[(1, 1)], -(m[(0, 1)] * m[(1, 0)]));
        Vector2::new(
            m[(1, 1)].mul_add(rhs[0], -(m[(0, 1)] * rhs[1])) / det,
            m[(0, 0)].mul_add(rhs[1], -(m[(1, 0)] * rhs[0])) / det,
        )
    }

    /// `T + V` with `T = ½ q̇ᵀ M q̇` and
    /// `V = m1 g (l1/2) sin θ1 + m2 g (l1 sin θ1 + (l2/2) sin(θ1+θ2))`, J.
    pub fn energy(&self, q: Vector2<f64>, qd: Vector2<f64>) -> f64 {
        let kinetic = 0.5 * qd.dot(&(self.mass_matrix(JointTrig::of(q).c2) * qd));
        let potential = self.gravity
            * (self.m1 * 0.5 * self.l1 * q[0].sin()
                + self.m2 * (self.l1 * q[0].sin() + 0.5 * self.l2 * (q[0] + q[1]).sin()));
        kinetic + potential
    }

    /// Power lost to viscous friction, `q̇ᵀ B q̇`, W.
    pub fn friction_power(&self, qd: Vector2<f64>) -> f64 {
        self.friction[0] * qd[0] * qd[0] + self.friction[1] * qd[1] * qd[1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn random_state(rng: &mut impl rand::Rng) -> (Arm, Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let design = Design::new(
            rng.random_range(0.1..0.8),
            rng.random_range(0.1..0.8),
            rng.random_range(0.5..8.0),
            rng.random_range(0.5..8.0),
        );
        let arm = Arm::new(design, &SimulationSettings::default());
        let mut v = || Vector2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
        (arm, v(), v(), v())
    }

    #[test]
    fn inverse_then_forward_dynamics_returns_the_acceleration() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..1000 {
            let (arm, q, qd, qdd) = random_state(&mut rng);
            let tau = arm.inverse_dynamics(q, qd, qdd);
            let back = arm.forward_dynamics(q, qd, tau);
            assert!(
                (back - qdd).norm() <= 1e-10 * (1.0 + qdd.norm()),
                "{qdd} -> {tau} -> {back}"
            );
        }
    }

    /// Along any motion, d(T+V)/dt = q̇ᵀ(τ − B q̇). Integrated with a fine
    /// RK4 (independent of the model's Euler stepping) over 50 ms under a
    /// constant torque, the energy change must equal the work done by τ less
    /// the friction losses.
    #[test]
    fn energy_changes_by_the_work_of_torque_less_friction() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20 {
            let (arm, mut q, mut qd, tau) = random_state(&mut rng);
            let e0 = arm.energy(q, qd);
            let power = |qd: Vector2<f64>| qd.dot(&tau) - arm.friction_power(qd);
            let f = |q: Vector2<f64>, qd: Vector2<f64>| (qd, arm.forward_dynamics(q, qd, tau));
            let dt = 1e-5;
            let mut work = 0.0;
            for _ in 0..5000 {
                let p0 = power(qd);
                let (k1q, k1v) = f(q, qd);
                let (k2q, k2v) = f(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v);
                let (k3q, k3v) = f(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v);
                let (k4q, k4v) = f(q + dt * k3q, qd + dt * k3v);
                q += dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
                qd += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
                work += 0.5 * dt * (p0 + power(qd));
            }
            let change = arm.energy(q, qd) - e0;
            assert!(
                (change - work).abs() <= 1e-6 * (1.0 + work.abs()),
                "ΔE = {change}, work = {work}"
            );
        }
    }

    #[test]
    fn the_mass_matrix_is_symmetric_positive_definite() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let (arm, q, _, _) = random_state(&mut rng);
            let m = arm.mass_matrix(JointTrig::of(q).c2);
            assert_eq!(m[(0, 1)], m[(1, 0)]);
            assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0);
        }
    }
}
