//! Drawing every figure of an experiment directory or of a single run directory from the
//! files already there (`sprl plot`), and after an experiment (`sprl experiment`).

use std::path::{Path, PathBuf};

use sprl_core::config::Setting;

use crate::error::{ExperimentError, Result};
use crate::figures::context::{ContextEvolution, ContextFrame, Gaussian2, chosen_iterations};
use crate::figures::curves::LearningCurves;
use crate::figures::trajectories::{Trajectories, TrajectoryPanel};
use crate::layout;
use crate::metrics::RunMetrics;
use crate::summary::{Summary, summarise};
use crate::trace;

/// Number of snapshots in the context-evolution figure.
pub const SNAPSHOTS: usize = 8;

/// What a plot call wrote, and what it could not draw and why.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlotOutput {
    /// Files written (PNG and SVG of every figure, summary tables).
    pub files: Vec<PathBuf>,
    /// Figures skipped, with the reason.
    pub skipped: Vec<String>,
}

/// Redraws `path`: an experiment directory (has `experiment.json`) or a run directory
/// (has `metrics.csv`).
pub fn plot(path: &Path) -> Result<PlotOutput> {
    if path.join(layout::MANIFEST_FILE).is_file() {
        plot_experiment(path)
    } else if layout::is_run_dir(path) {
        plot_run(path)
    } else {
        Err(ExperimentError::Invalid(format!(
            "{} is neither an experiment directory (no {}) nor a run directory (no {})",
            path.display(),
            layout::MANIFEST_FILE,
            layout::METRICS_FILE
        )))
    }
}

/// The setting an experiment was run with (`<out>/setting.yaml`, named as in the manifest).
pub fn experiment_setting(out: &Path) -> Result<Setting> {
    let manifest = crate::driver::read_manifest(out)?;
    let path = out.join(layout::SETTING_FILE);
    let text = std::fs::read_to_string(&path).map_err(ExperimentError::io(&path))?;
    Setting::from_yaml_str(&text, &manifest.setting, &path.display().to_string())
        .map_err(|e| ExperimentError::format(&path, e.to_string()))
}

/// The setting a run was trained with (`<run>/config.yaml`), named as in its
/// `summary.json`, else as in the manifest of the experiment holding it.
pub fn run_setting(run: &Path) -> Result<Setting> {
    let path = run.join("config.yaml");
    let setting =
        Setting::load(&path).map_err(|e| ExperimentError::format(&path, e.to_string()))?;
    let from_summary = std::fs::read_to_string(run.join(layout::FINISHED_MARKER))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("setting")?.as_str().map(str::to_string));
    let from_manifest = || {
        let out = run.parent()?.parent()?;
        crate::driver::read_manifest(out).ok().map(|m| m.setting)
    };
    Ok(match from_summary.or_else(from_manifest) {
        Some(name) => setting.with_name(&name),
        None => setting,
    })
}

/// The last two components of `path` (`<algorithm>/seed-<n>`), for titles.
fn short(path: &Path) -> String {
    let parts: Vec<String> = path
        .components()
        .rev()
        .take(2)
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.into_iter().rev().collect::<Vec<_>>().join("/")
}

fn frame(setting: &Setting) -> Option<(ContextFrame, Gaussian2)> {
    let c = &setting.curriculum().context;
    if c.lower.len() != 2 {
        return None;
    }
    Some((
        ContextFrame {
            names: [c.names[0].clone(), c.names[1].clone()],
            lower: [c.lower[0], c.lower[1]],
            upper: [c.upper[0], c.upper[1]],
            target: Gaussian2::new(&c.target_mean, &c.target_covariance)?,
        },
        Gaussian2::new(&c.initial_mean, &c.initial_covariance)?,
    ))
}

fn save(fig: &impl sprl_viz::Figure, stem: PathBuf, out: &mut PlotOutput) -> Result<()> {
    out.files.extend(sprl_viz::save(fig, &stem)?);
    Ok(())
}

fn context_figure(
    title: &str,
    setting: &Setting,
    metrics: &RunMetrics,
    stem: PathBuf,
    out: &mut PlotOutput,
) -> Result<()> {
    let Some((frame, initial)) = frame(setting) else {
        out.skipped.push(format!(
            "context evolution: the context has {} dimensions (see the entropy figure)",
            setting.context_dim()
        ));
        return Ok(());
    };
    let its = chosen_iterations(metrics.last_iteration().unwrap_or(0), SNAPSHOTS);
    let fig = ContextEvolution::from_metrics(title, frame, Some(initial), metrics, &its);
    save(&fig, stem, out)
}

