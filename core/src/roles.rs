//! The four roles of the node graph, free of any transport:
//! - [`Curriculum`] samples the contexts of an iteration from `mu~_i` (SPRL) or `mu` (C-REPS);
//! - [`PolicyRole`] samples one `theta_j ~ pi_i(. | c_j)` per episode;
//! - [`EnvironmentRole`] executes an episode and reports its reward;
//! - [`UpdateRole`] keeps the sample buffer, solves the dual, weights the samples, refits
//!   policy and context distribution and summarises the iteration.
//!
//! They exchange the plain messages below. The in-process runner ([`crate::runner`]) and
//! the DDS nodes move the same messages; randomness is keyed by (seed, iteration, episode),
//! so results do not depend on which process or thread serves an episode.

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::config::{Algorithm, Setting};
use crate::dual::DualSolution;
use crate::dual::{CrepsDual, SprlDual};
use crate::env::{EnvError, Environment, Outcome};
use crate::error::MathError;
use crate::extension_step::{
    DualInputs, ExtensionState, PlanInputs, kl_bound_step, wasserstein_step,
};
use crate::features::Features;
use crate::gaussian::Gaussian;
use crate::helper::Helpers;
use crate::lse::weights_kl;
use crate::policy::LinearGaussianPolicy;
use crate::refit::{
    JointRefit, JointSamples, PolicySamples, RefitOutcome, RefitParams, refit_joint, refit_policy,
};
use crate::scene::TracedEpisode;
use crate::seed::{Stream, stream};

/// The contexts of one iteration (curriculum -> policy).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContextBatch {
    /// Iteration (negative for the batches that pre-fill the buffer).
    pub iteration: i64,
    /// One context per episode.
    pub contexts: Vec<Vec<f64>>,
}

/// One episode to execute (policy -> environment, and -> update).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRequest {
    /// Iteration.
    pub iteration: i64,
    /// Episode index within the iteration.
    pub episode: u32,
    /// Context `c_j`.
    pub context: Vec<f64>,
    /// Parameters `theta_j`.
    pub theta: Vec<f64>,
}

/// The outcome of one episode (environment -> update).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Iteration.
    pub iteration: i64,
    /// Episode index within the iteration.
    pub episode: u32,
    /// Reward `R_j`.
    pub reward: f64,
    /// Success flag.
    pub success: bool,
}

/// Evaluation on the fixed target contexts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalStats {
    /// Mean reward with theta sampled from the policy.
    pub reward: f64,
    /// Success rate with theta sampled from the policy.
    pub success: f64,
    /// Success rate with theta = the policy mean.
    pub greedy_success: f64,
}

/// Everything learned in one update: the metrics row of the iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationSummary {
    /// Iteration.
    pub iteration: i64,
    /// `alpha_i` used in the dual (0 for C-REPS).
    pub alpha: f64,
    /// `eta` (C-REPS) or `eta_p` (SPRL).
    pub eta_p: f64,
    /// `eta_mu` (SPRL only).
    pub eta_mu: Option<f64>,
    /// Mean reward of this iteration's episodes.
    pub mean_reward: f64,
    /// Success rate of this iteration's episodes.
    pub success_rate: f64,
    /// Mean reward over the buffer (the automatic alpha uses it).
    pub buffer_mean_reward: f64,
    /// Minimum of the dual.
    pub dual_value: f64,
    /// Newton steps of the dual minimisation.
    pub dual_iterations: usize,
    /// `sum w log(N w)` of the policy weights (<= epsilon).
    pub policy_weights_kl: f64,
    /// Same for the context weights (SPRL).
    pub context_weights_kl: Option<f64>,
    /// The refit's multiplier and KL (appendix A.6).
    pub refit: RefitOutcome,
    /// `KL(mu~_{i+1} || mu)` in closed form.
    pub kl_to_target: f64,
    /// Entropy of `mu~_{i+1}`.
    pub context_entropy: f64,
    /// Entropy of `pi_{i+1}`.
    pub policy_entropy: f64,
    /// Mean of `mu~_{i+1}`.
    pub context_mean: Vec<f64>,
    /// Covariance of `mu~_{i+1}`, row-major.
    pub context_cov: Vec<f64>,
    /// Evaluation of `pi_{i+1}` on the target contexts, when evaluated.
    pub eval: Option<EvalStats>,
}

