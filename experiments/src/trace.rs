//! Trajectories of a run's final policy: the mean `theta` of the final policy (clipped to
//! the parameter bounds, as the evaluation's greedy rollouts) on the first
//! [`TRAJECTORIES`] evaluation contexts of the setting (drawn from the target
//! distribution), with the evaluation's noise streams.

use std::path::Path;

use sprl_core::roles::Evaluator;
use sprl_core::rundir::FinalState;
use sprl_core::seed::{Stream, stream};

use crate::error::{ExperimentError, Result};
use crate::figures::scene::scene_for;
use crate::figures::trajectories::TrajectoryPanel;
use crate::plot::run_setting;
use crate::trainer::{build_environment, environment_config};

/// Episodes drawn per run.
pub const TRAJECTORIES: usize = 12;

/// The trajectory panel of the run in `run`, or `None` if its environment has no drawing.
pub fn panel(run: &Path, title: &str) -> Result<Option<TrajectoryPanel>> {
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
    let seed = setting.update.evaluation.seed;
    let mut paths = Vec::new();
    let mut success = Vec::new();
    for (k, c) in evaluator.contexts().iter().take(TRAJECTORIES).enumerate() {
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
    let solved = success.iter().filter(|s| **s).count();
    let target = &setting.curriculum.context.target_mean;
    Ok(Some(TrajectoryPanel {
        title: format!("{title}: {solved} of {} succeed", success.len()),
        scene: drawer.scene(target),
        paths,
        success,
    }))
}
