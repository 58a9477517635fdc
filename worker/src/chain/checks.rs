//! The checks of docs/model.md §7 "Checks before any work" and §8
//! "Stability check", along given configurations (normally the nominal
//! trajectory q(t_k), k = 0 … N): the mass matrix must be positive
//! definite; explicit Euler is stable only while `dt · λmax(M⁻¹B) < 2`;
//! and with a PD loop, the discrete loop of one period must not grow.

use nalgebra::{DMatrix, Schur, SymmetricEigen};
use robopt_kernel::Integrator;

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

/// A loop whose period matrix has a spectral radius above this grows.
pub const STABLE_RADIUS: f64 = 1.0 + 1e-9;

/// The discrete control loop along the configurations (docs/model.md §8).
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityCheck {
    /// The largest spectral radius of one period's matrix.
    pub radius: f64,
    /// The configuration where it is largest.
    pub at: usize,
    /// The joint (1-based) whose own loop (its gains against its diagonal
    /// of M⁻¹) grows fastest there.
    pub joint: usize,
}

impl StabilityCheck {
    pub fn is_stable(&self) -> bool {
        self.radius <= STABLE_RADIUS
    }
}

/// One period of the loop linearised about the desired state, gravity's
/// and the velocity terms' gradients left out:
/// `ẍ = −M⁻¹(Kp e + (B + Kd) ė)`, i.e. `x' = A x` with
/// `A = [[0, I], [−M⁻¹Kp, −M⁻¹(B + Kd)]]`, integrated over `dt` in s steps
/// of `h = dt/s`: Euler `(I + hA)^s`; semi-implicit `S^s` with
/// `S = [[I + h²A₂₁, hI + h²A₂₂], [hA₂₁, I + hA₂₂]]`; RK4
/// `(I + hA + (hA)²/2 + (hA)³/6 + (hA)⁴/24)^s`. Its spectral radius (+∞
/// where M is not positive definite or the eigenvalues do not converge).
pub fn period_radius(
    m: &DMatrix<f64>,
    kp: &[f64],
    damping: &[f64],
    integrator: Integrator,
    substeps: u32,
    dt: f64,
) -> f64 {
    let n = m.nrows();
    let Some(inverse) = m.clone().cholesky().map(|c| c.inverse()) else {
        return f64::INFINITY;
    };
    let a21 = DMatrix::from_fn(n, n, |r, c| -inverse[(r, c)] * kp[c]);
    let a22 = DMatrix::from_fn(n, n, |r, c| -inverse[(r, c)] * damping[c]);
    let h = dt / f64::from(substeps.max(1));
    let identity = DMatrix::<f64>::identity(n, n);
    let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n)).copy_from(&identity);
    a.view_mut((n, 0), (n, n)).copy_from(&a21);
    a.view_mut((n, n), (n, n)).copy_from(&a22);
    let big = DMatrix::<f64>::identity(2 * n, 2 * n);
    let step = match integrator {
        Integrator::Euler => &big + &a * h,
        Integrator::SemiImplicit => {
            let mut s = DMatrix::<f64>::zeros(2 * n, 2 * n);
            s.view_mut((0, 0), (n, n)).copy_from(&(&identity + &a21 * (h * h)));
            s.view_mut((0, n), (n, n)).copy_from(&(&identity * h + &a22 * (h * h)));
            s.view_mut((n, 0), (n, n)).copy_from(&(&a21 * h));
            s.view_mut((n, n), (n, n)).copy_from(&(&identity + &a22 * h));
            s
        }
        Integrator::Rk4 => {
            let ha = &a * h;
            let ha2 = &ha * &ha;
            let ha3 = &ha2 * &ha;
            let ha4 = &ha3 * &ha;
            &big + &ha + ha2 / 2.0 + ha3 / 6.0 + ha4 / 24.0
        }
    };
    let mut period = big.clone();
    for _ in 0..substeps.max(1) {
        period = &period * &step;
    }
    if period.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    match Schur::try_new(period, f64::EPSILON, 10_000) {
        Some(schur) => schur.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max),
        None => f64::INFINITY,
    }
}

