//! Runs every `sprl analyze` study into `results/analysis/<study>` without the `sprl`
//! binary (useful while the root package does not build):
//! `cargo run --release -p sprl-analysis --example all_studies`.

use std::path::Path;

use sprl_analysis::studies::*;

fn main() -> Result<(), sprl_analysis::AnalysisError> {
    let root = Path::new("results/analysis");
    let reports = [
        run_continuation(
            ContinuationProblem::Homotopy,
            &root.join("continuation-homotopy"),
        )?,
        run_continuation(
            ContinuationProblem::PredatorPrey,
            &root.join("continuation-predator-prey"),
        )?,
        run_sensitivity(
            SensitivityProblem::Quartic,
            &root.join("sensitivity-quartic"),
        )?,
        run_sensitivity(SensitivityProblem::Lqr, &root.join("sensitivity-lqr"))?,
        run_bisimulation(&BisimulationSettings::default(), &root.join("bisimulation"))?,
    ];
    for report in reports {
        println!("{}", report.summary);
        for f in report.files {
            println!("  wrote {}", f.display());
        }
    }
    Ok(())
}
