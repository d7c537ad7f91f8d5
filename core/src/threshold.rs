//! The KL-constrained target of chapter 7: the parameters of `sprl-kl-bound` and the
//! schedule of its threshold `kappa_i` in `KL(mu~ || mu) <= kappa_i` (docs/extensions.md).

use serde::{Deserialize, Serialize};

/// `update.target_bound`: the parameters of the algorithm `sprl-kl-bound`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetBoundParams {
    /// The schedule of the threshold `kappa_i` (nats).
    pub threshold: ThresholdSchedule,
    /// The largest multiplier `eta_t` of the target bound the dual may take. A threshold
    /// that the context step bound `epsilon` does not let the update reach is relaxed to
    /// the nearest reachable target KL, computed as the solution at this multiplier
    /// ([`crate::dual::TargetBoundDual::solve_from`]); the metrics row shows it as
    /// `alpha` = the cap. Typical: `1e6`.
    pub multiplier_cap: f64,
}

impl TargetBoundParams {
    /// Checks the parameters, returning the offending field (below `target_bound.`) and a
    /// reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(self.multiplier_cap > 0.0 && self.multiplier_cap.is_finite()) {
            return Err((
                "multiplier_cap".into(),
                format!("{} must be a finite multiplier > 0", self.multiplier_cap),
            ));
        }
        self.threshold
            .validate()
            .map_err(|(f, r)| (format!("threshold.{f}"), r))
    }
}

/// How the threshold `kappa_i` of the target bound is chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ThresholdSchedule {
    /// A step table (like the alpha tables of appendix A.5): from iteration
    /// `iterations[k]` on, `kappa = values[k]`; `.inf` means no bound (SPRL at alpha = 0).
    Steps {
        /// First iteration of each step, strictly increasing, starting at 0.
        iterations: Vec<i64>,
        /// Threshold of each step (nats), positive; `.inf` allowed.
        values: Vec<f64>,
    },
    /// Automatic, in the spirit of the automatic alpha ([`crate::alpha::AlphaSchedule`]):
    /// no bound up to and including iteration `offset`, then
    /// `kappa_i = max(floor, (1 - share) KL^_i)` with `KL^_i` the same estimate of
    /// `KL(mu~_i || mu)` the automatic alpha divides by (the mean over the buffered contexts
    /// of `log mu~_i(c) - log mu(c)`): each update must bring the context distribution a
    /// share `share` closer to the target, in nats, until `floor`.
    Auto {
        /// The share of the current KL to the target each update removes, in `(0, 1)`.
        share: f64,
        /// Last iteration without a bound.
        offset: i64,
        /// The smallest threshold (nats), `> 0`.
        floor: f64,
    },
}

impl ThresholdSchedule {
    /// Checks the schedule, returning the offending field and a reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        match self {
            ThresholdSchedule::Steps { iterations, values } => {
                if iterations.len() != values.len() {
                    return Err((
                        "values".into(),
                        format!(
                            "has {} entries, threshold.iterations has {}",
                            values.len(),
                            iterations.len()
                        ),
                    ));
                }
                if iterations.first() != Some(&0) {
                    return Err(("iterations".into(), "must start at iteration 0".into()));
                }
                if iterations.windows(2).any(|w| w[0] >= w[1]) {
                    return Err(("iterations".into(), "must be strictly increasing".into()));
                }
                if let Some(v) = values.iter().find(|v| !(**v > 0.0)) {
                    return Err((
                        "values".into(),
                        format!("{v} is not a threshold > 0 (.inf: no bound)"),
                    ));
                }
                Ok(())
            }
            ThresholdSchedule::Auto { share, floor, .. } => {
                if !(*share > 0.0 && *share < 1.0) {
                    return Err(("share".into(), format!("{share} must be in (0, 1)")));
                }
                if !(*floor > 0.0 && floor.is_finite()) {
                    return Err(("floor".into(), format!("{floor} must be finite and > 0")));
                }
                Ok(())
            }
        }
    }

    /// `kappa_i` for iteration `i`, given the estimate `kl_estimate` of `KL(mu~_i || mu)`
    /// (only the automatic schedule uses it); `f64::INFINITY` for no bound.
    pub fn threshold(&self, i: i64, kl_estimate: f64) -> f64 {
        match self {
            ThresholdSchedule::Steps { iterations, values } => iterations
                .iter()
                .zip(values)
                .take_while(|(start, _)| **start <= i)
                .last()
                .map_or(f64::INFINITY, |(_, v)| *v),
            ThresholdSchedule::Auto {
                share,
                offset,
                floor,
            } => {
                if i <= *offset {
                    f64::INFINITY
                } else {
                    ((1.0 - share) * kl_estimate).max(*floor)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_table_holds_each_value_from_its_iteration_on() {
        let s = ThresholdSchedule::Steps {
            iterations: vec![0, 150, 200],
            values: vec![f64::INFINITY, 50.0, 1.0],
        };
        s.validate().expect("valid");
        assert_eq!(s.threshold(149, 3.0), f64::INFINITY);
        assert_eq!(s.threshold(150, 3.0), 50.0);
        assert_eq!(s.threshold(1000, 3.0), 1.0);
    }

    #[test]
    fn the_automatic_threshold_removes_a_share_of_the_kl_down_to_its_floor() {
        let s = ThresholdSchedule::Auto {
            share: 0.1,
            offset: 90,
            floor: 0.5,
        };
        s.validate().expect("valid");
        assert_eq!(s.threshold(90, 100.0), f64::INFINITY);
        assert!((s.threshold(91, 100.0) - 90.0).abs() < 1e-12);
        assert_eq!(s.threshold(91, 0.2), 0.5);
        assert_eq!(
            s.threshold(91, -3.0),
            0.5,
            "a negative KL estimate gives the floor"
        );
    }

    #[test]
    fn invalid_schedules_name_their_field() {
        let bad = [
            (
                ThresholdSchedule::Steps {
                    iterations: vec![0, 5],
                    values: vec![1.0, 0.0],
                },
                "values",
            ),
            (
                ThresholdSchedule::Steps {
                    iterations: vec![1],
                    values: vec![1.0],
                },
                "iterations",
            ),
            (
                ThresholdSchedule::Auto {
                    share: 1.0,
                    offset: 0,
                    floor: 1.0,
                },
                "share",
            ),
            (
                ThresholdSchedule::Auto {
                    share: 0.1,
                    offset: 0,
                    floor: f64::NAN,
                },
                "floor",
            ),
        ];
        for (s, field) in bad {
            assert_eq!(s.validate().unwrap_err().0, field, "{s:?}");
        }
        let p = TargetBoundParams {
            threshold: ThresholdSchedule::Auto {
                share: 0.1,
                offset: 0,
                floor: 1.0,
            },
            multiplier_cap: 0.0,
        };
        assert_eq!(p.validate().unwrap_err().0, "multiplier_cap");
    }
}
