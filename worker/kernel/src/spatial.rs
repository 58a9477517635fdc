//! Spatial (6-D) algebra for the recursive dynamics, on lanes, in
//! elementary steps: the pose of body i in body i−1 is
//! `Tx(a_{i−1}) · Rx(α_{i−1}) · Tz(d_i) · Rz(q_i + θ_i)` (see `model.rs`), so
//! every transform is two rotations about a coordinate axis and two shifts
//! along one, each touching only a few entries.
//!
//! Conventions (Featherstone): a motion is (ω, v) with v the velocity of the
//! point at the frame's origin, a force (n, f) with n the moment about the
//! origin. An inertia maps motion to momentum,
//! `[n; f] = [[A, B], [Bᵀ, C]] [ω; v]`, A and C symmetric. A rotation about
//! axis K has unit vectors `R e_I = c e_I + s e_J`, `R e_J = −s e_I + c e_J`
//! with (I, J, K) cyclic; "out" maps child coordinates to the parent's
//! (`u_p = R u_c`), "in" the reverse. A shift by `d e_K` moves the reference
//! point from the parent's point to the child's, which lies at `d e_K` from it.
//!
//! Symmetric 3×3 blocks are stored whole and kept symmetric by writing both
//! halves of every computed entry.

use crate::lanes::Lanes;

pub type Vec3<const W: usize> = [Lanes<W>; 3];
pub type Mat3<const W: usize> = [[Lanes<W>; 3]; 3];

/// The two axes after K, cyclically.
#[inline(always)]
const fn others(k: usize) -> (usize, usize) {
    ((k + 1) % 3, (k + 2) % 3)
}

/// cos, sin of a rotation angle φ, and of 2φ (`cos 2φ = c² − s²`,
/// `sin 2φ = 2cs`) for rotating symmetric tensors.
#[derive(Debug, Clone, Copy, Default)]
pub struct AxisRotation<const W: usize> {
    pub cos: Lanes<W>,
    pub sin: Lanes<W>,
    pub cos2: Lanes<W>,
    pub sin2: Lanes<W>,
}

impl<const W: usize> AxisRotation<W> {
    #[inline(always)]
    pub fn new(cos: Lanes<W>, sin: Lanes<W>) -> Self {
        let cs = cos * sin;
        AxisRotation {
            cos,
            sin,
            cos2: cos.mul_add(cos, -(sin * sin)),
            sin2: cs + cs,
        }
    }

    /// By [`crate::trig::sincos`].
    #[inline(always)]
    pub fn of_angle(angle: Lanes<W>) -> Self {
        let (sin, cos) = angle.sincos();
        AxisRotation::new(cos, sin)
    }
}

/// `u_p = R u_c`: `u'_I = c u_I − s u_J`, `u'_J = s u_I + c u_J`.
#[inline(always)]
pub fn rotate_out<const K: usize, const W: usize>(r: &AxisRotation<W>, u: Vec3<W>) -> Vec3<W> {
    let (i, j) = others(K);
    let mut out = u;
    out[i] = r.cos.mul_add(u[i], -(r.sin * u[j]));
    out[j] = r.sin.mul_add(u[i], r.cos * u[j]);
    out
}

/// `u_c = Rᵀ u_p`: `u'_I = c u_I + s u_J`, `u'_J = c u_J − s u_I`.
#[inline(always)]
pub fn rotate_in<const K: usize, const W: usize>(r: &AxisRotation<W>, u: Vec3<W>) -> Vec3<W> {
    let (i, j) = others(K);
    let mut out = u;
    out[i] = r.cos.mul_add(u[i], r.sin * u[j]);
    out[j] = r.cos.mul_add(u[j], -(r.sin * u[i]));
    out
}

