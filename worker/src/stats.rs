//! The one sample quantile every statistic in robopt uses: Monte Carlo
//! percentiles, medians and quartiles over seeds, benchmark medians.

/// The p-quantile of `values` by linear interpolation between order
/// statistics (Hyndman & Fan type 7, R's and NumPy's default):
/// `h = (n − 1) p`, `x[⌊h⌋] + (h − ⌊h⌋)(x[⌈h⌉] − x[⌊h⌋])` on the sorted
/// values. NaN for no values.
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    quantile_of_sorted(&sorted, p)
}

/// [`quantile`] of values already sorted ascending.
pub fn quantile_of_sorted(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_interpolate_between_order_statistics() {
        let v = [5.0, 1.0, 4.0, 2.0, 3.0];
        assert_eq!(
            (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75)),
            (2.0, 3.0, 4.0)
        );
        assert_eq!(quantile(&[1.0, 2.0], 0.5), 1.5);
        // NumPy: np.percentile(np.arange(1, 101), [95, 99]) = [95.05, 99.01].
        let hundred: Vec<f64> = (1..=100).map(f64::from).collect();
        assert!((quantile(&hundred, 0.95) - 95.05).abs() < 1e-12);
        assert!((quantile(&hundred, 0.99) - 99.01).abs() < 1e-12);
        assert_eq!((quantile(&hundred, 0.0), quantile(&hundred, 1.0)), (1.0, 100.0));
        assert!(quantile(&[], 0.5).is_nan());
    }
}
