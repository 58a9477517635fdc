//! Inverse dynamics by the recursive Newton–Euler algorithm (SPEC §7
//! "Dynamics": Pinocchio's `rnea` plus B q̇), on lanes.

use super::lanes::Lanes;
use super::model::LaneModel;
use super::spatial::{AxisRotation, Spatial};
use super::unroll::{for_joints, for_joints_rev};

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
    let tau = newton_euler(model, rotations, qd, Some(qdd));
    let mut out = tau;
    for_joints!(N, i => {
        out[i] = model.joints[i].friction.mul_add(qd[i], tau[i]);
    });
    out
}

/// `c(q, q̇)`: Coriolis, centrifugal and gravity torques (no friction), the
/// recursion at q̈ = 0, N·m.
#[inline(always)]
pub fn bias_torque<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
) -> [Lanes<W>; N] {
    newton_euler(model, rotations, qd, None)
}

#[inline(always)]
fn newton_euler<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
    qdd: Option<&[Lanes<W>; N]>,
) -> [Lanes<W>; N] {
    let mut base = Spatial::default();
    for k in 0..3 {
        base.linear[k] = -model.gravity[k];
    }
    let mut velocity = Spatial::default();
    let mut acceleration = base;
    let mut force = [Spatial::default(); N];
    for_joints!(N, i => {
        let mut v = if i == 0 {
            Spatial::default()
        } else {
            model.motion_in(i, &rotations[i], &velocity)
        };
        v.angular[2] += qd[i];
        let mut a = model.motion_in(i, &rotations[i], &acceleration);
        if let Some(qdd) = qdd {
            a.angular[2] += qdd[i];
        }
        if i > 0 {
            a = a.add(&v.cross_joint_rate(qd[i]));
        }
        let body = &model.joints[i].body;
        force[i] = body.apply(&a).add(&v.cross_force(&body.apply(&v)));
        velocity = v;
        acceleration = a;
    });
    let mut tau = [Lanes::ZERO; N];
    let mut child = Spatial::default();
    for_joints_rev!(N, i => {
        let mut f = force[i];
        if i + 1 < N {
            f = f.add(&child);
        }
        tau[i] = f.angular[2];
        if i > 0 {
            child = model.force_out(i, &rotations[i], &f);
        }
    });
    tau
}
