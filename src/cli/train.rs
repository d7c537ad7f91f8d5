//! `sprl train`: one training run of a setting. With `--transport inprocess` (the default)
//! the four roles share the in-process runner's bus, and the run is recorded to a rosbag2 bag
//! (all traffic of the bus, on the DDS graph's topics) unless `--no-record`; `--resume <bag>`
//! continues a recorded run from its last complete iteration. SIGINT and SIGTERM stop the run
//! at the next message and finish the bag cleanly. With `--transport dds` the four ROS 2 nodes
//! run on threads of this process over DDS (`sprl_nodes::local_graph`), `--envs K`
//! environment nodes sharing the episodes; the run directory is the same, bit for bit in its
//! metrics, and the `recorder` node, one more thread, records the graph to the same bag
//! directory unless `--no-record`; `--resume` continues a recorded run over DDS as well.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sprl_core::bus::BusMessage;
use sprl_core::config::{Algorithm, Setting};
use sprl_core::rundir::{RunDir, RunDirError};
use sprl_core::runner::{self, ResumeState, RunOptions};
use sprl_core::sink::{Sink, SinkError};
use sprl_nodes::bag::bus_recorder::{Recorder, RunIdentity};
use sprl_nodes::bag::replay::RecordedRun;
use sprl_nodes::bag::resume::Continuation;
use sprl_nodes::local_graph::{LocalGraph, LocalGraphError, LocalGraphOptions, SettingSource};

/// How the four roles of a run talk to each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// The in-process runner's bus (recorded to a bag unless --no-record; resumable).
    Inprocess,
    /// The four ROS 2 nodes on threads of this process, over DDS on loopback in the domain of
    /// ROS_DOMAIN_ID (the recorder node records a bag unless --no-record).
    Dds,
}

/// Arguments of `sprl train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// A built-in setting (gate-precision, gate-global, gate-precision-authors, ...).
    #[arg(
        long,
        default_value = "gate-precision",
        conflicts_with_all = ["params_file", "resume"]
    )]
    pub setting: String,
    /// A ROS 2 parameter file instead of a built-in setting.
    #[arg(long, conflicts_with = "resume")]
    pub params_file: Option<PathBuf>,
    /// Override the setting's algorithm.
    #[arg(long, conflicts_with = "resume")]
    pub algorithm: Option<Algorithm>,
    /// Seed of the run.
    #[arg(long, default_value_t = 1, conflicts_with = "resume")]
    pub seed: u64,
    /// Override the number of iterations.
    #[arg(long, conflicts_with = "resume")]
    pub iterations: Option<usize>,
    /// Set a parameter, ROS 2 style: `-p update.epsilon:=0.3` (repeatable).
    #[arg(
        short = 'p',
        long = "param",
        value_name = "NAME:=VALUE",
        conflicts_with = "resume"
    )]
    pub params: Vec<String>,
    /// Threads for episodes and evaluation (results do not depend on it); with `--transport
    /// dds`, the update node's evaluation threads.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// Output directory (default `runs/<setting>-<algorithm>-seed<seed>`; with `--resume`,
    /// `runs/<bag name>-resumed`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Bag directory to record all traffic to (default `bags/<run name>`, the run name being
    /// the output directory's name).
    #[arg(long, conflicts_with = "no_record")]
    pub bag: Option<PathBuf>,
    /// Split the bag: start a new file `<bag>_<n+1>.mcap` once a file reaches this many bytes
    /// (checked when a chunk closes; default: one file).
    #[arg(long, value_name = "BYTES", conflicts_with = "no_record", value_parser = clap::value_parser!(u64).range(1..))]
    pub bag_split_size: Option<u64>,
    /// Do not record a bag.
    #[arg(long)]
    pub no_record: bool,
    /// Continue the run recorded in this bag from its last complete iteration, with the
    /// bag's setting and seed. The updates in the bag are recomputed and checked first; the
    /// new run directory gets the metrics of all iterations and the new bag all messages.
    #[arg(long, value_name = "BAG")]
    pub resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// How the roles talk: `inprocess` or `dds` (the curriculum, policy, environment and
    /// update nodes on threads of this process, over DDS on loopback in the domain of
    /// ROS_DOMAIN_ID; same run directory and bit-identical metrics). With `dds` the recorder
    /// node records the graph to the same bag (--bag, --no-record), and --resume continues a
    /// bag over DDS (the update node resumes from it, the recorder copies it to the new bag).
    #[arg(long, value_enum, default_value_t = Transport::Inprocess)]
    pub transport: Transport,
    /// With `--transport dds`: environment nodes sharing the episodes (episode e goes to node
    /// e % K; results do not depend on K) [default: 1].
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..))]
    pub envs: Option<u32>,
}

