//! Kinematics of a serial chain (docs/model.md §7 "Chain", "Task"):
//! `A_i = Rz(q_i + θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)`, the tool point, its
//! 3×n position Jacobian, and position-only inverse kinematics by damped
//! least squares. Only IEEE operations and [`crate::trig::sincos`], so the
//! same bits on every machine.

use nalgebra::{Matrix3, Matrix3xX, Vector3};

use crate::lanes::Lanes;
use crate::model::LinkGeometry;
use crate::spatial::{rotate_out, AxisRotation, Vec3};
use crate::spec::{Chain, ChainError, MAX_JOINTS};

/// λ of the damped least squares, m.
pub const IK_DAMPING: f64 = 1e-4;
/// A step whose largest component exceeds this is scaled down to it, rad.
pub const IK_MAX_STEP: f64 = 0.2;
/// ‖e‖ at or below this counts as reached, m.
pub const IK_TOLERANCE: f64 = 1e-12;
/// Updates at most.
pub const IK_MAX_UPDATES: usize = 200;

impl<const W: usize> LinkGeometry<W> {
    /// One link's geometry in every lane.
    pub fn splat(link: &crate::spec::Link) -> Self {
        let (sin, cos) = crate::trig::sincos(link.alpha);
        LinkGeometry {
            a: Lanes::splat(link.a),
            d: Lanes::splat(link.d),
            theta: Lanes::splat(link.theta),
            alpha: AxisRotation::new(Lanes::splat(cos), Lanes::splat(sin)),
        }
    }
}

/// The tool point in frame 0, `A_1 ⋯ A_n · tool` (m), applied from the tip:
/// `x ← Rx(α_i) x`, `x_x += a_i`, `x ← Rz(q_i + θ_i) x`, `x_z += d_i`.
#[inline(always)]
pub fn tool_position_lanes<const W: usize>(links: &[LinkGeometry<W>], tool: Vec3<W>, q: &[Lanes<W>]) -> Vec3<W> {
    let mut x = tool;
    for (link, &qi) in links.iter().zip(q).rev() {
        x = rotate_out::<0, W>(&link.alpha, x);
        x[0] += link.a;
        x = rotate_out::<2, W>(&AxisRotation::of_angle(qi + link.theta), x);
        x[2] += link.d;
    }
    x
}

/// `‖p − target‖ = sqrt(dx² + dy² + dz²)`, m.
#[inline(always)]
pub fn distance_lanes<const W: usize>(p: Vec3<W>, target: Vec3<W>) -> Lanes<W> {
    let [dx, dy, dz] = [p[0] - target[0], p[1] - target[1], p[2] - target[2]];
    (dx * dx + dy * dy + dz * dz).sqrt()
}

/// The tool point FK(chain; q) in frame 0, m.
pub fn forward_kinematics(chain: &Chain, q: &[f64]) -> Result<[f64; 3], ChainError> {
    chain.check_length("q", q)?;
    let mut links = [LinkGeometry::<1>::default(); MAX_JOINTS];
    let mut lanes_q = [Lanes([0.0]); MAX_JOINTS];
    for (i, link) in chain.links().iter().enumerate() {
        links[i] = LinkGeometry::splat(link);
        lanes_q[i] = Lanes([q[i]]);
    }
    let n = chain.joints();
    let p = tool_position_lanes(&links[..n], chain.tool.map(|x| Lanes([x])), &lanes_q[..n]);
    Ok(p.map(|x| x.0[0]))
}

/// `‖a − b‖` in 3-D, m.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    distance_lanes(a.map(|x| Lanes([x])), b.map(|x| Lanes([x]))).0[0]
}

/// The 3×n position Jacobian of the tool point, `∂p/∂q`: column i is
/// `z_{i−1} × (p − o_{i−1})`, with z_{i−1} and o_{i−1} the axis and origin
/// of frame i−1 in frame 0 (from `R_i = R_{i−1} Rz(q_i + θ_i) Rx(α_i)`,
/// `o_i = o_{i−1} + R_{i−1} (a_i cos, a_i sin, d_i)`), m/rad.
pub fn jacobian(chain: &Chain, q: &[f64]) -> Result<Matrix3xX<f64>, ChainError> {
    chain.check_length("q", q)?;
    let n = chain.joints();
    let mut rotation = Matrix3::identity();
    let mut origin = Vector3::zeros();
    let mut axes = [Vector3::zeros(); MAX_JOINTS];
    let mut origins = [Vector3::zeros(); MAX_JOINTS];
    for (i, link) in chain.links().iter().enumerate() {
        axes[i] = rotation.column(2).into_owned();
        origins[i] = origin;
        let (s, c) = crate::trig::sincos(q[i] + link.theta);
        let (sa, ca) = crate::trig::sincos(link.alpha);
        origin += rotation * Vector3::new(link.a * c, link.a * s, link.d);
        rotation *= Matrix3::new(c, -s * ca, s * sa, s, c * ca, -c * sa, 0.0, sa, ca);
    }
    let tool = origin + rotation * Vector3::from(chain.tool);
    let mut j = Matrix3xX::zeros(n);
    for i in 0..n {
        j.set_column(i, &axes[i].cross(&(tool - origins[i])));
    }
    Ok(j)
}

/// A point reached by the inverse kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// rad.
    pub q: Vec<f64>,
    /// Updates applied.
    pub iterations: usize,
    /// ‖target − FK(q)‖ ≤ 1e-12, m.
    pub residual_m: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("not reached in {IK_MAX_UPDATES} updates: {residual_m:e} m away (a rough measure)")]
    Unreachable {
        /// ‖e‖ after the last update, m.
        residual_m: f64,
    },
    #[error(transparent)]
    Chain(#[from] ChainError),
}

/// Position-only inverse kinematics from `seed` by damped least squares:
/// `Δq = Jᵀ (J Jᵀ + λ² I₃)⁻¹ e`, `e = target − FK(q)`, λ = 1e-4; a step
/// whose largest |component| exceeds 0.2 rad is scaled (whole vector) to
/// 0.2 in that component. Before each update, and after the 200th,
/// ‖e‖ ≤ 1e-12 m stops. Angles are not wrapped.
pub fn inverse_kinematics(chain: &Chain, target: [f64; 3], seed: &[f64]) -> Result<IkSolution, IkError> {
    chain.check_length("ik_seed", seed)?;
    let mut q = seed.to_vec();
    let target = Vector3::from(target);
    let damping = Matrix3::identity() * (IK_DAMPING * IK_DAMPING);
    let mut update = 0;
    loop {
        let e = target - Vector3::from(forward_kinematics(chain, &q)?);
        let residual_m = distance(e.into(), [0.0; 3]);
        if residual_m <= IK_TOLERANCE {
            return Ok(IkSolution {
                q,
                iterations: update,
                residual_m,
            });
        }
        if update == IK_MAX_UPDATES || !residual_m.is_finite() {
            return Err(IkError::Unreachable { residual_m });
        }
        let j = jacobian(chain, &q)?;
        let Some(solved) = (&j * j.transpose() + damping).cholesky().map(|c| c.solve(&e)) else {
            return Err(IkError::Unreachable { residual_m });
        };
        let mut step = j.transpose() * solved;
        let largest = step.amax();
        if largest > IK_MAX_STEP {
            step *= IK_MAX_STEP / largest;
        }
        for (qi, di) in q.iter_mut().zip(step.iter()) {
            *qi += di;
        }
        update += 1;
    }
}