/// `R M Rᵀ` of a symmetric M: with `m̄ = (M_II + M_JJ)/2`,
/// `δ = (M_II − M_JJ)/2`, `t = δ cos 2φ − M_IJ sin 2φ`:
/// `M'_II = m̄ + t`, `M'_JJ = m̄ − t`, `M'_IJ = δ sin 2φ + M_IJ cos 2φ`,
/// `M'_IK = c M_IK − s M_JK`, `M'_JK = s M_IK + c M_JK`, `M'_KK = M_KK`.
#[inline(always)]
pub fn rotate_symmetric_out<const K: usize, const W: usize>(r: &AxisRotation<W>, m: &Mat3<W>) -> Mat3<W> {
    let (i, j) = others(K);
    let half = Lanes::splat(0.5);
    let mean = half * (m[i][i] + m[j][j]);
    let difference = half * (m[i][i] - m[j][j]);
    let t = r.cos2.mul_add(difference, -(r.sin2 * m[i][j]));
    let mut out = *m;
    out[i][i] = mean + t;
    out[j][j] = mean - t;
    out[i][j] = r.sin2.mul_add(difference, r.cos2 * m[i][j]);
    out[j][i] = out[i][j];
    out[i][K] = r.cos.mul_add(m[i][K], -(r.sin * m[j][K]));
    out[K][i] = out[i][K];
    out[j][K] = r.sin.mul_add(m[i][K], r.cos * m[j][K]);
    out[K][j] = out[j][K];
    out
}

/// `R B Rᵀ` of a general B: rows I, J mix, then columns I, J.
#[inline(always)]
pub fn rotate_general_out<const K: usize, const W: usize>(r: &AxisRotation<W>, b: &Mat3<W>) -> Mat3<W> {
    let (i, j) = others(K);
    let mut t = *b;
    for c in 0..3 {
        t[i][c] = r.cos.mul_add(b[i][c], -(r.sin * b[j][c]));
        t[j][c] = r.sin.mul_add(b[i][c], r.cos * b[j][c]);
    }
    let mut out = t;
    for row in &mut out {
        let (ti, tj) = (row[i], row[j]);
        row[i] = r.cos.mul_add(ti, -(r.sin * tj));
        row[j] = r.sin.mul_add(ti, r.cos * tj);
    }
    out
}

/// A spatial motion (ω, v) or force (n, f).
#[derive(Debug, Clone, Copy)]
pub struct Spatial<const W: usize> {
    /// ω (rad/s, rad/s²) or n (N·m).
    pub angular: Vec3<W>,
    /// v (m/s, m/s²) or f (N).
    pub linear: Vec3<W>,
}

impl<const W: usize> Default for Spatial<W> {
    #[inline(always)]
    fn default() -> Self {
        Spatial {
            angular: [Lanes::ZERO; 3],
            linear: [Lanes::ZERO; 3],
        }
    }
}

impl<const W: usize> Spatial<W> {
    /// Every component times `factor`.
    #[inline(always)]
    pub fn scale(&self, factor: Lanes<W>) -> Spatial<W> {
        let mut out = *self;
        for k in 0..3 {
            out.angular[k] = self.angular[k] * factor;
            out.linear[k] = self.linear[k] * factor;
        }
        out
    }

    #[inline(always)]
    pub fn add(&self, other: &Spatial<W>) -> Spatial<W> {
        let mut out = *self;
        for k in 0..3 {
            out.angular[k] += other.angular[k];
            out.linear[k] += other.linear[k];
        }
        out
    }

    /// Both parts rotated out about K.
    #[inline(always)]
    pub fn rotate_out<const K: usize>(&self, r: &AxisRotation<W>) -> Spatial<W> {
        Spatial {
            angular: rotate_out::<K, W>(r, self.angular),
            linear: rotate_out::<K, W>(r, self.linear),
        }
    }

    /// Both parts rotated in about K.
    #[inline(always)]
    pub fn rotate_in<const K: usize>(&self, r: &AxisRotation<W>) -> Spatial<W> {
        Spatial {
            angular: rotate_in::<K, W>(r, self.angular),
            linear: rotate_in::<K, W>(r, self.linear),
        }
    }

    /// A motion at the child's point: `v' = v + ω × d e_K`, i.e.
    /// `v_I += d ω_J`, `v_J −= d ω_I`.
    #[inline(always)]
    pub fn shift_motion_in<const K: usize>(&mut self, d: Lanes<W>) {
        let (i, j) = others(K);
        self.linear[i] = d.mul_add(self.angular[j], self.linear[i]);
        self.linear[j] = d.neg_mul_add(self.angular[i], self.linear[j]);
    }

    /// A force about the parent's point: `n' = n + d e_K × f`, i.e.
    /// `n_I −= d f_J`, `n_J += d f_I`.
    #[inline(always)]
    pub fn shift_force_out<const K: usize>(&mut self, d: Lanes<W>) {
        let (i, j) = others(K);
        self.angular[i] = d.neg_mul_add(self.linear[j], self.angular[i]);
        self.angular[j] = d.mul_add(self.linear[i], self.angular[j]);
    }