/// The output of an update (update -> curriculum, policy, and any observer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UpdateResult {
    /// Iteration.
    pub iteration: i64,
    /// `pi_{i+1}`.
    pub policy: LinearGaussianPolicy,
    /// `mu~_{i+1}` (the target for C-REPS).
    pub context: Gaussian,
    /// Metrics.
    pub summary: IterationSummary,
    /// Normalised policy weights of the buffered samples, oldest first.
    pub policy_weights: Vec<f64>,
    /// Normalised context weights (SPRL; empty for C-REPS).
    pub context_weights: Vec<f64>,
}

/// Why an update could not be made.
#[derive(Debug, thiserror::Error)]
pub enum UpdateError {
    /// The batch does not fit the iteration being collected.
    #[error("iteration {iteration}: {reason}")]
    BadBatch {
        /// Iteration.
        iteration: i64,
        /// What is wrong (field and value).
        reason: String,
    },
    /// The math failed (dual, refit).
    #[error("iteration {iteration}: {source}")]
    Math {
        /// Iteration.
        iteration: i64,
        /// The cause.
        source: MathError,
    },
}

/// The curriculum role: samples contexts.
#[derive(Debug, Clone)]
pub struct Curriculum {
    seed: u64,
    episodes: usize,
    retries: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    current: Gaussian,
}

impl Curriculum {
    /// The curriculum of `setting` for run `seed`: starts at `mu~_0` (SPRL) or samples the
    /// target `mu` throughout (C-REPS).
    pub fn new(setting: &Setting, seed: u64) -> Self {
        let c = setting.curriculum();
        Self {
            seed,
            episodes: c.episodes_per_iteration,
            retries: c.sampling_retries,
            lower: c.context.lower.clone(),
            upper: c.context.upper.clone(),
            current: initial_context(setting),
        }
    }

    /// The contexts of `iteration`, from the stream (seed, contexts, iteration), within
    /// the context bounds.
    pub fn sample(&self, iteration: i64) -> ContextBatch {
        let mut rng = stream(self.seed, Stream::Contexts, iteration, 0);
        let contexts = (0..self.episodes)
            .map(|_| {
                self.current
                    .sample_within(&mut rng, &self.lower, &self.upper, self.retries)
                    .iter()
                    .copied()
                    .collect()
            })
            .collect();
        ContextBatch {
            iteration,
            contexts,
        }
    }

    /// The current sampling distribution.
    pub fn distribution(&self) -> &Gaussian {
        &self.current
    }

    /// Adopts the distribution an update produced.
    pub fn adopt(&mut self, distribution: Gaussian) {
        self.current = distribution;
    }
}

/// `mu~_0` for SPRL (and its variants), `mu` for C-REPS.
fn initial_context(setting: &Setting) -> Gaussian {
    if setting.update().algorithm.is_self_paced() {
        setting.initial_context()
    } else {
        setting.target_context()
    }
}

/// `pi_0` of a setting.
pub fn initial_policy(setting: &Setting) -> Result<LinearGaussianPolicy, MathError> {
    let p = setting.policy();
    let features = Features::new(&p.features, setting.context_dim())?;
    let mean = crate::config::expand(&p.initial_mean, p.theta_dim);
    LinearGaussianPolicy::initial(features, &mean, p.initial_variance)
}

/// The policy role: samples parameters.
#[derive(Debug, Clone)]
pub struct PolicyRole {
    seed: u64,
    retries: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    policy: LinearGaussianPolicy,
}

