//! The two PD controllers theta encodes (thesis 2.3, 5.1).

use sprl_core::env::EnvError;

use super::config::THESIS_THETA_DIM;
use super::wall::WALL_Y;

/// The fixed goal height `y~_2` of controller 2 (thesis 2.3).
pub const GOAL2_Y: f64 = 0.0;

/// One PD controller `PD_i(s) = K_i (g_i - s) + k_i` (thesis 2.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdController {
    /// Feedback matrix `K_i`, row-major.
    pub gain: [[f64; 2]; 2],
    /// Offset `k_i`.
    pub offset: [f64; 2],
    /// Goal `g_i = [x~_i, y~_i]`.
    pub goal: [f64; 2],
}

impl PdController {
    /// The action `K (g - s) + k` at state `s` (thesis 2.3).
    pub fn action(&self, s: [f64; 2]) -> [f64; 2] {
        let e = [self.goal[0] - s[0], self.goal[1] - s[1]];
        [
            self.gain[0][0] * e[0] + self.gain[0][1] * e[1] + self.offset[0],
            self.gain[1][0] * e[0] + self.gain[1][1] * e[1] + self.offset[1],
        ]
    }
}

/// The two PD controllers encoded by theta.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerPair {
    /// Controller 1, steering towards the gate (goal height 2.5).
    pub first: PdController,
    /// Controller 2, steering towards the origin (goal height 0).
    pub second: PdController,
}

impl ControllerPair {
    /// Decodes theta (thesis 5.1, layout of the authors' code): `K_1 = theta[0..4]` row-major,
    /// `k_1 = theta[4..6]`, `x~_1 = theta[6]`, `K_2 = theta[7..11]`, `k_2 = theta[11..13]`,
    /// `x~_2 = theta[13]`; entries past 14 are ignored. `theta` must have at least 14 entries.
    pub fn from_theta(theta: &[f64]) -> Result<Self, EnvError> {
        if theta.len() < THESIS_THETA_DIM {
            return Err(EnvError::WrongLength {
                what: "theta",
                expected: THESIS_THETA_DIM,
                actual: theta.len(),
            });
        }
        let pd = |t: &[f64], goal_y: f64| PdController {
            gain: [[t[0], t[1]], [t[2], t[3]]],
            offset: [t[4], t[5]],
            goal: [t[6], goal_y],
        };
        Ok(ControllerPair {
            first: pd(&theta[0..7], WALL_Y),
            second: pd(&theta[7..14], GOAL2_Y),
        })
    }
}
