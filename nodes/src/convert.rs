//! Between the core's transport-neutral messages (`sprl_core::roles`) and the `sprl_msgs`
//! types on the wire. Every conversion from the wire validates first ([`crate::validate`]):
//! run id, iteration range, sizes and finiteness, so a role never sees a malformed message.
//!
//! Floats cross unchanged, so a run over DDS is bit for bit the run in process: distributions
//! are rebuilt from their covariances with the same constructor the update used (which
//! symmetrises, an exact no-op on an already symmetric matrix).

use nalgebra::{DMatrix, DVector};
use sprl_core::config::Setting;
use sprl_core::features::{FeatureConfig, Features};
use sprl_core::gaussian::Gaussian;
use sprl_core::policy::LinearGaussianPolicy;
use sprl_core::roles;
use sprl_msgs::{SprlMessage, msg};

use crate::validate::{Checker, Rejection};

/// The shapes a run's messages must have, from its setting.
#[derive(Debug, Clone)]
pub struct Shapes {
    /// Episodes per iteration.
    pub episodes: usize,
    /// Context dimension.
    pub context_dim: usize,
    /// Theta dimension.
    pub theta_dim: usize,
    /// The iterations a message may carry: pre-fill iterations are negative.
    pub iterations: std::ops::Range<i64>,
    /// The policy features.
    pub policy_features: FeatureConfig,
}

impl Shapes {
    /// The shapes of `setting`'s run.
    pub fn of(setting: &Setting) -> Shapes {
        Shapes {
            episodes: setting.curriculum().episodes_per_iteration,
            context_dim: setting.context_dim(),
            theta_dim: setting.policy().theta_dim,
            iterations: sprl_core::step::iterations(setting),
            policy_features: setting.policy().features.clone(),
        }
    }

