//! The two checks of docs/model.md §7 "Checks before any work", along given
//! configurations (normally the nominal trajectory q(t_k), k = 0 … N):
//! the mass matrix must be positive definite, and explicit Euler is stable
//! only while `dt · λmax(M⁻¹B) < 2`.

use nalgebra::{DMatrix, SymmetricEigen};

use super::dynamics::{articulated_pivots, mass_matrix};
use super::spec::{Chain, ChainError};

/// `M` counts as singular when `λmax/λmin` exceeds this (or λmin ≤ 0).
pub const SINGULAR_CONDITION: f64 = 1e12;

/// The mass matrix along the configurations.
#[derive(Debug, Clone, PartialEq)]
pub struct MassMatrixCheck {
    /// The smallest eigenvalue of M over the configurations, kg·m².
    pub min_eigenvalue: f64,
    /// The configuration where it is smallest (index into the given ones).
    pub min_eigenvalue_at: usize,
    /// The largest `λmax/λmin` (∞ when λmin ≤ 0).
    pub max_condition: f64,
    pub max_condition_at: usize,
    /// At `min_eigenvalue_at`, the link (1-based) with the smallest
    /// articulated pivot `D_i` (its inertia, and everything's beyond it,
    /// about its own joint axis with the joints beyond it free): the link
    /// to blame when M is singular.
    pub weakest_link: usize,
    /// That `D_i`, kg·m².
    pub weakest_pivot: f64,
}

impl MassMatrixCheck {
    /// λmin > 0 and `λmax/λmin ≤` [`SINGULAR_CONDITION`] everywhere.
    pub fn is_positive_definite(&self) -> bool {
        self.min_eigenvalue > 0.0 && self.max_condition <= SINGULAR_CONDITION
    }
}

/// Eigenvalues of M at each configuration (nalgebra's symmetric
/// eigen-decomposition) and, at the worst one, the articulated pivots.
/// `None` for no configurations.
pub fn mass_matrix_check<Q: AsRef<[f64]>>(
    chain: &Chain,
    configurations: impl IntoIterator<Item = Q>,
) -> Result<Option<MassMatrixCheck>, ChainError> {
    let mut check: Option<MassMatrixCheck> = None;
    let mut worst_q = Vec::new();
    for (at, q) in configurations.into_iter().enumerate() {
        let q = q.as_ref();
        let eigenvalues = SymmetricEigen::new(mass_matrix(chain, q)?).eigenvalues;
        let (low, high) = (eigenvalues.min(), eigenvalues.max());
        let condition = if low > 0.0 { high / low } else { f64::INFINITY };
        let c = check.get_or_insert(MassMatrixCheck {
            min_eigenvalue: f64::INFINITY,
            min_eigenvalue_at: 0,
            max_condition: 0.0,
            max_condition_at: 0,
            weakest_link: 0,
            weakest_pivot: f64::NAN,
        });
        // A NaN counts as the worst.
        if low.is_nan() || low < c.min_eigenvalue {
            c.min_eigenvalue = low;
            c.min_eigenvalue_at = at;
            worst_q = q.to_vec();
        }
        if condition.is_nan() || condition > c.max_condition {
            c.max_condition = condition;
            c.max_condition_at = at;
        }
    }
    if let Some(c) = &mut check {
        let pivots = articulated_pivots(chain, &worst_q)?;
        let (link, pivot) =
            pivots.iter().enumerate().fold(
                (0, f64::INFINITY),
                |best, (i, &d)| {
                    if d.is_nan() || d < best.1 {
                        (i, d)
                    } else {
                        best
                    }
                },
            );
        c.weakest_link = link + 1;
        c.weakest_pivot = pivot;
    }
    Ok(check)
}

/// Explicit Euler's stability figure along the configurations.
#[derive(Debug, Clone, PartialEq)]
pub struct EulerCheck {
    /// The largest `dt · λmax(M⁻¹B)` (∞ where M is not positive definite).
    pub figure: f64,
    /// The configuration where it is largest.
    pub at: usize,
    /// The joint (1-based) that drives the fastest friction mode: the
    /// largest component of its eigenvector in `B^½ M⁻¹ B^½`.
    pub joint: usize,
    /// The step, s, at which that figure would be 1.
    pub dt_for_figure_one: f64,
}

