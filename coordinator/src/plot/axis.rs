//! Axis ticks: nice values (1, 2, 5 × 10^k) inside the data, written
//! exactly. A cost axis turns logarithmic only when the costs span more
//! than a factor of 10; it is drawn in log10 space on a linear coordinate,
//! so its ticks are ours and not plotters' (which labels powers of ten
//! only, and so nothing on a run that stays within one decade).

use std::ops::Range;

/// A tick value written exactly as `digits × 10^exponent`, so that its
/// label is exact and parses back to the value drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    pub digits: i64,
    pub exponent: i32,
}

impl Tick {
    /// The nearest f64 to `digits × 10^exponent`.
    pub fn value(self) -> f64 {
        format!("{}e{}", self.digits, self.exponent).parse().unwrap_or(f64::NAN)
    }

    /// Shortest scientific form: `2e-4`, `2.5e-4`, `1e-3`, `0`. The style
    /// of every cost label.
    pub fn scientific(self) -> String {
        if self.digits == 0 {
            return "0".into();
        }
        let sign = if self.digits < 0 { "-" } else { "" };
        let digits = self.digits.unsigned_abs().to_string();
        let exponent = self.exponent + digits.len() as i32 - 1;
        let (lead, rest) = digits.split_at(1);
        let rest = rest.trim_end_matches('0');
        if rest.is_empty() {
            format!("{sign}{lead}e{exponent}")
        } else {
            format!("{sign}{lead}.{rest}e{exponent}")
        }
    }

    /// Plain decimal form: `0.25`, `-1.5`, `20`. The style of positions.
    pub fn decimal(self) -> String {
        let sign = if self.digits < 0 { "-" } else { "" };
        let digits = self.digits.unsigned_abs().to_string();
        if self.digits == 0 {
            return "0".into();
        }
        if self.exponent >= 0 {
            return format!("{sign}{digits}{}", "0".repeat(self.exponent as usize));
        }
        let point = digits.len() as i64 + i64::from(self.exponent);
        let (whole, fraction) = if point > 0 {
            let (w, f) = digits.split_at(point as usize);
            (w.to_string(), f.to_string())
        } else {
            ("0".to_string(), format!("{}{digits}", "0".repeat((-point) as usize)))
        };
        let fraction = fraction.trim_end_matches('0');
        if fraction.is_empty() {
            format!("{sign}{whole}")
        } else {
            format!("{sign}{whole}.{fraction}")
        }
    }
}

/// Most ticks an axis carries.
pub const MAX_TICKS: usize = 8;

/// Ticks at multiples of the largest step `m × 10^k` (m ∈ {5, 2, 1}) that
/// puts at least four of them inside `[lo, hi]`, or three when four would
/// take more than [`MAX_TICKS`]. Empty unless `lo < hi` are finite and
/// differ by more than 1e-9 relative.
pub fn linear_ticks(lo: f64, hi: f64) -> Vec<Tick> {
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    if !(lo.is_finite() && hi.is_finite() && span > 1e-9 * scale && span > 0.0) {
        return Vec::new();
    }
    let top = span.log10().floor() as i32 + 1;
    let mut three = None;
    for exponent in (top - 4..=top).rev() {
        for mantissa in [5i64, 2, 1] {
            let step = mantissa as f64 * 10f64.powi(exponent);
            let (first, last) = ((lo / step).ceil() as i64 - 1, (hi / step).floor() as i64 + 1);
            let ticks: Vec<Tick> = (first..=last)
                .map(|i| Tick {
                    digits: i * mantissa,
                    exponent,
                })
                .filter(|t| (lo..=hi).contains(&t.value()))
                .collect();
            match ticks.len() {
                0..=2 => {}
                3 => three = three.or(Some(ticks)),
                n if n <= MAX_TICKS => return ticks,
                _ => return three.unwrap_or(ticks),
            }
        }
    }
    three.unwrap_or_default()
}