impl PolicyRole {
    /// The policy role of `setting` for run `seed`, at `pi_0`.
    pub fn new(setting: &Setting, seed: u64) -> Result<Self, MathError> {
        let (lower, upper) = setting.theta_bounds();
        Ok(Self {
            seed,
            retries: setting.policy().sampling_retries,
            lower,
            upper,
            policy: initial_policy(setting)?,
        })
    }

    /// The request for episode `episode` of `iteration` in `context`: `theta` from the
    /// stream (seed, theta, iteration, episode), within the theta bounds.
    pub fn request(&self, iteration: i64, episode: u32, context: &[f64]) -> EpisodeRequest {
        let mut rng = stream(self.seed, Stream::Theta, iteration, u64::from(episode));
        let theta =
            self.policy
                .sample_within(&mut rng, context, &self.lower, &self.upper, self.retries);
        EpisodeRequest {
            iteration,
            episode,
            context: context.to_vec(),
            theta: theta.iter().copied().collect(),
        }
    }

    /// One request per context of the batch.
    pub fn requests(&self, batch: &ContextBatch) -> Vec<EpisodeRequest> {
        batch
            .contexts
            .iter()
            .enumerate()
            .map(|(e, c)| self.request(batch.iteration, e as u32, c))
            .collect()
    }

    /// The current policy.
    pub fn policy(&self) -> &LinearGaussianPolicy {
        &self.policy
    }

    /// Adopts the policy an update produced.
    pub fn adopt(&mut self, policy: LinearGaussianPolicy) {
        self.policy = policy;
    }
}

/// The environment role: executes episodes.
#[derive(Debug, Clone)]
pub struct EnvironmentRole {
    env: Arc<dyn Environment>,
    seed: u64,
}

impl EnvironmentRole {
    /// Wraps an environment for run `seed`.
    pub fn new(env: Arc<dyn Environment>, seed: u64) -> Self {
        Self { env, seed }
    }

    /// The environment.
    pub fn env(&self) -> &Arc<dyn Environment> {
        &self.env
    }

    /// Executes one episode with the noise stream (seed, episode, iteration, episode).
    pub fn execute(&self, req: &EpisodeRequest) -> Result<EpisodeResult, EnvError> {
        let mut rng = stream(
            self.seed,
            Stream::Episode,
            req.iteration,
            u64::from(req.episode),
        );
        let Outcome { reward, success } =
            self.env.rollout(&req.context, &req.theta, &mut rng, None)?;
        if !reward.is_finite() {
            return Err(EnvError::Diverged(format!(
                "iteration {} episode {}: reward {reward}",
                req.iteration, req.episode
            )));
        }
        Ok(EpisodeResult {
            iteration: req.iteration,
            episode: req.episode,
            reward,
            success,
        })
    }

    /// Executes requests on this thread and on any free helper ([`Helpers::map`]); results
    /// in request order.
    pub fn execute_all<'env>(
        &'env self,
        requests: Arc<Vec<EpisodeRequest>>,
        helpers: &Helpers<'env>,
    ) -> Result<Vec<EpisodeResult>, EnvError> {
        helpers.map(requests, move |r| self.execute(r))
    }
}

/// Maps `f` over `items` on up to `workers` threads, keeping the order of `items`: the first
/// share on the calling thread, each other share on a thread of its own. The first error
/// in item order is returned.
pub fn parallel_map<T: Sync, R: Send, E: Send>(
    items: &[T],
    workers: usize,
    f: impl Fn(&T) -> Result<R, E> + Sync,
) -> Result<Vec<R>, E> {
    let workers = workers.max(1).min(items.len().max(1));
    if workers == 1 {
        return items.iter().map(&f).collect();
    }
    let chunk = items.len().div_ceil(workers);
    std::thread::scope(|s| {
        let mut shares = items.chunks(chunk);
        let first = shares.next().unwrap_or_default();
        let handles: Vec<_> = shares
            .map(|part| s.spawn(|| part.iter().map(&f).collect::<Result<Vec<R>, E>>()))
            .collect();
        let mut out = Vec::with_capacity(items.len());
        for item in first {
            out.push(f(item)?);
        }
        for h in handles {
            out.extend(h.join().expect("episode worker panicked")?);
        }
        Ok(out)
    })
}

