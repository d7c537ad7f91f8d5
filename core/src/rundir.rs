//! The run directory a training run writes: `config.yaml` (the resolved setting),
//! `metrics.csv` (one row per iteration, flushed as it goes, so a failed run keeps what it
//! learned), `policy.json` (final policy and context distribution) and, last,
//! `summary.json` (its presence marks a finished run).
//!
//! A write that fails (a full disk) leaves nothing half-written: a metrics row is appended
//! whole or the file is cut back to its last complete row, and `policy.json` and
//! `summary.json` appear complete or not at all (written aside, then renamed).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bus::BusMessage;
use crate::config::Setting;
use crate::gaussian::Gaussian;
use crate::policy::LinearGaussianPolicy;
use crate::roles::{IterationSummary, UpdateResult};
use crate::sink::{Sink, SinkError};

/// A file of the run directory could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// I/O failure.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The directory already holds a run.
    #[error("{path} already holds a run (metrics.csv exists); choose another --out or remove it")]
    Exists {
        /// The directory.
        path: PathBuf,
    },
}

/// `policy.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinalState {
    /// Setting name.
    pub setting: String,
    /// Seed.
    pub seed: u64,
    /// Last iteration.
    pub iteration: i64,
    /// Final policy.
    pub policy: LinearGaussianPolicy,
    /// Final context distribution.
    pub context: Gaussian,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunSummary {
    /// Setting name.
    pub setting: String,
    /// Algorithm.
    pub algorithm: String,
    /// Seed.
    pub seed: u64,
    /// Iterations run.
    pub iterations: usize,
    /// Wall time of the run in seconds (not part of the result; for information).
    pub wall_seconds: f64,
    /// Final metrics row.
    pub last: IterationSummary,
}

/// The metrics header for a context of dimension `d`.
pub fn metrics_header(d: usize) -> String {
    let mut h = String::from(
        "iteration,alpha,eta_p,eta_mu,mean_reward,success_rate,eval_reward,eval_success,greedy_success,kl_to_target,context_entropy",
    );
    for i in 0..d {
        h.push_str(&format!(",context_mean_{i}"));
    }
    for i in 0..d {
        for j in 0..d {
            h.push_str(&format!(",context_cov_{i}_{j}"));
        }
    }
    h.push_str(",buffer_mean_reward,policy_entropy,dual_value,dual_iterations,policy_weights_kl,context_weights_kl,refit_eta,refit_kl,refit_capped");
    h
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, decimal)
}

/// A float as the shorter of its two shortest round-trip forms, plain (`0`, `0.99`) or with an
/// exponent (`1e-10`, `6.6e4`): either reads back to the same value; plain on a tie.
fn decimal(x: f64) -> String {
    let plain = x.to_string();
    let exponent = format!("{x:e}");
    if exponent.len() < plain.len() {
        exponent
    } else {
        plain
    }
}

/// One metrics row, in the order of [`metrics_header`]; each float in the shorter of its
/// plain and exponent round-trip forms (`0.99`, `1e-10`).
pub fn metrics_row(s: &IterationSummary) -> String {
    let mut cells = vec![
        s.iteration.to_string(),
        decimal(s.alpha),
        decimal(s.eta_p),
        opt(s.eta_mu),
        decimal(s.mean_reward),
        decimal(s.success_rate),
        opt(s.eval.map(|e| e.reward)),
        opt(s.eval.map(|e| e.success)),
        opt(s.eval.map(|e| e.greedy_success)),
        decimal(s.kl_to_target),
        decimal(s.context_entropy),
    ];
    cells.extend(s.context_mean.iter().map(|&v| decimal(v)));
    cells.extend(s.context_cov.iter().map(|&v| decimal(v)));
    cells.extend([
        decimal(s.buffer_mean_reward),
        decimal(s.policy_entropy),
        decimal(s.dual_value),
        s.dual_iterations.to_string(),
        decimal(s.policy_weights_kl),
        opt(s.context_weights_kl),
        decimal(s.refit.eta),
        decimal(s.refit.kl),
        u8::from(s.refit.capped).to_string(),
    ]);
    cells.join(",")
}

