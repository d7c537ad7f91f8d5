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
        BagCommand::Recover { bag } => {
            let report = sprl_rosbag::recover(&bag)
                .with_context(|| format!("recovering bag {}", bag.display()))?;
            print!("{report}");
            Ok(())
        }
    }
}
