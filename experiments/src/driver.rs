//! The experiment driver: many seeds of several algorithms on one setting, in parallel,
//! resumable.
//!
//! Every run is one deterministic training run (a pure function of the setting, the
//! algorithm and the seed) written to `<out>/<algorithm>/seed-<n>/`, so the number of
//! worker threads never changes a result. A run whose `summary.json` exists is finished
//! and skipped; a run directory without it (an interrupted run) is removed and trained
//! again, and the progress callback is told so.

use std::collections::{BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use sprl_core::config::Algorithm;

use crate::error::{ExperimentError, Result, RunFailure};
use crate::layout;

/// What trains one run. The real one wraps `sprl_core::runner::train`; tests use fakes.
pub trait Trainer: Sync {
    /// The setting's name (e.g. "gate-precision").
    fn setting_name(&self) -> &str;
    /// The resolved setting as text; an output directory holding results of a different
    /// text is refused.
    fn setting_text(&self) -> &str;
    /// The algorithms it can train.
    fn algorithms(&self) -> Vec<Algorithm>;
    /// Iterations a run of `algorithm` performs (for the progress bar).
    fn iterations(&self, algorithm: Algorithm) -> usize;
    /// Trains one run into `dir` (which does not exist yet), calling `on_iteration` after
    /// each iteration with its number. The run must write `summary.json` last.
    fn train(
        &self,
        algorithm: Algorithm,
        seed: u64,
        dir: &Path,
        on_iteration: &mut dyn FnMut(usize),
    ) -> std::result::Result<(), RunFailure>;
}

/// What an experiment is asked to do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// The output directory.
    pub out: PathBuf,
    /// Algorithms, in the order given.
    pub algorithms: Vec<String>,
    /// Seeds to run per algorithm.
    pub seeds: Vec<u64>,
    /// Worker threads.
    pub jobs: usize,
}

/// `<out>/experiment.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// The setting's name.
    pub setting: String,
    /// Every algorithm ever run into this directory.
    pub algorithms: Vec<String>,
    /// Every seed ever asked for.
    pub seeds: Vec<u64>,
}

/// One run to do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Job {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// The seed.
    pub seed: u64,
    /// Its directory.
    pub dir: PathBuf,
    /// Whether an unfinished directory is there already (it is removed first).
    pub restart: bool,
}

/// The checked plan: what is skipped, what is run.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// The plan.
    pub plan: Plan,
    /// Finished runs that are kept.
    pub skipped: Vec<(Algorithm, u64)>,
    /// Runs to do, in order (algorithm-major).
    pub jobs: Vec<Job>,
    /// Total iterations of the jobs.
    pub total_iterations: u64,
}

/// Progress reports, sent from the worker threads.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress<'a> {
    /// An unfinished run's directory is removed and the run trained again.
    Restarting {
        /// Its directory.
        dir: &'a Path,
    },
    /// A run started.
    Started {
        /// The algorithm.
        algorithm: Algorithm,
        /// The seed.
        seed: u64,
    },
    /// A run finished an iteration.
    Iteration {
        /// The algorithm.
        algorithm: Algorithm,
        /// The seed.
        seed: u64,
        /// The iteration just finished.
        iteration: usize,
    },
    /// A run finished.
    Finished {
        /// The algorithm.
        algorithm: Algorithm,
        /// The seed.
        seed: u64,
        /// Wall time of the run.
        elapsed: Duration,
    },
    /// A run failed.
    Failed {
        /// The algorithm.
        algorithm: Algorithm,
        /// The seed.
        seed: u64,
        /// Why.
        message: &'a str,
    },
}

/// What [`run`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Runs trained now.
    pub trained: Vec<(Algorithm, u64)>,
    /// Finished runs that were kept.
    pub skipped: Vec<(Algorithm, u64)>,
    /// Wall time of the whole call.
    pub elapsed: Duration,
}

