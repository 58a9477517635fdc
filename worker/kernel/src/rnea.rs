//! Inverse dynamics by the recursive Newton–Euler algorithm (docs/model.md §7
//! "Dynamics": Pinocchio's `rnea` plus B q̇), on lanes.

use crate::lanes::Lanes;
use crate::model::LaneModel;
use crate::spatial::{add_cross, rotate_in, AxisRotation, Spatial};
use crate::unroll::{for_joints, for_joints_rev};

/// `τ = M(q) q̈ + c(q, q̇) + B q̇` (N·m) at the configuration whose joint
/// rotations are `rotations` ([`LaneModel::joint_rotations`]), q̇ in rad/s,
/// q̈ in rad/s². Outward: `v_i = X_i v_{i−1} + S q̇_i`,
/// `a_i = X_i a_{i−1} + S q̈_i + v_i ×m S q̇_i` with `a_0 = −g`,
/// `f_i = I_i a_i + v_i ×* I_i v_i`; inward: `τ_i = Sᵀ f_i + B_i q̇_i`,
/// `f_{i−1} += X_iᵀ f_i`.
#[inline(always)]
pub fn inverse_dynamics<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
    qdd: &[Lanes<W>; N],
) -> [Lanes<W>; N] {
    let tau = newton_euler(model, rotations, qd, Some(qdd), &mut ());
    let mut out = tau;
    for_joints!(N, model.count(), i => {
        out[i] = model.joints[i].friction.mul_add(qd[i], tau[i]);
    });
    out
}

/// Work independent of the recursion, done a joint at a time between its
/// bodies: the processor fills the waits of one long chain of dependent
/// operations with the other's.
pub trait Alongside {
    fn step(&mut self, joint: usize);
}

impl Alongside for () {
    #[inline(always)]
    fn step(&mut self, _: usize) {}
}

/// `c(q, q̇)`: Coriolis, centrifugal and gravity torques (no friction), the
/// recursion at q̈ = 0, N·m; `alongside.step(i)` after body i's outward
/// step (`&mut ()` for nothing).
#[inline(always)]
pub fn bias_torque<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
    alongside: &mut impl Alongside,
) -> [Lanes<W>; N] {
    newton_euler(model, rotations, qd, None, alongside)
}

#[inline(always)]
fn newton_euler<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
    qdd: Option<&[Lanes<W>; N]>,
    alongside: &mut impl Alongside,
) -> [Lanes<W>; N] {
    let n = model.count();
    let (mut velocity, mut acceleration) = (Spatial::default(), Spatial::default());
    let mut force = [Spatial::default(); N];
    for_joints!(N, n, i => {
        if i == 0 {
            (velocity, acceleration, force[0]) = first_body(model, &rotations[0], qd[0], qdd);
        } else {
            let mut v = model.motion_in(i, &rotations[i], &velocity);
            v.angular[2] += qd[i];
            let mut a = model.motion_in(i, &rotations[i], &acceleration);
            if let Some(qdd) = qdd {
                a.angular[2] += qdd[i];
            }
            a.add_cross_joint_rate(&v, qd[i]);
            let body = &model.joints[i].body;
            force[i] = body.net_force(&v, &a);
            velocity = v;
            acceleration = a;
        }
        alongside.step(i);
    });
    let mut tau = [Lanes::ZERO; N];
    let mut child = Spatial::default();
    for_joints_rev!(N, n, i => {
        let mut f = force[i];
        if i + 1 < n {
            f = f.add(&child);
        }
        tau[i] = f.angular[2];
        if i > 1 {
            child = model.force_out(i, &rotations[i], &f);
        } else if i == 1 {
            // Into body 0 only the moment about joint 1 is wanted.
            child.angular[2] = model.force_out_moment_z(1, &rotations[1], &f);
        }
    });
    tau
}