    /// `(ω, v) ×* (n, f) = (ω × n + v × f, ω × f)`.
    #[inline(always)]
    pub fn cross_force(&self, force: &Spatial<W>) -> Spatial<W> {
        let wn = cross(self.angular, force.angular);
        let vf = cross(self.linear, force.linear);
        Spatial {
            angular: [wn[0] + vf[0], wn[1] + vf[1], wn[2] + vf[2]],
            linear: cross(self.angular, force.linear),
        }
    }

    /// `(ω, v) ×m (e_z q̇, 0) = q̇ (ω_y, −ω_x, 0; v_y, −v_x, 0)`: the
    /// velocity-product acceleration of a revolute joint about z.
    #[inline(always)]
    pub fn cross_joint_rate(&self, rate: Lanes<W>) -> Spatial<W> {
        let zero = Lanes::ZERO;
        Spatial {
            angular: [self.angular[1] * rate, -(self.angular[0] * rate), zero],
            linear: [self.linear[1] * rate, -(self.linear[0] * rate), zero],
        }
    }

    /// `self += v ×m S·rate` ([`Spatial::cross_joint_rate`]) without adding
    /// its two exact zeros.
    #[inline(always)]
    pub fn add_cross_joint_rate(&mut self, v: &Spatial<W>, rate: Lanes<W>) {
        self.angular[0] += v.angular[1] * rate;
        self.angular[1] += -(v.angular[0] * rate);
        self.linear[0] += v.linear[1] * rate;
        self.linear[1] += -(v.linear[0] * rate);
    }

    /// `a·ω + b·v` summed as `a0ω0 + a1ω1 + a2ω2 + b0v0 + b1v1 + b2v2`.
    #[inline(always)]
    pub fn dot(&self, other: &Spatial<W>) -> Lanes<W> {
        let mut sum = self.angular[0] * other.angular[0];
        sum = self.angular[1].mul_add(other.angular[1], sum);
        sum = self.angular[2].mul_add(other.angular[2], sum);
        sum = self.linear[0].mul_add(other.linear[0], sum);
        sum = self.linear[1].mul_add(other.linear[1], sum);
        self.linear[2].mul_add(other.linear[2], sum)
    }
}

/// `a × b = (a_y b_z − a_z b_y, a_z b_x − a_x b_z, a_x b_y − a_y b_x)`.
#[inline(always)]
pub fn cross<const W: usize>(a: Vec3<W>, b: Vec3<W>) -> Vec3<W> {
    [
        a[1].mul_add(b[2], -(a[2] * b[1])),
        a[2].mul_add(b[0], -(a[0] * b[2])),
        a[0].mul_add(b[1], -(a[1] * b[0])),
    ]
}

/// `base + a × b`, each component `base + a_J b_K − a_K b_J` in two fused
/// multiply-adds (the second term first).
#[inline(always)]
pub fn add_cross<const W: usize>(base: Vec3<W>, a: Vec3<W>, b: Vec3<W>) -> Vec3<W> {
    [
        a[1].mul_add(b[2], a[2].neg_mul_add(b[1], base[0])),
        a[2].mul_add(b[0], a[0].neg_mul_add(b[2], base[1])),
        a[0].mul_add(b[1], a[1].neg_mul_add(b[0], base[2])),
    ]
}

/// `M u` for a 3×3 M, each row summed left to right.
#[inline(always)]
pub fn mat_vec<const W: usize>(m: &Mat3<W>, u: Vec3<W>) -> Vec3<W> {
    let mut out = [Lanes::ZERO; 3];
    for r in 0..3 {
        out[r] = m[r][2].mul_add(u[2], m[r][1].mul_add(u[1], m[r][0] * u[0]));
    }
    out
}

/// `Mᵀ u`.
#[inline(always)]
pub fn mat_t_vec<const W: usize>(m: &Mat3<W>, u: Vec3<W>) -> Vec3<W> {
    let mut out = [Lanes::ZERO; 3];
    for c in 0..3 {
        out[c] = m[2][c].mul_add(u[2], m[1][c].mul_add(u[1], m[0][c] * u[0]));
    }
    out
}

