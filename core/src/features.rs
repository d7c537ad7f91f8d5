//! Feature functions of contexts: `phi(c)` of the value function `V(c) = omega^T phi(c)`
//! (thesis 4.1) and `phi_pi(c)` of the policy mean (thesis ch. 5).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Why a feature configuration does not fit the context; each names the field of the
/// `features` block at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// A per-dimension list has the wrong length.
    #[error("`{field}` has {len} entries, the context has {context_dim} dimensions")]
    Length {
        /// The field (`grid`, `lower`, `upper`, `bandwidth`).
        field: &'static str,
        /// Its entries.
        len: usize,
        /// The context dimension.
        context_dim: usize,
    },
    /// A grid dimension without centres.
    #[error("`grid[{index}]` is 0; every dimension needs a centre")]
    EmptyGrid {
        /// The dimension.
        index: usize,
    },
    /// A box whose lower corner is not below its upper one.
    #[error("`lower[{index}]` = {lower} is not below `upper[{index}]` = {upper}")]
    Bounds {
        /// The dimension.
        index: usize,
        /// `lower[index]`.
        lower: f64,
        /// `upper[index]`.
        upper: f64,
    },
    /// A bandwidth that is not positive and finite.
    #[error("`bandwidth[{index}]` = {value} must be positive")]
    Bandwidth {
        /// The dimension.
        index: usize,
        /// `bandwidth[index]`.
        value: f64,
    },
}

/// The `features` parameter block of a setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FeatureConfig {
    /// `[1, c_1, ..., c_d]`: linear with bias (thesis ch. 5, gate and reacher policies).
    Linear,
    /// Radial basis functions on a grid over a box, normalised to sum one, then a bias
    /// (thesis ch. 5, the value features of every setting).
    Rbf {
        /// Number of centres per context dimension.
        grid: Vec<usize>,
        /// Lower corner of the box the centres are spread over.
        lower: Vec<f64>,
        /// Upper corner of the box.
        upper: Vec<f64>,
        /// Per-dimension factors `b_k` of the kernel `exp(-sum_k b_k (c_k - m_k)^2)`. If
        /// absent, the authors' default `(upper - lower) * 1.2 / (2 n_k)`.
        #[serde(default)]
        bandwidth: Option<Vec<f64>>,
        /// Normalise the activations to sum one (default true).
        #[serde(default = "yes")]
        normalize: bool,
        /// Append a constant feature (default true).
        #[serde(default = "yes")]
        bias: bool,
    },
}

fn yes() -> bool {
    true
}

/// An evaluated feature map for contexts of a fixed dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    config: FeatureConfig,
    context_dim: usize,
    centres: Vec<Vec<f64>>,
    bandwidth: Vec<f64>,
}

impl Features {
    /// Builds the feature map for contexts of dimension `context_dim`, or says (naming the
    /// field) why the configuration does not fit.
    pub fn new(config: &FeatureConfig, context_dim: usize) -> Result<Self, FeatureError> {
        match config {
            FeatureConfig::Linear => Ok(Self {
                config: config.clone(),
                context_dim,
                centres: Vec::new(),
                bandwidth: Vec::new(),
            }),
            FeatureConfig::Rbf {
                grid,
                lower,
                upper,
                bandwidth,
                ..
            } => {
                for (name, len) in [
                    ("grid", grid.len()),
                    ("lower", lower.len()),
                    ("upper", upper.len()),
                ] {
                    if len != context_dim {
                        return Err(FeatureError::Length {
                            field: name,
                            len,
                            context_dim,
                        });
                    }
                }
                if let Some(index) = grid.iter().position(|&n| n == 0) {
                    return Err(FeatureError::EmptyGrid { index });
                }
                if let Some(index) = (0..context_dim).find(|&k| !(lower[k] < upper[k])) {
                    return Err(FeatureError::Bounds {
                        index,
                        lower: lower[index],
                        upper: upper[index],
                    });
                }
                let bandwidth = match bandwidth {
                    Some(b) if b.len() != context_dim => {
                        return Err(FeatureError::Length {
                            field: "bandwidth",
                            len: b.len(),
                            context_dim,
                        });
                    }
                    Some(b) => {
                        if let Some(index) = b.iter().position(|v| !(*v > 0.0 && v.is_finite())) {
                            return Err(FeatureError::Bandwidth {
                                index,
                                value: b[index],
                            });
                        }
                        b.clone()
                    }
                    None => (0..context_dim)
                        .map(|k| (upper[k] - lower[k]) * 1.2 / (2.0 * grid[k] as f64))
                        .collect(),
                };
                // Centres at linspace(lower, upper, n + 2) without the two ends; the last
                // dimension varies fastest.
                let axes: Vec<Vec<f64>> = (0..context_dim)
                    .map(|k| {
                        let n = grid[k];
                        let step = (upper[k] - lower[k]) / (n + 1) as f64;
                        (1..=n).map(|j| lower[k] + step * j as f64).collect()
                    })
                    .collect();
                let mut centres = vec![Vec::new()];
                for axis in &axes {
                    centres = centres
                        .into_iter()
                        .flat_map(|prefix| {
                            axis.iter().map(move |&v| {
                                let mut c = prefix.clone();
                                c.push(v);
                                c
                            })
                        })
                        .collect();
                }
                Ok(Self {
                    config: config.clone(),
                    context_dim,
                    centres,
                    bandwidth,
                })
            }
        }
    }

