//! Kinematics of a serial chain (SPEC §7 "Chain", "Task"):
//! `A_i = Rz(q_i + θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)`, the tool point, its
//! 3×n position Jacobian, and position-only inverse kinematics by damped
//! least squares. Only IEEE operations and [`crate::trig::sincos`], so the
//! same bits on every machine.

use nalgebra::{Matrix3, Matrix3xX, Vector3};

use super::lanes::Lanes;
use super::model::LinkGeometry;
use super::spatial::{rotate_out, AxisRotation, Vec3};
use super::spec::{Chain, ChainError, MAX_JOINTS};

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
    pub fn splat(link: &super::spec::Link) -> Self {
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

#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;
    use crate::chain::spec::Link;
    use rand::RngExt;

    /// A random chain of cylinders (never singular) with a tool offset.
    pub(crate) fn random_chain(rng: &mut impl rand::Rng, n: usize) -> Chain {
        let links: Vec<Link> = (0..n)
            .map(|_| {
                Link::new(
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(0.5..4.0),
                )
                .with_radius(rng.random_range(0.01..0.05))
            })
            .collect();
        Chain::new(&links).unwrap().with_tool([
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::random_chain;
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_jacobian_is_the_derivative_of_the_tool_position() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in 1..=7 {
            let chain = random_chain(&mut rng, n);
            let q: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
            let j = jacobian(&chain, &q).unwrap();
            let h = 1e-6;
            for i in 0..n {
                let (mut plus, mut minus) = (q.clone(), q.clone());
                plus[i] += h;
                minus[i] -= h;
                let p = forward_kinematics(&chain, &plus).unwrap();
                let m = forward_kinematics(&chain, &minus).unwrap();
                for r in 0..3 {
                    let fd = (p[r] - m[r]) / (2.0 * h);
                    assert!(
                        (fd - j[(r, i)]).abs() < 1e-8,
                        "n {n} column {i} row {r}: {fd} vs {}",
                        j[(r, i)]
                    );
                }
            }
        }
    }

    #[test]
    fn the_tool_position_is_the_product_of_the_dh_matrices() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for n in 1..=7 {
            let chain = random_chain(&mut rng, n);
            let q: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
            let mut t = nalgebra::Matrix4::<f64>::identity();
            for (link, qi) in chain.links().iter().zip(&q) {
                let (c, s) = ((qi + link.theta).cos(), (qi + link.theta).sin());
                let (ca, sa) = (link.alpha.cos(), link.alpha.sin());
                #[rustfmt::skip]
                let a = nalgebra::Matrix4::new(
                    c, -s * ca, s * sa, link.a * c,
                    s, c * ca, -c * sa, link.a * s,
                    0.0, sa, ca, link.d,
                    0.0, 0.0, 0.0, 1.0,
                );
                t *= a;
            }
            let want = t * nalgebra::Vector4::new(chain.tool[0], chain.tool[1], chain.tool[2], 1.0);
            let got = forward_kinematics(&chain, &q).unwrap();
            for r in 0..3 {
                assert!((got[r] - want[r]).abs() < 1e-14, "n {n}: {got:?} vs {want}");
            }
        }
    }

    #[test]
    fn inverse_kinematics_reaches_a_reachable_point_and_refuses_a_far_one() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for n in 3..=7 {
            let chain = random_chain(&mut rng, n);
            let goal: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let target = forward_kinematics(&chain, &goal).unwrap();
            let seed: Vec<f64> = goal.iter().map(|g| g + rng.random_range(-0.2..0.2)).collect();
            let solution = inverse_kinematics(&chain, target, &seed).unwrap();
            assert!(solution.residual_m <= IK_TOLERANCE);
            let back = forward_kinematics(&chain, &solution.q).unwrap();
            assert!(distance(back, target) <= IK_TOLERANCE);
            let far = inverse_kinematics(&chain, [10.0, 0.0, 0.0], &seed).unwrap_err();
            assert!(
                matches!(far, IkError::Unreachable { residual_m } if residual_m > 5.0),
                "{far}"
            );
        }
    }

    #[test]
    fn a_seed_on_the_target_takes_no_update() {
        let chain = random_chain(&mut rand_chacha::ChaCha8Rng::seed_from_u64(10), 3);
        let q = [0.3, -0.2, 0.5];
        let solution = inverse_kinematics(&chain, forward_kinematics(&chain, &q).unwrap(), &q).unwrap();
        assert_eq!((solution.iterations, solution.q.as_slice()), (0, &q[..]));
    }
}