/// The evaluation protocol: fixed contexts from the target distribution, drawn with the
/// evaluation seed; theta sampled from the policy and, separately, its mean.
#[derive(Debug, Clone)]
pub struct Evaluator {
    env: Arc<dyn Environment>,
    seed: u64,
    contexts: Vec<Vec<f64>>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    retries: usize,
}

impl Evaluator {
    /// The evaluator of `setting`.
    pub fn new(setting: &Setting, env: Arc<dyn Environment>) -> Self {
        let e = &setting.update().evaluation;
        let target = setting.target_context();
        let c = setting.curriculum();
        let mut rng = stream(e.seed, Stream::EvalContexts, 0, 0);
        let contexts = (0..e.contexts)
            .map(|_| {
                target
                    .sample_within(
                        &mut rng,
                        &c.context.lower,
                        &c.context.upper,
                        c.sampling_retries,
                    )
                    .iter()
                    .copied()
                    .collect()
            })
            .collect();
        let (lower, upper) = setting.theta_bounds();
        Self {
            env,
            seed: e.seed,
            contexts,
            lower,
            upper,
            retries: setting.policy().sampling_retries,
        }
    }

    /// The evaluation contexts.
    pub fn contexts(&self) -> &[Vec<f64>] {
        &self.contexts
    }

    /// Evaluates `policy` after update `iteration` on `workers` threads.
    pub fn evaluate(
        &self,
        policy: &LinearGaussianPolicy,
        iteration: i64,
        workers: usize,
    ) -> Result<EvalStats, EnvError> {
        Ok(self.evaluate_traced(policy, iteration, workers, 0)?.0)
    }

    /// [`Evaluator::evaluate`], also tracing the sampled episodes of the first `traced`
    /// contexts ([`Environment::rollout_traced`], the same outcomes, so the statistics do not
    /// change).
    pub fn evaluate_traced(
        &self,
        policy: &LinearGaussianPolicy,
        iteration: i64,
        workers: usize,
        traced: usize,
    ) -> Result<(EvalStats, Vec<TracedEpisode>), EnvError> {
        let idx: Vec<usize> = (0..self.contexts.len()).collect();
        let outcomes = parallel_map(&idx, workers, |&k| {
            let c = &self.contexts[k];
            let mut rng = stream(self.seed, Stream::EvalEpisode, iteration, k as u64);
            let theta = policy.sample_within(&mut rng, c, &self.lower, &self.upper, self.retries);
            let mut noise = stream(self.seed, Stream::EvalNoise, iteration, k as u64);
            let (sampled, trace) = if k < traced {
                let (o, trace) = self.env.rollout_traced(c, theta.as_slice(), &mut noise)?;
                let episode = TracedEpisode {
                    episode: k,
                    context: c.clone(),
                    theta: theta.as_slice().to_vec(),
                    outcome: o,
                    trace,
                };
                (o, Some(episode))
            } else {
                (
                    self.env.rollout(c, theta.as_slice(), &mut noise, None)?,
                    None,
                )
            };
            let mut greedy_theta = policy.mean(c);
            for ((v, lo), hi) in greedy_theta.iter_mut().zip(&self.lower).zip(&self.upper) {
                *v = v.clamp(*lo, *hi);
            }
            let mut noise = stream(self.seed, Stream::EvalNoise, iteration, k as u64);
            let greedy = self
                .env
                .rollout(c, greedy_theta.as_slice(), &mut noise, None)?;
            Ok::<_, EnvError>((sampled, greedy, trace))
        })?;
        let n = outcomes.len() as f64;
        let stats = EvalStats {
            reward: outcomes.iter().map(|(s, _, _)| s.reward).sum::<f64>() / n,
            success: outcomes.iter().filter(|(s, _, _)| s.success).count() as f64 / n,
            greedy_success: outcomes.iter().filter(|(_, g, _)| g.success).count() as f64 / n,
        };
        let traces = outcomes.into_iter().filter_map(|(_, _, t)| t).collect();
        Ok((stats, traces))
    }
}