    /// The configuration this map was built from.
    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// Context dimension.
    pub fn context_dim(&self) -> usize {
        self.context_dim
    }

    /// Number of features.
    pub fn dim(&self) -> usize {
        match &self.config {
            FeatureConfig::Linear => self.context_dim + 1,
            FeatureConfig::Rbf { bias, .. } => self.centres.len() + usize::from(*bias),
        }
    }

    /// Writes `phi(c)` into `out` (length [`Features::dim`]).
    pub fn eval_into(&self, c: &[f64], out: &mut [f64]) {
        match &self.config {
            FeatureConfig::Linear => {
                out[0] = 1.0;
                out[1..].copy_from_slice(c);
            }
            FeatureConfig::Rbf {
                normalize, bias, ..
            } => {
                let m = self.centres.len();
                let mut sum = 0.0;
                for (o, centre) in out[..m].iter_mut().zip(&self.centres) {
                    let q: f64 = centre
                        .iter()
                        .zip(c)
                        .zip(&self.bandwidth)
                        .map(|((m, x), b)| b * (x - m) * (x - m))
                        .sum();
                    *o = (-q).exp();
                    sum += *o;
                }
                if *normalize {
                    for o in &mut out[..m] {
                        *o /= sum;
                    }
                }
                if *bias {
                    out[m] = 1.0;
                }
            }
        }
    }

    /// `phi(c)` as a vector.
    pub fn eval(&self, c: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim()];
        self.eval_into(c, &mut out);
        out
    }

    /// The `N x F` matrix whose rows are `phi(c_i)`.
    pub fn matrix<'a>(&self, contexts: impl ExactSizeIterator<Item = &'a [f64]>) -> DMatrix<f64> {
        let n = contexts.len();
        let f = self.dim();
        let mut m = DMatrix::zeros(n, f);
        let mut row = vec![0.0; f];
        for (i, c) in contexts.enumerate() {
            self.eval_into(c, &mut row);
            for (j, v) in row.iter().enumerate() {
                m[(i, j)] = *v;
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn linear_features_prepend_a_bias() {
        let f = Features::new(&FeatureConfig::Linear, 2).expect("valid");
        assert_eq!(f.eval(&[3.0, -1.0]), vec![1.0, 3.0, -1.0]);
    }

    #[test]
    fn rbf_grid_centres_and_normalisation() {
        let cfg = FeatureConfig::Rbf {
            grid: vec![2, 1],
            lower: vec![0.0, 0.0],
            upper: vec![3.0, 2.0],
            bandwidth: Some(vec![1.0, 2.0]),
            normalize: true,
            bias: true,
        };
        let f = Features::new(&cfg, 2).expect("valid");
        assert_eq!(f.dim(), 3);
        assert_eq!(f.centres, vec![vec![1.0, 1.0], vec![2.0, 1.0]]);
        let phi = f.eval(&[1.0, 1.5]);
        // raw: exp(-(0 + 2*0.25)), exp(-(1 + 2*0.25))
        let (a, b) = ((-0.5f64).exp(), (-1.5f64).exp());
        assert_relative_eq!(phi[0], a / (a + b), epsilon = 1e-15);
        assert_relative_eq!(phi[1], b / (a + b), epsilon = 1e-15);
        assert_eq!(phi[2], 1.0);
    }

    #[test]
    fn gate_value_features_have_51_entries() {
        let cfg = FeatureConfig::Rbf {
            grid: vec![10, 5],
            lower: vec![-5.0, 0.1],
            upper: vec![5.0, 0.5],
            bandwidth: Some(vec![0.6, 150.0]),
            normalize: true,
            bias: true,
        };
        let f = Features::new(&cfg, 2).expect("valid");
        assert_eq!(f.dim(), 51);
        let phi = f.eval(&[-4.0, 0.2]);
        assert_relative_eq!(phi[..50].iter().sum::<f64>(), 1.0, epsilon = 1e-12);
    }

    #[test]
    fn mismatched_grid_is_explained() {
        let cfg = FeatureConfig::Rbf {
            grid: vec![10],
            lower: vec![-5.0, 0.1],
            upper: vec![5.0, 0.5],
            bandwidth: None,
            normalize: true,
            bias: true,
        };
        let err = Features::new(&cfg, 2).unwrap_err();
        assert_eq!(
            err,
            FeatureError::Length {
                field: "grid",
                len: 1,
                context_dim: 2
            }
        );
        assert!(err.to_string().contains("`grid` has 1 entries"), "{err}");
    }
}