/// A rigid body's inertia about a frame's origin: mass m, first moment
/// `h = m c` (c the centre of mass), rotational inertia Ī about the origin.
/// As a spatial inertia `A = Ī`, `B = [h]×`, `C = m·1`.
#[derive(Debug, Clone, Copy, Default)]
pub struct RigidInertia<const W: usize> {
    /// kg.
    pub mass: Lanes<W>,
    /// kg·m.
    pub first_moment: Vec3<W>,
    /// kg·m², symmetric.
    pub rotational: Mat3<W>,
}

impl<const W: usize> RigidInertia<W> {
    /// Momentum of a motion: `(Ī ω + h × v, m v − h × ω)`.
    #[inline(always)]
    pub fn apply(&self, motion: &Spatial<W>) -> Spatial<W> {
        let iw = mat_vec(&self.rotational, motion.angular);
        let hv = cross(self.first_moment, motion.linear);
        let hw = cross(self.first_moment, motion.angular);
        let mut out = Spatial::default();
        for k in 0..3 {
            out.angular[k] = iw[k] + hv[k];
            out.linear[k] = self.mass.mul_add(motion.linear[k], -hw[k]);
        }
        out
    }

    /// The net force of a body moving with velocity v and acceleration a,
    /// `I a + v ×* I v`, with the six cross products of that form folded
    /// into three (the Jacobi identity): with `a′ = a_v + ω × v_v` (the
    /// classical acceleration of the frame's origin),
    /// `n = Ī ω̇ + ω × Ī ω + h × a′`, `f = m a′ + ω̇ × h + ω × (ω × h)`.
    /// 57 operations where the form computed as written takes 81.
    #[inline(always)]
    pub fn net_force(&self, velocity: &Spatial<W>, acceleration: &Spatial<W>) -> Spatial<W> {
        let (w, dw) = (velocity.angular, acceleration.angular);
        let h = self.first_moment;
        let classical = add_cross(acceleration.linear, w, velocity.linear);
        let momentum = mat_vec(&self.rotational, w);
        let angular = add_cross(add_cross(mat_vec(&self.rotational, dw), w, momentum), h, classical);
        let scaled = [
            self.mass * classical[0],
            self.mass * classical[1],
            self.mass * classical[2],
        ];
        let linear = add_cross(add_cross(scaled, dw, h), w, cross(w, h));
        Spatial { angular, linear }
    }

    /// The same body in the parent's axes: `h' = R h`, `Ī' = R Ī Rᵀ`.
    #[inline(always)]
    pub fn rotate_out<const K: usize>(&self, r: &AxisRotation<W>) -> RigidInertia<W> {
        RigidInertia {
            mass: self.mass,
            first_moment: rotate_out::<K, W>(r, self.first_moment),
            rotational: rotate_symmetric_out::<K, W>(r, &self.rotational),
        }
    }

    /// The same body about the parent's point (`r = d e_K` from it to the
    /// child's): `h' = h + m r` and
    /// `Ī' = Ī − [h']×[r]× − [r]×[h]×`, i.e. with `σ = d (h_K + h'_K)`:
    /// `Ī'_II = Ī_II + σ`, `Ī'_JJ = Ī_JJ + σ`, `Ī'_IK = Ī_IK − d h_I`,
    /// `Ī'_JK = Ī_JK − d h_J`, the rest unchanged.
    #[inline(always)]
    pub fn shift_out<const K: usize>(&mut self, d: Lanes<W>) {
        let (i, j) = others(K);
        let h = self.first_moment;
        let shifted = self.mass.mul_add(d, h[K]);
        let sigma = d * (h[K] + shifted);
        let m = &mut self.rotational;
        m[i][i] += sigma;
        m[j][j] += sigma;
        m[i][K] = d.neg_mul_add(h[i], m[i][K]);
        m[K][i] = m[i][K];
        m[j][K] = d.neg_mul_add(h[j], m[j][K]);
        m[K][j] = m[j][K];
        self.first_moment[K] = shifted;
    }

    #[inline(always)]
    pub fn add(&self, other: &RigidInertia<W>) -> RigidInertia<W> {
        let mut out = *self;
        out.mass += other.mass;
        for r in 0..3 {
            out.first_moment[r] += other.first_moment[r];
            for c in 0..3 {
                out.rotational[r][c] += other.rotational[r][c];
            }
        }
        out
    }

