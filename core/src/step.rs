//! One learner step: the update role and the evaluator of a run behind one call, with the
//! run's iteration range and the check that the environment fits the setting. The
//! in-process runner ([`crate::runner`]) and the DDS update node drive the same step; each
//! only gathers an iteration's episodes its own way.

use std::ops::Range;
use std::sync::Arc;

use crate::config::{EvaluationParams, Setting, UpdateParams};
use crate::env::{EnvError, Environment};
use crate::error::MathError;
use crate::markers::{Marker, MarkerBuilder, TRACED_EPISODES};
use crate::policy::LinearGaussianPolicy;
use crate::roles::{
    EpisodeRequest, EpisodeResult, EvalStats, Evaluator, UpdateError, UpdateResult, UpdateRole,
};
use crate::scene::{EvaluationTraces, TracedEpisode};

/// Why the learner could not be made or could not step.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    /// The setting does not fit the environment.
    #[error("setting `{setting}`: {reason}")]
    Mismatch {
        /// Setting name.
        setting: String,
        /// What does not fit.
        reason: String,
    },
    /// The initial distributions are invalid.
    #[error(transparent)]
    Math(#[from] MathError),
    /// An update failed.
    #[error(transparent)]
    Update(#[from] UpdateError),
    /// An evaluation episode could not be executed.
    #[error("iteration {iteration}: {source}")]
    Evaluation {
        /// Iteration.
        iteration: i64,
        /// The cause.
        source: EnvError,
    },
}

/// The iterations of a run of `setting`: the pre-fill batches (negative, when
/// `update.prefill_buffer` is set: `buffer_iterations - 1` of them) and then
/// `update.iterations` updates from 0 on.
pub fn iterations(setting: &Setting) -> Range<i64> {
    let u = setting.update();
    let prefill = if u.prefill_buffer {
        u.buffer_iterations as i64 - 1
    } else {
        0
    };
    -prefill..u.iterations as i64
}

/// Checks that `env` takes the contexts and the policy parameters of `setting`.
pub fn check_dimensions(setting: &Setting, env: &dyn Environment) -> Result<(), StepError> {
    let mismatch = |reason: String| StepError::Mismatch {
        setting: setting.name().to_string(),
        reason,
    };
    if env.context_dim() != setting.context_dim() {
        return Err(mismatch(format!(
            "the context has {} dimensions, environment `{}` expects {}",
            setting.context_dim(),
            env.name(),
            env.context_dim()
        )));
    }
    if env.theta_dim() != setting.policy().theta_dim {
        return Err(mismatch(format!(
            "policy.theta_dim = {}, environment `{}` expects {}",
            setting.policy().theta_dim,
            env.name(),
            env.theta_dim()
        )));
    }
    Ok(())
}

/// The learner of one run: takes each iteration's episodes, updates, and evaluates the new
/// policy when the evaluation protocol says so.
#[derive(Debug, Clone)]
pub struct Learner {
    update: UpdateRole,
    evaluator: Arc<Evaluator>,
    evaluation: EvaluationParams,
    iterations: Range<i64>,
    workers: usize,
    traced: usize,
    traces: Option<EvaluationTraces>,
    markers: Option<MarkerBuilder>,
}

/// The evaluation of one update's policy, taken out of the [`Learner`]
/// ([`Learner::evaluation`]) to run on any thread.
#[derive(Debug)]
pub struct Evaluation {
    evaluator: Arc<Evaluator>,
    policy: LinearGaussianPolicy,
    iteration: i64,
    workers: usize,
    traced: usize,
}

/// What an [`Evaluation`] found, for [`Learner::take_evaluation`].
#[derive(Debug)]
pub struct Evaluated {
    iteration: i64,
    stats: EvalStats,
    episodes: Vec<TracedEpisode>,
}

impl Evaluation {
    /// Runs the evaluation episodes ([`Evaluator::evaluate_traced`]).
    pub fn run(self) -> Result<Evaluated, StepError> {
        let iteration = self.iteration;
        let (stats, episodes) = self
            .evaluator
            .evaluate_traced(&self.policy, iteration, self.workers, self.traced)
            .map_err(|source| StepError::Evaluation { iteration, source })?;
        Ok(Evaluated {
            iteration,
            stats,
            episodes,
        })
    }
}

impl Learner {
    /// The learner of a new run of `setting` with `seed` on `env`, evaluating on `workers`
    /// threads (results do not depend on it).
    pub fn new(
        setting: &Setting,
        env: Arc<dyn Environment>,
        seed: u64,
        workers: usize,
    ) -> Result<Self, StepError> {
        Self::resumed(setting, env, UpdateRole::new(setting, seed)?, workers)
    }

    /// The learner of a run of `setting` continued with `update`, the update role of the same
    /// setting and seed after the updates so far.
    pub fn resumed(
        setting: &Setting,
        env: Arc<dyn Environment>,
        update: UpdateRole,
        workers: usize,
    ) -> Result<Self, StepError> {
        check_dimensions(setting, env.as_ref())?;
        Ok(Self {
            update,
            evaluator: Arc::new(Evaluator::new(setting, env)),
            evaluation: setting.update().evaluation.clone(),
            iterations: iterations(setting),
            workers,
            traced: 0,
            traces: None,
            markers: None,
        })
    }

    /// The run's iterations ([`iterations`]).
    pub fn iterations(&self) -> Range<i64> {
        self.iterations.clone()
    }

    /// Takes the episodes of `iteration` (sorted by episode). A pre-fill iteration only fills
    /// the buffer and returns `None`; an update returns its result, its summary carrying the
    /// evaluation when one is due.
    pub fn step(
        &mut self,
        iteration: i64,
        requests: &[EpisodeRequest],
        results: &[EpisodeResult],
    ) -> Result<Option<UpdateResult>, StepError> {
        let Some(mut out) = self.update(iteration, requests, results)? else {
            return Ok(None);
        };
        self.evaluate(&mut out)?;
        Ok(Some(out))
    }

    /// The first half of [`Learner::step`]: the update alone, its summary without the
    /// evaluation. A driver may publish the new policy before [`Learner::evaluate`], so that
    /// the next iteration's episodes run while the policy is evaluated; the outcome is the
    /// same.
    pub fn update(
        &mut self,
        iteration: i64,
        requests: &[EpisodeRequest],
        results: &[EpisodeResult],
    ) -> Result<Option<UpdateResult>, StepError> {
        Ok(self.update.ingest(iteration, requests, results)?)
    }

    /// The second half of [`Learner::step`]: evaluates `update`'s policy into its summary when
    /// the evaluation protocol says so.
    pub fn evaluate(&mut self, update: &mut UpdateResult) -> Result<(), StepError> {
        if let Some(evaluation) = self.evaluation(update, self.workers) {
            let evaluated = evaluation.run()?;
            self.take_evaluation(update, evaluated);
        }
        Ok(())
    }

    /// [`Learner::evaluate`] taken apart, so that a driver can run the evaluation on another
    /// thread while the learner goes on with the next update: the evaluation of `update`'s
    /// policy on `workers` threads, `None` when the protocol does not ask for one after
    /// `update`. Its outcome goes back with [`Learner::take_evaluation`], before the markers
    /// of `update` are drawn; it does not depend on anything the learner does meanwhile.
    pub fn evaluation(&self, update: &UpdateResult, workers: usize) -> Option<Evaluation> {
        let iteration = update.iteration;
        self.evaluation
            .due(iteration, self.iterations.end)
            .then(|| Evaluation {
                evaluator: self.evaluator.clone(),
                policy: update.policy.clone(),
                iteration,
                workers,
                traced: self.traced,
            })
    }

    /// Puts what [`Evaluation::run`] found into `update`'s summary (and keeps its traced
    /// episodes for the markers).
    pub fn take_evaluation(&mut self, update: &mut UpdateResult, evaluated: Evaluated) {
        debug_assert_eq!(evaluated.iteration, update.iteration);
        update.summary.eval = Some(evaluated.stats);
        if self.traced > 0 {
            self.traces = Some(EvaluationTraces {
                iteration: evaluated.iteration,
                episodes: evaluated.episodes,
            });
        }
    }

    /// From the next update on, draws each update's markers with `builder`
    /// ([`Learner::markers`]) and traces the sampled episodes of the first
    /// [`TRACED_EPISODES`] evaluation contexts for them. The evaluation's outcomes and so
    /// every metric stay the same.
    pub fn draw_markers(&mut self, builder: MarkerBuilder) {
        self.traced = TRACED_EPISODES;
        self.markers = Some(builder);
    }

    /// The markers after `update`, the update of the iteration whose episodes were
    /// `requests` (its sampled contexts), with the latest traced evaluation; `None` unless
    /// [`Learner::draw_markers`] was called.
    pub fn markers(
        &self,
        update: &UpdateResult,
        requests: &[EpisodeRequest],
    ) -> Option<Vec<Marker>> {
        let builder = self.markers.as_ref()?;
        let contexts: Vec<Vec<f64>> = requests.iter().map(|r| r.context.clone()).collect();
        Some(builder.build(update, &contexts, self.traces.as_ref()))
    }

    /// Takes the parameters that may change while a run goes on (the KL bound and the alpha
    /// schedule) from `update`, for the updates from the next on.
    pub fn retune(&mut self, update: &UpdateParams) {
        self.update.set_epsilon(update.epsilon);
        self.update.set_alpha_schedule(update.alpha.clone());
    }
}