    /// Iterations that carry a distribution: the update of iteration `i` publishes those of
    /// `i + 1`, up to the one after the last.
    fn distribution_iterations(&self) -> std::ops::Range<i64> {
        1..self.iterations.end + 1
    }
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

/// The contexts of an iteration on the wire.
pub fn contexts_to_msg(run_id: &str, batch: &roles::ContextBatch, dim: usize) -> msg::ContextBatch {
    msg::ContextBatch {
        run_id: run_id.to_string(),
        iteration: batch.iteration,
        dim: dim as u32,
        contexts: batch.contexts.iter().flatten().copied().collect(),
    }
}

/// The contexts of an iteration from the wire.
pub fn contexts_from_msg(
    check: &Checker<'_>,
    shapes: &Shapes,
    m: &msg::ContextBatch,
) -> Result<roles::ContextBatch, Rejection> {
    check.common(m, shapes.iterations.clone())?;
    check.equals(m, "dim", m.dim as usize, shapes.context_dim)?;
    check.len(
        m,
        "contexts",
        m.contexts.len(),
        shapes.episodes * shapes.context_dim,
    )?;
    Ok(roles::ContextBatch {
        iteration: m.iteration,
        contexts: m
            .contexts
            .chunks(shapes.context_dim)
            .map(<[f64]>::to_vec)
            .collect(),
    })
}

/// One episode of an [`msg::EpisodeRequestBatch`]: the request and which attempt it is (0
/// for the first).
#[derive(Debug, Clone, PartialEq)]
pub struct Requested {
    /// The episode to execute.
    pub request: roles::EpisodeRequest,
    /// 0 for the episode's first request; each repetition counts up.
    pub attempt: u32,
}

/// Requests of iteration `iteration` on the wire as one batch, each with its attempt; the
/// dimensions are the requests' own (0 for an empty batch).
pub fn requests_to_msg<'r>(
    run_id: &str,
    iteration: i64,
    requests: impl IntoIterator<Item = (&'r roles::EpisodeRequest, u32)>,
) -> msg::EpisodeRequestBatch {
    let mut m = msg::EpisodeRequestBatch {
        run_id: run_id.to_string(),
        iteration,
        ..Default::default()
    };
    for (r, attempt) in requests {
        debug_assert_eq!(r.iteration, iteration, "one iteration per batch");
        m.context_dim = r.context.len() as u32;
        m.theta_dim = r.theta.len() as u32;
        m.episodes.push(r.episode);
        m.attempts.push(attempt);
        m.contexts.extend_from_slice(&r.context);
        m.thetas.extend_from_slice(&r.theta);
    }
    m
}

/// The episode indices of a batch: each below the iteration's episode count, ascending
/// without repeats.
fn check_episodes<T: SprlMessage>(
    check: &Checker<'_>,
    shapes: &Shapes,
    m: &T,
    episodes: &[u32],
) -> Result<(), Rejection> {
    for (k, e) in episodes.iter().enumerate() {
        let field = format!("episodes[{k}]");
        check.below(m, &field, u64::from(*e), shapes.episodes as u64)?;
        if k > 0 && *e <= episodes[k - 1] {
            return Err(check.invalid(
                m,
                field,
                format!(
                    "is {e} after {}, the episodes must be ascending",
                    episodes[k - 1]
                ),
            ));
        }
    }
    Ok(())
}

/// A batch of episode requests from the wire.
pub fn requests_from_msg(
    check: &Checker<'_>,
    shapes: &Shapes,
    m: &msg::EpisodeRequestBatch,
) -> Result<Vec<Requested>, Rejection> {
    check.common(m, shapes.iterations.clone())?;
    check.equals(m, "context_dim", m.context_dim as usize, shapes.context_dim)?;
    check.equals(m, "theta_dim", m.theta_dim as usize, shapes.theta_dim)?;
    let n = m.episodes.len();
    check.len(m, "attempts", m.attempts.len(), n)?;
    check.len(m, "contexts", m.contexts.len(), n * shapes.context_dim)?;
    check.len(m, "thetas", m.thetas.len(), n * shapes.theta_dim)?;
    check_episodes(check, shapes, m, &m.episodes)?;
    Ok((0..n)
        .map(|k| Requested {
            request: roles::EpisodeRequest {
                iteration: m.iteration,
                episode: m.episodes[k],
                context: m.contexts[k * shapes.context_dim..(k + 1) * shapes.context_dim].to_vec(),
                theta: m.thetas[k * shapes.theta_dim..(k + 1) * shapes.theta_dim].to_vec(),
            },
            attempt: m.attempts[k],
        })
        .collect())
}

/// Results of iteration `iteration` on the wire as one batch, naming the node that executed
/// them.
pub fn results_to_msg<'r>(
    run_id: &str,
    iteration: i64,
    results: impl IntoIterator<Item = &'r roles::EpisodeResult>,
    worker: &str,
) -> msg::EpisodeResultBatch {
    let mut m = msg::EpisodeResultBatch {
        run_id: run_id.to_string(),
        iteration,
        worker: worker.to_string(),
        ..Default::default()
    };
    for r in results {
        debug_assert_eq!(r.iteration, iteration, "one iteration per batch");
        m.episodes.push(r.episode);
        m.rewards.push(r.reward);
        m.successes.push(r.success);
    }
    m
}

/// A batch of episode results from the wire.
pub fn results_from_msg(
    check: &Checker<'_>,
    shapes: &Shapes,
    m: &msg::EpisodeResultBatch,
) -> Result<Vec<roles::EpisodeResult>, Rejection> {
    check.common(m, shapes.iterations.clone())?;
    let n = m.episodes.len();
    check.len(m, "rewards", m.rewards.len(), n)?;
    check.len(m, "successes", m.successes.len(), n)?;
    check_episodes(check, shapes, m, &m.episodes)?;
    Ok((0..n)
        .map(|k| roles::EpisodeResult {
            iteration: m.iteration,
            episode: m.episodes[k],
            reward: m.rewards[k],
            success: m.successes[k],
        })
        .collect())
}

