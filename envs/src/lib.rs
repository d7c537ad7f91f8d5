//! # sprl-envs
//!
//! The environments of thesis chapter 5 on the Rapier physics engine, behind the
//! [`sprl_core::env::Environment`] seam:
//! - [`gate`]: the point mass that must pass a gate in a wall (thesis 2.3 and 5.1);
//! - [`reacher`]: a 7-joint Fetch-like arm as a Rapier multibody, free reaching (5.2) and
//!   reaching among obstacles on a table (5.3).
//!
//! Each environment is configured by the `environment` section of a setting's parameter
//! file; [`EnvConfig`] is that section, tagged by its `env` key.

pub mod gate;
pub mod reacher;
pub mod scenery;

pub use scenery::build_scenery;

use serde::{Deserialize, Serialize};
use sprl_core::env::Environment;

/// The `environment` section of a setting, tagged by `env: gate | reacher | reacher-obstacle`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "env", rename_all = "kebab-case")]
pub enum EnvConfig {
    /// The gate point mass (thesis 5.1).
    Gate(gate::GateConfig),
    /// The free 3-D reacher (thesis 5.2).
    Reacher(reacher::ReacherConfig),
    /// The reacher with obstacles (thesis 5.3).
    ReacherObstacle(reacher::ObstacleConfig),
}

/// Why an environment could not be built from its configuration.
#[derive(Debug, thiserror::Error)]
#[error("environment parameter `{parameter}` = {value}: {reason}")]
pub struct BuildError {
    /// The offending parameter, as named in the parameter file.
    pub parameter: String,
    /// Its value, as text.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

impl EnvConfig {
    /// Builds the environment this section describes, validating every value.
    pub fn build(&self) -> Result<Box<dyn Environment>, BuildError> {
        match self {
            EnvConfig::Gate(c) => Ok(Box::new(gate::Gate::new(c)?)),
            EnvConfig::Reacher(c) => Ok(Box::new(reacher::Reacher::new(c)?)),
            EnvConfig::ReacherObstacle(c) => Ok(Box::new(reacher::ReacherObstacle::new(c)?)),
        }
    }
}

/// Builds the environment of a setting from its `environment` section, with errors that
/// name the setting's file.
pub fn build_environment(
    setting: &sprl_core::config::Setting,
) -> Result<std::sync::Arc<dyn Environment>, sprl_core::config::ConfigError> {
    let env =
        env_config(setting)?
            .build()
            .map_err(|e| sprl_core::config::ConfigError::Invalid {
                source_name: setting.source().to_string(),
                parameter: format!("environment.{}", e.parameter),
                value: e.value,
                reason: e.reason,
            })?;
    Ok(std::sync::Arc::from(env))
}

/// The `environment` section of a setting, parsed.
fn env_config(
    setting: &sprl_core::config::Setting,
) -> Result<EnvConfig, sprl_core::config::ConfigError> {
    serde_yaml_ng::from_value(setting.environment().clone()).map_err(|e| {
        sprl_core::config::ConfigError::Parse {
            source_name: setting.source().to_string(),
            message: format!("section `environment`: {e}"),
        }
    })
}
