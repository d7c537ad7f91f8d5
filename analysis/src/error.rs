//! The error a study reports.

use std::path::PathBuf;

use crate::continuation::ContinuationError;
use crate::mdp::MdpError;
use crate::sensitivity::SensitivityError;

/// An error of one of the `sprl analyze` studies.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// A continuation step failed where the study needs it to succeed.
    #[error(transparent)]
    Continuation(#[from] ContinuationError),
    /// A sensitivity or corrector failed where the study needs it to succeed.
    #[error(transparent)]
    Sensitivity(#[from] SensitivityError),
    /// An MDP measure failed.
    #[error(transparent)]
    Mdp(#[from] MdpError),
    /// A figure could not be written.
    #[error(transparent)]
    Viz(#[from] sprl_viz::VizError),
    /// A data file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A study produced an outcome that contradicts what it is meant to show.
    #[error("unexpected outcome: {0}")]
    Unexpected(String),
}