/// A retry request from the wire: the episodes must be valid indices.
pub fn retry_from_msg(
    check: &Checker<'_>,
    shapes: &Shapes,
    m: &msg::EpisodeRetry,
) -> Result<Vec<u32>, Rejection> {
    check.common(m, shapes.iterations.clone())?;
    for (k, e) in m.episodes.iter().enumerate() {
        check.below(
            m,
            &format!("episodes[{k}]"),
            u64::from(*e),
            shapes.episodes as u64,
        )?;
    }
    Ok(m.episodes.clone())
}

/// A context distribution on the wire, for iteration `iteration`.
pub fn distribution_to_msg(run_id: &str, iteration: i64, g: &Gaussian) -> msg::ContextDistribution {
    msg::ContextDistribution {
        run_id: run_id.to_string(),
        iteration,
        dim: g.dim() as u32,
        mean: g.mean().iter().copied().collect(),
        covariance: row_major(g.covariance()),
    }
}

/// A context distribution from the wire; the covariance must be positive definite.
pub fn distribution_from_msg(
    check: &Checker<'_>,
    shapes: &Shapes,
    m: &msg::ContextDistribution,
) -> Result<Gaussian, Rejection> {
    check.common(m, shapes.distribution_iterations())?;
    let d = shapes.context_dim;
    check.equals(m, "dim", m.dim as usize, d)?;
    check.len(m, "mean", m.mean.len(), d)?;
    check.len(m, "covariance", m.covariance.len(), d * d)?;
    Gaussian::new(
        DVector::from_column_slice(&m.mean),
        DMatrix::from_row_slice(d, d, &m.covariance),
    )
    .map_err(|e| check.invalid(m, "covariance", e.to_string()))
}

/// The policy on the wire, for iteration `iteration`.
pub fn policy_to_msg(run_id: &str, iteration: i64, p: &LinearGaussianPolicy) -> msg::Policy {
    let a = p.mean_weights();
    msg::Policy {
        run_id: run_id.to_string(),
        iteration,
        features: serde_json::to_string(p.features().config()).unwrap_or_default(),
        theta_dim: a.nrows() as u32,
        feature_dim: a.ncols() as u32,
        mean_weights: row_major(a),
        covariance: row_major(p.covariance()),
    }
}

/// The policy from the wire: its features must be the run's, its shapes consistent and its
/// covariance positive definite.
pub fn policy_from_msg(
    check: &Checker<'_>,
    shapes: &Shapes,
    m: &msg::Policy,
) -> Result<LinearGaussianPolicy, Rejection> {
    check.common(m, shapes.distribution_iterations())?;
    let config: FeatureConfig = serde_json::from_str(&m.features).map_err(|e| {
        check.invalid(
            m,
            "features",
            format!("is not a feature configuration: {e}"),
        )
    })?;
    if config != shapes.policy_features {
        return Err(check.invalid(
            m,
            "features",
            format!("is {}, this run's policy features differ", m.features),
        ));
    }
    let features = Features::new(&config, shapes.context_dim)
        .map_err(|e| check.invalid(m, "features", e.to_string()))?;
    let (t, f) = (shapes.theta_dim, features.dim());
    check.equals(m, "theta_dim", m.theta_dim as usize, t)?;
    check.equals(m, "feature_dim", m.feature_dim as usize, f)?;
    check.len(m, "mean_weights", m.mean_weights.len(), t * f)?;
    check.len(m, "covariance", m.covariance.len(), t * t)?;
    LinearGaussianPolicy::new(
        features,
        DMatrix::from_row_slice(t, f, &m.mean_weights),
        DMatrix::from_row_slice(t, t, &m.covariance),
    )
    .map_err(|e| check.invalid(m, "covariance", e.to_string()))
}

