//! The constants of W built chains of N joints, one chain per lane, in the
//! frames the recursive dynamics use.
//!
//! Body i is described in frame i′ = frame i−1 · Tz(d_i) · Rz(q_i + θ_i):
//! fixed to link i, its z axis the axis of joint i and its origin on it, so
//! the joint's motion subspace is the constant `S = (e_z, 0)`. Frame i
//! (the DH frame) is `i′ · Tx(a_i) · Rx(α_i)`, so the pose of body i in body
//! i−1 is `Tx(a_{i−1}) · Rx(α_{i−1}) · Tz(d_i) · Rz(q_i + θ_i)` (for i = 1,
//! in the world frame 0: `Tz(d_1) · Rz(q_1 + θ_1)`).

use crate::body::link_inertia;
use crate::lanes::Lanes;
use crate::spatial::{ArticulatedInertia, AxisRotation, Mat3, RigidInertia, Spatial, Vec3};
use crate::spec::Chain;
use std::mem::MaybeUninit;

use crate::unroll::{assert_unrolled, assume_init, for_joints, slots, ANY};

/// The DH geometry of one link in every lane: what the kinematics need.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinkGeometry<const W: usize> {
    /// a_i, m.
    pub a: Lanes<W>,
    /// d_i, m.
    pub d: Lanes<W>,
    /// θ_i, rad.
    pub theta: Lanes<W>,
    /// α_i as a rotation about x.
    pub alpha: AxisRotation<W>,
}

/// What joint i's dynamics need in every lane.
#[derive(Debug, Clone, Copy, Default)]
pub struct JointModel<const W: usize> {
    /// d_i, m.
    pub d: Lanes<W>,
    /// θ_i, rad.
    pub theta: Lanes<W>,
    /// a_{i−1}, m (unused for joint 1).
    pub parent_a: Lanes<W>,
    /// α_{i−1} (unused for joint 1).
    pub parent_alpha: AxisRotation<W>,
    /// B_i, N·m·s/rad.
    pub friction: Lanes<W>,
    /// The PD gains Kp_i (N·m/rad) and Kd_i (N·m·s/rad) of each run.
    pub kp: Lanes<W>,
    pub kd: Lanes<W>,
    /// |u_i| ≤ this, N·m (+∞: no limit).
    pub torque_limit: Lanes<W>,
    /// Link i about the origin of frame i′, in its axes.
    pub body: RigidInertia<W>,
}

/// W chains of N joints — or, for N = [`ANY`], of the `count()` joints
/// of the chains in its first slots (the one plain instance).
#[derive(Debug, Clone, Copy)]
pub struct LaneModel<const W: usize, const N: usize> {
    pub links: [LinkGeometry<W>; N],
    pub joints: [JointModel<W>; N],
    /// Gravity in frame 0, m/s².
    pub gravity: Vec3<W>,
    /// The tool point in frame n, m.
    pub tool: Vec3<W>,
    /// n, the chains' joint count.
    joint_count: usize,
    /// Whether some run has a finite torque limit on some joint.
    pub limited: bool,
}

