//! Where an experiment's files live.
//!
//! ```text
//! <out>/experiment.json            what was asked for: setting, algorithms, seeds
//! <out>/setting.yaml               the resolved setting every run was trained with
//! <out>/<algorithm>/seed-<n>/      one training run (metrics.csv, config.yaml, policy.json,
//!                                  summary.json written last: its existence = finished)
//! <out>/summary.csv                quantiles across seeds per algorithm and iteration
//! <out>/final.md                   final quantiles per algorithm, as a Markdown table
//! <out>/figures/                   PNG and SVG figures
//! ```

use std::path::{Path, PathBuf};

use crate::error::{ExperimentError, Result};

/// The file whose existence marks a finished run.
pub const FINISHED_MARKER: &str = "summary.json";
/// The per-iteration metrics of a run.
pub const METRICS_FILE: &str = "metrics.csv";
/// The experiment's description.
pub const MANIFEST_FILE: &str = "experiment.json";
/// The resolved setting of an experiment.
pub const SETTING_FILE: &str = "setting.yaml";
/// The summary across seeds.
pub const SUMMARY_FILE: &str = "summary.csv";
/// The final quantiles table.
pub const FINAL_TABLE_FILE: &str = "final.md";
/// The figures folder.
pub const FIGURES_DIR: &str = "figures";

/// The directory of run `seed` of `algorithm` in experiment `out`.
pub fn run_dir(out: &Path, algorithm: &str, seed: u64) -> PathBuf {
    out.join(algorithm).join(format!("seed-{seed}"))
}

/// Whether `dir` holds a finished run.
pub fn is_finished(dir: &Path) -> bool {
    dir.join(FINISHED_MARKER).is_file()
}

/// Whether `dir` looks like a single run's directory (it has a `metrics.csv`).
pub fn is_run_dir(dir: &Path) -> bool {
    dir.join(METRICS_FILE).is_file()
}

/// One run found in an experiment directory.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct FoundRun {
    /// The algorithm (its folder name).
    pub algorithm: String,
    /// The seed.
    pub seed: u64,
    /// The run's directory.
    pub dir: PathBuf,
    /// Whether `summary.json` exists.
    pub finished: bool,
}

/// Every `<algorithm>/seed-<n>` directory under `out`, sorted by algorithm then seed.
pub fn find_runs(out: &Path) -> Result<Vec<FoundRun>> {
    let mut runs = Vec::new();
    let entries = match std::fs::read_dir(out) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(runs),
        Err(e) => return Err(ExperimentError::io(out)(e)),
    };
    for entry in entries {
        let entry = entry.map_err(ExperimentError::io(out))?;
        let alg_dir = entry.path();
        if !alg_dir.is_dir() || alg_dir.file_name().is_some_and(|n| n == FIGURES_DIR) {
            continue;
        }
        let algorithm = entry.file_name().to_string_lossy().into_owned();
        for seed_entry in std::fs::read_dir(&alg_dir).map_err(ExperimentError::io(&alg_dir))? {
            let seed_entry = seed_entry.map_err(ExperimentError::io(&alg_dir))?;
            let name = seed_entry.file_name().to_string_lossy().into_owned();
            let Some(seed) = name.strip_prefix("seed-").and_then(|s| s.parse().ok()) else {
                continue;
            };
            let dir = seed_entry.path();
            if dir.is_dir() {
                runs.push(FoundRun {
                    finished: is_finished(&dir),
                    algorithm: algorithm.clone(),
                    seed,
                    dir,
                });
            }
        }
    }
    runs.sort();
    Ok(runs)
}