/// Checks `plan` against `trainer` and the output directory; nothing is written.
///
/// Errors (before any work): no algorithm, an unknown or repeated algorithm, no seed, zero
/// jobs, an output path that is a file, or an output directory that is not empty and holds
/// no experiment, or one of another setting or of a different resolved setting.
pub fn prepare(plan: Plan, trainer: &dyn Trainer) -> Result<Prepared> {
    if plan.algorithms.is_empty() {
        return Err(ExperimentError::Invalid("no algorithm given".into()));
    }
    let known = trainer.algorithms();
    let mut algorithms = Vec::new();
    for a in &plan.algorithms {
        let Some(&algorithm) = known.iter().find(|k| k.to_string() == *a) else {
            let names: Vec<String> = known.iter().map(Algorithm::to_string).collect();
            return Err(ExperimentError::Invalid(format!(
                "unknown algorithm {a:?} (known: {})",
                names.join(", ")
            )));
        };
        if algorithms.contains(&algorithm) {
            return Err(ExperimentError::Invalid(format!(
                "algorithm {a:?} given twice"
            )));
        }
        algorithms.push(algorithm);
    }
    if plan.seeds.is_empty() {
        return Err(ExperimentError::Invalid(
            "no seeds to run (--seeds must be at least 1)".into(),
        ));
    }
    if plan.jobs == 0 {
        return Err(ExperimentError::Invalid("--jobs must be at least 1".into()));
    }
    check_out_dir(&plan.out, trainer)?;

    let mut skipped = Vec::new();
    let mut jobs = Vec::new();
    let mut total_iterations = 0;
    for &a in &algorithms {
        for &seed in &plan.seeds {
            let dir = layout::run_dir(&plan.out, &a.to_string(), seed);
            if layout::is_finished(&dir) {
                skipped.push((a, seed));
            } else {
                total_iterations += trainer.iterations(a) as u64;
                jobs.push(Job {
                    algorithm: a,
                    seed,
                    restart: dir.exists(),
                    dir,
                });
            }
        }
    }
    Ok(Prepared {
        plan,
        skipped,
        jobs,
        total_iterations,
    })
}

fn check_out_dir(out: &Path, trainer: &dyn Trainer) -> Result<()> {
    if out.exists() && !out.is_dir() {
        return Err(ExperimentError::Conflict {
            path: out.to_path_buf(),
            message: "exists and is not a directory".into(),
        });
    }
    let manifest_path = out.join(layout::MANIFEST_FILE);
    if !manifest_path.exists() {
        let empty = match std::fs::read_dir(out) {
            Ok(mut entries) => entries.next().is_none(),
            Err(_) => true,
        };
        return if empty {
            Ok(())
        } else {
            Err(ExperimentError::Conflict {
                path: out.to_path_buf(),
                message: format!(
                    "is not empty and holds no {}: refusing to write experiment results into it",
                    layout::MANIFEST_FILE
                ),
            })
        };
    }
    let manifest = read_manifest(out)?;
    if manifest.setting != trainer.setting_name() {
        return Err(ExperimentError::Conflict {
            path: out.to_path_buf(),
            message: format!(
                "holds results of setting {:?}, not {:?}: choose another --out",
                manifest.setting,
                trainer.setting_name()
            ),
        });
    }
    let setting_path = out.join(layout::SETTING_FILE);
    let stored =
        std::fs::read_to_string(&setting_path).map_err(ExperimentError::io(&setting_path))?;
    if stored != trainer.setting_text() {
        return Err(ExperimentError::Conflict {
            path: out.to_path_buf(),
            message: format!(
                "holds results of setting {:?} with different parameters ({} differs from the \
                 setting resolved now): choose another --out",
                manifest.setting,
                setting_path.display()
            ),
        });
    }
    Ok(())
}

/// Reads `<out>/experiment.json`.
pub fn read_manifest(out: &Path) -> Result<Manifest> {
    let path = out.join(layout::MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).map_err(ExperimentError::io(&path))?;
    serde_json::from_str(&text).map_err(|e| ExperimentError::format(&path, e.to_string()))
}

