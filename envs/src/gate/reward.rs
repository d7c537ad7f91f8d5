//! The reward of an episode (thesis 5.1, or the authors' code).

use super::config::RewardKind;

/// Lower clip of the reward before any offset (thesis 5.1, authors' code): -100.
pub const REWARD_FLOOR: f64 = -100.0;

/// The reward of thesis 5.1 or of the authors' code, as configured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reward {
    /// Which formula.
    pub kind: RewardKind,
    /// Multiplier of `exp(-||x_f||)`.
    pub kappa: f64,
    /// Multiplier of the summed squared action norms.
    pub nu: f64,
}

impl Reward {
    /// The reward of an episode with final distance `d = ||x_f||` to the origin and action cost
    /// `sum_i a_i^T a_i` (thesis 5.1, reward with kappa, nu and the -100 clip).
    ///
    /// - thesis: `max(-100, kappa exp(-d) - nu cost)`;
    /// - authors: `100 + max(-100, kappa exp(-min(300, d)) - nu cost)`.
    ///
    /// An infinite cost (diverged controller) gives the clip floor; NaN inputs give NaN.
    pub fn evaluate(&self, final_distance: f64, action_cost: f64) -> f64 {
        match self.kind {
            RewardKind::Thesis => {
                clip_floor(self.kappa * (-final_distance).exp() - self.nu * action_cost)
            }
            RewardKind::Authors => {
                let d = if final_distance.is_nan() {
                    final_distance
                } else {
                    final_distance.min(300.0)
                };
                100.0 + clip_floor(self.kappa * (-d).exp() - self.nu * action_cost)
            }
        }
    }
}

/// `max(-100, r)`, keeping NaN (unlike `f64::max`) so that it can be reported.
fn clip_floor(r: f64) -> f64 {
    if r < REWARD_FLOOR { REWARD_FLOOR } else { r }
}
