//! Forward dynamics by Featherstone's articulated-body algorithm (SPEC §7
//! "Dynamics": Pinocchio's `aba` at τ − B q̇), on lanes.

use super::lanes::Lanes;
use super::model::LaneModel;
use super::spatial::{ArticulatedInertia, AxisRotation, Spatial};

/// `q̈` (rad/s²) for applied joint torques τ (N·m), with `S = (e_z, 0)`:
/// outward `v_i = X_i v_{i−1} + S q̇_i`, `c_i = v_i ×m S q̇_i`,
/// `p_i = v_i ×* I_i v_i`, `I^A_i = I_i`; inward `U_i = I^A_i S`,
/// `D_i = Sᵀ U_i`, `u_i = τ_i − B_i q̇_i − Sᵀ p_i`,
/// `I^a = I^A_i − U_i U_iᵀ / D_i`, `p^a = p_i + I^a c_i + U_i u_i / D_i`,
/// `I^A_{i−1} += X_iᵀ I^a X_i`, `p_{i−1} += X_iᵀ p^a`; outward again
/// `a′ = X_i a_{i−1} + c_i` (`a_0 = −g`), `q̈_i = (u_i − U_iᵀ a′) / D_i`,
/// `a_i = a′ + S q̈_i`.
#[inline(always)]
pub fn forward_dynamics<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
    tau: &[Lanes<W>; N],
) -> [Lanes<W>; N] {
    let mut bias_acceleration = [Spatial::default(); N];
    let mut bias_force = [Spatial::default(); N];
    let mut inertia = [ArticulatedInertia::default(); N];
    let mut velocity = Spatial::default();
    for i in 0..N {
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
        inertia[i] = body.to_articulated();
        velocity = v;
    }

    let mut column = [Spatial::default(); N];
    let mut inverse_pivot = [Lanes::ZERO; N];
    let mut reduced_torque = [Lanes::ZERO; N];
    for i in (0..N).rev() {
        let ia = inertia[i];
        let u_col = Spatial {
            angular: [ia.a[0][2], ia.a[1][2], ia.a[2][2]],
            linear: [ia.b[2][0], ia.b[2][1], ia.b[2][2]],
        };
        let inverse = Lanes::splat(1.0) / ia.a[2][2];
        let u = model.joints[i].friction.neg_mul_add(qd[i], tau[i]) - bias_force[i].angular[2];
        if i > 0 {
            let scaled = Spatial {
                angular: u_col.angular.map(|x| x * inverse),
                linear: u_col.linear.map(|x| x * inverse),
            };
            let mut reduced = ia;
            for r in 0..3 {
                for c in r..3 {
                    reduced.a[r][c] = u_col.angular[r].neg_mul_add(scaled.angular[c], ia.a[r][c]);
                    reduced.a[c][r] = reduced.a[r][c];
                    reduced.c[r][c] = u_col.linear[r].neg_mul_add(scaled.linear[c], ia.c[r][c]);
                    reduced.c[c][r] = reduced.c[r][c];
                }
                for c in 0..3 {
                    reduced.b[r][c] = u_col.angular[r].neg_mul_add(scaled.linear[c], ia.b[r][c]);
                }
            }
            let mut p = bias_force[i].add(&reduced.apply(&bias_acceleration[i]));
            for k in 0..3 {
                p.angular[k] = scaled.angular[k].mul_add(u, p.angular[k]);
                p.linear[k] = scaled.linear[k].mul_add(u, p.linear[k]);
            }
            let out = model.articulated_out(i, &rotations[i], &reduced);
            inertia[i - 1].add_assign(&out);
            bias_force[i - 1] = bias_force[i - 1].add(&model.force_out(i, &rotations[i], &p));
        }
        column[i] = u_col;
        inverse_pivot[i] = inverse;
        reduced_torque[i] = u;
    }

    let mut acceleration = Spatial::default();
    acceleration.linear = model.gravity.map(|g| -g);
    let mut qdd = [Lanes::ZERO; N];
    for i in 0..N {
        let mut a = model.motion_in(i, &rotations[i], &acceleration);
        if i > 0 {
            a = a.add(&bias_acceleration[i]);
        }
        qdd[i] = (reduced_torque[i] - column[i].dot(&a)) * inverse_pivot[i];
        a.angular[2] += qdd[i];
        acceleration = a;
    }
    qdd
}

/// `D_i = Sᵀ I^A_i S` (kg·m²): the inertia about joint i's axis of link i
/// and everything beyond it with the joints beyond it free. They are the
/// pivots of `M = Lᵀ D L` in the tip-first order (det M = Π D_i); a
/// `D_i ≈ 0` names link i as the one without inertia about its axis.
#[inline(always)]
pub fn articulated_pivots<const N: usize>(model: &LaneModel<1, N>, rotations: &[AxisRotation<1>; N]) -> [f64; N] {
    let mut inertia: [ArticulatedInertia<1>; N] = std::array::from_fn(|i| model.joints[i].body.to_articulated());
    let mut pivots = [0.0; N];
    for i in (0..N).rev() {
        let ia = inertia[i];
        pivots[i] = ia.a[2][2].0[0];
        if i > 0 {
            let u_col = Spatial {
                angular: [ia.a[0][2], ia.a[1][2], ia.a[2][2]],
                linear: [ia.b[2][0], ia.b[2][1], ia.b[2][2]],
            };
            let inverse = Lanes::splat(1.0) / ia.a[2][2];
            let mut reduced = ia;
            for r in 0..3 {
                for c in 0..3 {
                    reduced.a[r][c] = u_col.angular[r].neg_mul_add(u_col.angular[c] * inverse, ia.a[r][c]);
                    reduced.b[r][c] = u_col.angular[r].neg_mul_add(u_col.linear[c] * inverse, ia.b[r][c]);
                    reduced.c[r][c] = u_col.linear[r].neg_mul_add(u_col.linear[c] * inverse, ia.c[r][c]);
                }
            }
            // A pivot of zero leaves nothing to reduce by: carry the inertia
            // unreduced so the joints inward are still judged.
            if pivots[i] == 0.0 || !pivots[i].is_finite() {
                reduced = ia;
            }
            let out = model.articulated_out(i, &rotations[i], &reduced);
            inertia[i - 1].add_assign(&out);
        }
    }
    pivots
}