impl<const W: usize, const N: usize> LaneModel<W, N> {
    /// Lane l is `chain(l)`; every chain must have N joints, or at most 7
    /// for N = [`ANY`] (the caller's check: see `simulate.rs`).
    pub fn new<'a>(chain: impl Fn(usize) -> &'a Chain) -> Self {
        let joint_count = chain(0).joints();
        let mut model = LaneModel {
            links: [LinkGeometry::default(); N],
            joints: [JointModel::default(); N],
            gravity: Default::default(),
            tool: Default::default(),
            joint_count,
            limited: false,
        };
        for lane in 0..W {
            let chain = chain(lane);
            debug_assert!(chain.joints() == N || (N == ANY && chain.joints() == joint_count));
            for k in 0..3 {
                model.gravity[k].0[lane] = chain.gravity[k];
                model.tool[k].0[lane] = chain.tool[k];
            }
            for (i, link) in chain.links().iter().enumerate().take(N) {
                let (sin_alpha, cos_alpha) = crate::trig::sincos(link.alpha);
                let geometry = &mut model.links[i];
                geometry.a.0[lane] = link.a;
                geometry.d.0[lane] = link.d;
                geometry.theta.0[lane] = link.theta;
                set_rotation(&mut geometry.alpha, lane, cos_alpha, sin_alpha);

                let joint = &mut model.joints[i];
                joint.d.0[lane] = link.d;
                joint.theta.0[lane] = link.theta;
                joint.friction.0[lane] = link.friction;
                joint.kp.0[lane] = link.kp;
                joint.kd.0[lane] = link.kd;
                joint.torque_limit.0[lane] = link.torque_limit;
                model.limited |= link.torque_limit.is_finite();
                if i > 0 {
                    let parent = &chain.links()[i - 1];
                    let (sin_p, cos_p) = crate::trig::sincos(parent.alpha);
                    joint.parent_a.0[lane] = parent.a;
                    set_rotation(&mut joint.parent_alpha, lane, cos_p, sin_p);
                } else {
                    set_rotation(&mut joint.parent_alpha, lane, 1.0, 0.0);
                }
                let body = body_in_joint_frame(link, cos_alpha, sin_alpha);
                joint.body.mass.0[lane] = body.mass;
                for r in 0..3 {
                    joint.body.first_moment[r].0[lane] = body.first_moment[r];
                    for c in 0..3 {
                        joint.body.rotational[r][c].0[lane] = body.rotational[r][c];
                    }
                }
            }
        }
        model
    }

    /// n: N, a constant, in the instances of a fixed joint count (so every
    /// joint loop unrolls); the chains' own count in the plain instance.
    #[inline(always)]
    pub fn count(&self) -> usize {
        if N == ANY {
            self.joint_count
        } else {
            N
        }
    }

    /// The joint rotations `Rz(q_i + θ_i)` of a configuration.
    #[inline(always)]
    pub fn joint_rotations(&self, q: &[Lanes<W>; N]) -> [AxisRotation<W>; N] {
        let mut rotations: [MaybeUninit<AxisRotation<W>>; N] = slots(AxisRotation::default());
        for_joints!(N, self.count(), i => {
            rotations[i] = MaybeUninit::new(AxisRotation::of_angle(q[i] + self.joints[i].theta));
        });
        const { assert_unrolled(N) };
        // SAFETY: `for_joints!` wrote every one of the N entries (N ≤ 7,
        // checked at compile time above), or `slots` zeroed them (N = ANY).
        unsafe { assume_init(rotations) }
    }

    /// A motion of body i−1 (frame (i−1)′, or the world for i = 1) as seen
    /// in body i: the inverse steps of `Tx(a_{i−1}) Rx(α_{i−1}) Tz(d_i) Rz(φ_i)`.
    #[inline(always)]
    pub fn motion_in(&self, i: usize, rotation: &AxisRotation<W>, motion: &Spatial<W>) -> Spatial<W> {
        let joint = &self.joints[i];
        let mut m = *motion;
        if i > 0 {
            m.shift_motion_in::<0>(joint.parent_a);
            m = m.rotate_in::<0>(&joint.parent_alpha);
        }
        m.shift_motion_in::<2>(joint.d);
        m.rotate_in::<2>(rotation)
    }

    /// A force on body i as seen in body i−1 (index i ≥ 1, i.e. from joint 2
    /// on): the steps of `Tx(a_{i−1}) Rx(α_{i−1}) Tz(d_i) Rz(φ_i)`, last first.
    #[inline(always)]
    pub fn force_out(&self, i: usize, rotation: &AxisRotation<W>, force: &Spatial<W>) -> Spatial<W> {
        let joint = &self.joints[i];
        let mut f = force.rotate_out::<2>(rotation);
        f.shift_force_out::<2>(joint.d);
        let mut f = f.rotate_out::<0>(&joint.parent_alpha);
        f.shift_force_out::<0>(joint.parent_a);
        f
    }

    /// Only `n_z` of [`LaneModel::force_out`]: the torque about joint
    /// i−1's axis of a force on body i (index i ≥ 1). With the steps
    /// written out, `n_z = s_α n′_y + c_α n′_z + a f″_y` where `′` is after
    /// `Rz(φ)` and the shift by d, `″` after `Rx(α)`.
    #[inline(always)]
    pub fn force_out_moment_z(&self, i: usize, rotation: &AxisRotation<W>, force: &Spatial<W>) -> Lanes<W> {
        let joint = &self.joints[i];
        let (n, f) = (&force.angular, &force.linear);
        // Rz(φ) out, then n′_y += d f′_x.
        let fx = rotation.cos.mul_add(f[0], -(rotation.sin * f[1]));
        let fy = rotation.sin.mul_add(f[0], rotation.cos * f[1]);
        let ny = rotation.sin.mul_add(n[0], rotation.cos * n[1]);
        let ny = joint.d.mul_add(fx, ny);
        // Rx(α) out: n″_z = s n′_y + c n′_z, f″_y = c f′_y − s f′_z; then
        // n‴_z = n″_z + a f″_y.
        let alpha = &joint.parent_alpha;
        let nz = alpha.sin.mul_add(ny, alpha.cos * n[2]);
        let fy = alpha.cos.mul_add(fy, -(alpha.sin * f[2]));
        joint.parent_a.mul_add(fy, nz)
    }

    /// A rigid inertia of body i about body i−1's origin, in its axes
    /// (index i ≥ 1).
    #[inline(always)]
    pub fn rigid_out(&self, i: usize, rotation: &AxisRotation<W>, inertia: &RigidInertia<W>) -> RigidInertia<W> {
        let joint = &self.joints[i];
        let mut out = inertia.rotate_out::<2>(rotation);
        out.shift_out::<2>(joint.d);
        let mut out = out.rotate_out::<0>(&joint.parent_alpha);
        out.shift_out::<0>(joint.parent_a);
        out
    }

    /// An articulated inertia of body i about body i−1's origin, in its
    /// axes (index i ≥ 1): `Xᵀ I X`, step by step.
    #[inline(always)]
    pub fn articulated_out(
        &self,
        i: usize,
        rotation: &AxisRotation<W>,
        inertia: &ArticulatedInertia<W>,
    ) -> ArticulatedInertia<W> {
        let joint = &self.joints[i];
        let mut out = inertia.rotate_out::<2>(rotation);
        out.shift_out::<2>(joint.d);
        let mut out = out.rotate_out::<0>(&joint.parent_alpha);
        out.shift_out::<0>(joint.parent_a);
        out
    }
}

