//! Small statistics for the study: quartiles and the exact Wilcoxon
//! signed-rank test.

/// Quantile by linear interpolation between order statistics (type 7).
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = (n - 1) as f64 * p;
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// Two-sided p-value of the Wilcoxon signed-rank test of paired samples
/// `a`, `b` (differences a − b; zeros dropped, tied |d| get average ranks).
/// Exact by enumerating all 2ⁿ sign patterns for n ≤ 20, the normal
/// approximation beyond. None when no difference is non-zero.
pub fn wilcoxon_signed_rank(a: &[f64], b: &[f64]) -> Option<(f64, f64)> {
    let diffs: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).filter(|d| *d != 0.0).collect();
    let n = diffs.len();
    if n == 0 {
        return None;
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| diffs[i].abs().total_cmp(&diffs[j].abs()));
    let mut ranks = vec![0.0; n];
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && diffs[order[j + 1]].abs() == diffs[order[i]].abs() {
            j += 1;
        }
        let average = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = average;
        }
        i = j + 1;
    }
    let w_plus: f64 = (0..n).filter(|&k| diffs[k] > 0.0).map(|k| ranks[k]).sum();
    let centre = (n * (n + 1)) as f64 / 4.0;
    let observed = (w_plus - centre).abs();
    let p = if n <= 20 {
        let extreme = (0u32..1 << n)
            .filter(|mask| {
                let w: f64 = (0..n).filter(|k| mask & (1 << k) != 0).map(|k| ranks[k]).sum();
                (w - centre).abs() >= observed - 1e-9
            })
            .count();
        extreme as f64 / (1u64 << n) as f64
    } else {
        let sd = ((n * (n + 1) * (2 * n + 1)) as f64 / 24.0).sqrt();
        let z = observed / sd;
        // Two-sided normal tail by the complementary error function.
        erfc(z / std::f64::consts::SQRT_2)
    };
    Some((w_plus, p.min(1.0)))
}

/// erfc by Numerical Recipes' Chebyshev fit (relative error < 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(
            (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75)),
            (2.0, 3.0, 4.0)
        );
        assert_eq!(quantile(&[1.0, 2.0], 0.5), 1.5);
    }

    #[test]
    fn wilcoxon_matches_the_exact_tables() {
        // All five differences of one sign: W+ = 15, two-sided p = 2/32.
        let (w, p) = wilcoxon_signed_rank(&[2.0, 3.0, 4.0, 5.0, 6.0], &[1.0; 5]).unwrap();
        assert_eq!((w, p), (15.0, 0.0625));
        // Differences 1, -2, 3, -4, 5 (ranks 1..5): W+ = 9, centre 7.5;
        // |W+ - 7.5| >= 1.5 holds for 26 of the 32 sign patterns.
        let (w, p) = wilcoxon_signed_rank(&[1.0, -2.0, 3.0, -4.0, 5.0], &[0.0; 5]).unwrap();
        assert_eq!(w, 9.0);
        assert!((p - 26.0 / 32.0).abs() < 1e-12, "{p}");
        assert!(wilcoxon_signed_rank(&[1.0, 2.0], &[1.0, 2.0]).is_none());
    }

    #[test]
    fn the_normal_tail_is_right() {
        assert!((erfc(0.0) - 1.0).abs() < 1e-7);
        assert!((erfc(1.959964 / std::f64::consts::SQRT_2) - 0.05).abs() < 1e-6);
    }
}