/// Refuses the combinations of options that need the other transport, in clap's words (the
/// conflicts that do not depend on `--transport`'s value are clap's own).
fn check_transport(args: &TrainArgs) -> Result<(), clap::Error> {
    use clap::Args;
    let conflict = |message: String| {
        TrainArgs::augment_args(clap::Command::new("sprl train"))
            .error(clap::error::ErrorKind::ArgumentConflict, message)
    };
    if args.transport == Transport::Inprocess
        && let Some(k) = args.envs
    {
        return Err(conflict(format!(
            "the argument '--envs {k}' needs '--transport dds': environment nodes \
             exist only in the DDS graph (the in-process run uses --workers threads)"
        )));
    }
    Ok(())
}

/// Loads the setting of `args` with its overrides applied.
pub fn resolve_setting(args: &TrainArgs) -> anyhow::Result<Setting> {
    let mut setting = match &args.params_file {
        Some(path) => Setting::load(path)?,
        None => Setting::builtin(&args.setting)?,
    };
    for (name, value) in overrides(args)? {
        setting.set(&name, &value)?;
    }
    Ok(setting)
}

/// The setting overrides of `args` in the order they apply: `--algorithm`, `--iterations`,
/// then every `-p` (the DDS nodes get the same list as `-p` rules).
fn overrides(args: &TrainArgs) -> anyhow::Result<Vec<(String, String)>> {
    let mut o = Vec::new();
    if let Some(a) = args.algorithm {
        o.push(("update.algorithm".to_string(), a.to_string()));
    }
    if let Some(n) = args.iterations {
        o.push(("update.iterations".to_string(), n.to_string()));
    }
    for p in &args.params {
        let (name, value) = p
            .split_once(":=")
            .with_context(|| format!("parameter `{p}` is not of the form name:=value"))?;
        o.push((name.to_string(), value.to_string()));
    }
    Ok(o)
}

/// The name of a directory path (its last component).
fn dir_name(path: &Path) -> anyhow::Result<String> {
    path.file_name()
        .and_then(|n| n.to_str())
        .map(str::to_string)
        .with_context(|| format!("{} has no directory name", path.display()))
}

/// A resumed run's starting point: the replayed state and the rows so far.
struct Resume {
    bag: PathBuf,
    run: RecordedRun,
    state: ResumeState,
    rows: Vec<sprl_core::roles::IterationSummary>,
}

/// Reads and recomputes the bag to resume from.
fn load_resume(bag: &Path) -> anyhow::Result<Resume> {
    let c = Continuation::read(bag)?;
    let Some(state) = c.state else {
        bail!(
            "{}: no complete iteration recorded; start a new run instead",
            bag.display()
        );
    };
    Ok(Resume {
        bag: bag.to_path_buf(),
        run: c.run,
        state,
        rows: c.rows,
    })
}