/// One iteration's samples in the buffer, with their value features cached.
#[derive(Debug, Clone)]
struct Batch {
    contexts: Vec<Vec<f64>>,
    thetas: Vec<Vec<f64>>,
    rewards: Vec<f64>,
    value_features: DMatrix<f64>,
    /// `Phi^T Phi` of `value_features` ([`crate::dual::gram`]).
    gram: DMatrix<f64>,
}

/// What one algorithm's update produced, before the summary is made of it.
#[derive(Debug)]
struct Fit {
    alpha: f64,
    dual: DualSolution,
    policy: LinearGaussianPolicy,
    context: Gaussian,
    policy_weights: Vec<f64>,
    context_weights: Vec<f64>,
    refit: RefitOutcome,
    /// A chapter 7 variant's state for its next update.
    extension: Option<ExtensionState>,
}

/// The update role: the learner.
#[derive(Debug, Clone)]
pub struct UpdateRole {
    algorithm: Algorithm,
    episodes: usize,
    theta_dim: usize,
    context_dim: usize,
    epsilon: f64,
    buffer_len: usize,
    refit: crate::config::RefitMode,
    policy_ridge: f64,
    value_ridge: f64,
    alpha: crate::alpha::AlphaSchedule,
    /// The authors' context variance floor (SPRL), if the setting has one.
    context_variance_floor: Option<crate::config::VarianceFloor>,
    value_features: Features,
    target: Gaussian,
    /// `E_mu[phi(c)]` for C-REPS.
    feature_mean: DVector<f64>,
    policy: LinearGaussianPolicy,
    context: Gaussian,
    buffer: VecDeque<Batch>,
    /// The previous dual solution, the start of the next minimisation.
    last_dual: Option<crate::dual::DualSolution>,
    /// `sprl-kl-bound` and `sprl-wasserstein`: their parameters, the run's seed and the
    /// context box (the target samples of A.7), and their state after the last update.
    target_bound: Option<crate::threshold::TargetBoundParams>,
    wasserstein: Option<crate::wasserstein::WassersteinParams>,
    seed: u64,
    context_bounds: (Vec<f64>, Vec<f64>),
    sampling_retries: usize,
    last_extension: Option<ExtensionState>,
}

impl UpdateRole {
    /// The update role of `setting` for run `seed`, at `pi_0` and `mu~_0`.
    pub fn new(setting: &Setting, seed: u64) -> Result<Self, MathError> {
        let u = setting.update();
        let d = setting.context_dim();
        let value_features = Features::new(&u.value_features, d)?;
        let target = setting.target_context();
        // C-REPS: mean features over 10 N contexts from the target (the authors' estimate).
        let n_mean = 10 * setting.curriculum().episodes_per_iteration;
        let mut rng = stream(seed, Stream::FeatureMean, 0, 0);
        let c = &setting.curriculum().context;
        let samples: Vec<Vec<f64>> = (0..n_mean)
            .map(|_| {
                target
                    .sample_within(
                        &mut rng,
                        &c.lower,
                        &c.upper,
                        setting.curriculum().sampling_retries,
                    )
                    .iter()
                    .copied()
                    .collect()
            })
            .collect();
        let feature_mean = value_features
            .matrix(samples.iter().map(Vec::as_slice))
            .row_mean()
            .transpose();
        Ok(Self {
            algorithm: u.algorithm,
            episodes: setting.curriculum().episodes_per_iteration,
            theta_dim: setting.policy().theta_dim,
            context_dim: d,
            epsilon: u.epsilon,
            buffer_len: u.buffer_iterations,
            refit: u.refit,
            policy_ridge: u.policy_ridge,
            value_ridge: u.value_ridge,
            alpha: u.alpha.clone(),
            context_variance_floor: u.context_variance_floor.clone(),
            value_features,
            target,
            feature_mean,
            policy: initial_policy(setting)?,
            context: initial_context(setting),
            buffer: VecDeque::new(),
            last_dual: None,
            target_bound: u.target_bound.clone(),
            wasserstein: u.wasserstein.clone(),
            seed,
            context_bounds: (c.lower.clone(), c.upper.clone()),
            sampling_retries: setting.curriculum().sampling_retries,
            last_extension: None,
        })
    }

