//! `sprl bag`: inspect, repair and play rosbag2 bags recorded by `sprl` (the work is done by
//! `sprl-rosbag` and `sprl_nodes::bag::play`; this module only parses arguments and prints).

use std::path::PathBuf;

use anyhow::{Context, bail};

/// Inspect, repair or play a rosbag2 (MCAP) bag.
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
    /// Republish the bag over DDS (domain `ROS_DOMAIN_ID`) as its recorded CDR bytes, on the
    /// recorded topics with the recorded type names and QoS, keeping the recorded timing.
    /// SIGINT and SIGTERM stop it.
    Play(PlayArgs),
}

/// `sprl bag play` options.
#[derive(Debug, clap::Args)]
pub struct PlayArgs {
    /// Bag directory (or a single .mcap file).
    pub bag: PathBuf,
    /// Time scale (> 0): 2 plays twice as fast.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rate: f64,
    /// Only these topics, comma-separated (recorded names, or relative to /sprl).
    #[arg(long, value_delimiter = ',')]
    pub topics: Option<Vec<String>>,
    /// Start again after the last message, until interrupted.
    #[arg(long = "loop")]
    pub looped: bool,
    /// Republish the topics recorded under /sprl under this namespace instead.
    #[arg(long)]
    pub namespace: Option<String>,
    /// Before the first message, wait until every topic has this many matched subscriptions.
    #[arg(long, default_value_t = 0)]
    pub wait_for_subscribers: usize,
    /// Longest wait for those subscriptions, seconds.
    #[arg(long, default_value_t = 10.0)]
    pub wait_timeout: f64,
    /// Seconds to wait before the first message (after that wait for subscriptions).
    #[arg(long, default_value_t = 0.0)]
    pub delay: f64,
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
        BagCommand::Play(args) => play(args),
        BagCommand::Recover { bag } => {
            let report = sprl_rosbag::recover(&bag)
                .with_context(|| format!("recovering bag {}", bag.display()))?;
            print!("{report}");
            Ok(())
        }
    }
}

/// `sprl bag play`.
fn play(args: PlayArgs) -> anyhow::Result<()> {
    if !(args.wait_timeout >= 0.0) || !args.wait_timeout.is_finite() {
        bail!(
            "--wait-timeout {}: expected a non-negative number of seconds",
            args.wait_timeout
        );
    }
    if !(args.delay >= 0.0) || !args.delay.is_finite() {
        bail!(
            "--delay {}: expected a non-negative number of seconds",
            args.delay
        );
    }
    let domain_id = sprl_nodes::transport::domain_id_from_env()?;
    let mut options = sprl_nodes::bag::play::PlayOptions::new(domain_id);
    options.rate = args.rate;
    options.topics = args.topics;
    options.looped = args.looped;
    options.namespace = args.namespace;
    options.wait_for_subscribers = args.wait_for_subscribers;
    options.wait_timeout = std::time::Duration::from_secs_f64(args.wait_timeout);
    options.delay = std::time::Duration::from_secs_f64(args.delay);
    let stop = std::sync::Arc::clone(&options.stop);
    ctrlc::set_handler(move || stop.store(true, std::sync::atomic::Ordering::SeqCst))
        .context("installing the SIGINT/SIGTERM handler")?;
    let report = sprl_nodes::bag::play::play(&args.bag, &options)
        .with_context(|| format!("playing bag {}", args.bag.display()))?;
    print!("{report}");
    Ok(())
}

/// `sprl bag verify`.
fn verify(bag: &std::path::Path) -> anyhow::Result<()> {
    let run = sprl_nodes::bag::replay::RecordedRun::read(bag)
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
    let total = run.setting.update().iterations;
    println!(
        "{}: setting {}, seed {}, run id {}",
        bag.display(),
        run.setting.name(),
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
    let updates = run
        .iterations
        .values()
        .filter(|r| r.summary.is_some())
        .count() as u64;
    if run.marker_arrays > 0 || run.info.topic("/sprl/markers").is_some() {
        println!(
            "{} marker arrays decoded (visualization_msgs/msg/MarkerArray) for {updates} updates",
            run.marker_arrays
        );
        // A run stopped between an update's markers and its other messages leaves one more.
        if !(updates..=updates + 1).contains(&run.marker_arrays) {
            bail!(
                "{}: {} marker arrays for {updates} recorded updates: one per update expected",
                bag.display(),
                run.marker_arrays
            );
        }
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