fn set_rotation<const W: usize>(rotation: &mut AxisRotation<W>, lane: usize, cos: f64, sin: f64) {
    let one = AxisRotation::new(Lanes([cos]), Lanes([sin]));
    rotation.cos.0[lane] = one.cos.0[0];
    rotation.sin.0[lane] = one.sin.0[0];
    rotation.cos2.0[lane] = one.cos2.0[0];
    rotation.sin2.0[lane] = one.sin2.0[0];
}

/// Link i's body (docs/model.md §7, frame i) in frame i′:
/// `c′ = (a, 0, 0) + Rx(α) c`, `I′_c = Rx(α) I_c Rx(α)ᵀ`, and about the origin
/// `Ī = I′_c + m (|c′|² 1 − c′ c′ᵀ)`, `h = m c′`.
struct ScalarBody {
    mass: f64,
    first_moment: [f64; 3],
    rotational: [[f64; 3]; 3],
}

fn body_in_joint_frame(link: &crate::spec::Link, cos_alpha: f64, sin_alpha: f64) -> ScalarBody {
    let body = link_inertia(link);
    let rx = [
        [1.0, 0.0, 0.0],
        [0.0, cos_alpha, -sin_alpha],
        [0.0, sin_alpha, cos_alpha],
    ];
    let c = body.com;
    let com = [
        link.a + c[0],
        cos_alpha * c[1] - sin_alpha * c[2],
        sin_alpha * c[1] + cos_alpha * c[2],
    ];
    let mut rotated: Mat3<1> = Default::default();
    for (r, row) in rotated.iter_mut().enumerate() {
        for (col, entry) in row.iter_mut().enumerate() {
            let mut sum = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    sum += rx[r][a] * body.inertia[a][b] * rx[col][b];
                }
            }
            *entry = Lanes([sum]);
        }
    }
    let m = body.mass;
    let com2 = com[0] * com[0] + com[1] * com[1] + com[2] * com[2];
    let mut rotational = [[0.0; 3]; 3];
    for r in 0..3 {
        for col in 0..3 {
            let identity = if r == col { com2 } else { 0.0 };
            rotational[r][col] = rotated[r][col].0[0] + m * (identity - com[r] * com[col]);
        }
    }
    // Exactly symmetric whatever the rounding above.
    for (r, col) in [(1, 0), (2, 0), (2, 1)] {
        rotational[r][col] = rotational[col][r];
    }
    ScalarBody {
        mass: m,
        first_moment: com.map(|x| m * x),
        rotational,
    }
}
