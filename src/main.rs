//! `sprl`: the command-line entry point. It only parses arguments and wires things up; the
//! work is done by the library crates.

mod cli;

use clap::{Parser, Subcommand};

/// Self-paced contextual reinforcement learning (SPRL) and C-REPS.
#[derive(Debug, Parser)]
#[command(name = "sprl", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train one run of a setting (default: gate-precision with SPRL).
    Train(cli::train::TrainArgs),
    Experiment(cli::experiment::ExperimentArgs),
    Plot(cli::experiment::PlotArgs),
    Bag(cli::bag::BagArgs),
    Analyze(cli::analyze::AnalyzeArgs),
    // (new subcommands go here, one line each)
}

fn main() -> anyhow::Result<()> {
    // stderr, and the /rosout of the nodes this process runs (train --transport dds, bag play).
    sprl_nodes::shell::install_logging(
        tracing_subscriber::EnvFilter::try_from_default_env()
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
    );
    match Cli::parse().command {
        Command::Train(args) => cli::train::run(args),
        Command::Experiment(args) => cli::experiment::run_experiment(args),
        Command::Plot(args) => cli::experiment::run_plot(args),
        Command::Bag(args) => cli::bag::run(args),
        Command::Analyze(args) => cli::analyze::run(args),
        // (new dispatch arms go here, one line each)
    }
}
