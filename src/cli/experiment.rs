//! `sprl experiment`: many seeds of several algorithms on one setting, in parallel and
//! resumable, then the summary tables and figures; `sprl plot`: redraw them from the files.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sprl_core::config::Setting;
use sprl_experiments::driver::{self, Plan, Progress};
use sprl_experiments::plot;
use sprl_experiments::trainer::SettingTrainer;

/// Run seeds of several algorithms on one setting in parallel (resumable), then write
/// summary.csv, final.md and the figures.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Built-in setting (gate-precision, gate-global, gate-precision-authors,
    /// gate-global-authors, ...) or a parameter file.
    #[arg(long, default_value = "gate-precision")]
    pub setting: String,
    /// Comma-separated algorithms.
    #[arg(long, value_delimiter = ',', default_value = "sprl,creps")]
    pub algorithms: Vec<String>,
    /// Seeds per algorithm: runs `seed-<first>` .. `seed-<first + seeds - 1>`.
    #[arg(long, default_value_t = 20)]
    pub seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Runs trained at the same time (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory (created; resumed if it holds this experiment).
    #[arg(long)]
    pub out: PathBuf,
    /// Override a parameter of the setting, `node.name:=value` (repeatable), e.g.
    /// `-p update.iterations:=50`.
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    pub params: Vec<String>,
    /// Skip drawing the figures at the end.
    #[arg(long)]
    pub no_plot: bool,
}

/// Redraw the summary and figures of an experiment directory or a run directory.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// An experiment directory (written by `sprl experiment`) or a run directory.
    pub dir: PathBuf,
}

fn load_setting(name: &str, params: &[String]) -> anyhow::Result<Setting> {
    let path = PathBuf::from(name);
    let mut setting = if path.is_file() {
        Setting::load(&path)?
    } else {
        Setting::builtin(name)?
    };
    for p in params {
        let Some((key, value)) = p.split_once(":=") else {
            bail!("parameter override `{p}` is not of the form node.name:=value");
        };
        setting.set(key, value)?;
    }
    Ok(setting)
}

/// Runs `sprl experiment`.
pub fn run_experiment(args: ExperimentArgs) -> anyhow::Result<()> {
    let setting = load_setting(&args.setting, &args.params)?;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let trainer = SettingTrainer::new(setting, 1)?;
    let seeds: Vec<u64> = (0..args.seeds).map(|k| args.first_seed + k).collect();
    let plan = Plan {
        out: args.out.clone(),
        algorithms: args.algorithms.clone(),
        seeds,
        jobs,
    };
    let prepared = driver::prepare(plan, &trainer)?;
    let total_runs = prepared.jobs.len() + prepared.skipped.len();
    eprintln!(
        "{}: {} runs ({} finished and kept, {} to train) on {jobs} threads into {}",
        trainer.setting().name(),
        total_runs,
        prepared.skipped.len(),
        prepared.jobs.len(),
        args.out.display()
    );
    let bar = ProgressBar::new(prepared.total_iterations);
    bar.set_style(
        ProgressStyle::with_template(
            "[{elapsed_precise}] {bar:30} {pos}/{len} iterations, {per_sec}, {eta} left; {msg}",
        )
        .context("progress bar template")?,
    );
    // Without a terminal the bar is hidden; its messages then go to stderr as lines.
    let say = |line: String| {
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
    };
    let done = AtomicUsize::new(prepared.skipped.len());
    bar.set_message(format!(
        "seeds done {}/{total_runs}",
        prepared.skipped.len()
    ));
    let report = driver::run(&prepared, &trainer, &|p| match p {
        Progress::Iteration { .. } => bar.inc(1),
        Progress::Finished {
            algorithm,
            seed,
            elapsed,
        } => {
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            bar.set_message(format!("seeds done {d}/{total_runs}"));
            say(format!(
                "finished {algorithm} seed {seed} in {:.1} s ({d}/{total_runs} done)",
                elapsed.as_secs_f64()
            ));
        }
        Progress::Restarting { dir } => say(format!(
            "warning: {} holds an unfinished run (no summary.json): removing it and training again",
            dir.display()
        )),
        Progress::Failed {
            algorithm,
            seed,
            message,
        } => say(format!("error: {algorithm} seed {seed}: {message}")),
        Progress::Started { .. } => {}
    });
    bar.finish_and_clear();
    let report = match report {
        Ok(report) => report,
        Err(e) => {
            // Summarise and draw what did finish, then report the failures.
            if !args.no_plot {
                print_plot(plot::plot_experiment(&args.out)?);
            }
            return Err(e.into());
        }
    };
    eprintln!(
        "trained {} runs in {:.1} s ({} kept)",
        report.trained.len(),
        report.elapsed.as_secs_f64(),
        report.skipped.len()
    );
    if !args.no_plot {
        print_plot(plot::plot_experiment(&args.out)?);
    }
    Ok(())
}

fn print_plot(out: plot::PlotOutput) {
    for f in &out.files {
        println!("{}", f.display());
    }
    for s in &out.skipped {
        eprintln!("not drawn: {s}");
    }
}

/// Runs `sprl plot`.
pub fn run_plot(args: PlotArgs) -> anyhow::Result<()> {
    print_plot(plot::plot(&args.dir)?);
    Ok(())
}
