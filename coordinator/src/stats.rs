//! Statistics for the study: the Wilcoxon signed-rank test (exact for up
//! to 20 pairs) and Holm's correction for a family of tests. Quantiles are the model's one
//! ([`robopt_worker::stats::quantile`]).

pub use robopt_worker::stats::quantile;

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
        libm::erfc(z / std::f64::consts::SQRT_2)
    };
    Some((w_plus, p.min(1.0)))
}

/// Holm's step-down adjustment of the p-values of a family of tests (Holm
/// 1979): sorted ascending, the i-th (from 0) of m becomes the largest of
/// min(1, (m − j) p_(j)) over j ≤ i; returned in the order given. A test
/// is rejected at level α when its adjusted p is ≤ α.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![0.0; m];
    let mut running = 0.0f64;
    for (i, &k) in order.iter().enumerate() {
        running = running.max(((m - i) as f64 * p[k]).min(1.0));
        adjusted[k] = running;
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_steps_down_and_keeps_the_order() {
        // By hand: sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 is 0.02,
        // 0.03, 0.06, 0.04, made non-decreasing: 0.02, 0.03, 0.06, 0.06.
        let adjusted = holm(&[0.01, 0.04, 0.03, 0.005]);
        for (a, e) in adjusted.iter().zip([0.03, 0.06, 0.06, 0.02]) {
            assert!((a - e).abs() < 1e-15, "{adjusted:?}");
        }
        // 2 × 0.8 is capped at 1, and the larger p cannot fall below it.
        assert_eq!(holm(&[0.9, 0.8]), vec![1.0, 1.0]);
        assert!(holm(&[]).is_empty());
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
    fn beyond_twenty_pairs_the_normal_approximation_agrees_with_scipy() {
        // 25 pairs, differences ±1 … ±25: W+ = 187 (W− = 138);
        // scipy.stats.wilcoxon(d, method="approx", correction=False) gives
        // statistic 138, p = 0.5097549306564958 (SciPy 1.x, measured).
        let signs = [
            1, -1, 1, 1, -1, 1, -1, 1, 1, -1, 1, 1, -1, 1, -1, 1, 1, -1, 1, -1, 1, 1, -1, 1, -1,
        ];
        let d: Vec<f64> = (1..=25).zip(signs).map(|(k, s)| f64::from(k * s)).collect();
        let (w, p) = wilcoxon_signed_rank(&d, &[0.0; 25]).unwrap();
        assert_eq!(w, 187.0);
        assert!((p - 0.5097549306564958).abs() < 1e-12, "{p}");
    }
}
