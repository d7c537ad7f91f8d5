//! `sprl bag`: inspect and repair rosbag2 bags recorded by `sprl` (the work is done by
//! `sprl-rosbag`; this module only parses arguments and prints).

use std::path::PathBuf;

use anyhow::{Context, bail};

/// Inspect or repair a rosbag2 (MCAP) bag.
#[derive(Debug, clap::Args)]
pub struct BagArgs {
    #[command(subcommand)]
    pub command: BagCommand,
}

/// `sprl bag` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum BagCommand {
    /// Duration, message counts and types per topic, size (like `ros2 bag info`). Reads and
    /// verifies every chunk; exits with an error naming file and byte offset if any is damaged.
    Info {
        /// Bag directory (or a single .mcap file).
        bag: PathBuf,
    },
    /// Recompute every update of a bag recorded by `sprl train` from its recorded episode
    /// requests and results (pre-fill batches included) through a fresh update role, and check
    /// the recorded weights, policies, context distributions and summaries bit for bit. Names
    /// the first iteration that differs; reports damage and unrecorded iterations.
    Verify {
        /// Bag directory.
        bag: PathBuf,
    },
    /// Rebuild damaged or unfinished files (e.g. after SIGKILL) from their intact chunks, and
    /// metadata.yaml from the files. Originals are kept as `<file>.damaged`.
    Recover {
        /// Bag directory.
        bag: PathBuf,
    },
}

/// Runs a `sprl bag` subcommand.
pub fn run(args: BagArgs) -> anyhow::Result<()> {
    match args.command {
        BagCommand::Info { bag } => {
            let info = sprl_rosbag::BagInfo::read(&bag)
                .with_context(|| format!("reading bag {}", bag.display()))?;
            print!("{info}");
            if let Err(e) = info.check() {
                bail!("{e} (run `sprl bag recover {}`)", bag.display());
            }
            if !info.problems.is_empty() {
                bail!("{} problem(s) in {}", info.problems.len(), bag.display());
            }
            Ok(())
        }
        BagCommand::Verify { bag } => verify(&bag),
        BagCommand::Recover { bag } => {
            let report = sprl_rosbag::recover(&bag)
                .with_context(|| format!("recovering bag {}", bag.display()))?;
            print!("{report}");
            Ok(())
        }
    }
}

/// `sprl bag verify`.
fn verify(bag: &std::path::Path) -> anyhow::Result<()> {
    let run = sprl_nodes::replay::RecordedRun::read(bag)
        .with_context(|| format!("reading bag {}", bag.display()))?;
    let damage = run.info.check().err();
    for p in &run.info.problems {
        println!("problem: {p}");
    }
    if let Some(e) = &damage {
        println!("damaged: {e}; verifying what is intact");
    }
    let replay = run
        .replay()
        .with_context(|| format!("recomputing the run in {}", bag.display()))?;
    let total = run.setting.update.iterations;
    println!(
        "{}: setting {}, seed {}, run id {}",
        bag.display(),
        run.setting.name,
        run.seed,
        run.run_id
    );
    println!(
        "{} of {total} updates recomputed bit for bit (weights, policy, context distribution, summary)",
        replay.checked
    );
    if let Some(m) = &replay.mismatch {
        bail!("{}: first difference at {m}", bag.display());
    }
    if let Some(i) = replay.incomplete {
        println!("iteration {i} and later are not (completely) recorded");
    }
    if !run.info.is_sound() {
        bail!(
            "{}: the bag is damaged or unfinished; the intact part verified (run `sprl bag recover`)",
            bag.display()
        );
    }
    Ok(())
}
