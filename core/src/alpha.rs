//! Schedules of the penalty multiplier `alpha` of the SPRL objective (4.11).

use serde::{Deserialize, Serialize};

/// How `alpha_i = tau(i)` is chosen (Algorithm 2's alpha schedule).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AlphaSchedule {
    /// A step table (appendix A.5, table A.1): from iteration `iterations[k]` on, alpha is
    /// `values[k]`.
    Steps {
        /// First iteration of each step, strictly increasing, starting at 0.
        iterations: Vec<i64>,
        /// Alpha of each step, non-negative.
        values: Vec<f64>,
    },
    /// Automatic (chapter 7; the authors' `PercentageSchedule`): 0 up to and including
    /// iteration `offset`, then `share * |mean reward| / KL(mu~ || mu)`, capped at `cap`
    /// (and `cap` when the KL estimate is not positive).
    Auto {
        /// The share `p` of the mean reward the KL penalty should make up.
        share: f64,
        /// Last iteration with alpha = 0.
        offset: i64,
        /// Upper bound on alpha.
        cap: f64,
    },
}

impl AlphaSchedule {
    /// Checks the schedule, returning the offending field and a reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        match self {
            AlphaSchedule::Steps { iterations, values } => {
                if iterations.len() != values.len() {
                    return Err((
                        "alpha.values".into(),
                        format!(
                            "has {} entries, alpha.iterations has {}",
                            values.len(),
                            iterations.len()
                        ),
                    ));
                }
                if iterations.first() != Some(&0) {
                    return Err((
                        "alpha.iterations".into(),
                        "must start at iteration 0".into(),
                    ));
                }
                if iterations.windows(2).any(|w| w[0] >= w[1]) {
                    return Err((
                        "alpha.iterations".into(),
                        "must be strictly increasing".into(),
                    ));
                }
                if let Some(v) = values.iter().find(|v| !(**v >= 0.0 && v.is_finite())) {
                    return Err((
                        "alpha.values".into(),
                        format!("{v} is not a finite alpha >= 0"),
                    ));
                }
                Ok(())
            }
            AlphaSchedule::Auto { share, cap, .. } => {
                if !(*share >= 0.0 && share.is_finite()) {
                    return Err(("alpha.share".into(), format!("{share} must be >= 0")));
                }
                if !(*cap > 0.0 && cap.is_finite()) {
                    return Err(("alpha.cap".into(), format!("{cap} must be > 0")));
                }
                Ok(())
            }
        }
    }

    /// `alpha` for iteration `i`, given the mean reward and the estimate
    /// `mean_j (log mu~_i(c_j) - log mu(c_j))` of `KL(mu~_i || mu)` over the buffered contexts
    /// (only the automatic schedule uses them).
    pub fn alpha(&self, i: i64, mean_reward: f64, kl_estimate: f64) -> f64 {
        match self {
            AlphaSchedule::Steps { iterations, values } => iterations
                .iter()
                .zip(values)
                .take_while(|(start, _)| **start <= i)
                .last()
                .map_or(0.0, |(_, v)| *v),
            AlphaSchedule::Auto { share, offset, cap } => {
                if i <= *offset {
                    0.0
                } else if kl_estimate <= 0.0 {
                    *cap
                } else {
                    (share * mean_reward.abs() / kl_estimate).min(*cap)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_table_of_gate_precision() {
        let s = AlphaSchedule::Steps {
            iterations: vec![0, 80, 150, 200],
            values: vec![0.0, 1e-6, 0.1, 2.5],
        };
        s.validate().expect("valid");
        assert_eq!(s.alpha(0, 0.0, 0.0), 0.0);
        assert_eq!(s.alpha(79, 0.0, 0.0), 0.0);
        assert_eq!(s.alpha(80, 0.0, 0.0), 1e-6);
        assert_eq!(s.alpha(199, 0.0, 0.0), 0.1);
        assert_eq!(s.alpha(349, 0.0, 0.0), 2.5);
    }

    #[test]
    fn automatic_schedule() {
        let s = AlphaSchedule::Auto {
            share: 0.02,
            offset: 140,
            cap: 2.5,
        };
        assert_eq!(s.alpha(140, 50.0, 1.0), 0.0);
        assert_eq!(s.alpha(141, 50.0, 2.0), 0.5);
        assert_eq!(s.alpha(141, -50.0, 0.1), 2.5);
        assert_eq!(s.alpha(141, 50.0, -0.1), 2.5);
    }

    #[test]
    fn invalid_tables_are_explained() {
        let s = AlphaSchedule::Steps {
            iterations: vec![0, 10, 5],
            values: vec![0.0, 1.0, 2.0],
        };
        assert_eq!(s.validate().unwrap_err().0, "alpha.iterations");
        let s = AlphaSchedule::Steps {
            iterations: vec![0],
            values: vec![-1.0],
        };
        assert_eq!(s.validate().unwrap_err().0, "alpha.values");
    }
}
