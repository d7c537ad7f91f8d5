//! The studies behind `sprl analyze`: each computes its numbers, writes them as CSV/JSON
//! and draws its figures (PNG and SVG) into an output directory.

mod bisimulation;
mod continuation;
mod sensitivity;

use std::path::PathBuf;

pub use bisimulation::{BisimulationSettings, run_bisimulation};
pub use continuation::{ContinuationProblem, run_continuation};
pub use sensitivity::{SensitivityProblem, run_sensitivity};

/// What a study wrote and its headline numbers.
#[derive(Debug, Clone)]
pub struct StudyReport {
    /// Every file written (figures, CSV, JSON).
    pub files: Vec<PathBuf>,
    /// The numbers of `summary.json`.
    pub summary: serde_json::Value,
}

impl StudyReport {
    /// `summary` as pretty-printed JSON (what `summary.json` holds).
    pub fn summary_json(&self) -> String {
        crate::output::json(&self.summary)
    }
}