/// Body 1's velocity, acceleration and force, `v_1 = (0, 0, w; 0, 0, 0)`
/// (w = q̇_1) and `a_1 = (0, 0, q̈_1; R_zᵀ (−g))` (the shift along z moves
/// nothing while ω = 0), without their exact zeros: the general steps
/// ([`RigidInertia::net_force`](crate::spatial::RigidInertia::net_force))
/// multiply and add them, and IEEE arithmetic forbids the compiler to drop
/// them (0·x is NaN for infinite x, −0 + 0 is +0). Every other term is
/// rounded as in those steps, so the values are theirs but for the sign of
/// a zero.
#[inline(always)]
fn first_body<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotation: &AxisRotation<W>,
    w: Lanes<W>,
    qdd: Option<&[Lanes<W>; N]>,
) -> (Spatial<W>, Spatial<W>, Spatial<W>) {
    // No closures (`array::map`) here: they were not inlined into the
    // 8-lane loop (31 calls a step in its disassembly), which halved the
    // 6R kernel's speed.
    let body = &model.joints[0].body;
    let (inertia, h, m) = (&body.rotational, body.first_moment, body.mass);
    let [gx, gy, gz] = model.gravity;
    let g = rotate_in::<2, W>(rotation, [-gx, -gy, -gz]);
    let zero = Lanes::ZERO;
    let alpha = if let Some(qdd) = qdd { qdd[0] } else { zero };
    let velocity = Spatial {
        angular: [zero, zero, w],
        linear: [zero; 3],
    };
    let acceleration = Spatial {
        angular: [zero, zero, alpha],
        linear: g,
    };
    // a′ = g (ω × v_v = 0); Ī ω = Ī e_z w; ω × Ī ω = w (−(Ī ω)_y, (Ī ω)_x, 0),
    // added to Ī ω̇ = Ī e_z q̈_1.
    let momentum = [inertia[0][2] * w, inertia[1][2] * w];
    let turned = if qdd.is_some() {
        [
            w.neg_mul_add(momentum[1], inertia[0][2] * alpha),
            w.mul_add(momentum[0], inertia[1][2] * alpha),
            inertia[2][2] * alpha,
        ]
    } else {
        [-(w * momentum[1]), w * momentum[0], zero]
    };
    let angular = add_cross(turned, h, g);
    // f = m a′ + ω̇ × h + ω × (ω × h), ω × h = w (−h_y, h_x, 0).
    let mut linear = [m * g[0], m * g[1], m * g[2]];
    if qdd.is_some() {
        linear[0] = alpha.neg_mul_add(h[1], linear[0]);
        linear[1] = alpha.mul_add(h[0], linear[1]);
    }
    let spun = [-(w * h[1]), w * h[0]];
    linear[0] = w.neg_mul_add(spun[1], linear[0]);
    linear[1] = w.mul_add(spun[0], linear[1]);
    (velocity, acceleration, Spatial { angular, linear })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::random_chain;
    use rand::{RngExt, SeedableRng};

    /// `first_body` drops exact zeros from the general steps: its values are
    /// theirs (`==`, for which −0 and +0 are one value), whatever the body,
    /// gravity, rates and accelerations.
    #[test]
    fn the_first_body_has_the_values_of_the_general_steps() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
        for _ in 0..200 {
            let mut chain = random_chain(&mut rng, 2);
            chain.gravity = std::array::from_fn(|_| rng.random_range(-10.0..10.0));
            let model = LaneModel::<1, 2>::new(|_| &chain);
            let q = [
                Lanes([rng.random_range(-3.0..3.0)]),
                Lanes([rng.random_range(-3.0..3.0)]),
            ];
            let rotations = model.joint_rotations(&q);
            let (w, qdd) = (
                Lanes([rng.random_range(-3.0..3.0)]),
                [Lanes([rng.random_range(-9.0..9.0)]); 2],
            );
            for qdd in [Some(&qdd), None] {
                let (v, a, f) = first_body(&model, &rotations[0], w, qdd);
                // The general steps from the world at rest, a_0 = −g.
                let mut world = Spatial::default();
                let mut v_general = model.motion_in(0, &rotations[0], &world);
                v_general.angular[2] += w;
                world.linear = model.gravity.map(|g| -g);
                let mut a_general = model.motion_in(0, &rotations[0], &world);
                if let Some(qdd) = qdd {
                    a_general.angular[2] += qdd[0];
                }
                a_general.add_cross_joint_rate(&v_general, w);
                let f_general = model.joints[0].body.net_force(&v_general, &a_general);
                for (got, want) in [(v, v_general), (a, a_general), (f, f_general)] {
                    assert_eq!(got.angular, want.angular);
                    assert_eq!(got.linear, want.linear);
                }
            }
        }
    }
}