/// Ticks of a logarithmic axis inside `[lo, hi]` (0 < lo < hi): powers of
/// ten (every n-th decade when there are many), else 1-2-5 per decade,
/// else every digit; at least three whenever hi/lo > 10. Also returns the
/// minor ticks (the other digits of each decade) for light grid lines.
pub fn log_ticks(lo: f64, hi: f64) -> (Vec<Tick>, Vec<Tick>) {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return (Vec::new(), Vec::new());
    }
    let (k0, k1) = (lo.log10().floor() as i32 - 1, hi.log10().ceil() as i32 + 1);
    let inside = |mantissas: &[i64]| -> Vec<Tick> {
        (k0..=k1)
            .flat_map(|exponent| mantissas.iter().map(move |&digits| Tick { digits, exponent }))
            .filter(|t| (lo..=hi).contains(&t.value()))
            .collect()
    };
    let digits: Vec<i64> = (1..=9).collect();
    let every_digit = inside(&digits);
    let powers = inside(&[1]);
    if powers.len() >= 3 {
        let stride = powers.len().div_ceil(MAX_TICKS - 2) as i32;
        if stride > 1 {
            let major: Vec<Tick> = powers
                .iter()
                .copied()
                .filter(|t| t.exponent.rem_euclid(stride) == 0)
                .collect();
            let minor = powers.into_iter().filter(|t| !major.contains(t)).collect();
            return (major, minor);
        }
        let minor = every_digit.into_iter().filter(|t| t.digits != 1).collect();
        return (powers, minor);
    }
    for mantissas in [&[1i64, 2, 5][..], &digits] {
        let major = inside(mantissas);
        if major.len() >= 3 {
            let minor = every_digit.iter().copied().filter(|t| !major.contains(t)).collect();
            return (major, minor);
        }
    }
    (every_digit, Vec::new())
}

/// Integer ticks in `[lo, hi]` at multiples of the smallest step
/// (1, 2, 5 × 10^k, at least 1) that keeps them at most [`MAX_TICKS`]:
/// generations 0…50 get 0, 10, …, 50, never one line per generation.
pub fn count_ticks(lo: f64, hi: f64) -> Vec<Tick> {
    if !(lo.is_finite() && hi.is_finite() && hi >= lo) {
        return Vec::new();
    }
    for exponent in 0..19 {
        for mantissa in [1i64, 2, 5] {
            let step = mantissa * 10i64.pow(exponent as u32);
            let first = (lo / step as f64).ceil() as i64;
            let last = (hi / step as f64).floor() as i64;
            if last - first < MAX_TICKS as i64 {
                return (first..=last)
                    .map(|i| Tick {
                        digits: i * step,
                        exponent: 0,
                    })
                    .collect();
            }
        }
    }
    Vec::new()
}

/// Whether a cost axis is drawn in m or in log10 m.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    Log,
}

/// Costs above this ratio of largest to smallest get a logarithmic axis.
pub const LOG_ABOVE_RATIO: f64 = 10.0;

/// Costs agreeing to this relative width (a constant series, one point)
/// are shown on their middle ± [`FLAT_HALF_WIDTH`].
pub const FLAT_BELOW: f64 = 1e-3;
/// Relative half-width of the axis of a flat series.
pub const FLAT_HALF_WIDTH: f64 = 0.01;

/// The cost axis of a figure, fitted to the costs it shows.
#[derive(Debug, Clone, PartialEq)]
pub struct CostAxis {
    pub scale: Scale,
    /// The axis in drawing coordinates (log10 m when logarithmic), padded.
    pub range: Range<f64>,
    /// The costs (m) the ticks cover: the data's, or the widened range of
    /// a flat series.
    pub covered: Range<f64>,
    /// Labelled ticks, m.
    pub ticks: Vec<Tick>,
    /// Unlabelled ticks (light grid lines), m.
    pub minor: Vec<Tick>,
}

impl CostAxis {
    /// Fits the axis to the finite costs among `costs_m` (non-positive
    /// ones rule out a log axis; none at all give 0 … 1 mm).
    pub fn fit(costs_m: impl IntoIterator<Item = f64>) -> CostAxis {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for c in costs_m.into_iter().filter(|c| c.is_finite()) {
            lo = lo.min(c);
            hi = hi.max(c);
        }
        if lo > hi {
            (lo, hi) = (0.0, 1e-3);
        }
        if lo > 0.0 && hi > LOG_ABOVE_RATIO * lo {
            let (ticks, minor) = log_ticks(lo, hi);
            let (a, b) = (lo.log10(), hi.log10());
            let pad = 0.04 * (b - a);
            return CostAxis {
                scale: Scale::Log,
                range: a - pad..b + pad,
                covered: lo..hi,
                ticks,
                minor,
            };
        }
        let middle = 0.5 * (lo + hi);
        if hi - lo <= FLAT_BELOW * middle.abs() || hi == lo {
            let half = if middle == 0.0 {
                1e-4
            } else {
                FLAT_HALF_WIDTH * middle.abs()
            };
            (lo, hi) = (middle - half, middle + half);
        }
        let pad = 0.05 * (hi - lo);
        CostAxis {
            scale: Scale::Linear,
            range: lo - pad..hi + pad,
            covered: lo..hi,
            ticks: linear_ticks(lo, hi),
            minor: Vec::new(),
        }
    }

    /// Where `cost_m` is drawn; None if it cannot be (not finite, or not
    /// positive on a log axis).
    pub fn coord(&self, cost_m: f64) -> Option<f64> {
        match self.scale {
            _ if !cost_m.is_finite() => None,
            Scale::Linear => Some(cost_m),
            Scale::Log if cost_m > 0.0 => Some(cost_m.log10()),
            Scale::Log => None,
        }
    }

