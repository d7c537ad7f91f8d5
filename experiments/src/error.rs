//! The one error type of the experiment library.

use std::path::PathBuf;

/// What can go wrong while planning, running, summarising or drawing an experiment.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A file or directory could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A `metrics.csv` (or another table) is malformed.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line where known.
        message: String,
    },
    /// The experiment was asked for something it cannot do (checked before any work starts).
    #[error("{0}")]
    Invalid(String),
    /// The output directory holds results that these would overwrite or mix with.
    #[error("{path}: {message}")]
    Conflict {
        /// The directory.
        path: PathBuf,
        /// What is already there and why it conflicts.
        message: String,
    },
    /// One or more training runs failed.
    #[error("{} run(s) failed: {}", .0.len(), .0.join("; "))]
    Runs(Vec<String>),
    /// A figure could not be written.
    #[error(transparent)]
    Figure(#[from] sprl_viz::VizError),
}

impl ExperimentError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> ExperimentError {
        let path = path.into();
        move |source| ExperimentError::Io { path, source }
    }

    /// A format error in `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> ExperimentError {
        ExperimentError::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Why one training run of an experiment failed.
#[derive(Debug, thiserror::Error)]
pub enum RunFailure {
    /// The setting did not take the run's algorithm, or its environment does not build.
    #[error(transparent)]
    Config(#[from] sprl_core::config::ConfigError),
    /// The run directory could not be created or written.
    #[error(transparent)]
    RunDir(#[from] sprl_core::rundir::RunDirError),
    /// Training stopped with an error.
    #[error(transparent)]
    Train(#[from] sprl_core::runner::TrainError),
    /// A file or directory of the run could not be removed, created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Training returned without writing the run's finish marker.
    #[error("training returned but wrote no {0}")]
    Unfinished(PathBuf),
    /// Training panicked, with the panic's message.
    #[error("panicked: {0}")]
    Panicked(String),
}

impl RunFailure {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> RunFailure {
        let path = path.into();
        move |source| RunFailure::Io { path, source }
    }
}

/// The result type of this crate.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;