/// `dt · λmax(M⁻¹B)` with `λ(M⁻¹B) = λ(B^½ M⁻¹ B^½)` (symmetric), M⁻¹ by
/// Cholesky. `None` for no configurations.
pub fn euler_check<Q: AsRef<[f64]>>(
    chain: &Chain,
    dt: f64,
    configurations: impl IntoIterator<Item = Q>,
) -> Result<Option<EulerCheck>, ChainError> {
    let n = chain.joints();
    let root_b: Vec<f64> = chain.links().iter().map(|l| l.friction.max(0.0).sqrt()).collect();
    let mut check: Option<EulerCheck> = None;
    for (at, q) in configurations.into_iter().enumerate() {
        let m = mass_matrix(chain, q.as_ref())?;
        let (rate, joint) = match m.cholesky() {
            Some(cholesky) => {
                let inverse = cholesky.inverse();
                let scaled = DMatrix::from_fn(n, n, |r, c| root_b[r] * inverse[(r, c)] * root_b[c]);
                let eigen = SymmetricEigen::new(scaled);
                let top = eigen.eigenvalues.imax();
                (eigen.eigenvalues[top], eigen.eigenvectors.column(top).iamax())
            }
            None => (f64::INFINITY, 0),
        };
        let figure = dt * rate;
        let c = check.get_or_insert(EulerCheck {
            figure: f64::NEG_INFINITY,
            at: 0,
            joint: 1,
            dt_for_figure_one: f64::NAN,
        });
        if figure.is_nan() || figure > c.figure {
            *c = EulerCheck {
                figure,
                at,
                joint: joint + 1,
                dt_for_figure_one: dt / figure,
            };
        }
    }
    Ok(check)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::spec::Link;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn a_thin_rod_on_its_own_axis_at_the_tip_makes_m_singular_and_is_named() {
        // Link 3 runs along z_2 (a = 0, d = 0.2): a thin rod on joint 3's axis.
        let links = [
            Link::new(0.0, 0.3, FRAC_PI_2, 0.0, 3.0).with_radius(0.05),
            Link::new(0.4, 0.0, FRAC_PI_2, 0.0, 2.0),
            Link::new(0.0, 0.2, 0.0, 0.0, 1.0),
        ];
        let configurations = [[0.1, 0.4, 0.2], [0.3, -0.5, 1.0]];
        let chain = Chain::new(&links).unwrap();
        let check = mass_matrix_check(&chain, configurations).unwrap().unwrap();
        assert!(!check.is_positive_definite(), "{check:?}");
        assert_eq!(check.weakest_link, 3);
        // A radius gives it inertia about its axis.
        let mut fixed = links;
        fixed[2] = fixed[2].with_radius(0.02);
        let check = mass_matrix_check(&Chain::new(&fixed).unwrap(), configurations)
            .unwrap()
            .unwrap();
        assert!(check.is_positive_definite(), "{check:?}");
        assert!(
            (check.weakest_pivot - 1.0 * 0.02 * 0.02 / 2.0).abs() < 1e-12,
            "{check:?}"
        );
    }

    #[test]
    fn a_one_joint_arms_euler_figure_is_dt_b_over_its_inertia() {
        let (m, a, b, dt) = (2.0, 0.5, 3.0, 1e-3);
        let chain = Chain::new(&[Link::new(a, 0.0, 0.0, 0.0, m).with_friction(b)]).unwrap();
        let check = euler_check(&chain, dt, [[0.3], [1.0]]).unwrap().unwrap();
        let inertia = m * a * a / 3.0;
        assert!((check.figure - dt * b / inertia).abs() < 1e-15, "{check:?}");
        assert_eq!(check.joint, 1);
        assert!((check.dt_for_figure_one - inertia / b).abs() < 1e-12);
    }

    #[test]
    fn the_light_wrist_with_friction_drives_the_euler_figure() {
        let chain = Chain::new(&[
            Link::new(0.4, 0.0, 0.0, 0.0, 5.0).with_friction(1.0),
            Link::new(0.3, 0.0, 0.0, 0.0, 3.0).with_friction(1.0),
            Link::new(0.05, 0.0, 0.0, 0.0, 0.2).with_friction(1.0),
        ])
        .unwrap();
        let check = euler_check(&chain, 1e-3, [[0.0, 0.5, 0.5]]).unwrap().unwrap();
        assert_eq!(check.joint, 3, "{check:?}");
        assert!(check.figure > 1.0, "{check:?}");
    }
}
