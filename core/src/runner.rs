//! The in-process driver: the four roles connected by a bus that hands each message to its
//! receivers in a fixed order, and to a [`Sink`] (progress display, run directory, the MCAP
//! recorder). The learner is the [`Learner`] the DDS update node drives too; the DDS
//! transport replaces only the bus.

use std::sync::Arc;

use crate::bus::BusMessage;
use crate::config::Setting;
use crate::env::{EnvError, Environment};
use crate::helper::{Helpers, Slot};
use crate::markers::MarkerBuilder;
use crate::roles::{
    Curriculum, EnvironmentRole, EpisodeRequest, PolicyRole, UpdateResult, UpdateRole,
};
use crate::scene::Scenery;
use crate::sink::{Sink, SinkError};
use crate::step::{Evaluated, Learner, StepError};

/// Options of a run that are not part of the setting.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The run's seed.
    pub seed: u64,
    /// Threads for episodes and evaluation (results do not depend on it). From 2 on, the run
    /// keeps `workers - 1` helper threads ([`crate::helper`]) that share each iteration's
    /// episodes with the calling thread and run each update's evaluation (with half of the
    /// workers) beside the next iteration's episodes and update; between jobs they spin for
    /// a few milliseconds instead of sleeping, so a run keeps its cores busy.
    pub workers: usize,
    /// The geometry of the environment's tasks, for the markers of each update (sent to the
    /// sink as [`BusMessage::Markers`] when the setting's `update.markers` is on); `None`:
    /// no markers.
    pub scenery: Option<Arc<dyn Scenery>>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The learner could not be made or could not step (a mismatch of setting and
    /// environment, invalid initial distributions, a failed update or evaluation).
    #[error(transparent)]
    Step(#[from] StepError),
    /// An episode could not be executed.
    #[error("iteration {iteration}: {source}")]
    Env {
        /// Iteration.
        iteration: i64,
        /// The cause.
        source: EnvError,
    },
    /// The sink asked to stop (e.g. writing a file failed).
    #[error(transparent)]
    Sink(#[from] SinkError),
}

/// The end state of a run.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The last update (final policy, context distribution, summary).
    pub last: UpdateResult,
}

/// Runs the graph in one process: pre-fills the buffer, then `iterations` updates. Every
/// message and every completed iteration (its summary carries the evaluation) go to
/// `sink`; an `Err` from it stops the run.
pub fn train(
    setting: &Setting,
    env: Arc<dyn Environment>,
    options: RunOptions,
    sink: &mut dyn Sink,
) -> Result<TrainOutcome, TrainError> {
    train_from(setting, env, options, None, sink)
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
    sink: &mut dyn Sink,
) -> Result<TrainOutcome, TrainError> {
    let RunOptions {
        seed,
        workers,
        scenery,
    } = options;
    let (mut learner, first, last) = match resume {
        None => {
            let learner = Learner::new(setting, env.clone(), seed, workers)?;
            let first = learner.iterations().start;
            (learner, first, None)
        }
        Some(ResumeState { update, last }) => {
            let learner = Learner::resumed(setting, env.clone(), update, workers)?;
            (learner, last.iteration + 1, Some(last))
        }
    };
    let mut curriculum = Curriculum::new(setting, seed);
    let mut policy = PolicyRole::new(setting, seed).map_err(StepError::Math)?;
    if let Some(last) = &last {
        curriculum.adopt(last.context.clone());
        policy.adopt(last.policy.clone());
    }
    let mut last = last;
    if let Some(scenery) = scenery.filter(|_| setting.update().markers) {
        learner.draw_markers(MarkerBuilder::new(setting, scenery));
    }
    let environment = EnvironmentRole::new(env, seed);
    let overlap = workers >= 2;
    // With the overlap, `workers - 1` helper threads for the whole run (`crate::helper`): they
    // share each iteration's episodes with this thread and run the evaluations; without it
    // none, and the episodes run here.
    let helpers = Helpers::new(if overlap { workers - 1 } else { 0 });
    std::thread::scope(|s| -> Result<(), TrainError> {
        helpers.start(s);
        // however the loop ends, the helpers end with it (the scope joins them)
        let _stop = StopHelpers(&helpers);
        // The last update, its episodes' requests and its evaluation: running on a helper
        // beside the next iteration's episodes and update when `overlap`, else done.
        let mut pending: Option<Pending> = None;
        for iteration in first..learner.iterations().end {
            let batch = curriculum.sample(iteration);
            let requests = Arc::new(policy.requests(&batch));
            let results = environment.execute_all(Arc::clone(&requests), &helpers);
            let stepped = results
                .as_ref()
                .ok()
                .map(|results| learner.update(iteration, &requests, results));
            // The sink sees every message in the order of a run without the overlap: the
            // previous update, then this iteration's contexts, requests and results.
            if let Some(p) = pending.take() {
                last = Some(p.finish(&mut learner, sink)?);
            }
            sink.accept(BusMessage::Contexts(&batch))?;
            sink.accept(BusMessage::Requests(&requests))?;
            let results = results.map_err(|source| TrainError::Env { iteration, source })?;
            sink.accept(BusMessage::Results(&results))?;
            let Some(out) = stepped.expect("results were executed")? else {
                continue;
            };
            curriculum.adopt(out.context.clone());
            policy.adopt(out.policy.clone());
            // With the overlap the evaluation keeps one worker's share of the threads.
            let threads = if overlap { workers / 2 } else { workers };
            let evaluation = match learner.evaluation(&out, threads) {
                None => Evaluating::NotDue,
                Some(e) if overlap => Evaluating::Running(helpers.submit(move || e.run())),
                Some(e) => Evaluating::Done(e.run()),
            };
            pending = Some(Pending {
                update: out,
                requests,
                evaluation,
            });
        }
        if let Some(p) = pending.take() {
            last = Some(p.finish(&mut learner, sink)?);
        }
        Ok(())
    })?;
    Ok(TrainOutcome {
        last: last.expect("at least one iteration (validated)"),
    })
}

/// An update whose evaluation may still be running.
struct Pending {
    update: UpdateResult,
    requests: Arc<Vec<EpisodeRequest>>,
    evaluation: Evaluating,
}

/// Where an update's evaluation is.
enum Evaluating {
    /// The protocol asks for none after this update.
    NotDue,
    /// On a helper thread.
    Running(Slot<Result<Evaluated, StepError>>),
    /// Finished.
    Done(Result<Evaluated, StepError>),
}

/// Stops the helpers when dropped.
struct StopHelpers<'a, 'env>(&'a Helpers<'env>);

impl Drop for StopHelpers<'_, '_> {
    fn drop(&mut self) {
        self.0.stop();
    }
}

impl Pending {
    /// Waits for the evaluation, puts it into the update's summary and hands the update (and
    /// its markers) to `sink`.
    fn finish(
        self,
        learner: &mut Learner,
        sink: &mut dyn Sink,
    ) -> Result<UpdateResult, TrainError> {
        let Pending {
            mut update,
            requests,
            evaluation,
        } = self;
        let evaluated = match evaluation {
            Evaluating::NotDue => None,
            Evaluating::Running(slot) => Some(slot.wait().expect("the evaluation thread panicked")),
            Evaluating::Done(e) => Some(e),
        };
        if let Some(e) = evaluated {
            learner.take_evaluation(&mut update, e?);
        }
        let iteration = update.iteration;
        if let Some(shapes) = learner.markers(&update, &requests) {
            sink.accept(BusMessage::Markers {
                iteration,
                markers: &shapes,
            })?;
        }
        sink.accept(BusMessage::Update(&update))?;
        Ok(update)
    }
}
