//! Empirical quantiles across seeds.
//!
//! The definition is the linear interpolation between order statistics (Hyndman and Fan's
//! type 7, the default of numpy and R, which the authors' plots use): for sorted values
//! `x_0 <= ... <= x_{n-1}` and a probability `p` in `[0, 1]`, let `h = (n - 1) p`; then
//!
//! `Q(p) = x_{floor(h)} + (h - floor(h)) (x_{floor(h) + 1} - x_{floor(h)})`,
//!
//! so `Q(0)` is the minimum, `Q(1)` the maximum and `Q(0.5)` the usual median.

/// The three quantiles every table and band of the experiments shows (thesis ch. 5).
pub const BAND: [f64; 3] = [0.1, 0.5, 0.9];

/// The `p`-quantile of `values` (any order) by linear interpolation (type 7).
///
/// Returns `None` for an empty slice, a `p` outside `[0, 1]` or any non-finite value:
/// a NaN among the seeds is a bug upstream, not something to average over.
///
/// ```
/// use sprl_experiments::quantile::quantile;
/// assert_eq!(quantile(&[4.0, 1.0, 3.0, 2.0], 0.5), Some(2.5));
/// ```
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=1.0).contains(&p) || values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    Some(sorted_quantile(&sorted, p))
}

/// The 10 %, 50 % and 90 % quantiles of `values` (see [`quantile`]).
pub fn band(values: &[f64]) -> Option<[f64; 3]> {
    if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    Some(BAND.map(|p| sorted_quantile(&sorted, p)))
}

fn sorted_quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    let frac = h - lo as f64;
    sorted[lo] + frac * (sorted[hi] - sorted[lo])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-12)
    }

    #[test]
    fn four_values_by_hand() {
        // h = 3 p: p = 0.1 -> h = 0.3 -> 1 + 0.3 * (2 - 1) = 1.3;
        // p = 0.9 -> h = 2.7 -> 3 + 0.7 * (4 - 3) = 3.7.
        let v = [3.0, 1.0, 4.0, 2.0];
        assert!(close(quantile(&v, 0.1), 1.3));
        assert!(close(quantile(&v, 0.5), 2.5));
        assert!(close(quantile(&v, 0.9), 3.7));
        assert!(close(quantile(&v, 0.0), 1.0));
        assert!(close(quantile(&v, 1.0), 4.0));
    }

    #[test]
    fn twenty_seeds_of_success_rates_by_hand() {
        // 20 values 0.00, 0.05, ..., 0.95 shuffled; h = 19 p.
        // p = 0.1: h = 1.9 -> 0.05 + 0.9 * 0.05 = 0.095; p = 0.5: h = 9.5 -> 0.475;
        // p = 0.9: h = 17.1 -> 0.85 + 0.1 * 0.05 = 0.855.
        let mut v: Vec<f64> = (0..20).map(|i| ((i * 7) % 20) as f64 * 0.05).collect();
        v.reverse();
        let [q10, q50, q90] = band(&v).expect("finite values");
        assert!((q10 - 0.095).abs() < 1e-12, "{q10}");
        assert!((q50 - 0.475).abs() < 1e-12, "{q50}");
        assert!((q90 - 0.855).abs() < 1e-12, "{q90}");
    }

    #[test]
    fn skewed_values_by_hand() {
        // Sorted [0, 0, 0, 1, 10]; h = 4 p: p = 0.1 -> 0; p = 0.5 -> x_2 = 0;
        // p = 0.9 -> h = 3.6 -> 1 + 0.6 * 9 = 6.4.
        let v = [10.0, 0.0, 1.0, 0.0, 0.0];
        let [q10, q50, q90] = band(&v).expect("finite values");
        assert_eq!((q10, q50), (0.0, 0.0));
        assert!((q90 - 6.4).abs() < 1e-12, "{q90}");
    }

    #[test]
    fn one_value_is_every_quantile() {
        assert_eq!(band(&[0.7]), Some([0.7, 0.7, 0.7]));
    }

    #[test]
    fn empty_nan_and_bad_probability_give_none() {
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(band(&[]), None);
        assert_eq!(quantile(&[1.0, f64::NAN], 0.5), None);
        assert_eq!(band(&[1.0, f64::INFINITY]), None);
        assert_eq!(quantile(&[1.0], 1.5), None);
        assert_eq!(quantile(&[1.0], -0.1), None);
    }
}
