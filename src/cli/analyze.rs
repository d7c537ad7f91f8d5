//! `sprl analyze`: the motivating studies of thesis chapters 2 and 3 (continuation,
//! sensitivity analysis, bisimulation metrics). Parsing and wiring only; the studies live in
//! `sprl-analysis`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use sprl_analysis::studies::{
    self, BisimulationSettings, ContinuationProblem, SensitivityProblem, StudyReport,
};

/// Run the motivating studies of thesis chapters 2 and 3 (continuation, sensitivity
/// analysis, bisimulation metrics) and write their figures (PNG, SVG) and data (CSV, JSON).
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    #[command(subcommand)]
    study: Study,
}

/// The studies.
#[derive(Debug, clap::Subcommand)]
enum Study {
    /// Homotopic predictor-corrector (Algorithm 1) on the homotopy of section 2 (figs. 2.1,
    /// 2.2) or the predator-prey model (2.6) (fig. 2.3).
    Continuation {
        /// Which system to trace.
        #[arg(long, value_enum, default_value_t = ContinuationArg::Homotopy)]
        problem: ContinuationArg,
        /// Output directory (default `results/analysis/continuation-<problem>`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Sensitivity (3.2) of parametric optima: the quartic of section 3.1 (figs. 3.1, 3.2) or
    /// the LQR point mass of 3.1.2 (figs. 3.3, 3.4).
    Sensitivity {
        /// Which problem.
        #[arg(long, value_enum, default_value_t = SensitivityArg::Quartic)]
        problem: SensitivityArg,
        /// Output directory (default `results/analysis/sensitivity-<problem>`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Bisimulation (3.7) and lax bisimulation (3.9) metrics in the 4 x 4 grid world, and the
    /// context path under d_MDP (figs. 3.5 to 3.8).
    Bisimulation {
        /// Discount gamma; the metric weights are c_R = gamma, c_T = 1 - gamma.
        #[arg(long, default_value_t = BisimulationSettings::default().gamma)]
        gamma: f64,
        /// Horizon N of the policy-based measure of section 3.2.6.
        #[arg(long, default_value_t = BisimulationSettings::default().policy_horizon)]
        policy_horizon: usize,
        /// Output directory (default `results/analysis/bisimulation`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ContinuationArg {
    Homotopy,
    PredatorPrey,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum SensitivityArg {
    Quartic,
    Lqr,
}

fn out_dir(out: Option<PathBuf>, study: &str) -> PathBuf {
    out.unwrap_or_else(|| Path::new("results/analysis").join(study))
}

fn print(report: &StudyReport) {
    print!("{}", report.summary_json());
    for file in &report.files {
        eprintln!("wrote {}", file.display());
    }
}

/// Runs `sprl analyze`.
pub fn run(args: AnalyzeArgs) -> anyhow::Result<()> {
    let report = match args.study {
        Study::Continuation { problem, out } => {
            let (problem, name) = match problem {
                ContinuationArg::Homotopy => {
                    (ContinuationProblem::Homotopy, "continuation-homotopy")
                }
                ContinuationArg::PredatorPrey => (
                    ContinuationProblem::PredatorPrey,
                    "continuation-predator-prey",
                ),
            };
            let dir = out_dir(out, name);
            studies::run_continuation(problem, &dir)
                .with_context(|| format!("continuation study into {}", dir.display()))?
        }
        Study::Sensitivity { problem, out } => {
            let (problem, name) = match problem {
                SensitivityArg::Quartic => (SensitivityProblem::Quartic, "sensitivity-quartic"),
                SensitivityArg::Lqr => (SensitivityProblem::Lqr, "sensitivity-lqr"),
            };
            let dir = out_dir(out, name);
            studies::run_sensitivity(problem, &dir)
                .with_context(|| format!("sensitivity study into {}", dir.display()))?
        }
        Study::Bisimulation {
            gamma,
            policy_horizon,
            out,
        } => {
            anyhow::ensure!(
                gamma > 0.0 && gamma < 1.0,
                "--gamma must lie in (0, 1), got {gamma}"
            );
            let dir = out_dir(out, "bisimulation");
            let settings = BisimulationSettings {
                gamma,
                policy_horizon,
            };
            studies::run_bisimulation(&settings, &dir)
                .with_context(|| format!("bisimulation study into {}", dir.display()))?
        }
    };
    print(&report);
    Ok(())
}