fn write_manifest(prepared: &Prepared, trainer: &dyn Trainer) -> Result<()> {
    let out = &prepared.plan.out;
    std::fs::create_dir_all(out).map_err(ExperimentError::io(out))?;
    let mut manifest = if out.join(layout::MANIFEST_FILE).exists() {
        read_manifest(out)?
    } else {
        Manifest {
            setting: trainer.setting_name().to_string(),
            algorithms: Vec::new(),
            seeds: Vec::new(),
        }
    };
    for a in &prepared.plan.algorithms {
        if !manifest.algorithms.contains(a) {
            manifest.algorithms.push(a.clone());
        }
    }
    let seeds: BTreeSet<u64> = manifest
        .seeds
        .iter()
        .chain(&prepared.plan.seeds)
        .copied()
        .collect();
    manifest.seeds = seeds.into_iter().collect();
    let path = out.join(layout::MANIFEST_FILE);
    let text = serde_json::to_string_pretty(&manifest)
        .map_err(|e| ExperimentError::format(&path, e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(ExperimentError::io(&path))?;
    let path = out.join(layout::SETTING_FILE);
    std::fs::write(&path, trainer.setting_text()).map_err(ExperimentError::io(&path))?;
    Ok(())
}

/// Runs the prepared jobs on `plan.jobs` threads, reporting to `progress`.
///
/// A failing (or panicking) run does not stop the others: every job is attempted, the
/// failed ones stay unfinished (a later call trains them again), and all failures are
/// returned together.
pub fn run(
    prepared: &Prepared,
    trainer: &dyn Trainer,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<Report> {
    let start = Instant::now();
    write_manifest(prepared, trainer)?;
    let queue = Mutex::new(prepared.jobs.iter().collect::<VecDeque<_>>());
    let trained = Mutex::new(Vec::new());
    let failures = Mutex::new(Vec::new());
    let workers = prepared.plan.jobs.min(prepared.jobs.len()).max(1);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let Some(job) = lock(&queue).pop_front() else {
                        break;
                    };
                    match run_job(job, trainer, progress) {
                        Ok(()) => lock(&trained).push((job.algorithm, job.seed)),
                        Err(failure) => {
                            let message = failure.to_string();
                            progress(Progress::Failed {
                                algorithm: job.algorithm,
                                seed: job.seed,
                                message: &message,
                            });
                            lock(&failures)
                                .push(format!("{} seed {}: {message}", job.algorithm, job.seed));
                        }
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    if !failures.is_empty() {
        return Err(ExperimentError::Runs(failures));
    }
    let mut trained = trained.into_inner().unwrap_or_else(|e| e.into_inner());
    trained.sort_by_key(|(a, seed)| (a.to_string(), *seed));
    Ok(Report {
        trained,
        skipped: prepared.skipped.clone(),
        elapsed: start.elapsed(),
    })
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn run_job(
    job: &Job,
    trainer: &dyn Trainer,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> std::result::Result<(), RunFailure> {
    if job.dir.exists() {
        progress(Progress::Restarting { dir: &job.dir });
        std::fs::remove_dir_all(&job.dir).map_err(RunFailure::io(&job.dir))?;
    }
    if let Some(parent) = job.dir.parent() {
        std::fs::create_dir_all(parent).map_err(RunFailure::io(parent))?;
    }
    progress(Progress::Started {
        algorithm: job.algorithm,
        seed: job.seed,
    });
    let start = Instant::now();
    let mut on_iteration = |iteration: usize| {
        progress(Progress::Iteration {
            algorithm: job.algorithm,
            seed: job.seed,
            iteration,
        })
    };
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        trainer.train(job.algorithm, job.seed, &job.dir, &mut on_iteration)
    }));
    match result {
        Ok(Ok(())) if layout::is_finished(&job.dir) => {
            progress(Progress::Finished {
                algorithm: job.algorithm,
                seed: job.seed,
                elapsed: start.elapsed(),
            });
            Ok(())
        }
        Ok(Ok(())) => Err(RunFailure::Unfinished(
            job.dir.join(layout::FINISHED_MARKER),
        )),
        Ok(Err(failure)) => Err(failure),
        Err(panic) => Err(RunFailure::Panicked(
            panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("(no message)")
                .to_string(),
        )),
    }
}