/// A run directory being written.
#[derive(Debug)]
pub struct RunDir {
    dir: PathBuf,
    /// `metrics.csv`, opened for appending.
    metrics: File,
    /// The length of `metrics.csv` up to its last complete row.
    metrics_len: u64,
    setting: String,
    algorithm: String,
    iterations: usize,
    seed: u64,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl RunDir {
    /// Creates `dir` for the run of `setting` with `seed` and writes `config.yaml` and the
    /// metrics header. Refuses a directory that already holds `metrics.csv`: the run claims
    /// the directory by creating `metrics.csv` with `create_new` (atomic), before it writes
    /// anything else, so of two runs started together on one directory exactly one runs and
    /// the other touches none of its files.
    pub fn create(dir: &Path, setting: &Setting, seed: u64) -> Result<Self, RunDirError> {
        let metrics_path = dir.join("metrics.csv");
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let file = match File::options()
            .append(true)
            .create_new(true)
            .open(&metrics_path)
        {
            Ok(file) => file,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                return Err(RunDirError::Exists {
                    path: dir.to_path_buf(),
                });
            }
            Err(e) => return Err(io(&metrics_path)(e)),
        };
        let config = dir.join("config.yaml");
        write_whole(&config, setting.to_yaml().as_bytes())?;
        let mut run = Self {
            dir: dir.to_path_buf(),
            metrics: file,
            metrics_len: 0,
            setting: setting.name().to_string(),
            algorithm: setting.update().algorithm.to_string(),
            iterations: setting.update().iterations,
            seed,
        };
        run.append_metrics(&metrics_header(setting.context_dim()))?;
        Ok(run)
    }

    /// Appends `line` and a newline to `metrics.csv` in one write; if that fails, cuts the
    /// file back to its last complete line (a full disk may take part of a write).
    fn append_metrics(&mut self, line: &str) -> Result<(), RunDirError> {
        let path = self.dir.join("metrics.csv");
        let text = format!("{line}\n");
        if let Err(source) = self.metrics.write_all(text.as_bytes()) {
            // Best effort: shortening a file needs no space. If even that fails, the error
            // below still names the file.
            let _ = self.metrics.set_len(self.metrics_len);
            return Err(RunDirError::Io { path, source });
        }
        self.metrics_len += text.len() as u64;
        Ok(())
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Appends one metrics row (whole, or not at all).
    pub fn record(&mut self, s: &IterationSummary) -> Result<(), RunDirError> {
        self.append_metrics(&metrics_row(s))
    }

    /// [`RunDir::finish`] for the run it was created for, whose last update is `last`, after
    /// `wall_seconds`.
    pub fn finish_run(self, last: &UpdateResult, wall_seconds: f64) -> Result<(), RunDirError> {
        let state = FinalState {
            setting: self.setting.clone(),
            seed: self.seed,
            iteration: last.iteration,
            policy: last.policy.clone(),
            context: last.context.clone(),
        };
        let summary = RunSummary {
            setting: self.setting.clone(),
            algorithm: self.algorithm.clone(),
            seed: self.seed,
            iterations: self.iterations,
            wall_seconds,
            last: last.summary.clone(),
        };
        self.finish(&state, &summary)
    }

    /// Writes `policy.json` and then `summary.json`.
    pub fn finish(self, state: &FinalState, summary: &RunSummary) -> Result<(), RunDirError> {
        for (name, text) in [
            ("policy.json", serde_json::to_string_pretty(state)),
            ("summary.json", serde_json::to_string_pretty(summary)),
        ] {
            let p = self.dir.join(name);
            let text = text.map_err(|e| RunDirError::Io {
                path: p.clone(),
                source: std::io::Error::other(e),
            })?;
            write_whole(&p, text.as_bytes())?;
        }
        Ok(())
    }
}

/// Writes `bytes` to `path` complete or not at all: to `<path>.partial` first, then renamed;
/// on failure the partial file is removed.
fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), RunDirError> {
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let partial = PathBuf::from(partial);
    let written = std::fs::write(&partial, bytes).and_then(|()| std::fs::rename(&partial, path));
    written.map_err(|source| {
        let _ = std::fs::remove_file(&partial);
        RunDirError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// The run directory as a sink: each completed iteration becomes a metrics row.
impl Sink for RunDir {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        if let BusMessage::Update(u) = message {
            self.record(&u.summary)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::decimal;

    #[test]
    fn a_float_is_written_in_the_shorter_of_its_plain_and_exponent_forms_and_reads_back() {
        for (x, text) in [
            (0.0, "0"),
            (0.99, "0.99"),
            (108.987, "108.987"),
            (1e-10, "1e-10"),
            (66000.0, "66000"),
            (1e6, "1e6"),
            (-2.5e-7, "-2.5e-7"),
            (0.1 + 0.2, "0.30000000000000004"),
        ] {
            assert_eq!(decimal(x), text);
            assert_eq!(text.parse::<f64>().expect("reads back"), x);
        }
    }
}