/// Runs `sprl train`.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    if let Err(e) = check_transport(&args) {
        e.exit();
    }
    if args.transport == Transport::Dds {
        return run_dds(args);
    }
    let resume = args.resume.as_deref().map(load_resume).transpose()?;
    let (setting, seed, run_id) = match &resume {
        Some(r) => (r.run.setting.clone(), r.run.seed, r.run.run_id.clone()),
        None => {
            let setting = resolve_setting(&args)?;
            let id = sprl_nodes::shell::default_run_id(&setting, args.seed);
            (setting, args.seed, id)
        }
    };
    let env = sprl_envs::build_environment(&setting)?;
    let algorithm = setting.update().algorithm;
    let out = match (&args.out, &resume) {
        (Some(o), _) => o.clone(),
        (None, Some(r)) => PathBuf::from(format!("runs/{}-resumed", dir_name(&r.bag)?)),
        (None, None) => PathBuf::from(format!("runs/{}-{algorithm}-seed{seed}", setting.name())),
    };
    let bag_dir = bag_dir(&args, &out)?;
    let mut dir = RunDir::create(&out, &setting, seed)?;
    let mut recorder = if args.no_record {
        None
    } else {
        let mut rec = Recorder::create_split(
            &bag_dir,
            RunIdentity {
                setting: &setting,
                seed,
                run_id: &run_id,
                resumed_from: resume.as_ref().map(|r| r.bag.as_path()),
            },
            args.bag_split_size,
        )
        .with_context(|| format!("creating bag {}", bag_dir.display()))?;
        if let Some(r) = &resume {
            for m in r.run.messages_through(r.state.last.iteration) {
                rec.copy(&m.topic, m.times, &m.data)?;
            }
            rec.flush()?;
        }
        Some(rec)
    };
    let (state, done) = match resume {
        Some(r) => {
            for row in &r.rows {
                dir.record(row)?;
            }
            let done = r.state.last.iteration as u64 + 1;
            (Some(r.state), done)
        }
        None => (None, 0),
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
            .context("installing the SIGINT/SIGTERM handler")?;
    }
    let bar = progress_bar(args.quiet, setting.update().iterations as u64);
    bar.set_position(done);
    let start = Instant::now();
    let result = runner::train_from(
        &setting,
        env,
        RunOptions {
            seed,
            workers: args.workers,
            // Markers go only to the bag: without one they are not made.
            scenery: if args.no_record {
                None
            } else {
                Some(sprl_envs::build_scenery(&setting)?)
            },
        },
        state,
        &mut (
            Interrupt(&stop),
            recorder.as_mut(),
            &mut dir,
            Progress(&bar),
        ),
    );
    bar.finish_and_clear();
    let finished = recorder.map(|rec| {
        let messages = rec.message_count();
        rec.finish().map(|_| messages)
    });
    let bag_note = match &finished {
        Some(Ok(n)) => format!("; {n} messages recorded in {}", bag_dir.display()),
        Some(Err(e)) => format!("; the bag {} is unfinished: {e}", bag_dir.display()),
        None => String::new(),
    };
    let outcome = match result {
        Ok(o) => o,
        Err(e) => {
            let hint = if finished.is_some() {
                format!(
                    "; continue with `sprl train --resume {}`",
                    bag_dir.display()
                )
            } else {
                String::new()
            };
            return Err(e).with_context(|| {
                format!(
                    "run stopped; metrics so far are in {}{bag_note}{hint}",
                    out.display()
                )
            });
        }
    };
    if let Some(Err(e)) = finished {
        return Err(e).with_context(|| format!("finishing bag {}", bag_dir.display()));
    }
    let last = outcome.last;
    let wall = start.elapsed().as_secs_f64();
    dir.finish_run(&last, wall)?;
    print_summary(&setting, seed, &last.summary, wall, &out, &bag_note)
}

/// Stops the run at the next message once a signal has set the flag.
struct Interrupt<'a>(&'a AtomicBool);

impl Sink for Interrupt<'_> {
    fn accept(&mut self, _: BusMessage<'_>) -> Result<(), SinkError> {
        if self.0.load(Ordering::SeqCst) {
            return Err(SinkError::Interrupted);
        }
        Ok(())
    }
}

/// The progress bar as a sink: each update moves it and shows alpha, reward and success.
struct Progress<'a>(&'a ProgressBar);

impl Sink for Progress<'_> {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        if let BusMessage::Update(u) = message {
            let s = &u.summary;
            self.0.set_position(s.iteration as u64 + 1);
            self.0
                .set_message(progress_message(s.alpha, s.mean_reward, s.success_rate));
        }
        Ok(())
    }
}

/// The progress bar's message: alpha, mean reward and success rate of the last update.
fn progress_message(alpha: f64, reward: f64, success: f64) -> String {
    format!("alpha {alpha:.3e}  reward {reward:8.3}  success {success:.2}")
}

/// A progress bar of `total` iterations (hidden when `quiet`).
fn progress_bar(quiet: bool, total: u64) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

/// The summary line of a finished run (the same for both transports).
fn print_summary(
    setting: &Setting,
    seed: u64,
    last: &sprl_core::roles::IterationSummary,
    wall: f64,
    out: &Path,
    bag_note: &str,
) -> anyhow::Result<()> {
    let eval = last
        .eval
        .context("the last iteration is always evaluated")?;
    println!(
        "{} {} seed {seed}: {} iterations in {wall:.2} s; target success {:.2} (greedy {:.2}), reward {:.3}; results in {}{bag_note}",
        setting.name(),
        setting.update().algorithm,
        setting.update().iterations,
        eval.success,
        eval.greedy_success,
        eval.reward,
        out.display()
    );
    Ok(())
}

/// The bag directory of a run writing `out`: `--bag`, else `bags/<name of out>`; refused when
/// it already holds files and the run records.
fn bag_dir(args: &TrainArgs, out: &Path) -> anyhow::Result<PathBuf> {
    let bag_dir = match &args.bag {
        Some(b) => b.clone(),
        None => PathBuf::from("bags").join(dir_name(out)?),
    };
    if !args.no_record
        && std::fs::read_dir(&bag_dir).is_ok_and(|mut entries| entries.next().is_some())
    {
        bail!(
            "bag directory {} already holds files; choose another --bag or --out, or --no-record",
            bag_dir.display()
        );
    }
    Ok(bag_dir)
}