    /// As a general spatial inertia.
    #[inline(always)]
    pub fn to_articulated(&self) -> ArticulatedInertia<W> {
        let zero = Lanes::ZERO;
        let [hx, hy, hz] = self.first_moment;
        let m = self.mass;
        ArticulatedInertia {
            a: self.rotational,
            b: [[zero, -hz, hy], [hz, zero, -hx], [-hy, hx, zero]],
            c: [[m, zero, zero], [zero, m, zero], [zero, zero, m]],
        }
    }
}

/// A symmetric 6×6 spatial inertia `[[A, B], [Bᵀ, C]]` (articulated-body
/// inertias are not rigid-body ones).
#[derive(Debug, Clone, Copy, Default)]
pub struct ArticulatedInertia<const W: usize> {
    pub a: Mat3<W>,
    pub b: Mat3<W>,
    pub c: Mat3<W>,
}

impl<const W: usize> ArticulatedInertia<W> {
    /// `[A ω + B v; Bᵀ ω + C v]`.
    #[inline(always)]
    pub fn apply(&self, motion: &Spatial<W>) -> Spatial<W> {
        let aw = mat_vec(&self.a, motion.angular);
        let bv = mat_vec(&self.b, motion.linear);
        let btw = mat_t_vec(&self.b, motion.angular);
        let cv = mat_vec(&self.c, motion.linear);
        let mut out = Spatial::default();
        for k in 0..3 {
            out.angular[k] = aw[k] + bv[k];
            out.linear[k] = btw[k] + cv[k];
        }
        out
    }

    /// In the parent's axes: every block `R X Rᵀ`.
    #[inline(always)]
    pub fn rotate_out<const K: usize>(&self, r: &AxisRotation<W>) -> ArticulatedInertia<W> {
        ArticulatedInertia {
            a: rotate_symmetric_out::<K, W>(r, &self.a),
            b: rotate_general_out::<K, W>(r, &self.b),
            c: rotate_symmetric_out::<K, W>(r, &self.c),
        }
    }

    /// About the parent's point (`r = d e_K` from it to the child's):
    /// `Xᵀ I X` with `X = [[1, 0], [−[r]×, 1]]`, i.e. `C' = C`,
    /// `B' = B + [r]× C`, `A' = A − B'[r]× + [r]× Bᵀ`:
    /// `B'_I· = B_I· − d C_J·`, `B'_J· = B_J· + d C_I·`,
    /// `A'_II = A_II − d (B'_IJ + B_IJ)`, `A'_JJ = A_JJ + d (B'_JI + B_JI)`,
    /// `A'_IJ = A_IJ + d (B'_II − B_JJ)`, `A'_IK = A_IK − d B_KJ`,
    /// `A'_JK = A_JK + d B_KI`, `A'_KK = A_KK`.
    #[inline(always)]
    pub fn shift_out<const K: usize>(&mut self, d: Lanes<W>) {
        let (i, j) = others(K);
        let b = self.b;
        let mut shifted = b;
        for col in 0..3 {
            shifted[i][col] = d.neg_mul_add(self.c[j][col], b[i][col]);
            shifted[j][col] = d.mul_add(self.c[i][col], b[j][col]);
        }
        let a = &mut self.a;
        a[i][i] = d.neg_mul_add(shifted[i][j] + b[i][j], a[i][i]);
        a[j][j] = d.mul_add(shifted[j][i] + b[j][i], a[j][j]);
        a[i][j] = d.mul_add(shifted[i][i] - b[j][j], a[i][j]);
        a[j][i] = a[i][j];
        a[i][K] = d.neg_mul_add(b[K][j], a[i][K]);
        a[K][i] = a[i][K];
        a[j][K] = d.mul_add(b[K][i], a[j][K]);
        a[K][j] = a[j][K];
        self.b = shifted;
    }

