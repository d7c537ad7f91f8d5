//! The gate environment (thesis 2.3 and 5.1): a point mass in the plane, driven by two PD
//! controllers, must pass a gate in a wall at height `y = 2.5` and then reach the origin.
//!
//! # Dynamics (thesis eq. in 2.3 and 5.1)
//! The state `s = [x, y]` starts at [`START`] and follows, for [`GateConfig::steps`] steps of
//! length [`GateConfig::dt`],
//!
//! ```text
//! s' = s + dt (a + [5, -1] + delta),   delta ~ N(0, noise_std^2 I)
//! a  = K_i (g_i - s) + k_i             (PD_i of thesis 2.3)
//! ```
//!
//! with `theta = (K_1 row-major, k_1, x~_1, K_2 row-major, k_2, x~_2)` in R^14 and the fixed goal
//! heights `y~_1 = 2.5`, `y~_2 = 0` (see [`ControllerPair::from_theta`]). Controller 1 is active
//! until the state first satisfies `y - 2.5 < 0.01`; from then on controller 2 acts for good.
//!
//! # The wall
//! The wall is checked only on a downward crossing, `y >= 2.5 > y'`, as in the authors' code. The
//! crossing is found by a Rapier ray cast along the step against the wall's colliders
//! ([`GateWall`]); a hit on the wall's top face is a crash, and the episode ends at the crash point
//! `[x_cross, 2.5]` (thesis 2.3: "x_f and y_f are set to the current position"). The context is
//! `c = [gate_x, half_width]`: the gap is `|x - gate_x| <= half_width` (thesis 2.3 reads
//! `c = [-4, 0.1]` as `x in [-4.1, -3.9]`). [`analytic_crossing`] is the same rule in closed form,
//! kept for the cross-check test and for steps outside the f32 range of the colliders.
//!
//! # Randomness (determinism)
//! Each executed step draws exactly two standard normals from the episode's stream, first the x
//! then the y perturbation, before the state update; nothing else is drawn. A crashed episode
//! draws nothing for the steps it does not execute. With `noise_std = 0` nothing is drawn at all.
//! The authors' code draws its 100 x 2 perturbations up front; the distribution of the executed
//! steps is the same.

mod config;
mod controllers;
mod reward;
mod simulation;
mod wall;

pub use config::{
    AUTHORS_NOISE_STD, AUTHORS_THETA_DIM, GateConfig, RewardKind, THESIS_NOISE_STD,
    THESIS_THETA_DIM,
};
pub use controllers::{ControllerPair, GOAL2_Y, PdController};
pub use reward::{REWARD_FLOOR, Reward};
pub use simulation::{CONTEXT_DIM, DRIFT, Episode, Gate, START, SUCCESS_DISTANCE, SWITCH_MARGIN};
pub use wall::{
    BASE_HALF_THICKNESS, Crossing, GateWall, RAPIER_RANGE, WALL_Y, analytic_crossing, crossing_x,
};