/// What the summary message needs besides the core's summary.
#[derive(Debug, Clone, Copy)]
pub struct SummaryContext<'a> {
    /// The run id.
    pub run_id: &'a str,
    /// The run's iteration count.
    pub iterations: u32,
    /// `sprl` or `creps`.
    pub algorithm: &'a str,
    /// The epsilon the update used.
    pub epsilon: f64,
}

/// An iteration summary on the wire.
pub fn summary_to_msg(c: SummaryContext<'_>, s: &roles::IterationSummary) -> msg::IterationSummary {
    let eval = s.eval;
    msg::IterationSummary {
        run_id: c.run_id.to_string(),
        iteration: s.iteration,
        iterations: c.iterations,
        algorithm: c.algorithm.to_string(),
        epsilon: c.epsilon,
        alpha: s.alpha,
        eta_p: s.eta_p,
        eta_mu: s.eta_mu.unwrap_or(0.0),
        mean_reward: s.mean_reward,
        success_rate: s.success_rate,
        buffer_mean_reward: s.buffer_mean_reward,
        evaluated: eval.is_some(),
        eval_reward: eval.map_or(0.0, |e| e.reward),
        eval_success: eval.map_or(0.0, |e| e.success),
        greedy_success: eval.map_or(0.0, |e| e.greedy_success),
        kl_to_target: s.kl_to_target,
        context_entropy: s.context_entropy,
        policy_entropy: s.policy_entropy,
        dual_value: s.dual_value,
        dual_iterations: s.dual_iterations as u32,
        policy_weights_kl: s.policy_weights_kl,
        context_weights_kl: s.context_weights_kl.unwrap_or(0.0),
        refit_eta: s.refit.eta,
        refit_kl: s.refit.kl,
        refit_capped: s.refit.capped,
    }
}

