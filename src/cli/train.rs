//! `sprl train`: one training run of a setting, in process.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use sprl_core::config::{Algorithm, Setting};
use sprl_core::rundir::{FinalState, RunDir, RunSummary};
use sprl_core::runner::{self, BusMessage, RunOptions};

/// Arguments of `sprl train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// A built-in setting (gate-precision, gate-global, gate-precision-authors, ...).
    #[arg(long, default_value = "gate-precision", conflicts_with = "params_file")]
    pub setting: String,
    /// A ROS 2 parameter file instead of a built-in setting.
    #[arg(long)]
    pub params_file: Option<PathBuf>,
    /// Override the setting's algorithm.
    #[arg(long)]
    pub algorithm: Option<Algorithm>,
    /// Seed of the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Override the number of iterations.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Set a parameter, ROS 2 style: `-p update.epsilon:=0.3` (repeatable).
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    pub params: Vec<String>,
    /// Threads for episodes and evaluation (results do not depend on it).
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// Output directory (default `runs/<setting>-<algorithm>-seed<seed>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Loads the setting of `args` with its overrides applied.
pub fn resolve_setting(args: &TrainArgs) -> anyhow::Result<Setting> {
    let mut setting = match &args.params_file {
        Some(path) => Setting::load(path)?,
        None => Setting::builtin(&args.setting)?,
    };
    if let Some(a) = args.algorithm {
        setting.set("update.algorithm", &a.to_string())?;
    }
    if let Some(n) = args.iterations {
        setting.set("update.iterations", &n.to_string())?;
    }
    for p in &args.params {
        let (name, value) = p
            .split_once(":=")
            .with_context(|| format!("parameter `{p}` is not of the form name:=value"))?;
        setting.set(name, value)?;
    }
    Ok(setting)
}

/// Runs `sprl train`.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let setting = resolve_setting(&args)?;
    let env = sprl_envs::build_environment(&setting)?;
    let algorithm = setting.update.algorithm;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!("runs/{}-{algorithm}-seed{}", setting.name, args.seed))
    });
    let mut dir = RunDir::create(&out, &setting)?;
    let total = setting.update.iterations as u64;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let start = Instant::now();
    let result = runner::train(
        &setting,
        env,
        RunOptions {
            seed: args.seed,
            workers: args.workers,
        },
        &mut |msg| {
            if let BusMessage::Update(u) = msg {
                dir.record(&u.summary).map_err(|e| e.to_string())?;
                let s = &u.summary;
                bar.set_position(s.iteration as u64 + 1);
                bar.set_message(format!(
                    "alpha {:.3e}  reward {:8.3}  success {:.2}",
                    s.alpha, s.mean_reward, s.success_rate
                ));
            }
            Ok(())
        },
    );
    bar.finish_and_clear();
    let outcome = result.with_context(|| format!("run stopped; metrics so far are in {}", out.display()))?;
    let last = outcome.last;
    let wall = start.elapsed().as_secs_f64();
    dir.finish(
        &FinalState {
            setting: setting.name.clone(),
            seed: args.seed,
            iteration: last.iteration,
            policy: last.policy.clone(),
            context: last.context.clone(),
        },
        &RunSummary {
            setting: setting.name.clone(),
            algorithm: algorithm.to_string(),
            seed: args.seed,
            iterations: setting.update.iterations,
            wall_seconds: wall,
            last: last.summary.clone(),
        },
    )?;
    let eval = last.summary.eval.expect("the last iteration is always evaluated");
    println!(
        "{} {algorithm} seed {}: {} iterations in {wall:.2} s; target success {:.2} (greedy {:.2}), reward {:.3}; results in {}",
        setting.name,
        args.seed,
        setting.update.iterations,
        eval.success,
        eval.greedy_success,
        eval.reward,
        out.display()
    );
    Ok(())
}