/// The gains and damping of a chain: Kp and B + Kd per joint.
fn loop_gains(chain: &Chain) -> (Vec<f64>, Vec<f64>) {
    let links = chain.links();
    (
        links.iter().map(|l| l.kp).collect(),
        links.iter().map(|l| l.friction + l.kd).collect(),
    )
}

/// The loop's largest spectral radius along the configurations, with the
/// chain's gains (its links' `kp`, `kd`) and friction. `None` for no
/// configurations.
pub fn stability_check<Q: AsRef<[f64]>>(
    chain: &Chain,
    integrator: Integrator,
    substeps: u32,
    dt: f64,
    configurations: impl IntoIterator<Item = Q>,
) -> Result<Option<StabilityCheck>, ChainError> {
    let (kp, damping) = loop_gains(chain);
    let mut check: Option<StabilityCheck> = None;
    for (at, q) in configurations.into_iter().enumerate() {
        let m = mass_matrix(chain, q.as_ref())?;
        let radius = period_radius(&m, &kp, &damping, integrator, substeps, dt);
        if check.as_ref().is_none_or(|c| radius.is_nan() || radius > c.radius) {
            // The joint: its own loop about its diagonal of M⁻¹.
            let inverse = m.clone().cholesky().map(|c| c.inverse());
            let joint = (0..chain.joints())
                .map(|j| {
                    let inertia = inverse.as_ref().map_or(f64::INFINITY, |i| 1.0 / i[(j, j)]);
                    let one = DMatrix::from_element(1, 1, inertia);
                    (
                        j,
                        period_radius(&one, &kp[j..=j], &damping[j..=j], integrator, substeps, dt),
                    )
                })
                .fold(
                    (0, f64::NEG_INFINITY),
                    |best, (j, r)| if r > best.1 { (j, r) } else { best },
                )
                .0;
            check = Some(StabilityCheck {
                radius,
                at,
                joint: joint + 1,
            });
        }
    }
    Ok(check)
}

/// The largest period `dt' ≤ dt` (to 3 significant digits) at which the
/// loop at configuration `q` is stable, or None if even dt/10⁶ is not.
pub fn stable_period(chain: &Chain, integrator: Integrator, substeps: u32, dt: f64, q: &[f64]) -> Option<f64> {
    let (kp, damping) = loop_gains(chain);
    let m = mass_matrix(chain, q).ok()?;
    let stable = |period: f64| period_radius(&m, &kp, &damping, integrator, substeps, period) <= STABLE_RADIUS;
    let (mut low, mut high) = (dt * 1e-6, dt);
    if !stable(low) {
        return None;
    }
    for _ in 0..60 {
        let mid = (low * high).sqrt();
        if stable(mid) {
            low = mid;
        } else {
            high = mid;
        }
    }
    Some(round_down(low, 3))
}

/// The largest factor c ≤ 1 (to 3 significant digits) by which joint
/// `joint`'s (1-based; 0 for every joint's) Kp and Kd can be scaled for the
/// loop at `q` to be stable, or None if no scale of those gains is.
pub fn stable_gain_scale(
    chain: &Chain,
    joint: usize,
    integrator: Integrator,
    substeps: u32,
    dt: f64,
    q: &[f64],
) -> Option<f64> {
    let m = mass_matrix(chain, q).ok()?;
    let (kp, damping) = loop_gains(chain);
    let stable = |c: f64| {
        let (mut kp, mut damping) = (kp.clone(), damping.clone());
        for (j, link) in chain.links().iter().enumerate() {
            if joint == 0 || j + 1 == joint {
                kp[j] = c * link.kp;
                damping[j] = link.friction + c * link.kd;
            }
        }
        period_radius(&m, &kp, &damping, integrator, substeps, dt) <= STABLE_RADIUS
    };
    let (mut low, mut high) = (1e-9, 1.0);
    if !stable(low) {
        return None;
    }
    for _ in 0..60 {
        let mid = 0.5 * (low + high);
        if stable(mid) {
            low = mid;
        } else {
            high = mid;
        }
    }
    Some(round_down(low, 3))
}

