//! The joint-space mass matrix by the composite-rigid-body algorithm, and
//! forward dynamics by it and a square-root-free Cholesky factorisation
//! (`M = L D Lᵀ`), on lanes.

use super::lanes::Lanes;
use super::model::LaneModel;
use super::rnea::bias_torque;
use super::spatial::{AxisRotation, Spatial};
use super::unroll::{for_joints, for_joints_rev};

/// `M(q)` (kg·m²), symmetric. Composite inertias inward,
/// `I^c_{i−1} = I_{i−1} + X_iᵀ I^c_i X_i`; then `M_ii = Sᵀ I^c_i S` and, with
/// `F = I^c_i S` carried inward by `F ← X_jᵀ F`, `M_{i,j−1} = Sᵀ F`.
#[inline(always)]
pub fn mass_matrix<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
) -> [[Lanes<W>; N]; N] {
    let mut m = [[Lanes::ZERO; N]; N];
    let mut child = model.joints[0].body;
    for_joints_rev!(N, i => {
        let mut composite = model.joints[i].body;
        if i + 1 < N {
            composite = composite.add(&child);
        }
        let h = composite.first_moment;
        // I^c S: (Ī e_z, e_z × h).
        let mut f = Spatial {
            angular: [composite.rotational[0][2], composite.rotational[1][2], composite.rotational[2][2]],
            linear: [-h[1], h[0], Lanes::ZERO],
        };
        m[i][i] = f.angular[2];
        for j in (2..=i).rev() {
            f = model.force_out(j, &rotations[j], &f);
            m[i][j - 1] = f.angular[2];
            m[j - 1][i] = f.angular[2];
        }
        if i >= 1 {
            // Into body 0 only the moment about joint 1 is wanted.
            m[i][0] = model.force_out_moment_z(1, &rotations[1], &f);
            m[0][i] = m[i][0];
        }
        if i > 0 {
            child = model.rigid_out(i, &rotations[i], &composite);
        }
    });
    m
}

/// `M = L D Lᵀ` of a symmetric positive definite M (L unit lower
/// triangular): `D_j = M_jj − Σ_{k<j} L_jk² D_k`,
/// `L_ij = (M_ij − Σ_{k<j} L_ik L_jk D_k) / D_j`.
#[derive(Debug, Clone, Copy)]
pub struct Ldlt<const W: usize, const N: usize> {
    lower: [[Lanes<W>; N]; N],
    inverse_pivot: [Lanes<W>; N],
}

impl<const W: usize, const N: usize> Ldlt<W, N> {
    #[inline(always)]
    pub fn new(m: &[[Lanes<W>; N]; N]) -> Self {
        let mut lower = [[Lanes::ZERO; N]; N];
        let mut pivots = [Lanes::ZERO; N];
        let mut inverse_pivot = [Lanes::ZERO; N];
        for_joints!(N, j => {
            // L_jk D_k of row j.
            let mut scaled = [Lanes::ZERO; N];
            let mut pivot = m[j][j];
            for k in 0..j {
                scaled[k] = lower[j][k] * pivots[k];
                pivot = lower[j][k].neg_mul_add(scaled[k], pivot);
            }
            pivots[j] = pivot;
            inverse_pivot[j] = Lanes::splat(1.0) / pivot;
            for i in j + 1..N {
                let mut sum = m[i][j];
                for k in 0..j {
                    sum = lower[i][k].neg_mul_add(scaled[k], sum);
                }
                lower[i][j] = sum * inverse_pivot[j];
            }
        });
        Ldlt { lower, inverse_pivot }
    }

    /// x with `M x = b`: `L y = b`, then `Lᵀ x = D⁻¹ y`.
    #[inline(always)]
    pub fn solve(&self, b: &[Lanes<W>; N]) -> [Lanes<W>; N] {
        let lower = &self.lower;
        let mut x = *b;
        for_joints!(N, i => {
            for k in 0..i {
                x[i] = lower[i][k].neg_mul_add(x[k], x[i]);
            }
        });
        for_joints!(N, i => {
            x[i] = x[i] * self.inverse_pivot[i];
        });
        for_joints_rev!(N, i => {
            for k in i + 1..N {
                x[i] = lower[k][i].neg_mul_add(x[k], x[i]);
            }
        });
        x
    }
}

/// Solves `M x = b` by [`Ldlt`].
#[inline(always)]
pub fn solve_ldlt<const W: usize, const N: usize>(m: &[[Lanes<W>; N]; N], b: &[Lanes<W>; N]) -> [Lanes<W>; N] {
    Ldlt::new(m).solve(b)
}

/// Forward dynamics `q̈ = M(q)⁻¹ (τ − B q̇ − c(q, q̇))` (rad/s²) for applied
/// joint torques τ (N·m).
#[inline(always)]
pub fn forward_dynamics<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
    qd: &[Lanes<W>; N],
    tau: &[Lanes<W>; N],
) -> [Lanes<W>; N] {
    // The factorisation is one long chain of dependent operations; the
    // bias torque, independent of it, comes after it in the instruction
    // stream so the processor can fill the chain's waits with it.
    let factors = Ldlt::new(&mass_matrix(model, rotations));
    let bias = bias_torque(model, rotations, qd);
    let mut rhs = [Lanes::ZERO; N];
    for_joints!(N, i => {
        rhs[i] = model.joints[i].friction.neg_mul_add(qd[i], tau[i]) - bias[i];
    });
    factors.solve(&rhs)
}