    /// Changes the KL bound from the next update on (a run-time parameter change).
    pub fn set_epsilon(&mut self, epsilon: f64) {
        self.epsilon = epsilon;
    }

    /// Changes the alpha schedule from the next update on.
    pub fn set_alpha_schedule(&mut self, alpha: crate::alpha::AlphaSchedule) {
        self.alpha = alpha;
    }

    /// The policy the next samples are drawn from.
    pub fn policy(&self) -> &LinearGaussianPolicy {
        &self.policy
    }

    /// The context distribution the next samples are drawn from.
    pub fn context(&self) -> &Gaussian {
        &self.context
    }

    fn check(
        &self,
        iteration: i64,
        requests: &[EpisodeRequest],
        results: &[EpisodeResult],
    ) -> Result<(), UpdateError> {
        let bad = |reason: String| UpdateError::BadBatch { iteration, reason };
        if requests.len() != self.episodes || results.len() != self.episodes {
            return Err(bad(format!(
                "{} requests and {} results, expected {} episodes",
                requests.len(),
                results.len(),
                self.episodes
            )));
        }
        for (k, (q, r)) in requests.iter().zip(results).enumerate() {
            if q.iteration != iteration || r.iteration != iteration {
                return Err(bad(format!(
                    "episode {k} belongs to iteration {} / {}",
                    q.iteration, r.iteration
                )));
            }
            if q.episode as usize != k || r.episode as usize != k {
                return Err(bad(format!(
                    "episode {k} is numbered {} / {}",
                    q.episode, r.episode
                )));
            }
            if q.context.len() != self.context_dim {
                return Err(bad(format!(
                    "episode {k}: context has {} entries, expected {}",
                    q.context.len(),
                    self.context_dim
                )));
            }
            if q.theta.len() != self.theta_dim {
                return Err(bad(format!(
                    "episode {k}: theta has {} entries, expected {}",
                    q.theta.len(),
                    self.theta_dim
                )));
            }
            if !r.reward.is_finite() {
                return Err(bad(format!("episode {k}: reward is {}", r.reward)));
            }
        }
        Ok(())
    }

    /// Takes the episodes of `iteration` (sorted by episode). Negative iterations only
    /// pre-fill the buffer and return `None`; others run the update.
    pub fn ingest(
        &mut self,
        iteration: i64,
        requests: &[EpisodeRequest],
        results: &[EpisodeResult],
    ) -> Result<Option<UpdateResult>, UpdateError> {
        self.check(iteration, requests, results)?;
        let contexts: Vec<Vec<f64>> = requests.iter().map(|q| q.context.clone()).collect();
        let value_features = self
            .value_features
            .matrix(contexts.iter().map(Vec::as_slice));
        self.buffer.push_back(Batch {
            thetas: requests.iter().map(|q| q.theta.clone()).collect(),
            rewards: results.iter().map(|r| r.reward).collect(),
            contexts,
            gram: crate::dual::gram(&value_features),
            value_features,
        });
        while self.buffer.len() > self.buffer_len {
            self.buffer.pop_front();
        }
        if iteration < 0 {
            return Ok(None);
        }
        let mean_reward = results.iter().map(|r| r.reward).sum::<f64>() / results.len() as f64;
        let success_rate =
            results.iter().filter(|r| r.success).count() as f64 / results.len() as f64;
        self.update(iteration, mean_reward, success_rate)
            .map(Some)
            .map_err(|source| UpdateError::Math { iteration, source })
    }

