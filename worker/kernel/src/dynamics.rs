//! The dynamics of one chain at one state, for any n: `rnea.rs`, `crba.rs`
//! and `aba.rs` on the kernel's one plain instance (one lane, any joint
//! count, the bits the kernel's lanes have).

use nalgebra::DMatrix;

use crate::lanes::Lanes;
use crate::model::LaneModel;
use crate::simulate::FdAlgorithm;
use crate::spec::{Chain, ChainError};
use crate::unroll::ANY;

/// The plain instance's slots of n values (the rest zero).
fn lanes(values: &[f64]) -> [Lanes<1>; ANY] {
    std::array::from_fn(|i| Lanes([values.get(i).copied().unwrap_or(0.0)]))
}

/// The first n of the plain instance's slots.
fn scalars(values: [Lanes<1>; ANY], n: usize) -> Vec<f64> {
    values[..n].iter().map(|x| x.0[0]).collect()
}

/// The plain instance's model of `chain`.
fn model(chain: &Chain) -> LaneModel<1, ANY> {
    LaneModel::<1, ANY>::new(|_| chain)
}

fn check(chain: &Chain, named: &[(&'static str, &[f64])]) -> Result<(), ChainError> {
    named
        .iter()
        .try_for_each(|(what, values)| chain.check_length(what, values))
}

/// `τ = M(q) q̈ + c(q, q̇) + B q̇`, N·m (q rad, q̇ rad/s, q̈ rad/s²).
pub fn inverse_dynamics(chain: &Chain, q: &[f64], qd: &[f64], qdd: &[f64]) -> Result<Vec<f64>, ChainError> {
    check(chain, &[("q", q), ("qd", qd), ("qdd", qdd)])?;
    let model = model(chain);
    let rotations = model.joint_rotations(&lanes(q));
    let tau = crate::rnea::inverse_dynamics(&model, &rotations, &lanes(qd), &lanes(qdd));
    Ok(scalars(tau, chain.joints()))
}

/// `q̈` (rad/s²) for applied torques τ (N·m): `M q̈ = τ − B q̇ − c(q, q̇)`.
pub fn forward_dynamics(
    chain: &Chain,
    algorithm: FdAlgorithm,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<Vec<f64>, ChainError> {
    check(chain, &[("q", q), ("qd", qd), ("tau", tau)])?;
    let qdd = crate::simulate::forward_dynamics(algorithm, &model(chain), &lanes(q), &lanes(qd), &lanes(tau));
    Ok(scalars(qdd, chain.joints()))
}

/// `M(q)`, kg·m² (n × n, symmetric).
pub fn mass_matrix(chain: &Chain, q: &[f64]) -> Result<DMatrix<f64>, ChainError> {
    check(chain, &[("q", q)])?;
    let model = model(chain);
    let m = crate::crba::mass_matrix(&model, &model.joint_rotations(&lanes(q)));
    let n = chain.joints();
    Ok(DMatrix::from_fn(n, n, |r, c| m[r][c].0[0]))
}

/// `D_i`, kg·m²: joint i's articulated inertia about its axis
/// (`aba::articulated_pivots`).
pub fn articulated_pivots(chain: &Chain, q: &[f64]) -> Result<Vec<f64>, ChainError> {
    check(chain, &[("q", q)])?;
    let model = model(chain);
    let pivots = crate::aba::articulated_pivots(&model, &model.joint_rotations(&lanes(q)));
    Ok(pivots[..chain.joints()].to_vec())
}

/// `T = ½ q̇ᵀ M q̇`, `V = −Σ m_i g · c_i` (c_i link i's centre of mass in
/// frame 0), J.
pub fn energy(chain: &Chain, q: &[f64], qd: &[f64]) -> Result<f64, ChainError> {
    check(chain, &[("q", q), ("qd", qd)])?;
    let m = mass_matrix(chain, q)?;
    let v = nalgebra::DVector::from_column_slice(qd);
    let kinetic = 0.5 * v.dot(&(&m * &v));
    // Centres of mass: FK of a chain cut after link i with the tool at c_i.
    let mut potential = 0.0;
    for i in 0..chain.joints() {
        let body = crate::body::link_inertia(&chain.links()[i]);
        let cut = Chain::new(&chain.links()[..=i])?.with_tool(body.com);
        let c = crate::kinematics::forward_kinematics(&cut, &q[..=i])?;
        potential -= body.mass * (0..3).map(|k| chain.gravity[k] * c[k]).sum::<f64>();
    }
    Ok(kinetic + potential)
}
