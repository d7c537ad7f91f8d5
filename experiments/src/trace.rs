//! Trajectories of a run's final policy: the mean `theta` of the final policy (clipped to
//! the parameter bounds, as the evaluation's greedy rollouts) on the first evaluation
//! contexts of the setting (drawn from the target distribution), with the evaluation's
//! noise streams.
//!
//! A narrow target (3 sigma below [`NARROW`] of the context box in every dimension, as in
//! "precision") is drawn as one panel: the scene of the target mean with [`TRAJECTORIES`]
//! trajectories. A wide target ("global") gets [`WIDE_PANELS`] panels, each the scene of
//! its own context with its one trajectory, since one scene would misplace the gates.

use std::path::Path;

use sprl_core::roles::Evaluator;
use sprl_core::rundir::FinalState;
use sprl_core::seed::{Stream, stream};

use crate::error::{ExperimentError, Result};
use crate::figures::scene::scene_for;
use crate::figures::trajectories::TrajectoryPanel;
use crate::plot::run_setting;
use crate::trainer::{build_environment, environment_config};

/// Episodes drawn per run for a narrow target.
pub const TRAJECTORIES: usize = 12;
/// Panels (contexts) drawn per run for a wide target.
pub const WIDE_PANELS: usize = 4;
/// A target is narrow if its 3-sigma half-width is below this share of the box width.
pub const NARROW: f64 = 0.25;

/// The trajectory panels of the run in `run` (drawn in colour `series`), or `None` if its
/// environment has no drawing.
pub fn panels(run: &Path, title: &str, series: usize) -> Result<Option<Vec<TrajectoryPanel>>> {
    let setting = run_setting(run)?;
    let Some(drawer) = scene_for(&environment_config(&setting)?) else {
        return Ok(None);
    };
    let path = run.join("policy.json");
    let text = std::fs::read_to_string(&path).map_err(ExperimentError::io(&path))?;
    let state: FinalState =
        serde_json::from_str(&text).map_err(|e| ExperimentError::format(&path, e.to_string()))?;
    let env = build_environment(&setting)?;
    let evaluator = Evaluator::new(&setting, env.clone());
    let (lower, upper) = setting.theta_bounds();
    let seed = setting.update().evaluation.seed;
    let ctx = &setting.curriculum().context;
    let d = ctx.lower.len();
    let narrow = (0..d).all(|k| {
        3.0 * ctx.target_covariance[k * d + k].sqrt() < NARROW * (ctx.upper[k] - ctx.lower[k])
    });
    let count = if narrow { TRAJECTORIES } else { WIDE_PANELS };
    let mut paths = Vec::new();
    let mut success = Vec::new();
    let contexts: Vec<Vec<f64>> = evaluator.contexts().iter().take(count).cloned().collect();
    for (k, c) in contexts.iter().enumerate() {
        let mut theta = state.policy.mean(c);
        for ((v, lo), hi) in theta.iter_mut().zip(&lower).zip(&upper) {
            *v = v.clamp(*lo, *hi);
        }
        let mut noise = stream(seed, Stream::EvalNoise, state.iteration, k as u64);
        let mut trace = Vec::new();
        let outcome = env
            .rollout(c, theta.as_slice(), &mut noise, Some(&mut trace))
            .map_err(|e| ExperimentError::format(&path, format!("rollout of context {k}: {e}")))?;
        paths.push(trace);
        success.push(outcome.success);
    }
    if narrow {
        let solved = success.iter().filter(|s| **s).count();
        return Ok(Some(vec![TrajectoryPanel {
            title: format!("{title}: {solved} of {} succeed", success.len()),
            scene: drawer.scene(&ctx.target_mean),
            paths,
            success,
            series,
        }]));
    }
    Ok(Some(
        contexts
            .iter()
            .zip(paths)
            .zip(success)
            .map(|((c, path), ok)| TrajectoryPanel {
                title: format!(
                    "{title}, c = ({}): {}",
                    c.iter()
                        .map(|v| format!("{v:.2}"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    if ok { "success" } else { "failure" }
                ),
                scene: drawer.scene(c),
                paths: vec![path],
                success: vec![ok],
                series,
            })
            .collect(),
    ))
}
