//! Forward dynamics by Featherstone's articulated-body algorithm (docs/model.md §7
//! "Dynamics": Pinocchio's `aba` at τ − B q̇), on lanes.

use crate::lanes::Lanes;
use crate::model::LaneModel;
use crate::spatial::{ArticulatedInertia, AxisRotation, Spatial};
use crate::unroll::{for_joints, for_joints_rev};

/// `U = I^A S` for `S = (e_z, 0)`: the angular-z column `(A e_z; Bᵀ e_z)`.
#[inline(always)]
fn joint_column<const W: usize>(ia: &ArticulatedInertia<W>) -> Spatial<W> {
    Spatial {
        angular: [ia.a[0][2], ia.a[1][2], ia.a[2][2]],
        linear: [ia.b[2][0], ia.b[2][1], ia.b[2][2]],
    }
}

/// `I^a = I^A − U (U/D)ᵀ`, symmetric blocks computed once per pair.
#[inline(always)]
fn reduce<const W: usize>(ia: &mut ArticulatedInertia<W>, u: &Spatial<W>, scaled: &Spatial<W>) {
    for r in 0..3 {
        for c in r..3 {
            ia.a[r][c] = u.angular[r].neg_mul_add(scaled.angular[c], ia.a[r][c]);
            ia.a[c][r] = ia.a[r][c];
            ia.c[r][c] = u.linear[r].neg_mul_add(scaled.linear[c], ia.c[r][c]);
            ia.c[c][r] = ia.c[r][c];
        }
        for c in 0..3 {
            ia.b[r][c] = u.angular[r].neg_mul_add(scaled.linear[c], ia.b[r][c]);
        }
    }
}

/// `q̈` (rad/s²) for applied joint torques τ (N·m), with `S = (e_z, 0)`:
/// outward `v_i = X_i v_{i−1} + S q̇_i`, `c_i = v_i ×m S q̇_i`,
/// `p_i = v_i ×* I_i v_i`; inward `I^A_i = I_i + X_{i+1}ᵀ I^a_{i+1} X_{i+1}`,
/// `p^A_i = p_i + X_{i+1}ᵀ p^a_{i+1}`, `U_i = I^A_i S`, `D_i = Sᵀ U_i`,
/// `u_i = τ_i − B_i q̇_i − Sᵀ p^A_i`, `I^a_i = I^A_i − U_i U_iᵀ / D_i`,
/// `p^a_i = p^A_i + I^a_i c_i + U_i u_i / D_i`; outward again
/// `a′ = X_i a_{i−1} + c_i` (`a_0 = −g`), `q̈_i = (u_i − U_iᵀ a′) / D_i`,
/// `a_i = a′ + S q̈_i`.
#[inline(always)]
pub fn forward_dynamics<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
    tau: &[Lanes<W>; N],
) -> [Lanes<W>; N] {
    let n = model.count();
    let mut bias_acceleration = [Spatial::default(); N];
    let mut bias_force = [Spatial::default(); N];
    let mut velocity = Spatial::default();
    for_joints!(N, n, i => {
        let mut v = if i == 0 {
            Spatial::default()
        } else {
            model.motion_in(i, &rotations[i], &velocity)
        };
        v.angular[2] += qd[i];
        if i > 0 {
            bias_acceleration[i] = v.cross_joint_rate(qd[i]);
        }
        let body = &model.joints[i].body;
        bias_force[i] = v.cross_force(&body.apply(&v));
        velocity = v;
    });

    let mut column = [Spatial::default(); N];
    let mut inverse_pivot = [Lanes::ZERO; N];
    let mut reduced_torque = [Lanes::ZERO; N];
    let mut child_inertia = ArticulatedInertia::default();
    let mut child_force = Spatial::default();
    for_joints_rev!(N, n, i => {
        let mut ia = model.joints[i].body.to_articulated();
        let mut p = bias_force[i];
        if i + 1 < n {
            ia.add_assign(&child_inertia);
            p = p.add(&child_force);
        }
        let u_col = joint_column(&ia);
        let inverse = Lanes::splat(1.0) / ia.a[2][2];
        let u = model.joints[i].friction.neg_mul_add(qd[i], tau[i]) - p.angular[2];
        if i > 0 {
            let scaled = u_col.scale(inverse);
            reduce(&mut ia, &u_col, &scaled);
            p = p.add(&ia.apply(&bias_acceleration[i]));
            for k in 0..3 {
                p.angular[k] = scaled.angular[k].mul_add(u, p.angular[k]);
                p.linear[k] = scaled.linear[k].mul_add(u, p.linear[k]);
            }
            child_inertia = model.articulated_out(i, &rotations[i], &ia);
            child_force = model.force_out(i, &rotations[i], &p);
        }
        column[i] = u_col;
        inverse_pivot[i] = inverse;
        reduced_torque[i] = u;
    });

    let mut acceleration = Spatial::default();
    for k in 0..3 {
        acceleration.linear[k] = -model.gravity[k];
    }
    let mut qdd = [Lanes::ZERO; N];
    for_joints!(N, n, i => {
        let mut a = model.motion_in(i, &rotations[i], &acceleration);
        if i > 0 {
            a = a.add(&bias_acceleration[i]);
        }
        qdd[i] = (reduced_torque[i] - column[i].dot(&a)) * inverse_pivot[i];
        a.angular[2] += qdd[i];
        acceleration = a;
    });
    qdd
}

/// `D_i = Sᵀ I^A_i S` (kg·m²): the inertia about joint i's axis of link i
/// and everything beyond it with the joints beyond it free. They are the
/// pivots of M factored tip first (det M = Π D_i); a `D_i ≈ 0` names link i
/// as the one without inertia about its axis.
pub fn articulated_pivots<const N: usize>(model: &LaneModel<1, N>, rotations: &[AxisRotation<1>; N]) -> [f64; N] {
    let n = model.count();
    let mut pivots = [0.0; N];
    let mut child_inertia = ArticulatedInertia::default();
    for i in (0..n).rev() {
        let mut ia = model.joints[i].body.to_articulated();
        if i + 1 < n {
            ia.add_assign(&child_inertia);
        }
        pivots[i] = ia.a[2][2].0[0];
        if i > 0 {
            // A pivot of zero leaves nothing to reduce by: carry the inertia
            // unreduced so the joints inward are still judged.
            if pivots[i] != 0.0 && pivots[i].is_finite() {
                let u_col = joint_column(&ia);
                let scaled = u_col.scale(Lanes::splat(1.0) / ia.a[2][2]);
                reduce(&mut ia, &u_col, &scaled);
            }
            child_inertia = model.articulated_out(i, &rotations[i], &ia);
        }
    }
    pivots
}
