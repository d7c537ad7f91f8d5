//! # sprl-experiments
//!
//! Multi-seed experiments on one setting, their quantile summaries and the figures of
//! thesis chapter 5 (learning curves with quantile bands, the evolution of the context
//! distribution, trajectories of final policies), for `sprl experiment` and `sprl plot`.
//!
//! - [`driver`]: plan, check and run seeds of several algorithms in parallel, resumably;
//! - [`metrics`]: reading a run's `metrics.csv`;
//! - [`quantile`]: the quantile definition (linear interpolation, type 7);
//! - [`summary`]: `summary.csv` and the final-quantile table;
//! - [`figures`]: the figures, each a [`sprl_viz::Figure`];
//! - [`trainer`]: the real trainer (`sprl_core::runner::train` into a run directory);
//! - [`plot`]: redrawing every figure of an experiment or run directory ([`trace`]: the
//!   trajectories of final policies);
//! - [`layout`]: where the files of an experiment live.

pub mod driver;
pub mod error;
pub mod figures;
pub mod layout;
pub mod metrics;
pub mod plot;
pub mod quantile;
pub mod summary;
pub mod trace;
pub mod trainer;

pub use error::{ExperimentError, Result};
