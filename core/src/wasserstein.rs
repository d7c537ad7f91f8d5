//! The Wasserstein penalty of appendix A.7: the parameters of `sprl-wasserstein`, the
//! metric on the context space, the target samples `c2 ~ mu` of the transport plan and the
//! distance estimate the automatic penalty weight divides by (docs/extensions.md).
//!
//! The metric is the Euclidean distance of contexts scaled by the context box,
//! `d(c1, c2) = || (c1 - c2) / (upper - lower) ||_2`: a metric (so the penalty is the
//! entropic approximation of the 1-Wasserstein distance `W_1`, whose pull on the context
//! distribution does not vanish as it nears the target, unlike the squared distance's
//! `W_2^2`), and unitless, so that every context dimension counts (the gate's position
//! spans 10, its width 0.4).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::alpha::AlphaSchedule;
use crate::gaussian::Gaussian;
use crate::seed::{Stream, stream};

/// `update.wasserstein`: the parameters of the algorithm `sprl-wasserstein`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WassersteinParams {
    /// The schedule of the penalty weight `alpha` of the transport cost (reward per unit of
    /// box-scaled distance). `steps`: a table; `auto`: `share |mean reward| / W^` with
    /// `W^` = [`gaussian_w2`] of `mu~_i` and `mu`, capped.
    pub alpha: AlphaSchedule,
    /// `epsilon_gamma`, the KL bound of the transport plan to `mu~_i x mu`; at least
    /// `update.epsilon`, so that `alpha = 0` is SPRL's `alpha = 0` (docs/extensions.md).
    pub epsilon_gamma: f64,
    /// Number of target samples `c2_j ~ mu` per update (stream `TargetPairs`, per
    /// iteration); the plan has (buffer size) x this many pairs. Typical: 100.
    pub target_samples: usize,
}

impl WassersteinParams {
    /// Checks the parameters against the KL bound `epsilon`, returning the offending field
    /// (below `wasserstein.`) and a reason.
    pub fn validate(&self, epsilon: f64) -> Result<(), (String, String)> {
        if !(self.epsilon_gamma >= epsilon && self.epsilon_gamma.is_finite()) {
            return Err((
                "epsilon_gamma".into(),
                format!(
                    "{} must be finite and at least update.epsilon = {epsilon}",
                    self.epsilon_gamma
                ),
            ));
        }
        if self.target_samples == 0 {
            return Err(("target_samples".into(), "0 must be at least 1".into()));
        }
        self.alpha.validate()
    }
}

/// `d(c1, c2)` of the module docs for every pair: `d[(i, j)] = d(c1[i], c2[j])`.
pub fn distances(c1: &[&[f64]], c2: &[Vec<f64>], lower: &[f64], upper: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(c1.len(), c2.len(), |i, j| {
        c1[i]
            .iter()
            .zip(&c2[j])
            .zip(lower.iter().zip(upper))
            .map(|((a, b), (lo, hi))| ((a - b) / (hi - lo)).powi(2))
            .sum::<f64>()
            .sqrt()
    })
}

/// The target samples `c2_j ~ mu` of update `iteration`, within the context box, from the
/// stream `(seed, TargetPairs, iteration)`.
pub fn target_samples(
    target: &Gaussian,
    n: usize,
    bounds: (&[f64], &[f64]),
    retries: usize,
    seed: u64,
    iteration: i64,
) -> Vec<Vec<f64>> {
    let mut rng = stream(seed, Stream::TargetPairs, iteration, 0);
    (0..n)
        .map(|_| {
            target
                .sample_within(&mut rng, bounds.0, bounds.1, retries)
                .iter()
                .copied()
                .collect()
        })
        .collect()
}

/// The 2-Wasserstein distance of two Gaussians in box-scaled coordinates, in closed form:
/// `W_2^2 = |m1 - m2|^2 + tr(S1 + S2 - 2 (S2^1/2 S1 S2^1/2)^1/2)`. An upper bound on `W_1`,
/// the distance the penalty approximates; the automatic penalty weight divides by it.
pub fn gaussian_w2(a: &Gaussian, b: &Gaussian, lower: &[f64], upper: &[f64]) -> f64 {
    let scale = DVector::from_iterator(lower.len(), lower.iter().zip(upper).map(|(l, u)| u - l));
    let scaled = |g: &Gaussian| {
        let m = g.mean().component_div(&scale);
        let s = DMatrix::from_fn(g.dim(), g.dim(), |i, j| {
            g.covariance()[(i, j)] / (scale[i] * scale[j])
        });
        (m, s)
    };
    let (m1, s1) = scaled(a);
    let (m2, s2) = scaled(b);
    let r2 = sqrt_psd(&s2);
    let cross = sqrt_psd(&(&r2 * &s1 * &r2));
    let w2 = (m1 - m2).norm_squared() + (s1 + s2 - cross * 2.0).trace();
    w2.max(0.0).sqrt()
}

/// The square root of a symmetric positive semi-definite matrix (eigenvalues clipped at 0).
fn sqrt_psd(m: &DMatrix<f64>) -> DMatrix<f64> {
    let e = ((m + m.transpose()) * 0.5).symmetric_eigen();
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()));
    &e.eigenvectors * d * e.eigenvectors.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn gaussian(m: [f64; 2], v: [f64; 2]) -> Gaussian {
        Gaussian::new(
            DVector::from_column_slice(&m),
            DMatrix::from_diagonal(&DVector::from_column_slice(&v)),
        )
        .expect("gaussian")
    }

    #[test]
    fn distances_are_euclidean_in_box_units() {
        let c1: [&[f64]; 1] = [&[0.0, 0.1]];
        let c2 = vec![vec![3.0, 0.5], vec![0.0, 0.1]];
        let d = distances(&c1, &c2, &[-5.0, 0.1], &[5.0, 0.5]);
        assert_relative_eq!(d[(0, 0)], (0.3f64.powi(2) + 1.0).sqrt(), epsilon = 1e-15);
        assert_eq!(d[(0, 1)], 0.0);
    }

    #[test]
    fn the_gaussian_w2_of_diagonal_gaussians_is_means_and_standard_deviations() {
        // diagonal: W2^2 = |dm|^2 + sum (s1 - s2)^2 in box units
        let (lo, hi) = ([-5.0, 0.0], [5.0, 1.0]);
        let a = gaussian([0.0, 0.5], [4.0, 0.01]);
        let b = gaussian([-4.0, 0.2], [1.0, 0.04]);
        let expect = (0.4f64.powi(2) + 0.3f64.powi(2) + 0.1f64.powi(2) + 0.1f64.powi(2)).sqrt();
        assert_relative_eq!(gaussian_w2(&a, &b, &lo, &hi), expect, epsilon = 1e-12);
        assert!(gaussian_w2(&a, &a, &lo, &hi) < 1e-7);
    }

    #[test]
    fn epsilon_gamma_below_epsilon_is_refused() {
        let p = WassersteinParams {
            alpha: AlphaSchedule::Steps {
                iterations: vec![0],
                values: vec![1.0],
            },
            epsilon_gamma: 0.3,
            target_samples: 10,
        };
        assert_eq!(p.validate(0.4).unwrap_err().0, "epsilon_gamma");
        assert!(p.validate(0.3).is_ok());
    }
}
