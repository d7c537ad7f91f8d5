//! The linear-Gaussian policy `pi(theta | c) = N(theta | A phi_pi(c), Sigma)` (thesis ch. 5).

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::MathError;
use crate::features::{FeatureConfig, Features};
use crate::gaussian::{cholesky, log_det};

/// `pi(theta | c) = N(theta | A phi(c), Sigma)` with `A` of shape `theta_dim x feature_dim`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "PolicyRepr", into = "PolicyRepr")]
pub struct LinearGaussianPolicy {
    features: Features,
    a: DMatrix<f64>,
    cov: DMatrix<f64>,
    chol: Cholesky<f64, Dyn>,
    log_det: f64,
}

/// Serialised form: the feature configuration, `A` row by row, `Sigma` row by row.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PolicyRepr {
    context_dim: usize,
    features: FeatureConfig,
    mean_weights: Vec<Vec<f64>>,
    covariance: Vec<Vec<f64>>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn from_rows(r: &[Vec<f64>], what: &str) -> Result<DMatrix<f64>, MathError> {
    let n = r.len();
    let m = r.first().map_or(0, Vec::len);
    if r.iter().any(|row| row.len() != m) {
        return Err(MathError::Shape(format!(
            "{what} has rows of different lengths"
        )));
    }
    Ok(DMatrix::from_fn(n, m, |i, j| r[i][j]))
}

impl TryFrom<PolicyRepr> for LinearGaussianPolicy {
    type Error = MathError;
    fn try_from(r: PolicyRepr) -> Result<Self, MathError> {
        let features = Features::new(&r.features, r.context_dim)?;
        Self::new(
            features,
            from_rows(&r.mean_weights, "mean_weights")?,
            from_rows(&r.covariance, "covariance")?,
        )
    }
}

impl From<LinearGaussianPolicy> for PolicyRepr {
    fn from(p: LinearGaussianPolicy) -> Self {
        PolicyRepr {
            context_dim: p.features.context_dim(),
            features: p.features.config().clone(),
            mean_weights: rows(&p.a),
            covariance: rows(&p.cov),
        }
    }
}

impl PartialEq for LinearGaussianPolicy {
    fn eq(&self, other: &Self) -> bool {
        self.features == other.features && self.a == other.a && self.cov == other.cov
    }
}

impl LinearGaussianPolicy {
    /// A policy from its feature map, mean weights `A` (`theta_dim x feature_dim`) and
    /// covariance (`theta_dim x theta_dim`, positive definite).
    pub fn new(features: Features, a: DMatrix<f64>, cov: DMatrix<f64>) -> Result<Self, MathError> {
        let d = a.nrows();
        if a.ncols() != features.dim() {
            return Err(MathError::Shape(format!(
                "mean weights have {} columns, the features have {} entries",
                a.ncols(),
                features.dim()
            )));
        }
        if cov.nrows() != d || cov.ncols() != d {
            return Err(MathError::Shape(format!(
                "policy covariance is {}x{}, theta has {d} entries",
                cov.nrows(),
                cov.ncols()
            )));
        }
        let cov = (&cov + cov.transpose()) * 0.5;
        let chol = cholesky(&cov, "policy covariance")?;
        let log_det = log_det(&chol);
        Ok(Self {
            features,
            a,
            cov,
            chol,
            log_det,
        })
    }

    /// The initial policy: mean `initial_mean` in every context (the bias column of `A`),
    /// covariance `variance * I` (thesis 5.1: a zero-mean Gaussian with wide variance).
    pub fn initial(features: Features, mean: &[f64], variance: f64) -> Result<Self, MathError> {
        let d = mean.len();
        let mut a = DMatrix::zeros(d, features.dim());
        let bias_col = match features.config() {
            FeatureConfig::Linear => Some(0),
            FeatureConfig::Rbf { bias: true, .. } => Some(features.dim() - 1),
            FeatureConfig::Rbf { .. } => None,
        };
        match bias_col {
            Some(j) => a.set_column(j, &DVector::from_column_slice(mean)),
            None if mean.iter().all(|m| *m == 0.0) => {}
            None => {
                return Err(MathError::Shape(
                    "a non-zero initial mean needs features with a bias".into(),
                ));
            }
        }
        Self::new(features, a, DMatrix::identity(d, d) * variance)
    }

    /// The feature map `phi_pi`.
    pub fn features(&self) -> &Features {
        &self.features
    }

    /// Dimension of theta.
    pub fn theta_dim(&self) -> usize {
        self.a.nrows()
    }

    /// Mean weights `A`.
    pub fn mean_weights(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// Covariance `Sigma`.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.cov
    }

    pub(crate) fn chol(&self) -> &Cholesky<f64, Dyn> {
        &self.chol
    }

    pub(crate) fn log_det(&self) -> f64 {
        self.log_det
    }

    /// The mean `A phi(c)` (the greedy parameters in context `c`).
    pub fn mean(&self, c: &[f64]) -> DVector<f64> {
        &self.a * DVector::from_vec(self.features.eval(c))
    }