    fn update(
        &mut self,
        iteration: i64,
        mean_reward: f64,
        success_rate: f64,
    ) -> Result<UpdateResult, MathError> {
        let m: usize = self.buffer.iter().map(|b| b.rewards.len()).sum();
        let f = self.value_features.dim();
        let mut phi = DMatrix::zeros(m, f);
        let mut row = 0;
        for b in &self.buffer {
            phi.rows_mut(row, b.rewards.len())
                .copy_from(&b.value_features);
            row += b.rewards.len();
        }
        let rewards: Vec<f64> = self
            .buffer
            .iter()
            .flat_map(|b| b.rewards.iter().copied())
            .collect();
        let contexts: Vec<&[f64]> = self
            .buffer
            .iter()
            .flat_map(|b| b.contexts.iter().map(Vec::as_slice))
            .collect();
        let thetas: Vec<&[f64]> = self
            .buffer
            .iter()
            .flat_map(|b| b.thetas.iter().map(Vec::as_slice))
            .collect();
        let buffer_mean_reward = rewards.iter().sum::<f64>() / m as f64;
        let samples = PolicySamples::new(&self.policy, &contexts, &thetas);
        let Fit {
            alpha,
            dual: sol,
            policy,
            context,
            policy_weights: wp,
            context_weights: wm,
            refit,
            extension,
        } = match self.algorithm {
            Algorithm::Creps => self.fit_creps(&rewards, &phi, &samples)?,
            _ => self.fit_self_paced(
                iteration,
                &rewards,
                &phi,
                &contexts,
                &samples,
                buffer_mean_reward,
            )?,
        };
        self.last_dual = Some(sol.clone());
        self.last_extension = extension;
        let d = context.dim();
        let summary = IterationSummary {
            iteration,
            alpha,
            eta_p: sol.eta_p,
            eta_mu: sol.eta_mu,
            mean_reward,
            success_rate,
            buffer_mean_reward,
            dual_value: sol.value,
            dual_iterations: sol.iterations,
            policy_weights_kl: weights_kl(&wp),
            context_weights_kl: (!wm.is_empty()).then(|| weights_kl(&wm)),
            refit,
            kl_to_target: context.kl(&self.target),
            context_entropy: context.entropy(),
            policy_entropy: policy.entropy(),
            context_mean: context.mean().iter().copied().collect(),
            context_cov: (0..d * d)
                .map(|k| context.covariance()[(k / d, k % d)])
                .collect(),
            eval: None,
        };
        self.policy = policy.clone();
        self.context = context.clone();
        Ok(UpdateResult {
            iteration,
            policy,
            context,
            summary,
            policy_weights: wp,
            context_weights: wm,
        })
    }

    fn refit_params(&self) -> RefitParams {
        RefitParams {
            mode: self.refit,
            epsilon: self.epsilon,
            ridge: self.policy_ridge,
        }
    }

    /// `Phi^T Phi` of the buffer's value features: the sum of its batches'.
    fn buffer_gram(&self) -> DMatrix<f64> {
        let f = self.value_features.dim();
        self.buffer
            .iter()
            .fold(DMatrix::zeros(f, f), |sum, b| sum + &b.gram)
    }

    /// C-REPS: the dual on the buffer, then the policy refit; the context distribution stays.
    fn fit_creps(
        &self,
        rewards: &[f64],
        phi: &DMatrix<f64>,
        samples: &PolicySamples,
    ) -> Result<Fit, MathError> {
        let dual = CrepsDual::new(
            rewards,
            phi,
            self.feature_mean.clone(),
            self.epsilon,
            self.value_ridge,
        )?;
        let sol = dual.solve_from(self.last_dual.as_ref())?;
        let wp = sol.policy_weights.clone();
        let (policy, refit) = refit_policy(&self.policy, samples, &wp, self.refit_params())?;
        Ok(Fit {
            alpha: 0.0,
            dual: sol,
            policy,
            context: self.context.clone(),
            policy_weights: wp,
            context_weights: Vec::new(),
            refit,
            extension: None,
        })
    }

