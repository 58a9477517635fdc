//! The joint-space mass matrix by the composite-rigid-body algorithm, and
//! forward dynamics by it and a square-root-free Cholesky factorisation
//! (`M = L D Lᵀ`), on lanes.

use crate::lanes::Lanes;
use crate::model::LaneModel;
use crate::rnea::{bias_torque, Alongside};
use crate::spatial::{AxisRotation, Spatial};
use std::mem::MaybeUninit;

use crate::unroll::{assert_unrolled, assume_init_square, for_joints, for_joints_rev, square_slots};

/// `M(q)` (kg·m²), symmetric. Composite inertias inward,
/// `I^c_{i−1} = I_{i−1} + X_iᵀ I^c_i X_i`; then `M_ii = Sᵀ I^c_i S` and, with
/// `F = I^c_i S` carried inward by `F ← X_jᵀ F`, `M_{i,j−1} = Sᵀ F`.
#[inline(always)]
pub fn mass_matrix<const W: usize, const N: usize>(
    model: &LaneModel<W, N>,
    rotations: &[AxisRotation<W>; N],
) -> [[Lanes<W>; N]; N] {
    let n = model.count();
    let mut m: [[MaybeUninit<Lanes<W>>; N]; N] = square_slots(Lanes::ZERO);
    let mut child = model.joints[0].body;
    for_joints_rev!(N, n, i => {
        let mut composite = model.joints[i].body;
        if i + 1 < n {
            composite = composite.add(&child);
        }
        let h = composite.first_moment;
        // I^c S: (Ī e_z, e_z × h).
        let mut f = Spatial {
            angular: [composite.rotational[0][2], composite.rotational[1][2], composite.rotational[2][2]],
            linear: [-h[1], h[0], Lanes::ZERO],
        };
        m[i][i] = MaybeUninit::new(f.angular[2]);
        for j in (2..=i).rev() {
            f = model.force_out(j, &rotations[j], &f);
            m[i][j - 1] = MaybeUninit::new(f.angular[2]);
            m[j - 1][i] = MaybeUninit::new(f.angular[2]);
        }
        if i >= 1 {
            // Into body 0 only the moment about joint 1 is wanted.
            let moment = model.force_out_moment_z(1, &rotations[1], &f);
            m[i][0] = MaybeUninit::new(moment);
            m[0][i] = MaybeUninit::new(moment);
        }
        if i > 0 {
            child = model.rigid_out(i, &rotations[i], &composite);
        }
    });
    const { assert_unrolled(N) };
    // SAFETY: row i got (i, i), (i, j−1) for j = i … 2 and (i, 0), i.e.
    // every (i, j ≤ i), each mirrored to (j, i): all N² entries (every
    // row: N ≤ 7, checked at compile time above), or `square_slots` zeroed
    // them (N = ANY).
    unsafe { assume_init_square(m) }
}

/// `M = L D Lᵀ` of a symmetric positive definite M (L unit lower
/// triangular): `D_j = M_jj − Σ_{k<j} L_jk² D_k`,
/// `L_ij = (M_ij − Σ_{k<j} L_ik L_jk D_k) / D_j`, in place in a copy of M,
/// a column at a time so that the forward dynamics can interleave the
/// columns with the bias torque's recursion: L below the diagonal, D on it,
/// and `L_jk D_k` in the upper triangle's (k, j), where M's copy of
/// `M_kj = M_jk` is no longer read.
#[derive(Debug, Clone, Copy)]
pub struct Ldlt<const W: usize, const N: usize> {
    factors: [[Lanes<W>; N]; N],
    inverse_pivot: [Lanes<W>; N],
    /// n in the plain instance (see [`Ldlt::count`]).
    count: usize,
}

impl<const W: usize, const N: usize> Ldlt<W, N> {
    /// M before any column is factored ([`Ldlt::column`] j = 0 … N−1 in
    /// turn factors it).
    #[inline(always)]
    pub fn unfactored(m: [[Lanes<W>; N]; N], count: usize) -> Self {
        Ldlt {
            factors: m,
            inverse_pivot: [Lanes::ZERO; N],
            count,
        }
    }

    /// n: the constant N, but in the plain instance ([`crate::unroll::ANY`]).
    #[inline(always)]
    fn count(&self) -> usize {
        if N == crate::unroll::ANY {
            self.count
        } else {
            N
        }
    }

    /// Column j of L and D_j (columns 0 … j−1 done).
    // Indexed loops, as in the rest of the kernel: with j a constant
    // (`for_joints!`) every index is one, and the entries stay in registers.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub fn column(&mut self, j: usize) {
        let n = self.count();
        let f = &mut self.factors;
        let mut pivot = f[j][j];
        for k in 0..j {
            f[k][j] = f[j][k] * f[k][k];
            pivot = f[j][k].neg_mul_add(f[k][j], pivot);
        }
        f[j][j] = pivot;
        self.inverse_pivot[j] = Lanes::splat(1.0) / pivot;
        for i in j + 1..n {
            let mut sum = f[i][j];
            for k in 0..j {
                sum = f[i][k].neg_mul_add(f[k][j], sum);
            }
            f[i][j] = sum * self.inverse_pivot[j];
        }
    }

    /// x with `M x = b`: `L y = b`, then `Lᵀ x = D⁻¹ y`.
    #[inline(always)]
    pub fn solve(&self, b: &[Lanes<W>; N]) -> [Lanes<W>; N] {
        let (lower, n) = (&self.factors, self.count());
        let mut x = *b;
        for_joints!(N, n, i => {
            for k in 0..i {
                x[i] = lower[i][k].neg_mul_add(x[k], x[i]);
            }
        });
        for_joints!(N, n, i => {
            x[i] = x[i] * self.inverse_pivot[i];
        });
        for_joints_rev!(N, n, i => {
            for k in i + 1..n {
                x[i] = lower[k][i].neg_mul_add(x[k], x[i]);
            }
        });
        x
    }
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
    // The factorisation is one long chain of dependent operations, the
    // bias torque another, independent of it: a column of the one after
    // each body of the other, so the processor fills either's waits with
    // the other's work (the same operations, so the same bits, as one after
    // the other).
    let mut factors = Ldlt::unfactored(mass_matrix(model, rotations), model.count());
    let bias = bias_torque(model, rotations, qd, &mut factors);
    let mut rhs = [Lanes::ZERO; N];
    for_joints!(N, model.count(), i => {
        rhs[i] = model.joints[i].friction.neg_mul_add(qd[i], tau[i]) - bias[i];
    });
    factors.solve(&rhs)
}

impl<const W: usize, const N: usize> Alongside for Ldlt<W, N> {
    #[inline(always)]
    fn step(&mut self, joint: usize) {
        self.column(joint);
    }
}