/// `x` rounded down to `digits` significant digits.
fn round_down(x: f64, digits: i32) -> f64 {
    if x <= 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(digits - 1 - x.log10().floor() as i32);
    (x * scale).floor() / scale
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

    /// One joint of inertia I under Euler: the period matrix
    /// `[[1, h], [−h kp/I, 1 − h (b + kd)/I]]` has the determinant
    /// `1 − h(b + kd)/I + h² kp/I`, the product of its eigenvalues; without
    /// damping it is `1 + h² kp/I` > 1 (Euler grows an undamped spring).
    #[test]
    fn the_period_radius_is_the_one_joint_loops_and_grows_without_damping() {
        let inertia = DMatrix::from_element(1, 1, 0.02);
        let (h, kp) = (1e-3, 400.0);
        let undamped = period_radius(&inertia, &[kp], &[0.0], Integrator::Euler, 1, h);
        assert!(
            (undamped - (1.0 + h * h * kp / 0.02).sqrt()).abs() < 1e-12,
            "{undamped}"
        );
        assert!(undamped > STABLE_RADIUS);
        // Damped well inside the step's range: stable.
        let damped = period_radius(&inertia, &[kp], &[4.0], Integrator::Euler, 1, h);
        assert!(damped < 1.0, "{damped}");
        // Damping beyond 2I/h makes Euler's eigenvalue 1 − h d/I < −1.
        let over = period_radius(&inertia, &[kp], &[2.0 * 0.02 / h * 1.05], Integrator::Euler, 1, h);
        assert!(over > STABLE_RADIUS, "{over}");
        // RK4 with substeps converges to the exact flow, whose radius is
        // exp(−ζ ω dt) < 1 for any damping.
        let exact = period_radius(&inertia, &[kp], &[0.5], Integrator::Rk4, 16, h);
        let omega2 = kp / 0.02;
        let decay = (-0.5 / 0.02 / 2.0 * h).exp();
        assert!((exact - decay).abs() < 1e-9, "{exact} vs {decay} (ω² = {omega2})");
    }

    #[test]
    fn an_unstable_loop_is_named_with_a_stable_period_and_gain() {
        let chain = Chain::new(&[
            Link::new(0.4, 0.0, 0.0, 0.0, 2.0)
                .with_friction(1.0)
                .with_gains(300.0, 10.0),
            Link::new(0.3, 0.0, 0.0, 0.0, 0.5)
                .with_friction(0.5)
                .with_gains(100.0, 6.0),
        ])
        .unwrap();
        let q = [[0.3, 0.8], [0.5, 1.2]];
        let check = stability_check(&chain, Integrator::Euler, 1, 0.01, q).unwrap().unwrap();
        assert!(!check.is_stable(), "{check:?}");
        assert_eq!(check.joint, 2, "the light distal joint's loop grows: {check:?}");
        let worst = q[check.at];
        let period = stable_period(&chain, Integrator::Euler, 1, 0.01, &worst).unwrap();
        assert!(period < 0.01);
        let at = stability_check(&chain, Integrator::Euler, 1, period, [worst])
            .unwrap()
            .unwrap();
        assert!(at.is_stable(), "{period} s: {at:?}");
        let scale = stable_gain_scale(&chain, 2, Integrator::Euler, 1, 0.01, &worst).unwrap();
        assert!(scale < 1.0);
        let mut softer = chain;
        let link = &mut softer.links_mut()[1];
        (link.kp, link.kd) = (scale * link.kp, scale * link.kd);
        let at = stability_check(&softer, Integrator::Euler, 1, 0.01, [worst])
            .unwrap()
            .unwrap();
        assert!(at.is_stable() || at.joint != 2, "scale {scale}: {at:?}");
        // RK4 with substeps steadies the same gains at the same period.
        let rk4 = stability_check(&chain, Integrator::Rk4, 4, 0.01, q).unwrap().unwrap();
        assert!(rk4.is_stable(), "{rk4:?}");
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
