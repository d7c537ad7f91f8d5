//! The in-process graph: the four roles connected by a bus that hands each message to its
//! receivers in a fixed order, and to an observer (progress display, metrics files, the
//! MCAP recorder). The DDS transport replaces only the bus.

use std::sync::Arc;

use crate::config::Setting;
use crate::env::{EnvError, Environment};
use crate::error::MathError;
use crate::roles::{
    ContextBatch, Curriculum, EnvironmentRole, EpisodeRequest, EpisodeResult, Evaluator,
    PolicyRole, UpdateError, UpdateResult, UpdateRole,
};

/// A message on the bus, with the topic it travels on in the DDS graph.
#[derive(Debug, Clone, Copy)]
pub enum BusMessage<'a> {
    /// `contexts`: curriculum -> policy.
    Contexts(&'a ContextBatch),
    /// `episode_requests`: policy -> environment, update.
    Request(&'a EpisodeRequest),
    /// `episode_results`: environment -> update.
    Result(&'a EpisodeResult),
    /// `policy`, `context_distribution`, `iteration_summary`: update -> curriculum, policy.
    Update(&'a UpdateResult),
}

impl BusMessage<'_> {
    /// Relative topic name of the message in the DDS graph.
    pub fn topic(&self) -> &'static str {
        match self {
            BusMessage::Contexts(_) => "contexts",
            BusMessage::Request(_) => "episode_requests",
            BusMessage::Result(_) => "episode_results",
            BusMessage::Update(_) => "update",
        }
    }
}

/// Options of a run that are not part of the setting.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// The run's seed.
    pub seed: u64,
    /// Threads for episodes and evaluation (results do not depend on it).
    pub workers: usize,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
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
    /// An episode could not be executed.
    #[error("iteration {iteration}: {source}")]
    Env {
        /// Iteration.
        iteration: i64,
        /// The cause.
        source: EnvError,
    },
    /// An update failed.
    #[error(transparent)]
    Update(#[from] UpdateError),
    /// The observer asked to stop (e.g. writing a file failed).
    #[error("{0}")]
    Observer(String),
}

/// The end state of a run.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The last update (final policy, context distribution, summary).
    pub last: UpdateResult,
}

/// Runs the graph in one process: pre-fills the buffer, then `iterations` updates. Every
/// message and every completed iteration (its summary carries the evaluation) go to
/// `observe`; an `Err` from it stops the run.
pub fn train(
    setting: &Setting,
    env: Arc<dyn Environment>,
    options: RunOptions,
    observe: &mut dyn FnMut(BusMessage<'_>) -> Result<(), String>,
) -> Result<TrainOutcome, TrainError> {
    train_from(setting, env, options, None, observe)
}

/// Where a continued run picks up: the update role after the update of `last.iteration`
/// (its buffer and the dual solution it warm-starts from) and that update's output, which
/// the curriculum and policy roles adopt.
#[derive(Debug, Clone)]
pub struct ResumeState {
    /// The update role as it was after `last` (made for the same setting and seed).
    pub update: UpdateRole,
    /// The last completed update.
    pub last: UpdateResult,
}

/// Like [`train`], but with `resume` starts at iteration `resume.last.iteration + 1` from a
/// restored state; the curriculum and policy roles adopt `resume.last`'s distributions (their
/// randomness is keyed by seed and iteration, so they need nothing else). With the update role
/// of the same setting and seed after the same updates, the iterations that follow are those
/// of the uninterrupted run bit for bit. A `resume` at or past the last iteration runs nothing
/// and returns its `last`.
pub fn train_from(
    setting: &Setting,
    env: Arc<dyn Environment>,
    options: RunOptions,
    resume: Option<ResumeState>,
    observe: &mut dyn FnMut(BusMessage<'_>) -> Result<(), String>,
) -> Result<TrainOutcome, TrainError> {
    let mismatch = |reason: String| TrainError::Mismatch {
        setting: setting.name.clone(),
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
    if env.theta_dim() != setting.policy.theta_dim {
        return Err(mismatch(format!(
            "policy.theta_dim = {}, environment `{}` expects {}",
            setting.policy.theta_dim,
            env.name(),
            env.theta_dim()
        )));
    }
    let seed = options.seed;
    let mut curriculum = Curriculum::new(setting, seed);
    let mut policy = PolicyRole::new(setting, seed)?;
    let environment = EnvironmentRole::new(env.clone(), seed);
    let evaluator = Evaluator::new(setting, env);
    let u = &setting.update;
    let prefill = if u.prefill_buffer {
        u.buffer_iterations as i64 - 1
    } else {
        0
    };
    let iterations = u.iterations as i64;
    let stop = TrainError::Observer;
    let (mut update, first, mut last) = match resume {
        None => (UpdateRole::new(setting, seed)?, -prefill, None),
        Some(ResumeState { update, last }) => {
            curriculum.adopt(last.context.clone());
            policy.adopt(last.policy.clone());
            (update, last.iteration + 1, Some(last))
        }
    };
    for iteration in first..iterations {
        let batch = curriculum.sample(iteration);
        observe(BusMessage::Contexts(&batch)).map_err(stop)?;
        let requests = policy.requests(&batch);
        for r in &requests {
            observe(BusMessage::Request(r)).map_err(stop)?;
        }
        let results = environment
            .execute_all(&requests, options.workers)
            .map_err(|source| TrainError::Env { iteration, source })?;
        for r in &results {
            observe(BusMessage::Result(r)).map_err(stop)?;
        }
        let Some(mut out) = update.ingest(iteration, &requests, &results)? else {
            continue;
        };
        if u.evaluation.due(iteration, iterations) {
            out.summary.eval = Some(
                evaluator
                    .evaluate(&out.policy, iteration, options.workers)
                    .map_err(|source| TrainError::Env { iteration, source })?,
            );
        }
        observe(BusMessage::Update(&out)).map_err(stop)?;
        curriculum.adopt(out.context.clone());
        policy.adopt(out.policy.clone());
        last = Some(out);
    }
    Ok(TrainOutcome {
        last: last.expect("at least one iteration (validated)"),
    })
}
