//! The `environment` section of a gate setting ([`GateConfig`]) and its reward variants.

use serde::{Deserialize, Serialize};

use crate::BuildError;

/// Perturbation standard deviation of the thesis, `sqrt(1e-3)` (delta ~ N(0, 1e-3 I), 2.3).
pub const THESIS_NOISE_STD: f64 = 0.031_622_776_601_683_79;
/// Perturbation standard deviation of the authors' code.
pub const AUTHORS_NOISE_STD: f64 = 0.05;
/// Dimension of theta in the thesis (5.1): 14.
pub const THESIS_THETA_DIM: usize = 14;
/// Dimension of theta in the authors' code: 16, of which the last two are unused.
pub const AUTHORS_THETA_DIM: usize = 16;

/// Which reward of the gate is computed (thesis 5.1 vs. the authors' published code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardKind {
    /// Thesis 5.1: `kappa exp(-||x_f||) - nu sum_i a_i^T a_i`, clipped below at -100;
    /// `kappa = 100`, `nu = 1e-4` unless overridden.
    Thesis,
    /// Authors' code: `100 + max(-100, kappa exp(-min(300, ||s_T||)) - nu sum_i ||a_i||^2)`;
    /// `kappa = 10`, `nu = 1e-4` unless overridden.
    Authors,
}

impl RewardKind {
    /// The default `kappa` of this variant.
    pub fn default_kappa(self) -> f64 {
        match self {
            RewardKind::Thesis => 100.0,
            RewardKind::Authors => 10.0,
        }
    }

    /// The default `nu` of this variant (1e-4 in both).
    pub fn default_nu(self) -> f64 {
        1e-4
    }
}

fn default_theta_dim() -> usize {
    THESIS_THETA_DIM
}

/// The `environment` section of a gate setting (`env: gate` in the parameter file).
///
/// ```yaml
/// env: gate
/// reward: thesis            # or: authors
/// noise_std: 0.0316227766016838
/// steps: 100
/// dt: 0.05
/// # optional: theta_dim (14 or 16), kappa, nu
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GateConfig {
    /// Which reward formula (thesis 5.1 or the authors' code).
    pub reward: RewardKind,
    /// Standard deviation of the per-axis perturbation `delta` (velocity units; thesis
    /// `sqrt(1e-3)` ~ 0.0316, authors 0.05). Must be finite and >= 0.
    pub noise_std: f64,
    /// Number of state transitions per episode (100). Must be >= 1.
    pub steps: usize,
    /// Time step in seconds (0.05). Must be finite and > 0.
    pub dt: f64,
    /// Length of theta: 14 (thesis) or 16 (the authors' layout; entries 14 and 15 unused).
    #[serde(default = "default_theta_dim")]
    pub theta_dim: usize,
    /// Override of the reward's distance multiplier `kappa` (default: 100 thesis, 10 authors).
    /// Thesis 2.3's first formulation, `10 (exp(-d) - 1e-5 sum u^T u)`, is `kappa = 10`,
    /// `nu = 1e-4` with `reward: thesis`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<f64>,
    /// Override of the action penalty multiplier `nu` (default 1e-4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu: Option<f64>,
}

impl GateConfig {
    /// The thesis' gate (5.1): thesis reward, noise `N(0, 1e-3 I)`, 100 steps of 0.05 s.
    pub fn thesis() -> Self {
        GateConfig {
            reward: RewardKind::Thesis,
            noise_std: THESIS_NOISE_STD,
            steps: 100,
            dt: 0.05,
            theta_dim: THESIS_THETA_DIM,
            kappa: None,
            nu: None,
        }
    }

    /// The authors' published gate: their reward with the +100 offset, noise std 0.05,
    /// theta in R^16.
    pub fn authors() -> Self {
        GateConfig {
            reward: RewardKind::Authors,
            noise_std: AUTHORS_NOISE_STD,
            theta_dim: AUTHORS_THETA_DIM,
            ..GateConfig::thesis()
        }
    }
}

pub(super) fn invalid(parameter: &str, value: impl std::fmt::Display, reason: &str) -> BuildError {
    BuildError {
        parameter: parameter.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}
