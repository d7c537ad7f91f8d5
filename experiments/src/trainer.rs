//! The real [`Trainer`]: one run of a setting with `sprl_core::runner::train`, written as a
//! run directory with `sprl_core::rundir::RunDir` (`config.yaml`, `metrics.csv` row by row,
//! `policy.json`, then `summary.json`).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use sprl_core::bus::BusMessage;
use sprl_core::config::{Algorithm, Setting};
use sprl_core::env::Environment;
use sprl_core::rundir::RunDir;
use sprl_core::runner::{self, RunOptions};
use sprl_core::sink;
use sprl_envs::EnvConfig;

use crate::driver::Trainer;
use crate::error::{ExperimentError, Result, RunFailure};

/// Trains runs of one setting.
#[derive(Debug, Clone)]
pub struct SettingTrainer {
    setting: Setting,
    text: String,
    workers: usize,
}

/// The environment section of `setting`, parsed and checked to build.
pub fn environment_config(setting: &Setting) -> Result<EnvConfig> {
    let config: EnvConfig =
        serde_yaml_ng::from_value(setting.environment().clone()).map_err(|e| {
            ExperimentError::Invalid(format!("{}: section `environment`: {e}", setting.source()))
        })?;
    Ok(config)
}

/// Builds the environment of `setting` (`sprl_envs::build_environment`).
pub fn build_environment(setting: &Setting) -> Result<Arc<dyn Environment>> {
    sprl_envs::build_environment(setting).map_err(|e| ExperimentError::Invalid(e.to_string()))
}

impl SettingTrainer {
    /// A trainer of `setting`, each run using `workers` threads for its episodes (results do
    /// not depend on it). Fails if the environment section does not build.
    pub fn new(setting: Setting, workers: usize) -> Result<SettingTrainer> {
        build_environment(&setting)?;
        Ok(SettingTrainer {
            text: setting.to_yaml(),
            setting,
            workers: workers.max(1),
        })
    }

    /// The setting.
    pub fn setting(&self) -> &Setting {
        &self.setting
    }
}

impl Trainer for SettingTrainer {
    fn setting_name(&self) -> &str {
        self.setting.name()
    }

    fn setting_text(&self) -> &str {
        &self.text
    }

    fn algorithms(&self) -> Vec<Algorithm> {
        Algorithm::ALL.to_vec()
    }

    fn iterations(&self, _algorithm: Algorithm) -> usize {
        self.setting.update().iterations
    }

    fn train(
        &self,
        algorithm: Algorithm,
        seed: u64,
        dir: &Path,
        on_iteration: &mut dyn FnMut(usize),
    ) -> std::result::Result<(), RunFailure> {
        let start = Instant::now();
        let mut setting = self.setting.clone();
        setting.set("update.algorithm", &algorithm.to_string())?;
        let env = sprl_envs::build_environment(&setting)?;
        let mut run_dir = RunDir::create(dir, &setting, seed)?;
        let options = RunOptions {
            seed,
            workers: self.workers,
            scenery: None,
        };
        let mut progress = sink::from_fn(|message| {
            if let BusMessage::Update(update) = message
                && update.iteration >= 0
            {
                on_iteration(update.iteration as usize);
            }
            Ok(())
        });
        let outcome = runner::train(&setting, env, options, &mut (&mut run_dir, &mut progress))?;
        Ok(run_dir.finish_run(&outcome.last, start.elapsed().as_secs_f64())?)
    }
}