/// Shows the update node's progress from the rows of `metrics.csv` it has written so far.
fn show_progress(bar: &ProgressBar, metrics: &Path) {
    let Ok(text) = std::fs::read_to_string(metrics) else {
        return;
    };
    let rows = text.lines().count().saturating_sub(1);
    bar.set_position(rows as u64);
    if rows == 0 {
        return;
    }
    let cells: Vec<&str> = text.lines().last().unwrap_or_default().split(',').collect();
    let number = |i: usize| cells.get(i).and_then(|c| c.parse::<f64>().ok());
    if let (Some(alpha), Some(reward), Some(success)) = (number(1), number(4), number(5)) {
        bar.set_message(progress_message(alpha, reward, success));
    }
}

/// `sprl train --transport dds`: the graph inside this process, the update node writing the
/// run directory, the recorder node the bag.
fn run_dds(args: TrainArgs) -> anyhow::Result<()> {
    // A resumed run is the bag's: its setting, seed and run id (the update node recomputes
    // the bag and checks it again before it goes on).
    let recorded = args
        .resume
        .as_deref()
        .map(|bag| RecordedRun::read(bag).with_context(|| format!("reading bag {}", bag.display())))
        .transpose()?;
    let (setting, seed, run_id) = match &recorded {
        Some(r) => (r.setting.clone(), r.seed, Some(r.run_id.clone())),
        None => (resolve_setting(&args)?, args.seed, None),
    };
    let algorithm = setting.update().algorithm;
    let out = match (&args.out, &args.resume) {
        (Some(o), _) => o.clone(),
        (None, Some(bag)) => PathBuf::from(format!("runs/{}-resumed", dir_name(bag)?)),
        (None, None) => PathBuf::from(format!("runs/{}-{algorithm}-seed{seed}", setting.name())),
    };
    // The update node refuses such a directory too, but only after the others have started.
    if out.join("metrics.csv").exists() {
        return Err(RunDirError::Exists { path: out }.into());
    }
    let bag_dir = bag_dir(&args, &out)?;
    let envs = args.envs.unwrap_or(1);
    let mut graph = LocalGraph::prepare(&LocalGraphOptions {
        setting: match (&recorded, &args.params_file) {
            (Some(r), _) => SettingSource::Loaded(Box::new(r.setting.clone())),
            (None, Some(path)) => SettingSource::File(path.clone()),
            (None, None) => SettingSource::Builtin(args.setting.clone()),
        },
        overrides: if recorded.is_some() {
            Vec::new()
        } else {
            overrides(&args)?
        },
        seed,
        envs: envs as usize,
        out: Some(out.clone()),
        eval_workers: args.workers.max(1),
        domain_id: None,
        run_id,
        resume: args.resume.clone(),
    })?;
    if graph.setting().raw() != setting.raw() {
        bail!(
            "the DDS nodes resolved another setting than `sprl train` from the same options \
             (compare {} with the in-process run's); not starting",
            out.join("config.yaml").display()
        );
    }
    if !args.no_record {
        graph.record_split(&bag_dir, args.bag_split_size)?;
    }
    for (node, params) in graph.node_params() {
        tracing::debug!(node, "parameters: {params:?}");
    }
    {
        let stop = graph.stop_handle();
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
            .context("installing the SIGINT/SIGTERM handler")?;
    }
    let bar = progress_bar(args.quiet, setting.update().iterations as u64);
    let domain = graph.domain_id();
    let metrics = out.join("metrics.csv");
    let start = Instant::now();
    let result = std::thread::scope(|scope| {
        let running = scope.spawn(|| graph.run_recorded());
        while !running.is_finished() {
            if !args.quiet {
                show_progress(&bar, &metrics);
            }
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
        running
            .join()
            .unwrap_or_else(|payload| std::panic::resume_unwind(payload))
    });
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let bag_note = match (&result.recording, args.no_record) {
        (_, true) => String::new(),
        (Some(r), false) => format!(
            "; {} messages recorded in {}",
            r.counts.values().sum::<u64>(),
            r.bag.as_deref().unwrap_or(&bag_dir).display()
        ),
        (None, false) => format!("; the bag {} is unfinished", bag_dir.display()),
    };
    let summary = match result.outcome {
        Ok(Some(s)) => s,
        Ok(None) => bail!(
            "the DDS graph ended without a run directory in {}",
            out.display()
        ),
        Err(LocalGraphError::Stopped) => {
            bail!(
                "run stopped by a signal; metrics so far are in {}{bag_note}",
                out.display()
            )
        }
        Err(e) => {
            return Err(e).with_context(|| {
                format!(
                    "DDS graph in domain {domain} with {envs} environment node(s) stopped; \
                     metrics so far are in {}{bag_note}",
                    out.display()
                )
            });
        }
    };
    print_summary(&setting, seed, &summary.last, wall, &out, &bag_note)
}
