//! The dynamics of one chain at one state, for any n: the 1-lane instances
//! of `rnea.rs`, `crba.rs` and `aba.rs` (the bits the kernel's lanes have).

use nalgebra::DMatrix;

use super::dispatch::with_joints;
use super::lanes::Lanes;
use super::model::LaneModel;
use super::simulate::FdAlgorithm;
use super::spec::{Chain, ChainError};

fn lanes<const N: usize>(values: &[f64]) -> [Lanes<1>; N] {
    std::array::from_fn(|i| Lanes([values[i]]))
}

fn scalars<const N: usize>(values: [Lanes<1>; N]) -> Vec<f64> {
    values.iter().map(|x| x.0[0]).collect()
}

fn check(chain: &Chain, named: &[(&'static str, &[f64])]) -> Result<(), ChainError> {
    named
        .iter()
        .try_for_each(|(what, values)| chain.check_length(what, values))
}

/// `τ = M(q) q̈ + c(q, q̇) + B q̇`, N·m (q rad, q̇ rad/s, q̈ rad/s²).
pub fn inverse_dynamics(chain: &Chain, q: &[f64], qd: &[f64], qdd: &[f64]) -> Result<Vec<f64>, ChainError> {
    check(chain, &[("q", q), ("qd", qd), ("qdd", qdd)])?;
    with_joints!(chain.joints(), N => {
        let model = LaneModel::<1, N>::new(|_| chain);
        let rotations = model.joint_rotations(&lanes(q));
        scalars(super::rnea::inverse_dynamics(&model, &rotations, &lanes(qd), &lanes(qdd)))
    })
    .ok_or(ChainError::JointCount(chain.joints()))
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
    with_joints!(chain.joints(), N => {
        let model = LaneModel::<1, N>::new(|_| chain);
        scalars(super::simulate::forward_dynamics(algorithm, &model, &lanes(q), &lanes(qd), &lanes(tau)))
    })
    .ok_or(ChainError::JointCount(chain.joints()))
}

/// `M(q)`, kg·m² (n × n, symmetric).
pub fn mass_matrix(chain: &Chain, q: &[f64]) -> Result<DMatrix<f64>, ChainError> {
    check(chain, &[("q", q)])?;
    with_joints!(chain.joints(), N => {
        let model = LaneModel::<1, N>::new(|_| chain);
        let m = super::crba::mass_matrix(&model, &model.joint_rotations(&lanes(q)));
        DMatrix::from_fn(N, N, |r, c| m[r][c].0[0])
    })
    .ok_or(ChainError::JointCount(chain.joints()))
}

/// `D_i`, kg·m²: joint i's articulated inertia about its axis
/// (`aba::articulated_pivots`).
pub fn articulated_pivots(chain: &Chain, q: &[f64]) -> Result<Vec<f64>, ChainError> {
    check(chain, &[("q", q)])?;
    with_joints!(chain.joints(), N => {
        let model = LaneModel::<1, N>::new(|_| chain);
        super::aba::articulated_pivots(&model, &model.joint_rotations(&lanes(q))).to_vec()
    })
    .ok_or(ChainError::JointCount(chain.joints()))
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
        let body = super::body::link_inertia(&chain.links()[i]);
        let cut = Chain::new(&chain.links()[..=i])?.with_tool(body.com);
        let c = super::kinematics::forward_kinematics(&cut, &q[..=i])?;
        potential -= body.mass * (0..3).map(|k| chain.gravity[k] * c[k]).sum::<f64>();
    }
    Ok(kinetic + potential)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::kinematics::tests_support::random_chain;
    use rand::{RngExt, SeedableRng};

    fn random_state(rng: &mut impl rand::Rng, n: usize) -> [Vec<f64>; 3] {
        std::array::from_fn(|_| (0..n).map(|_| rng.random_range(-2.0..2.0)).collect())
    }

    #[test]
    fn the_mass_matrix_is_symmetric_positive_definite() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        for n in 1..=7 {
            for _ in 0..20 {
                let chain = random_chain(&mut rng, n);
                let [q, _, _] = random_state(&mut rng, n);
                let m = mass_matrix(&chain, &q).unwrap();
                assert_eq!(m, m.transpose(), "n {n}");
                let eigen = m.clone().symmetric_eigen();
                assert!(eigen.eigenvalues.min() > 0.0, "n {n}: {}", eigen.eigenvalues);
            }
        }
    }

    #[test]
    fn the_mass_matrix_is_the_inverse_dynamics_of_unit_accelerations() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(22);
        for n in 1..=7 {
            let chain = random_chain(&mut rng, n);
            let [q, qd, _] = random_state(&mut rng, n);
            let m = mass_matrix(&chain, &q).unwrap();
            let zero = vec![0.0; n];
            let bias = inverse_dynamics(&chain, &q, &qd, &zero).unwrap();
            for c in 0..n {
                let mut unit = zero.clone();
                unit[c] = 1.0;
                let tau = inverse_dynamics(&chain, &q, &qd, &unit).unwrap();
                for r in 0..n {
                    let column = tau[r] - bias[r];
                    assert!((column - m[(r, c)]).abs() < 1e-12 * (1.0 + m.amax()), "n {n} ({r},{c})");
                }
            }
        }
    }

    #[test]
    fn inverse_then_forward_dynamics_returns_the_acceleration_by_both_algorithms() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        for n in 1..=7 {
            for _ in 0..20 {
                let chain = random_chain(&mut rng, n);
                let [q, qd, qdd] = random_state(&mut rng, n);
                let tau = inverse_dynamics(&chain, &q, &qd, &qdd).unwrap();
                let cond = {
                    let e = mass_matrix(&chain, &q).unwrap().symmetric_eigen().eigenvalues;
                    e.max() / e.min()
                };
                for algorithm in [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky] {
                    let back = forward_dynamics(&chain, algorithm, &q, &qd, &tau).unwrap();
                    for j in 0..n {
                        assert!(
                            (back[j] - qdd[j]).abs() <= 1e-14 * cond * (1.0 + qdd[j].abs()),
                            "{algorithm:?} n {n} joint {j}: {} vs {} (cond {cond:e})",
                            back[j],
                            qdd[j]
                        );
                    }
                }
            }
        }
    }

    /// Along any motion `d(T+V)/dt = q̇ᵀ(τ − B q̇)`: integrated with a fine
    /// RK4 under a constant torque, the energy change equals the work of τ
    /// less the friction losses.
    #[test]
    fn energy_changes_by_the_work_of_torque_less_friction() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(24);
        for n in [1, 2, 3, 5, 7] {
            let mut chain = random_chain(&mut rng, n);
            for link in chain.links_mut() {
                link.friction = rng.random_range(0.0..0.5);
            }
            let [q0, qd0, tau] = random_state(&mut rng, n);
            let tau: Vec<f64> = tau.iter().map(|t| t * 0.5).collect();
            let f = |q: &[f64], qd: &[f64]| forward_dynamics(&chain, FdAlgorithm::Aba, q, qd, &tau).unwrap();
            let power = |qd: &[f64]| {
                (0..n)
                    .map(|j| qd[j] * tau[j] - chain.links()[j].friction * qd[j] * qd[j])
                    .sum::<f64>()
            };
            let axpy = |x: &[f64], a: f64, y: &[f64]| x.iter().zip(y).map(|(x, y)| x + a * y).collect::<Vec<f64>>();
            let (mut q, mut qd) = (q0.clone(), qd0.clone());
            let e0 = energy(&chain, &q, &qd).unwrap();
            let (dt, steps) = (2e-5, 2500);
            let mut work = 0.0;
            for _ in 0..steps {
                let p0 = power(&qd);
                let k1v = f(&q, &qd);
                let k1q = qd.clone();
                let (q2, v2) = (axpy(&q, 0.5 * dt, &k1q), axpy(&qd, 0.5 * dt, &k1v));
                let k2v = f(&q2, &v2);
                let (q3, v3) = (axpy(&q, 0.5 * dt, &v2), axpy(&qd, 0.5 * dt, &k2v));
                let k3v = f(&q3, &v3);
                let (q4, v4) = (axpy(&q, dt, &v3), axpy(&qd, dt, &k3v));
                let k4v = f(&q4, &v4);
                for j in 0..n {
                    q[j] += dt / 6.0 * (k1q[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
                    qd[j] += dt / 6.0 * (k1v[j] + 2.0 * k2v[j] + 2.0 * k3v[j] + k4v[j]);
                }
                work += 0.5 * dt * (p0 + power(&qd));
            }
            let change = energy(&chain, &q, &qd).unwrap() - e0;
            assert!(
                (change - work).abs() <= 1e-6 * (1.0 + work.abs() + e0.abs()),
                "n {n}: ΔE = {change}, work = {work}"
            );
        }
    }
}