    #[inline(always)]
    pub fn add_assign(&mut self, other: &ArticulatedInertia<W>) {
        for r in 0..3 {
            for c in 0..3 {
                self.a[r][c] += other.a[r][c];
                self.b[r][c] += other.b[r][c];
                self.c[r][c] += other.c[r][c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    //! Every elementary step against the dense 6×6 algebra.
    use super::*;
    use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
    use rand::{RngExt, SeedableRng};

    type L = Lanes<1>;

    fn l(x: f64) -> L {
        Lanes([x])
    }

    fn skew(r: Vector3<f64>) -> Matrix3<f64> {
        Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
    }

    fn axis_matrix(k: usize, c: f64, s: f64) -> Matrix3<f64> {
        let (i, j) = others(k);
        let mut m = Matrix3::identity();
        m[(i, i)] = c;
        m[(j, i)] = s;
        m[(i, j)] = -s;
        m[(j, j)] = c;
        m
    }

    fn to_mat3(m: &Mat3<1>) -> Matrix3<f64> {
        Matrix3::from_fn(|r, c| m[r][c].0[0])
    }

    fn from_mat3(m: Matrix3<f64>) -> Mat3<1> {
        std::array::from_fn(|r| std::array::from_fn(|c| l(m[(r, c)])))
    }

    fn dense(inertia: &ArticulatedInertia<1>) -> Matrix6<f64> {
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&to_mat3(&inertia.a));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&to_mat3(&inertia.b));
        out.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&to_mat3(&inertia.b).transpose());
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&to_mat3(&inertia.c));
        out
    }

    fn spatial(v: &Spatial<1>) -> Vector6<f64> {
        Vector6::new(
            v.angular[0].0[0],
            v.angular[1].0[0],
            v.angular[2].0[0],
            v.linear[0].0[0],
            v.linear[1].0[0],
            v.linear[2].0[0],
        )
    }

    fn random_symmetric(rng: &mut impl rand::Rng) -> Matrix3<f64> {
        let m = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        m + m.transpose()
    }