/// All figures and tables of an experiment directory.
pub fn plot_experiment(dir: &Path) -> Result<PlotOutput> {
    let mut out = PlotOutput::default();
    let setting = experiment_setting(dir)?;
    let summary = Summary::of_experiment(dir)?;
    summary.write(dir)?;
    out.files.extend([
        dir.join(layout::SUMMARY_FILE),
        dir.join(layout::FINAL_TABLE_FILE),
    ]);
    if summary.algorithms.is_empty() {
        out.skipped.push("all figures: no finished run yet".into());
        return Ok(out);
    }
    let figures = dir.join(layout::FIGURES_DIR);
    let name = setting.name();
    let curves = LearningCurves::from_summary(
        &format!("{name}: target contexts, median and 10-90 % across seeds"),
        &summary.algorithms,
    );
    save(&curves, figures.join("learning-curves"), &mut out)?;
    let entropy = LearningCurves::entropy_from_summary(
        &format!("{name}: entropy of the context distribution"),
        &summary.algorithms,
    );
    save(&entropy, figures.join("context-entropy"), &mut out)?;

    // One representative run per algorithm: the seed whose final target success is
    // closest to the median (ties: the lowest seed).
    let mut panels = Vec::new();
    let mut columns = 1;
    for (series, a) in summary.algorithms.iter().enumerate() {
        let Some(seed) = representative_seed(dir, a)? else {
            continue;
        };
        let run = layout::run_dir(dir, &a.algorithm, seed);
        // Every self-paced algorithm moves its context distribution: SPRL's figure keeps
        // its name, the chapter 7 variants' carry theirs.
        if a.algorithm != "creps" {
            let m = RunMetrics::read(&run.join(layout::METRICS_FILE))?;
            let stem = match a.algorithm.as_str() {
                "sprl" => "context-evolution".to_string(),
                other => format!("context-evolution-{other}"),
            };
            let label = match a.algorithm.as_str() {
                "sprl" => "SPRL".to_string(),
                other => other.to_string(),
            };
            context_figure(
                &format!("{name}: context distribution of {label}, seed {seed} (3 sigma)"),
                &setting,
                &m,
                figures.join(stem),
                &mut out,
            )?;
        }
        match trace::panels(&run, &format!("{} (seed {seed})", a.algorithm), series) {
            Ok(Some(p)) => {
                columns = p.len();
                panels.extend(p);
            }
            Ok(None) => {}
            Err(e) => out
                .skipped
                .push(format!("trajectories of {}: {e}", run.display())),
        }
    }
    // One panel per algorithm (a narrow target): side by side.
    if columns == 1 {
        columns = panels.len();
    }
    draw_trajectories(
        name,
        columns,
        panels,
        figures.join("trajectories"),
        &mut out,
    )?;
    Ok(out)
}

fn draw_trajectories(
    name: &str,
    columns: usize,
    panels: Vec<TrajectoryPanel>,
    stem: PathBuf,
    out: &mut PlotOutput,
) -> Result<()> {
    if panels.is_empty() {
        out.skipped
            .push("trajectories: no run with a drawable environment and final policy".into());
        return Ok(());
    }
    let fig = Trajectories {
        title: format!("{name}: final policies (mean) on target contexts"),
        panels,
        columns,
    };
    save(&fig, stem, out)
}

fn representative_seed(dir: &Path, a: &crate::summary::AlgorithmSummary) -> Result<Option<u64>> {
    let (Some(it), Some(b)) = (a.last.iteration, a.last.eval_success) else {
        return Ok(a.seeds.first().copied());
    };
    let mut best: Option<(f64, u64)> = None;
    for &seed in &a.seeds {
        let m =
            RunMetrics::read(&layout::run_dir(dir, &a.algorithm, seed).join(layout::METRICS_FILE))?;
        if let Some(v) = m.value("eval_success", it) {
            let d = (v - b.q[1]).abs();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, seed));
            }
        }
    }
    Ok(best.map(|(_, s)| s).or(a.seeds.first().copied()))
}

/// All figures of a single run directory, into `<run>/figures/`.
pub fn plot_run(run: &Path) -> Result<PlotOutput> {
    let mut out = PlotOutput::default();
    let setting = run_setting(run)?;
    let metrics = RunMetrics::read(&run.join(layout::METRICS_FILE))?;
    let algorithm = setting.update().algorithm.to_string();
    let figures = run.join(layout::FIGURES_DIR);
    let one = summarise(&algorithm, &[(0, metrics.clone())]);
    let title = format!("{}: {} run {}", setting.name(), algorithm, short(run));
    let curves = LearningCurves::from_summary(&title, std::slice::from_ref(&one));
    save(&curves, figures.join("learning-curves"), &mut out)?;
    let entropy = LearningCurves::entropy_from_summary(&title, std::slice::from_ref(&one));
    save(&entropy, figures.join("context-entropy"), &mut out)?;
    if setting.update().algorithm.is_self_paced() {
        context_figure(
            &format!(
                "{}: context distribution of {} (3 sigma)",
                setting.name(),
                short(run)
            ),
            &setting,
            &metrics,
            figures.join("context-evolution"),
            &mut out,
        )?;
    } else {
        out.skipped.push(format!(
            "context evolution: {algorithm} samples the target distribution throughout"
        ));
    }
    match trace::panels(run, &algorithm, 0) {
        Ok(Some(p)) => draw_trajectories(
            setting.name(),
            p.len(),
            p,
            figures.join("trajectories"),
            &mut out,
        )?,
        Ok(None) => out
            .skipped
            .push("trajectories: this environment has no drawing".into()),
        Err(e) => out.skipped.push(format!("trajectories: {e}")),
    }
    Ok(out)
}