    /// A draw from `pi(. | c)` within `[lower, upper]`: redraw up to `retries` times, then
    /// clip (the authors' bounded sampling). Each attempt draws all `D` standard normals `z`
    /// (so the stream advances alike whatever the outcome) and forms `mean + L z` row by row,
    /// stopping at the first entry out of bounds; the last attempt is formed whole and
    /// clipped.
    pub fn sample_within<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        c: &[f64],
        lower: &[f64],
        upper: &[f64],
        retries: usize,
    ) -> DVector<f64> {
        let mut x = self.mean(c);
        let mean = x.clone();
        let l = self.chol.l_dirty();
        let d = mean.len();
        let bound = |v: &[f64], j: usize| v.get(j).copied();
        let mut z = vec![0.0; d];
        for attempt in 0..=retries {
            for zi in &mut z {
                *zi = rng.sample(StandardNormal);
            }
            let last = attempt == retries;
            let mut inside = true;
            for j in 0..d {
                let mut v = mean[j];
                for (k, zk) in z.iter().enumerate().take(j + 1) {
                    v += l[(j, k)] * zk;
                }
                x[j] = v;
                let (lo, hi) = (bound(lower, j), bound(upper, j));
                if lo.is_some_and(|lo| v < lo) || hi.is_some_and(|hi| v > hi) {
                    inside = false;
                    if !last {
                        break;
                    }
                }
            }
            if inside {
                return x;
            }
        }
        for (j, v) in x.iter_mut().enumerate() {
            if let Some(lo) = bound(lower, j) {
                *v = v.max(lo);
            }
            if let Some(hi) = bound(upper, j) {
                *v = v.min(hi);
            }
        }
        x
    }

    /// `log pi(theta | c)`.
    pub fn log_pdf(&self, theta: &[f64], c: &[f64]) -> f64 {
        let diff = DVector::from_column_slice(theta) - self.mean(c);
        let maha = diff.dot(&self.chol.solve(&diff));
        -0.5 * (maha + self.log_det + self.theta_dim() as f64 * (2.0 * std::f64::consts::PI).ln())
    }

    /// Differential entropy of `pi(. | c)` (the same in every context).
    pub fn entropy(&self) -> f64 {
        0.5 * (self.log_det
            + self.theta_dim() as f64 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::{Stream, stream};

    #[test]
    fn initial_policy_has_the_given_mean_everywhere_and_serialises() {
        let f = Features::new(&FeatureConfig::Linear, 2).expect("features");
        let p = LinearGaussianPolicy::initial(f, &[1.0, 2.0, 3.0], 4.0).expect("policy");
        assert_eq!(p.mean(&[7.0, -3.0]).as_slice(), &[1.0, 2.0, 3.0]);
        let json = serde_json::to_string(&p).expect("ser");
        let q: LinearGaussianPolicy = serde_json::from_str(&json).expect("de");
        assert_eq!(p, q);
        let mut rng = stream(1, Stream::Theta, 0, 0);
        let t = p.sample_within(&mut rng, &[0.0, 0.0], &[-1.0; 3], &[1.0; 3], 0);
        assert!(t.iter().all(|v| (-1.0..=1.0).contains(v)));
    }

    /// The early exit changes nothing: each draw is the first attempt of `mean + L z` that
    /// lies in the box, as when every attempt is formed whole, or the last one clipped.
    #[test]
    fn bounded_sampling_takes_the_first_whole_draw_inside_the_box() {
        let f = Features::new(&FeatureConfig::Linear, 1).expect("features");
        let a = DMatrix::from_row_slice(3, 2, &[0.5, 1.0, -0.2, 0.3, 0.0, -1.0]);
        let cov = DMatrix::from_row_slice(3, 3, &[1.0, 0.3, 0.1, 0.3, 2.0, -0.4, 0.1, -0.4, 1.5]);
        let p = LinearGaussianPolicy::new(f, a, cov).expect("policy");
        let (lower, upper) = ([-1.0, -1.5, -1.0], [1.0, 1.5, 1.0]);
        let l = p.chol.l();
        let (mut clipped, mut redrawn) = (0, 0);
        for k in 0..400 {
            let c = [0.01 * k as f64 - 2.0];
            let retries = k % 5;
            let mut rng = stream(7, Stream::Theta, 0, k as u64);
            let got = p.sample_within(&mut rng, &c, &lower, &upper, retries);
            let mut rng = stream(7, Stream::Theta, 0, k as u64);
            let mean = p.mean(&c);
            let mut expected = None;
            for attempt in 0..=retries {
                let z = DVector::from_fn(3, |_, _| rng.sample::<f64, _>(StandardNormal));
                let x = &mean + &l * z;
                let inside = (0..3).all(|j| x[j] >= lower[j] && x[j] <= upper[j]);
                if inside || attempt == retries {
                    if !inside {
                        clipped += 1;
                    } else if attempt > 0 {
                        redrawn += 1;
                    }
                    expected = Some(DVector::from_fn(3, |j, _| x[j].clamp(lower[j], upper[j])));
                    break;
                }
            }
            let expected = expected.expect("an attempt");
            for j in 0..3 {
                assert!(
                    (got[j] - expected[j]).abs() <= 1e-12,
                    "draw {k}: {got} against {expected}"
                );
            }
        }
        assert!(
            clipped > 10 && redrawn > 10,
            "{clipped} clipped, {redrawn} redrawn"
        );
    }
}