    fn random_articulated(rng: &mut impl rand::Rng) -> ArticulatedInertia<1> {
        ArticulatedInertia {
            a: from_mat3(random_symmetric(rng)),
            b: from_mat3(Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0))),
            c: from_mat3(random_symmetric(rng)),
        }
    }

    fn random_rigid(rng: &mut impl rand::Rng) -> RigidInertia<1> {
        RigidInertia {
            mass: l(rng.random_range(0.1..3.0)),
            first_moment: std::array::from_fn(|_| l(rng.random_range(-1.0..1.0))),
            rotational: from_mat3(random_symmetric(rng)),
        }
    }

    /// `v ×*` as a dense 6 × 6 matrix: `[[ω×, v×], [0, ω×]]`.
    fn dense_cross_star(v: &Spatial<1>) -> Matrix6<f64> {
        let sv = spatial(v);
        let (w, lin) = (sv.fixed_rows::<3>(0).into_owned(), sv.fixed_rows::<3>(3).into_owned());
        let mut cross_star = Matrix6::zeros();
        cross_star.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(w));
        cross_star.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(lin));
        cross_star.fixed_view_mut::<3, 3>(3, 3).copy_from(&skew(w));
        cross_star
    }

    fn random_spatial(rng: &mut impl rand::Rng) -> Spatial<1> {
        Spatial {
            angular: std::array::from_fn(|_| l(rng.random_range(-1.0..1.0))),
            linear: std::array::from_fn(|_| l(rng.random_range(-1.0..1.0))),
        }
    }

    /// The dense motion transform parent → child of a rotation E (child
    /// axes = parent axes · E) after a shift r: `[[Eᵀ, 0], [−Eᵀ[r]×, Eᵀ]]`.
    fn motion_transform(e: Matrix3<f64>, r: Vector3<f64>) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&e.transpose());
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&e.transpose());
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-e.transpose() * skew(r)));
        x
    }

    fn close6(a: Matrix6<f64>, b: Matrix6<f64>) -> bool {
        (a - b).amax() < 1e-13
    }

    #[test]
    fn rotations_and_shifts_are_the_dense_spatial_transforms() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let angle: f64 = rng.random_range(-3.0..3.0);
            let d: f64 = rng.random_range(-1.0..1.0);
            let rot = AxisRotation::of_angle(l(angle));
            let (c, s) = (angle.cos(), angle.sin());
            let inertia = random_articulated(&mut rng);
            let motion = random_spatial(&mut rng);
            for k in [0usize, 2] {
                let e = axis_matrix(k, c, s);
                let mut r = Vector3::zeros();
                r[k] = d;
                let x_rot = motion_transform(e, Vector3::zeros());
                let x_shift = motion_transform(Matrix3::identity(), r);
                // Rotation: the child's inertia in the parent's axes is
                // Xᵀ I X; a motion maps in by X, a force out by Xᵀ.
                let (rotated, moved_in, force_out) = match k {
                    0 => (
                        inertia.rotate_out::<0>(&rot),
                        motion.rotate_in::<0>(&rot),
                        motion.rotate_out::<0>(&rot),
                    ),
                    _ => (
                        inertia.rotate_out::<2>(&rot),
                        motion.rotate_in::<2>(&rot),
                        motion.rotate_out::<2>(&rot),
                    ),
                };
                assert!(close6(dense(&rotated), x_rot.transpose() * dense(&inertia) * x_rot));
                assert!((spatial(&moved_in) - x_rot * spatial(&motion)).amax() < 1e-14);
                assert!((spatial(&force_out) - x_rot.transpose() * spatial(&motion)).amax() < 1e-14);
                // Shift.
                let (mut shifted, mut m_in, mut f_out) = (inertia, motion, motion);
                match k {
                    0 => {
                        shifted.shift_out::<0>(l(d));
                        m_in.shift_motion_in::<0>(l(d));
                        f_out.shift_force_out::<0>(l(d));
                    }
                    _ => {
                        shifted.shift_out::<2>(l(d));
                        m_in.shift_motion_in::<2>(l(d));
                        f_out.shift_force_out::<2>(l(d));
                    }
                }
                let want = x_shift.transpose() * dense(&inertia) * x_shift;
                assert!(close6(dense(&shifted), want), "{}\n{}", dense(&shifted), want);
                assert!((spatial(&m_in) - x_shift * spatial(&motion)).amax() < 1e-14);
                assert!((spatial(&f_out) - x_shift.transpose() * spatial(&motion)).amax() < 1e-14);
            }
        }
    }

    #[test]
    fn rigid_inertia_steps_agree_with_their_articulated_form() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        for _ in 0..50 {
            let body = random_rigid(&mut rng);
            let rot = AxisRotation::of_angle(l(rng.random_range(-3.0..3.0)));
            let d = l(rng.random_range(-1.0..1.0));
            let motion = random_spatial(&mut rng);
            assert!((spatial(&body.apply(&motion)) - dense(&body.to_articulated()) * spatial(&motion)).amax() < 1e-14);
            let mut rigid = body.rotate_out::<2>(&rot);
            rigid.shift_out::<2>(d);
            let rigid = rigid.rotate_out::<0>(&rot);
            let mut rigid2 = rigid;
            rigid2.shift_out::<0>(d);
            let mut art = body.to_articulated().rotate_out::<2>(&rot);
            art.shift_out::<2>(d);
            let mut art = art.rotate_out::<0>(&rot);
            art.shift_out::<0>(d);
            assert!(close6(dense(&rigid2.to_articulated()), dense(&art)));
        }
    }

    #[test]
    fn the_net_force_is_i_a_plus_v_cross_star_i_v_in_dense_algebra() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for _ in 0..200 {
            let body = random_rigid(&mut rng);
            let (v, a) = (random_spatial(&mut rng), random_spatial(&mut rng));
            let inertia = dense(&body.to_articulated());
            let want = inertia * spatial(&a) + dense_cross_star(&v) * inertia * spatial(&v);
            let got = spatial(&body.net_force(&v, &a));
            assert!(
                (got - want).amax() < 1e-13 * (1.0 + want.amax()),
                "{got} against {want}"
            );
            // And the steps it replaces, in lanes.
            let steps = body.apply(&a).add(&v.cross_force(&body.apply(&v)));
            assert!((got - spatial(&steps)).amax() < 1e-13 * (1.0 + want.amax()));
        }
    }

    #[test]
    fn the_force_cross_product_is_the_dense_one() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let v = random_spatial(&mut rng);
        let f = random_spatial(&mut rng);
        assert!((spatial(&v.cross_force(&f)) - dense_cross_star(&v) * spatial(&f)).amax() < 1e-15);
        let sv = spatial(&v);
        let (w, lin) = (sv.fixed_rows::<3>(0).into_owned(), sv.fixed_rows::<3>(3).into_owned());
        let rate = l(0.7);
        let mut joint = Vector6::zeros();
        joint[2] = 0.7;
        let mut cross_m = Matrix6::zeros();
        cross_m.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(w));
        cross_m.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(lin));
        cross_m.fixed_view_mut::<3, 3>(3, 3).copy_from(&skew(w));
        assert!((spatial(&v.cross_joint_rate(rate)) - cross_m * joint).amax() < 1e-15);
    }
}
