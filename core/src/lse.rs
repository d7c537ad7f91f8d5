//! Numerically stable log-sum-exp and exponential weights (thesis 4.4).

/// `log( (1/N) sum_i exp(x_i) )`, computed as `log(sum exp(x_i - x_max)) + x_max - log N`
/// (thesis 4.4). Returns `-inf` for an empty slice.
pub fn log_mean_exp(x: &[f64]) -> f64 {
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    let sum: f64 = x.iter().map(|&v| (v - max).exp()).sum();
    sum.ln() + max - (x.len() as f64).ln()
}

/// Normalised exponential weights `w_i = exp(x_i - x_max) / sum_j exp(x_j - x_max)`
/// (thesis 4.4: the shift by the maximum leaves the normalised weights unchanged and keeps
/// every exponent at most 0). The result sums to one.
pub fn softmax(x: &[f64]) -> Vec<f64> {
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut w: Vec<f64> = x.iter().map(|&v| (v - max).exp()).collect();
    let sum: f64 = w.iter().sum();
    for v in &mut w {
        *v /= sum;
    }
    w
}

/// Kullback-Leibler divergence of normalised sample weights `w` from the uniform weights
/// `1/N` of the sampling distribution: `sum_i w_i log(N w_i)`. This is the sample estimate of
/// `D_KL(p || q)` of constraint (4.3) / (4.8) for a reweighting `p_i ∝ q_i w_i`.
pub fn weights_kl(w: &[f64]) -> f64 {
    let n = w.len() as f64;
    w.iter()
        .filter(|&&v| v > 0.0)
        .map(|&v| v * (n * v).ln())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn log_mean_exp_matches_naive_and_survives_overflow() {
        let x = [0.1, -2.0, 3.5];
        let naive = (x.iter().map(|v: &f64| v.exp()).sum::<f64>() / 3.0).ln();
        assert_relative_eq!(log_mean_exp(&x), naive, epsilon = 1e-14);
        // exp(1000) overflows; the shifted form does not.
        let big = [1000.0, 1000.0];
        assert_relative_eq!(log_mean_exp(&big), 1000.0, epsilon = 1e-12);
        assert_eq!(log_mean_exp(&[]), f64::NEG_INFINITY);
    }

    #[test]
    fn softmax_normalises_and_is_shift_invariant() {
        let w = softmax(&[1.0, 2.0, 3.0]);
        assert_relative_eq!(w.iter().sum::<f64>(), 1.0, epsilon = 1e-15);
        let e = [1f64.exp(), 2f64.exp(), 3f64.exp()];
        let s: f64 = e.iter().sum();
        for (a, b) in w.iter().zip(e) {
            assert_relative_eq!(*a, b / s, epsilon = 1e-15);
        }
        let shifted = softmax(&[801.0, 802.0, 803.0]);
        for (a, b) in w.iter().zip(shifted) {
            assert_relative_eq!(*a, b, epsilon = 1e-12);
        }
    }

    #[test]
    fn weights_kl_is_zero_for_uniform_and_log_n_for_a_point_mass() {
        assert_relative_eq!(weights_kl(&[0.25; 4]), 0.0, epsilon = 1e-15);
        assert_relative_eq!(
            weights_kl(&[1.0, 0.0, 0.0, 0.0]),
            4f64.ln(),
            epsilon = 1e-15
        );
    }
}
