//! The 7-joint Fetch-like arm on Rapier: free reaching (thesis 5.2) and reaching among
//! obstacles on a table (thesis 5.3).
//!
//! Skeleton: the configuration types and the environment seam; the arm follows.

use serde::{Deserialize, Serialize};
use sprl_core::env::{EnvError, Environment, Outcome, Point};
use sprl_core::seed::StreamRng;

use crate::BuildError;

/// The `environment` section of the `reacher` setting (thesis 5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReacherConfig {
    /// Steps per episode (thesis 5.2: 50).
    pub steps: usize,
    /// Number of basis functions `L` (thesis 5.2: 10).
    pub basis_functions: usize,
    /// Reward scale `kappa` (thesis 5.2: 10).
    pub kappa: f64,
    /// Action penalty `nu` (thesis 5.2: 1e-2).
    pub nu: f64,
}

/// The `environment` section of the `reacher-obstacle` setting (thesis 5.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Steps per episode (150).
    pub steps: usize,
    /// Number of basis functions `L` (thesis 5.3: 20).
    pub basis_functions: usize,
    /// Reward scale `kappa` (thesis 5.3: 20).
    pub kappa: f64,
    /// Action penalty `nu` (thesis 5.3: 1e-2).
    pub nu: f64,
}

/// Free reaching of a 3-D goal (thesis 5.2).
#[derive(Debug)]
pub struct Reacher {
    config: ReacherConfig,
}

impl Reacher {
    /// Builds the environment, validating the configuration.
    pub fn new(config: &ReacherConfig) -> Result<Reacher, BuildError> {
        Ok(Reacher {
            config: config.clone(),
        })
    }
}

impl Environment for Reacher {
    fn name(&self) -> &str {
        "reacher"
    }
    fn context_dim(&self) -> usize {
        3
    }
    fn theta_dim(&self) -> usize {
        self.config.basis_functions * 3
    }
    fn rollout(
        &self,
        context: &[f64],
        theta: &[f64],
        _rng: &mut StreamRng,
        _trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError> {
        self.check_inputs(context, theta)?;
        Err(EnvError::Diverged("reacher not implemented yet".into()))
    }
}

/// Reaching among obstacles on a table (thesis 5.3).
#[derive(Debug)]
pub struct ReacherObstacle {
    config: ObstacleConfig,
}

impl ReacherObstacle {
    /// Builds the environment, validating the configuration.
    pub fn new(config: &ObstacleConfig) -> Result<ReacherObstacle, BuildError> {
        Ok(ReacherObstacle {
            config: config.clone(),
        })
    }
}

impl Environment for ReacherObstacle {
    fn name(&self) -> &str {
        "reacher-obstacle"
    }
    fn context_dim(&self) -> usize {
        2
    }
    fn theta_dim(&self) -> usize {
        self.config.basis_functions * 2
    }
    fn rollout(
        &self,
        context: &[f64],
        theta: &[f64],
        _rng: &mut StreamRng,
        _trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError> {
        self.check_inputs(context, theta)?;
        Err(EnvError::Diverged(
            "reacher-obstacle not implemented yet".into(),
        ))
    }
}
