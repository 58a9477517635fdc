//! The AR(1) (Gauss–Markov) torque disturbance (docs/model.md §2) and the random
//! streams it is drawn from.
//!
//! The realisation of corner `r`, replicate `k` under run seed `seed` comes
//! from its own ChaCha8 stream: key = the 8 little-endian bytes of `seed`
//! followed by 24 zero bytes, stream (nonce) = `r·2³² + k`. Each step draws
//! the joint-1 then the joint-2 standard normal (`rand_distr::StandardNormal`).
//! Nothing else feeds the stream, so a realisation is the same whichever
//! worker computes it and in whatever order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The ChaCha8 stream of corner `corner`, replicate `replicate`.
pub fn stream(seed: u64, corner: u32, replicate: u32) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream((u64::from(corner) << 32) | u64::from(replicate));
    rng
}

/// Fills `out` with one AR(1) realisation per joint j:
/// `n_0 = στj z_0`, `n_k = φ n_{k−1} + στj √(1−φ²) z_k`, z standard normal,
/// i.e. `n_0 ~ N(0, στ²)` and innovations `a_k ~ N(0, στ²(1−φ²))`, so the
/// process is stationary with standard deviation στ and lag-1
/// autocorrelation φ.
pub fn fill_ar1(rng: &mut ChaCha8Rng, torque_sigma: [f64; 2], phi: f64, out: &mut [[f64; 2]]) {
    let innovation = (1.0 - phi * phi).sqrt();
    let mut previous = [0.0; 2];
    for (k, slot) in out.iter_mut().enumerate() {
        for j in 0..2 {
            let z: f64 = StandardNormal.sample(rng);
            previous[j] = if k == 0 {
                torque_sigma[j] * z
            } else {
                phi * previous[j] + torque_sigma[j] * innovation * z
            };
        }
        *slot = previous;
    }
}

/// The realisation of `(seed, corner, replicate)`, `steps` long.
pub fn realisation(
    seed: u64,
    corner: u32,
    replicate: u32,
    torque_sigma: [f64; 2],
    phi: f64,
    steps: usize,
) -> Vec<[f64; 2]> {
    let mut out = vec![[0.0; 2]; steps];
    fill_ar1(&mut stream(seed, corner, replicate), torque_sigma, phi, &mut out);
    out
}

/// Fills `out` (step-major: entry `k·n + j` is n_k of joint j) with one
/// AR(1) realisation per joint drawn from `rng`: each step draws joint 1's
/// standard normal, then joint 2's, … joint n's, and
/// `n_0 = σj z_0`, `n_k = φ n_{k−1} + σj √(1−φ²) z_k`. For n = 2 these are
/// the bits of [`disturbance::fill_ar1`].
pub fn fill_ar1_joints(rng: &mut rand_chacha::ChaCha8Rng, sigma: &[f64], phi: f64, out: &mut [f64]) {
    use rand_distr::{Distribution, StandardNormal};
    let n = sigma.len();
    let innovation = (1.0 - phi * phi).sqrt();
    for k in 0..out.len() / n {
        for j in 0..n {
            let z: f64 = StandardNormal.sample(rng);
            out[k * n + j] = if k == 0 {
                sigma[j] * z
            } else {
                phi * out[(k - 1) * n + j] + sigma[j] * innovation * z
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sample mean, standard deviation and lag-1 autocorrelation of joint j,
    /// pooled over many independent realisations.
    fn statistics(sigma: [f64; 2], phi: f64, j: usize) -> (f64, f64, f64, usize) {
        let (mut n, mut sum, mut sum_sq, mut lag) = (0usize, 0.0, 0.0, 0.0);
        for corner in 0..8 {
            for replicate in 0..25 {
                let x = realisation(42, corner, replicate, sigma, phi, 1000);
                for k in 0..x.len() {
                    n += 1;
                    sum += x[k][j];
                    sum_sq += x[k][j] * x[k][j];
                    if k > 0 {
                        lag += x[k][j] * x[k - 1][j];
                    }
                }
            }
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean * mean;
        let rho = (lag / (n - 200) as f64) / var;
        (mean, var.sqrt(), rho, n)
    }

    /// 200 realisations × 1000 steps. With φ = 0.8 the effective number of
    /// independent samples is n(1−φ)/(1+φ) ≈ 22 000, so the standard error
    /// of the mean is σ/√22 000 ≈ 0.0067σ; of the standard deviation about
    /// σ·√((1+φ²)/(2n(1−φ²))) ≈ 0.003σ; of ρ about √((1−φ²)/n) ≈ 0.0013.
    /// The bounds below are five standard errors.
    #[test]
    fn ar1_samples_have_zero_mean_sigma_spread_and_phi_correlation() {
        let sigma = [0.01, 0.03];
        let phi = 0.8;
        for j in 0..2 {
            let (mean, sd, rho, n) = statistics(sigma, phi, j);
            assert_eq!(n, 200_000);
            assert!(mean.abs() < 5.0 * 0.0067 * sigma[j], "joint {j}: mean {mean}");
            assert!((sd / sigma[j] - 1.0).abs() < 5.0 * 0.003, "joint {j}: sd {sd}");
            assert!((rho - phi).abs() < 5.0 * 0.0013, "joint {j}: rho {rho}");
        }
    }

    #[test]
    fn a_realisation_depends_only_on_seed_corner_and_replicate() {
        let sigma = [0.01, 0.01];
        let forward: Vec<_> = (0..8).map(|c| realisation(7, c, 0, sigma, 0.8, 500)).collect();
        let backward: Vec<_> = (0..8).rev().map(|c| realisation(7, c, 0, sigma, 0.8, 500)).collect();
        for c in 0..8 {
            assert_eq!(forward[c], backward[7 - c]);
        }
        assert_ne!(forward[0], forward[1]);
        assert_ne!(
            realisation(7, 0, 0, sigma, 0.8, 500),
            realisation(7, 0, 1, sigma, 0.8, 500)
        );
        assert_ne!(
            realisation(7, 0, 0, sigma, 0.8, 500),
            realisation(8, 0, 0, sigma, 0.8, 500)
        );
        // A shorter realisation is a prefix of a longer one.
        assert_eq!(
            realisation(7, 3, 0, sigma, 0.8, 100)[..],
            realisation(7, 3, 0, sigma, 0.8, 500)[..100]
        );
    }

    #[test]
    fn zero_sigma_gives_no_disturbance() {
        assert!(realisation(1, 0, 0, [0.0, 0.0], 0.8, 100)
            .iter()
            .all(|n| *n == [0.0, 0.0]));
    }
}