    /// SPRL: alpha, the dual (4.15) on the buffer, the joint refit, then the authors'
    /// context variance floor if the setting has one. `sprl-kl-bound` and
    /// `sprl-wasserstein` differ in the dual step only ([`crate::extension_step`]).
    fn fit_self_paced(
        &self,
        iteration: i64,
        rewards: &[f64],
        phi: &DMatrix<f64>,
        contexts: &[&[f64]],
        samples: &PolicySamples,
        buffer_mean_reward: f64,
    ) -> Result<Fit, MathError> {
        let m = rewards.len();
        let target = self.target.log_pdf_many(contexts.iter().copied());
        let current = self.context.log_pdf_many(contexts.iter().copied());
        let log_ratio: Vec<f64> = target.iter().zip(&current).map(|(t, c)| t - c).collect();
        let kl_estimate = -log_ratio.iter().sum::<f64>() / m as f64;
        let inputs = DualInputs {
            iteration,
            rewards,
            phi,
            contexts,
            log_ratio: &log_ratio,
            kl_estimate,
            buffer_mean_reward,
            epsilon: self.epsilon,
            value_ridge: self.value_ridge,
            last_dual: self.last_dual.as_ref(),
            last: self.last_extension.as_ref(),
        };
        let (alpha, sol, extension) = match self.algorithm {
            Algorithm::SprlKlBound => {
                let params = self.target_bound.as_ref().expect("validated setting");
                let step = kl_bound_step(params, &inputs)?;
                (step.alpha, step.dual, Some(step.state))
            }
            Algorithm::SprlWasserstein => {
                let params = self.wasserstein.as_ref().expect("validated setting");
                let plan = PlanInputs {
                    target: &self.target,
                    current: &self.context,
                    value_features: &self.value_features,
                    bounds: (&self.context_bounds.0, &self.context_bounds.1),
                    retries: self.sampling_retries,
                    seed: self.seed,
                };
                let step = wasserstein_step(params, &inputs, &plan)?;
                (step.alpha, step.dual, Some(step.state))
            }
            _ => {
                let alpha = self.alpha.alpha(iteration, buffer_mean_reward, kl_estimate);
                let dual = SprlDual::new(
                    rewards,
                    phi,
                    &log_ratio,
                    alpha,
                    self.epsilon,
                    self.value_ridge,
                )?
                .with_gram(self.buffer_gram());
                (alpha, dual.solve_from(self.last_dual.as_ref())?, None)
            }
        };
        let (wp, wm) = (sol.policy_weights.clone(), sol.context_weights.clone());
        let ctx: Vec<DVector<f64>> = contexts
            .iter()
            .map(|c| DVector::from_column_slice(c))
            .collect();
        let joint = JointSamples {
            policy: samples,
            contexts: &ctx,
            policy_weights: &wp,
            context_weights: &wm,
        };
        let JointRefit {
            policy,
            context,
            outcome: refit,
        } = refit_joint(&self.policy, &self.context, &joint, self.refit_params())?;
        // The authors' floor: only while this update's KL estimate is above the
        // threshold (run_experiment.py, `sprl_iteration_function`).
        let context = match &self.context_variance_floor {
            Some(f) if kl_estimate > f.kl_threshold => {
                crate::refit::floor_variances(&context, &f.lower)?.0
            }
            _ => context,
        };
        Ok(Fit {
            alpha,
            dual: sol,
            policy,
            context,
            policy_weights: wp,
            context_weights: wm,
            refit,
            extension,
        })
    }
}
