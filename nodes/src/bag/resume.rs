//! Continuing a recorded run: a bag read back and recomputed ([`crate::bag::replay`]) as the
//! point where a run goes on, for `sprl train --resume` (in process) and for an update node
//! restarted with `-p resume:=BAG` (over DDS, from the bag the recorder node is still
//! writing: everything flushed so far, an unfinished last chunk left out).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sprl_core::config::Setting;
use sprl_core::roles::IterationSummary;
use sprl_core::runner::ResumeState;

use crate::bag::replay::{Mismatch, RecordedIteration, RecordedRun, ReplayError};

/// Why a bag cannot be continued.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// The bag could not be read or recomputed.
    #[error("{path}: {source}")]
    Read {
        /// The bag.
        path: PathBuf,
        /// The cause.
        source: Box<ReplayError>,
    },
    /// A recorded update does not recompute.
    #[error("{path}: the recorded run does not recompute ({mismatch}); not resuming from it")]
    Mismatch {
        /// The bag.
        path: PathBuf,
        /// Where it differs.
        mismatch: Box<Mismatch>,
    },
    /// The bag holds another run than the one to continue.
    #[error("{path}: the bag's {what} is {bag}, the run's is {run}; not resuming from it")]
    OtherRun {
        /// The bag.
        path: PathBuf,
        /// `run id`, `seed` or `setting`.
        what: &'static str,
        /// The bag's value.
        bag: String,
        /// The run's value.
        run: String,
    },
}

/// A recorded run and where it goes on.
#[derive(Debug, Clone)]
pub struct Continuation {
    /// The bag as read.
    pub run: RecordedRun,
    /// The state after the last recomputed update (none: no update recorded yet, the run
    /// starts from its first pre-fill iteration).
    pub state: Option<ResumeState>,
    /// The summaries of the recomputed updates: the metrics rows so far.
    pub rows: Vec<IterationSummary>,
}

impl Continuation {
    /// Reads the bag at `path` and recomputes it; damage is logged (the intact part counts),
    /// a recorded update that does not recompute is an error.
    pub fn read(path: &Path) -> Result<Continuation, ResumeError> {
        let read = |source| ResumeError::Read {
            path: path.to_path_buf(),
            source: Box::new(source),
        };
        let run = RecordedRun::read(path).map_err(read)?;
        for p in &run.info.problems {
            tracing::warn!(bag = %path.display(), "{p}");
        }
        if let Err(e) = run.info.check() {
            tracing::warn!(bag = %path.display(), "{e}; resuming from the intact part");
        }
        let replay = run.replay().map_err(read)?;
        if let Some(m) = replay.mismatch {
            return Err(ResumeError::Mismatch {
                path: path.to_path_buf(),
                mismatch: Box::new(m),
            });
        }
        Ok(Continuation {
            run,
            state: replay.state,
            rows: replay.summaries,
        })
    }

    /// Checks that the bag holds the run of `setting`, `seed` and `run_id`.
    pub fn check_run(&self, setting: &Setting, seed: u64, run_id: &str) -> Result<(), ResumeError> {
        let other = |what, bag: String, run: String| ResumeError::OtherRun {
            path: self.run.path.clone(),
            what,
            bag,
            run,
        };
        if self.run.run_id != run_id {
            return Err(other("run id", self.run.run_id.clone(), run_id.to_string()));
        }
        if self.run.seed != seed {
            return Err(other("seed", self.run.seed.to_string(), seed.to_string()));
        }
        let (bag, run) = (self.run.setting.to_yaml(), setting.to_yaml());
        if bag != run {
            let differs = bag
                .lines()
                .zip(run.lines())
                .find(|(a, b)| a != b)
                .map_or_else(
                    || ("(a line more or less)".to_string(), String::new()),
                    |(a, b)| (a.trim().to_string(), b.trim().to_string()),
                );
            return Err(other("setting", differs.0, differs.1));
        }
        Ok(())
    }

    /// The first iteration the continued run computes.
    pub fn next_iteration(&self) -> i64 {
        self.state
            .as_ref()
            .map_or_else(|| self.run.first_iteration(), |s| s.last.iteration + 1)
    }

    /// The recorded episodes of the iterations from [`Continuation::next_iteration`] on
    /// (those of an update the bag does not hold whole): a continued run takes them as if
    /// they had just arrived.
    pub fn pending(&self) -> BTreeMap<i64, &RecordedIteration> {
        self.run
            .iterations
            .range(self.next_iteration()..)
            .map(|(i, r)| (*i, r))
            .collect()
    }
}