    /// The axis title: `quantity (m)` or `quantity (m, log scale)`.
    pub fn title(&self, quantity: &str) -> String {
        match self.scale {
            Scale::Linear => format!("{quantity} (m)"),
            Scale::Log => format!("{quantity} (m, log scale)"),
        }
    }

    /// Drawing coordinates of the labelled and the minor ticks.
    pub fn tick_coords(&self) -> (Vec<f64>, Vec<f64>) {
        let at = |ticks: &[Tick]| ticks.iter().filter_map(|t| self.coord(t.value())).collect();
        (at(&self.ticks), at(&self.minor))
    }

    /// The label of the labelled tick drawn at `coord`.
    pub fn label_at(&self, coord: f64) -> String {
        self.ticks
            .iter()
            .filter_map(|t| Some(((self.coord(t.value())? - coord).abs(), t)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or_else(String::new, |(_, t)| t.scientific())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(ticks: &[Tick]) -> Vec<f64> {
        ticks.iter().map(|t| t.value()).collect()
    }

    #[track_caller]
    fn assert_ticks_inside(ticks: &[Tick], lo: f64, hi: f64) {
        let v = values(ticks);
        assert!(v.len() >= 3, "[{lo:e}, {hi:e}]: only {v:?}");
        assert!(v.len() <= MAX_TICKS, "[{lo:e}, {hi:e}]: too many {v:?}");
        assert!(v.iter().all(|x| (lo..=hi).contains(x)), "[{lo:e}, {hi:e}]: {v:?}");
        assert!(v.windows(2).all(|w| w[0] < w[1]), "ascending: {v:?}");
        for t in ticks {
            let label = t.scientific();
            assert_eq!(label.parse::<f64>().unwrap(), t.value(), "{label} reads back");
        }
    }

    /// Equal steps of 1, 2 or 5 × 10^k.
    #[track_caller]
    fn assert_nice_steps(ticks: &[Tick]) {
        let exponent = ticks.iter().map(|t| t.exponent).min().unwrap();
        let digits: Vec<i64> = ticks
            .iter()
            .map(|t| t.digits * 10i64.pow((t.exponent - exponent) as u32))
            .collect();
        let step = digits[1] - digits[0];
        assert!(digits.windows(2).all(|w| w[1] - w[0] == step), "{digits:?}");
        let lead = step.to_string();
        assert!(["1", "2", "5"].contains(&lead.trim_end_matches('0')), "step {step}");
    }

    /// 1…9 × 10^k.
    #[track_caller]
    fn assert_one_digit(ticks: &[Tick]) {
        for t in ticks {
            assert_eq!(t.scientific().split('e').next().unwrap().len(), 1, "{}", t.scientific());
        }
    }

    #[test]
    fn labels_are_short_exact_and_read_back() {
        let t = |digits, exponent| Tick { digits, exponent };
        assert_eq!(t(2, -4).scientific(), "2e-4");
        assert_eq!(t(25, -5).scientific(), "2.5e-4");
        assert_eq!(t(10, -4).scientific(), "1e-3");
        assert_eq!(t(-150, -6).scientific(), "-1.5e-4");
        assert_eq!(t(0, -4).scientific(), "0");
        assert_eq!(t(25, -2).decimal(), "0.25");
        assert_eq!(t(-15, -1).decimal(), "-1.5");
        assert_eq!(t(2, 1).decimal(), "20");
        assert_eq!(t(5, -3).decimal(), "0.005");
        assert_eq!(t(40, -2).decimal(), "0.4");
        assert_eq!(t(0, -2).decimal(), "0");
    }

    #[test]
    fn linear_ticks_put_three_to_eight_nice_values_inside_any_range() {
        let ranges = [
            (1.0e-4, 1.5e-4),
            (2.31e-4, 2.37e-4),
            (1.0e-4, 9.9e-4),
            (3.3e-4, 3.31e-4),
            (0.9, 1.1),
            (-1.0, 1.0),
            (-0.37, -0.36),
            (0.0, 1e-3),
            (1e-3, 1.0001e-3),
            (123.0, 124.0),
            (5e-4, 5.0001e-4),
            (0.1, 0.7),
            (-0.123, 0.456),
        ];
        for (lo, hi) in ranges {
            assert_ticks_inside(&linear_ticks(lo, hi), lo, hi);
            assert_nice_steps(&linear_ticks(lo, hi));
        }
        for k in 0..2000 {
            let lo = 1e-5 * (1.0 + k as f64 * 0.37);
            let hi = lo * (1.0 + 0.002 * (1 + k % 997) as f64);
            assert_ticks_inside(&linear_ticks(lo, hi), lo, hi);
            assert_nice_steps(&linear_ticks(lo, hi));
        }
        let four = linear_ticks(9.27e-4, 2.1e-3);
        assert_eq!(
            four.iter().map(|t| t.scientific()).collect::<Vec<_>>(),
            ["1e-3", "1.2e-3", "1.4e-3", "1.6e-3", "1.8e-3", "2e-3"]
        );
        assert!(linear_ticks(1.0, 1.0).is_empty());
        assert!(linear_ticks(2.0, 1.0).is_empty());
        assert!(linear_ticks(f64::NAN, 1.0).is_empty());
    }

    #[test]
    fn log_ticks_cover_several_decades_with_at_least_three() {
        for (lo, hi) in [
            (1e-4, 1e-3),
            (1.1e-4, 1.2e-3),
            (3e-5, 2e-3),
            (1e-6, 1e-2),
            (2e-9, 3e0),
            (1e-30, 1e10),
            (4.9e-4, 5.1e-3),
        ] {
            let (major, minor) = log_ticks(lo, hi);
            assert_ticks_inside(&major, lo, hi);
            assert_one_digit(&major);
            assert!(minor.iter().all(|t| !major.contains(t)));
        }
        let powers = values(&log_ticks(1e-6, 1e-2).0);
        assert_eq!(powers, vec![1e-6, 1e-5, 1e-4, 1e-3, 1e-2]);
        let one_decade = values(&log_ticks(1.1e-4, 1.2e-3).0);
        assert_eq!(one_decade, vec![2e-4, 5e-4, 1e-3]);
    }

    #[test]
    fn count_ticks_are_integers_and_few() {
        let as_text = |lo, hi| {
            count_ticks(lo, hi)
                .iter()
                .map(|t| t.decimal())
                .collect::<Vec<_>>()
                .join(" ")
        };
        assert_eq!(as_text(0.0, 50.0), "0 10 20 30 40 50");
        assert_eq!(as_text(0.0, 5.0), "0 1 2 3 4 5");
        assert_eq!(as_text(0.0, 1.0), "0 1");
        assert_eq!(as_text(0.0, 0.0), "0");
        assert_eq!(as_text(0.0, 2040.0), "0 500 1000 1500 2000");
        assert_eq!(as_text(40.0, 3030.0), "500 1000 1500 2000 2500 3000");
        for hi in 1..500 {
            let ticks = count_ticks(0.0, hi as f64);
            assert!(ticks.len() <= MAX_TICKS && ticks.len() >= 2, "0..{hi}");
        }
    }

    #[test]
    fn a_cost_axis_is_logarithmic_only_past_a_factor_of_ten() {
        let linear = CostAxis::fit([2.0e-4, 2.5e-4, 9.0e-4]);
        assert_eq!(linear.scale, Scale::Linear);
        assert_eq!(linear.title("error"), "error (m)");
        assert_ticks_inside(&linear.ticks, 2.0e-4, 9.0e-4);
        let log = CostAxis::fit([1.5e-4, 3e-3, f64::NAN, f64::INFINITY]);
        assert_eq!(log.scale, Scale::Log);
        assert_eq!(log.title("error"), "error (m, log scale)");
        assert_ticks_inside(&log.ticks, 1.5e-4, 3e-3);
        assert_eq!(log.coord(1e-3), Some(-3.0));
        assert_eq!(log.coord(0.0), None);
        assert_eq!(log.label_at(-3.0), "1e-3");
        let with_zero = CostAxis::fit([0.0, 1e-3]);
        assert_eq!(with_zero.scale, Scale::Linear);
        assert_ticks_inside(&with_zero.ticks, 0.0, 1e-3);
    }

    #[test]
    fn a_flat_series_or_one_point_still_gets_three_ticks_around_it() {
        for costs in [vec![2.3456e-4; 51], vec![7.7e-4], vec![1e-3, 1e-3 * (1.0 + 1e-7)]] {
            let axis = CostAxis::fit(costs.iter().copied());
            let c = costs[0];
            assert_eq!(axis.scale, Scale::Linear);
            assert!(axis.covered.start < c && c < axis.covered.end);
            assert_ticks_inside(&axis.ticks, c * (1.0 - FLAT_HALF_WIDTH), c * (1.0 + FLAT_HALF_WIDTH));
            assert!(axis.range.start < axis.covered.start && axis.covered.end < axis.range.end);
        }
        let zero = CostAxis::fit([0.0, 0.0]);
        assert_ticks_inside(&zero.ticks, -1e-4, 1e-4);
        let nothing = CostAxis::fit(std::iter::empty());
        assert_ticks_inside(&nothing.ticks, 0.0, 1e-3);
        let no_finite = CostAxis::fit([f64::NAN, f64::INFINITY]);
        assert_eq!(no_finite, nothing);
    }
}