/// The weights of an update on the wire.
pub fn weights_to_msg(run_id: &str, u: &roles::UpdateResult) -> msg::Weights {
    msg::Weights {
        run_id: run_id.to_string(),
        iteration: u.iteration,
        policy_weights: u.policy_weights.clone(),
        context_weights: u.context_weights.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setting() -> Setting {
        Setting::builtin("gate-precision").unwrap()
    }

    const CHECK: Checker<'static> = Checker {
        topic: "/sprl/t",
        run_id: "run",
    };

    #[test]
    fn distributions_and_policies_cross_bit_for_bit() {
        let s = setting();
        let shapes = Shapes::of(&s);
        let g = Gaussian::new(
            DVector::from_vec(vec![0.1, 0.25]),
            DMatrix::from_row_slice(2, 2, &[7.0, 0.01 / 3.0, 0.01 / 3.0, 0.003]),
        )
        .unwrap();
        let back =
            distribution_from_msg(&CHECK, &shapes, &distribution_to_msg("run", 3, &g)).unwrap();
        assert_eq!(back, g);
        let p = roles::initial_policy(&s).unwrap();
        let back = policy_from_msg(&CHECK, &shapes, &policy_to_msg("run", 3, &p)).unwrap();
        assert_eq!(back, p);
        assert_eq!(back.covariance(), p.covariance());
    }

    #[test]
    fn request_and_result_batches_cross_bit_for_bit() {
        let s = setting();
        let shapes = Shapes::of(&s);
        let policy = roles::PolicyRole::new(&s, 7).unwrap();
        let contexts = roles::Curriculum::new(&s, 7).sample(3);
        let requests = policy.requests(&contexts);
        let m = requests_to_msg("run", 3, requests.iter().map(|r| (r, r.episode % 2)));
        assert_eq!(m.episodes.len(), shapes.episodes);
        let back = requests_from_msg(&CHECK, &shapes, &m).unwrap();
        for (r, b) in requests.iter().zip(&back) {
            assert_eq!(&b.request, r);
            assert_eq!(b.attempt, r.episode % 2);
        }
        let results: Vec<roles::EpisodeResult> = [4u32, 9]
            .iter()
            .map(|&episode| roles::EpisodeResult {
                iteration: 3,
                episode,
                reward: 0.1 * f64::from(episode),
                success: episode == 9,
            })
            .collect();
        let m = results_to_msg("run", 3, &results, "/sprl/environment");
        assert_eq!(m.worker, "/sprl/environment");
        assert_eq!(results_from_msg(&CHECK, &shapes, &m).unwrap(), results);
    }

    #[test]
    fn malformed_messages_name_their_field() {
        let s = setting();
        let shapes = Shapes::of(&s);
        let request = msg::EpisodeRequestBatch {
            run_id: "run".into(),
            iteration: 0,
            episodes: vec![3, 5],
            attempts: vec![0, 0],
            context_dim: 2,
            theta_dim: 14,
            contexts: vec![-4.0, 0.2, 1.0, 0.3],
            thetas: vec![0.0; 27],
        };
        let field =
            |m: &msg::EpisodeRequestBatch| requests_from_msg(&CHECK, &shapes, m).unwrap_err().field;
        assert_eq!(field(&request), "thetas");
        let request = msg::EpisodeRequestBatch {
            thetas: vec![0.0; 28],
            ..request
        };
        assert_eq!(
            requests_from_msg(&CHECK, &shapes, &request).unwrap().len(),
            2
        );
        for (bad, name) in [
            (
                msg::EpisodeRequestBatch {
                    episodes: vec![3, 100],
                    ..request.clone()
                },
                "episodes[1]",
            ),
            (
                msg::EpisodeRequestBatch {
                    episodes: vec![5, 3],
                    ..request.clone()
                },
                "episodes[1]",
            ),
            (
                msg::EpisodeRequestBatch {
                    attempts: vec![0],
                    ..request.clone()
                },
                "attempts",
            ),
            (
                msg::EpisodeRequestBatch {
                    theta_dim: 13,
                    ..request.clone()
                },
                "theta_dim",
            ),
            (
                msg::EpisodeRequestBatch {
                    iteration: -10,
                    ..request.clone()
                },
                "iteration",
            ),
        ] {
            assert_eq!(field(&bad), name);
        }
        assert!(
            requests_from_msg(
                &CHECK,
                &shapes,
                &msg::EpisodeRequestBatch {
                    iteration: -9,
                    ..request
                }
            )
            .is_ok()
        );
        let results = msg::EpisodeResultBatch {
            run_id: "run".into(),
            iteration: 0,
            episodes: vec![1, 2],
            rewards: vec![0.5, 1.5],
            successes: vec![true],
            worker: "/sprl/env".into(),
        };
        assert_eq!(
            results_from_msg(&CHECK, &shapes, &results)
                .unwrap_err()
                .field,
            "successes"
        );
        let mut bad = distribution_to_msg("run", 2, &s.initial_context());
        bad.covariance = vec![1.0, 2.0, 2.0, 1.0]; // not positive definite
        assert_eq!(
            distribution_from_msg(&CHECK, &shapes, &bad)
                .unwrap_err()
                .field,
            "covariance"
        );
        let mut bad = policy_to_msg("run", 2, &roles::initial_policy(&s).unwrap());
        bad.features =
            r#"{"kind":"rbf","grid":[2,2],"lower":[0,0],"upper":[1,1],"bandwidth":[1,1]}"#.into();
        assert_eq!(
            policy_from_msg(&CHECK, &shapes, &bad).unwrap_err().field,
            "features"
        );
        let batch = msg::ContextBatch {
            run_id: "run".into(),
            iteration: 0,
            dim: 2,
            contexts: vec![0.0; 199],
        };
        assert_eq!(
            contexts_from_msg(&CHECK, &shapes, &batch)
                .unwrap_err()
                .field,
            "contexts"
        );
    }
}
