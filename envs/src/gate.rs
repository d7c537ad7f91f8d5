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

use rand::Rng;
use rand_distr::StandardNormal;
use rapier3d::prelude::{ColliderBuilder, ColliderSet, Ray, RayIntersection, SharedShape};
use serde::{Deserialize, Serialize};
use sprl_core::env::{EnvError, Environment, Outcome, Point};
use sprl_core::seed::StreamRng;

use crate::BuildError;

/// Start position `[x, y]` of the point mass (thesis 5.1).
pub const START: [f64; 2] = [0.0, 5.0];
/// The constant drift `[5, -1]` of the dynamics (thesis 2.3).
pub const DRIFT: [f64; 2] = [5.0, -1.0];
/// Height of the wall, and the fixed goal height `y~_1` of controller 1 (thesis 2.3).
pub const WALL_Y: f64 = 2.5;
/// The fixed goal height `y~_2` of controller 2 (thesis 2.3).
pub const GOAL2_Y: f64 = 0.0;
/// Controller 2 takes over once `y - 2.5 <` this margin (authors' code: 1e-2).
pub const SWITCH_MARGIN: f64 = 0.01;
/// An episode succeeds when `||s_T|| <` this distance (authors' code: 5e-2).
pub const SUCCESS_DISTANCE: f64 = 0.05;
/// Perturbation standard deviation of the thesis, `sqrt(1e-3)` (delta ~ N(0, 1e-3 I), 2.3).
pub const THESIS_NOISE_STD: f64 = 0.031_622_776_601_683_79;
/// Perturbation standard deviation of the authors' code.
pub const AUTHORS_NOISE_STD: f64 = 0.05;
/// Lower clip of the reward before any offset (thesis 5.1, authors' code): -100.
pub const REWARD_FLOOR: f64 = -100.0;
/// Dimension of the context `[gate_x, half_width]`.
pub const CONTEXT_DIM: usize = 2;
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

fn invalid(parameter: &str, value: impl std::fmt::Display, reason: &str) -> BuildError {
    BuildError {
        parameter: parameter.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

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

/// What happens at a step that may cross the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crossing {
    /// The step crosses `y = 2.5` downwards through the gap.
    Pass,
    /// The step crosses `y = 2.5` downwards outside the gap, at this x.
    Crash {
        /// The x coordinate of the crossing (world frame).
        x: f64,
    },
}

/// The crossing x of a step from `from` to `to` that crosses `y = 2.5` downwards
/// (`from.y >= 2.5 > to.y`), by linear interpolation (thesis 2.3, authors' code); `None` for any
/// other step.
pub fn crossing_x(from: [f64; 2], to: [f64; 2]) -> Option<f64> {
    if from[1] >= WALL_Y && WALL_Y > to[1] {
        let alpha = (WALL_Y - from[1]) / (to[1] - from[1]);
        Some(alpha * to[0] + (1.0 - alpha) * from[0])
    } else {
        None
    }
}

/// The wall rule in closed form (thesis 2.3): for a downward crossing, a crash if
/// `|x_cross - gate_x| > half_width`; `None` if the step does not cross downwards.
pub fn analytic_crossing(
    gate_x: f64,
    half_width: f64,
    from: [f64; 2],
    to: [f64; 2],
) -> Option<Crossing> {
    crossing_x(from, to).map(|x| {
        if (x - gate_x).abs() > half_width {
            Crossing::Crash { x }
        } else {
            Crossing::Pass
        }
    })
}

/// Extent of the tiled wall beyond the gap edge, in the gate frame: `1e18` (f32 safe: squared
/// half-extents stay below `f32::MAX`).
const TILE_OUTER_EDGES: [f64; 4] = [1.0, 1e6, 1e12, 1e18];
/// Inner edge (distance beyond the gap edge) of each tile; tiles overlap so that f32 rounding of
/// a tile's edges (at most ~6e-8 of its size) never opens a crack between neighbours.
const TILE_INNER_EDGES: [f64; 4] = [0.0, 0.5, 5e5, 5e11];
/// Half-thickness of the wall boxes for steps of unit size (their top face is the wall line).
/// Thin, so that the f32 offset of a box's centre below the line (`ulp(1e-3)` ~ 1e-10) does not
/// limit the precision of near-horizontal crossings; see [`GateWall::half_thickness_for`].
pub const BASE_HALF_THICKNESS: f64 = 1e-3;
/// Half-depth of the wall boxes along z (the plane of motion is `z = 0`).
const TILE_HALF_DEPTH: f64 = 1.0;
/// Steps whose end points lie farther than this from the gate centre (gate frame, any axis) are
/// resolved by [`analytic_crossing`]: the colliders are f32 and end at `1e18`. Only controllers far
/// outside any sensible range reach this (a step of 1e15 length units).
pub const RAPIER_RANGE: f64 = 1e15;
/// Length of the wall ray in units of the step (see [`GateWall::check`]).
const MAX_TOI: f32 = 2.0;

/// The shapes of the tiles of one side of the wall, for one wall thickness; only their positions
/// depend on the context.
#[derive(Debug, Clone)]
struct TileShapes {
    half_thickness: f64,
    shapes: [SharedShape; 4],
}

impl TileShapes {
    fn new(half_thickness: f64) -> Self {
        TileShapes {
            half_thickness,
            shapes: std::array::from_fn(|k| {
                let half_width = 0.5 * (TILE_OUTER_EDGES[k] - TILE_INNER_EDGES[k]);
                SharedShape::cuboid(
                    half_width as f32,
                    half_thickness as f32,
                    TILE_HALF_DEPTH as f32,
                )
            }),
        }
    }
}

/// The wall with its gate as Rapier colliders (thesis 2.3, "a wall at height y = 2.5 ... through a
/// gate"), for one context.
///
/// The wall is built in the gate's own frame: origin at `(gate_x, 2.5)`, x to the right, y up,
/// z out of the plane. Each side of the gap `|x| <= half_width` is a row of four overlapping boxes
/// with their top face on `y = 0`, growing from 1 to 1e18 units wide (one huge box would place its
/// inner edge with f32 error of its own size). Steps are expressed in this frame in f64 before the
/// conversion to f32, so f32 precision is relative to distances from the gate, not to the absolute
/// coordinates.
///
/// The thesis' wall is a line; the boxes' thickness is a numerical device. It must be resolvable
/// in f32 at the scale of the step cast against it (a ray from a height of 1e10 cannot see a box
/// 2e-3 thick), so [`GateWall::check`] uses a wall at least as thick as
/// [`GateWall::half_thickness_for`] the step, building a thicker one for large steps.
#[derive(Debug)]
pub struct GateWall {
    gate_x: f64,
    half_width: f64,
    half_thickness: f64,
    colliders: ColliderSet,
}

impl GateWall {
    /// Builds the wall for the gap `|x - gate_x| <= half_width` (context of thesis 2.3), with boxes
    /// of half-thickness `half_thickness` below the line.
    pub fn new(gate_x: f64, half_width: f64, half_thickness: f64) -> Self {
        Self::with_shapes(gate_x, half_width, &TileShapes::new(half_thickness))
    }

    fn with_shapes(gate_x: f64, half_width: f64, shapes: &TileShapes) -> Self {
        let mut colliders = ColliderSet::with_capacity(2 * shapes.shapes.len());
        for side in [-1.0_f64, 1.0] {
            for (k, shape) in shapes.shapes.iter().enumerate() {
                let centre = half_width + 0.5 * (TILE_INNER_EDGES[k] + TILE_OUTER_EDGES[k]);
                let translation = rapier3d::math::Vector::new(
                    (side * centre) as f32,
                    -shapes.half_thickness as f32,
                    0.0,
                );
                colliders.insert(
                    ColliderBuilder::new(shape.clone())
                        .translation(translation)
                        .build(),
                );
            }
        }
        GateWall {
            gate_x,
            half_width,
            half_thickness: shapes.half_thickness,
            colliders,
        }
    }

    /// The wall's colliders (gate frame, see the type's documentation).
    pub fn colliders(&self) -> &ColliderSet {
        &self.colliders
    }

    /// The half-thickness of this wall's boxes.
    pub fn half_thickness(&self) -> f64 {
        self.half_thickness
    }

    /// The smallest box half-thickness that f32 resolves for the step `from -> to` in the gate
    /// frame `o, d`: [`BASE_HALF_THICKNESS`] times `max(1, max(|o|_inf, |d|_inf) / 100)` rounded up
    /// to a power of 10, so the box is always at least ~100 f32 ulps of the step's scale thick.
    /// Steps within 100 units of the gate (all but diverging controllers) use the base thickness.
    pub fn half_thickness_for(gate_x: f64, from: [f64; 2], to: [f64; 2]) -> f64 {
        let scale = [
            from[0] - gate_x,
            from[1] - WALL_Y,
            to[0] - from[0],
            to[1] - from[1],
        ]
        .iter()
        .fold(1.0_f64, |m, v| m.max(v.abs() / 100.0));
        BASE_HALF_THICKNESS * 10f64.powi(scale.log10().ceil() as i32)
    }

    /// The first hit of `ray` (gate frame, up to [`MAX_TOI`]) on any of the wall's colliders.
    ///
    /// Each collider's shape is ray-cast at its pose, as Rapier's `QueryPipeline` does for the
    /// leaves its BVH selects; with eight boxes, building that BVH per wall (2.4 us measured) costs
    /// more than casting against all of them (~0.15 us).
    fn first_hit(&self, ray: &Ray) -> Option<RayIntersection> {
        self.colliders
            .iter()
            .filter_map(|(_, co)| {
                co.shape()
                    .cast_ray_and_get_normal(co.position(), ray, MAX_TOI, true)
            })
            .min_by(|a, b| a.time_of_impact.total_cmp(&b.time_of_impact))
    }

    /// Checks the step `from -> to` (world frame) against the wall by a Rapier ray cast along
    /// the step (thesis 2.3 wall rule). `None` if the step does not cross `y = 2.5` downwards
    /// (the wall acts only on downward crossings, as in the authors' code).
    ///
    /// The ray starts at `from` with direction `to - from`; a first hit on a box's top face is a
    /// crash at `x = from.x + toi (to.x - from.x)`. A first hit on a side face means the step went
    /// down through the gap and then sideways into the wall below the line: a pass. Steps beyond
    /// [`RAPIER_RANGE`] fall back to [`analytic_crossing`].
    pub fn check(&self, from: [f64; 2], to: [f64; 2]) -> Option<Crossing> {
        crossing_x(from, to)?;
        let o = [from[0] - self.gate_x, from[1] - WALL_Y];
        let d = [to[0] - from[0], to[1] - from[1]];
        let e = [o[0] + d[0], o[1] + d[1]];
        if [o[0], o[1], e[0], e[1]]
            .iter()
            .any(|v| v.abs() > RAPIER_RANGE)
        {
            return analytic_crossing(self.gate_x, self.half_width, from, to);
        }
        let needed = GateWall::half_thickness_for(self.gate_x, from, to);
        if needed > self.half_thickness {
            return GateWall::new(self.gate_x, self.half_width, needed).check(from, to);
        }
        let ray = Ray::new(
            rapier3d::math::Vector::new(o[0] as f32, o[1] as f32, 0.0),
            rapier3d::math::Vector::new(d[0] as f32, d[1] as f32, 0.0),
        );
        // The step is known (in f64) to cross the line at some toi in [0, 1]; f32 rounding can put
        // the hit a little past 1 when the crossing is near the step's end, so the ray is cast
        // twice as far. Past the step's end the ray is below the line: it cannot meet a top face
        // there, so the longer ray finds no other crossing.
        match self.first_hit(&ray) {
            Some(hit) if hit.normal.y > 0.5 => {
                let toi = f64::from(hit.time_of_impact).clamp(0.0, 1.0);
                Some(Crossing::Crash {
                    x: from[0] + toi * d[0],
                })
            }
            _ => Some(Crossing::Pass),
        }
    }
}

/// Which implementation of the wall rule an episode uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WallModel {
    /// Rapier ray casts against the wall's colliders ([`GateWall::check`]); the environment's.
    Rapier,
    /// The closed form [`analytic_crossing`], for cross-checks.
    Analytic,
}

/// How an episode ended, before the reward (thesis 2.3 and 5.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    /// Final position `x_f`: after the last step, or the crash point `[x_cross, 2.5]`.
    pub final_state: [f64; 2],
    /// `sum_i a_i^T a_i` over the executed steps (including the crashing step).
    pub action_cost: f64,
    /// Number of executed steps (actions taken).
    pub steps: usize,
    /// The index of the first step acting with controller 2, if it took over.
    pub switch_step: Option<usize>,
    /// Whether the episode ended at the wall.
    pub crashed: bool,
    /// Whether the state or the action cost overflowed; the episode then stops with an infinite
    /// action cost (the reward is the clip floor) and is not a success.
    pub diverged: bool,
}

impl Episode {
    /// Distance of the final state to the origin, `||x_f||`.
    pub fn final_distance(&self) -> f64 {
        self.final_state[0].hypot(self.final_state[1])
    }

    /// Success of thesis ch. 5 and the authors' code: `||x_f|| < 0.05`.
    pub fn success(&self) -> bool {
        !self.diverged && self.final_distance() < SUCCESS_DISTANCE
    }
}

/// The gate environment (thesis 2.3 and 5.1) behind the [`Environment`] seam.
#[derive(Debug, Clone)]
pub struct Gate {
    config: GateConfig,
    reward: Reward,
    shapes: TileShapes,
}

impl Gate {
    /// Builds the gate from its configuration, validating every value.
    pub fn new(config: &GateConfig) -> Result<Gate, BuildError> {
        if !(config.dt.is_finite() && config.dt > 0.0) {
            return Err(invalid("dt", config.dt, "must be a finite number > 0"));
        }
        if config.steps == 0 {
            return Err(invalid("steps", config.steps, "must be at least 1"));
        }
        if !(config.noise_std.is_finite() && config.noise_std >= 0.0) {
            return Err(invalid(
                "noise_std",
                config.noise_std,
                "must be a finite number >= 0",
            ));
        }
        if config.theta_dim != THESIS_THETA_DIM && config.theta_dim != AUTHORS_THETA_DIM {
            return Err(invalid(
                "theta_dim",
                config.theta_dim,
                "must be 14 (thesis) or 16 (authors' layout, last two unused)",
            ));
        }
        for (name, value) in [("kappa", config.kappa), ("nu", config.nu)] {
            if let Some(v) = value
                && !(v.is_finite() && v >= 0.0)
            {
                return Err(invalid(name, v, "must be a finite number >= 0"));
            }
        }
        let reward = Reward {
            kind: config.reward,
            kappa: config.kappa.unwrap_or(config.reward.default_kappa()),
            nu: config.nu.unwrap_or(config.reward.default_nu()),
        };
        Ok(Gate {
            config: config.clone(),
            reward,
            shapes: TileShapes::new(BASE_HALF_THICKNESS),
        })
    }

    /// The validated configuration.
    pub fn config(&self) -> &GateConfig {
        &self.config
    }

    /// The reward in use.
    pub fn reward(&self) -> Reward {
        self.reward
    }

    /// The wall for a context `[gate_x, half_width]`, as [`Gate::simulate`] builds it.
    pub fn wall(&self, context: &[f64]) -> Result<GateWall, EnvError> {
        sprl_core::env::check_vector("context", context, CONTEXT_DIM)?;
        Ok(GateWall::with_shapes(context[0], context[1], &self.shapes))
    }

    /// Runs one episode of the dynamics of thesis 2.3 / 5.1 without computing the reward.
    ///
    /// Per step: pick the controller (switch once `y - 2.5 < 0.01`), act, add the action's
    /// squared norm to the cost, draw the x then the y perturbation, step, and on a downward
    /// crossing of `y = 2.5` cast against the wall (built once per episode, at the first such
    /// crossing). If `trace` is given, the start and every visited position (including a crash
    /// point) are appended as `[x, y, 0]`.
    pub fn simulate(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Episode, EnvError> {
        self.simulate_with(context, theta, rng, trace, WallModel::Rapier)
    }

    /// [`Gate::simulate`] with the wall rule in closed form ([`analytic_crossing`]) instead of the
    /// Rapier ray cast: the reference the colliders are checked against.
    pub fn simulate_analytic(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Episode, EnvError> {
        self.simulate_with(context, theta, rng, trace, WallModel::Analytic)
    }

    /// [`Gate::simulate`] with a choice of wall model (the analytic one for cross-checks).
    fn simulate_with(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        mut trace: Option<&mut Vec<Point>>,
        model: WallModel,
    ) -> Result<Episode, EnvError> {
        self.check_inputs(context, theta)?;
        let controllers = ControllerPair::from_theta(theta)?;
        let (dt, std) = (self.config.dt, self.config.noise_std);
        let mut wall: Option<GateWall> = None;
        let mut s = START;
        let mut episode = Episode {
            final_state: s,
            action_cost: 0.0,
            steps: 0,
            switch_step: None,
            crashed: false,
            diverged: false,
        };
        if let Some(t) = trace.as_deref_mut() {
            t.push([s[0], s[1], 0.0]);
        }
        for step in 0..self.config.steps {
            if episode.switch_step.is_none() && s[1] - WALL_Y < SWITCH_MARGIN {
                episode.switch_step = Some(step);
            }
            let controller = if episode.switch_step.is_some() {
                &controllers.second
            } else {
                &controllers.first
            };
            let a = controller.action(s);
            episode.action_cost += a[0] * a[0] + a[1] * a[1];
            episode.steps = step + 1;
            let noise = if std > 0.0 {
                let nx: f64 = rng.sample(StandardNormal);
                let ny: f64 = rng.sample(StandardNormal);
                [std * nx, std * ny]
            } else {
                [0.0, 0.0]
            };
            let next = [
                s[0] + dt * (a[0] + DRIFT[0] + noise[0]),
                s[1] + dt * (a[1] + DRIFT[1] + noise[1]),
            ];
            if !(next[0].is_finite() && next[1].is_finite() && episode.action_cost.is_finite()) {
                episode.diverged = true;
                episode.action_cost = f64::INFINITY;
                break;
            }
            if crossing_x(s, next).is_some() {
                let crossing = match model {
                    WallModel::Rapier => wall
                        .get_or_insert_with(|| {
                            GateWall::with_shapes(context[0], context[1], &self.shapes)
                        })
                        .check(s, next),
                    WallModel::Analytic => analytic_crossing(context[0], context[1], s, next),
                };
                if let Some(Crossing::Crash { x }) = crossing {
                    s = [x, WALL_Y];
                    episode.crashed = true;
                    if let Some(t) = trace.as_deref_mut() {
                        t.push([s[0], s[1], 0.0]);
                    }
                    break;
                }
            }
            s = next;
            if let Some(t) = trace.as_deref_mut() {
                t.push([s[0], s[1], 0.0]);
            }
        }
        episode.final_state = s;
        Ok(episode)
    }
}

impl Environment for Gate {
    fn name(&self) -> &str {
        "gate"
    }

    fn context_dim(&self) -> usize {
        CONTEXT_DIM
    }

    fn theta_dim(&self) -> usize {
        self.config.theta_dim
    }

    /// One episode and its reward (thesis 5.1): [`Gate::simulate`] then [`Reward::evaluate`].
    fn rollout(
        &self,
        context: &[f64],
        theta: &[f64],
        rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError> {
        let episode = self.simulate(context, theta, rng, trace)?;
        let reward = self
            .reward
            .evaluate(episode.final_distance(), episode.action_cost);
        if !reward.is_finite() {
            return Err(EnvError::Diverged(format!(
                "gate reward {reward} (final state {:?}, action cost {})",
                episode.final_state, episode.action_cost
            )));
        }
        Ok(Outcome {
            reward,
            success: episode.success(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn quiet() -> Gate {
        let config = GateConfig {
            noise_std: 0.0,
            ..GateConfig::thesis()
        };
        Gate::new(&config).expect("valid config")
    }

    fn rng(seed: u64) -> StreamRng {
        StreamRng::seed_from_u64(seed)
    }

    /// theta from its parts (thesis 5.1 layout).
    fn theta(k1: [f64; 4], b1: [f64; 2], x1: f64, k2: [f64; 4], b2: [f64; 2], x2: f64) -> Vec<f64> {
        let mut t = Vec::with_capacity(14);
        t.extend_from_slice(&k1);
        t.extend_from_slice(&b1);
        t.push(x1);
        t.extend_from_slice(&k2);
        t.extend_from_slice(&b2);
        t.push(x2);
        t
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn theta_layout_follows_the_authors_code() {
        let t: Vec<f64> = (0..14).map(f64::from).collect();
        let c = ControllerPair::from_theta(&t).expect("14 entries");
        assert_eq!(c.first.gain, [[0.0, 1.0], [2.0, 3.0]]);
        assert_eq!(c.first.offset, [4.0, 5.0]);
        assert_eq!(c.first.goal, [6.0, 2.5]);
        assert_eq!(c.second.gain, [[7.0, 8.0], [9.0, 10.0]]);
        assert_eq!(c.second.offset, [11.0, 12.0]);
        assert_eq!(c.second.goal, [13.0, 0.0]);
        // a = K (g - s) + k at s = [1, 2]: g - s = [5, 0.5].
        assert_eq!(c.first.action([1.0, 2.0]), [0.5 + 4.0, 10.0 + 1.5 + 5.0]);
    }

    /// theta = 0, no noise: the drift alone, x += 0.25 and y -= 0.05 per step. At y = 2.5
    /// (step 50) x = 12.5, outside the gate [0, 0.1]: crash at [12.5, 2.5], no action cost,
    /// reward 100 exp(-sqrt(12.5^2 + 2.5^2)).
    #[test]
    fn drift_only_crashes_at_the_hand_computed_point() {
        let gate = quiet();
        let mut trace = Vec::new();
        let e = gate
            .simulate(&[0.0, 0.1], &[0.0; 14], &mut rng(0), Some(&mut trace))
            .expect("valid inputs");
        assert!(e.crashed);
        assert!(close(e.final_state[0], 12.5, 1e-9), "{:?}", e.final_state);
        assert_eq!(e.final_state[1], 2.5);
        assert_eq!(e.action_cost, 0.0);
        assert_eq!(e.switch_step, Some(50));
        assert!(e.steps == 50 || e.steps == 51, "{}", e.steps);
        assert_eq!(trace.len(), e.steps + 1);
        assert_eq!(trace[0], [0.0, 5.0, 0.0]);
        assert_eq!(trace[1], [0.25, 4.95, 0.0]);
        assert_eq!(
            *trace.last().expect("non-empty"),
            [e.final_state[0], 2.5, 0.0]
        );
        let d = (12.5f64 * 12.5 + 2.5 * 2.5).sqrt();
        let out = gate
            .rollout(&[0.0, 0.1], &[0.0; 14], &mut rng(0), None)
            .expect("valid inputs");
        assert!(
            close(out.reward, 100.0 * (-d).exp(), 1e-9),
            "{}",
            out.reward
        );
        assert!(!out.success);
    }

    /// theta = 0 through a gate placed where the drift crosses: 100 steps, final [25, 0].
    #[test]
    fn drift_only_through_the_gate_ends_after_all_steps() {
        let gate = quiet();
        let mut trace = Vec::new();
        let e = gate
            .simulate(&[12.5, 0.1], &[0.0; 14], &mut rng(0), Some(&mut trace))
            .expect("valid inputs");
        assert!(!e.crashed);
        assert_eq!(e.steps, 100);
        assert_eq!(trace.len(), 101);
        assert!(close(e.final_state[0], 25.0, 1e-12));
        assert!(e.final_state[1].abs() < 1e-12, "{:?}", e.final_state);
        let out = gate
            .rollout(&[12.5, 0.1], &[0.0; 14], &mut rng(0), None)
            .expect("valid inputs");
        assert!(close(out.reward, 100.0 * (-25.0f64).exp(), 1e-9));
    }

    /// K_1 = 2 I, k_1 = -drift, x~_1 = 0; K_2 = 5 I, k_2 = -drift, x~_2 = 0. Then x stays 0;
    /// under PD_1 the height error e_n = y_n - 2.5 = 2.5 * 0.9^n, so PD_2 takes over at the first
    /// n with e_n < 0.01: n = 53 (e_52 = 0.0104, e_53 = 0.0094). Under PD_2, y_{53+m} = y_53 0.75^m.
    /// The first PD_2 step crosses y = 2.5 at x = 0: through the gate [0, 0.1], into the wall for
    /// the gate [1, 0.1]. Action costs are geometric sums.
    fn two_stage() -> Vec<f64> {
        theta(
            [2.0, 0.0, 0.0, 2.0],
            [-5.0, 1.0],
            0.0,
            [5.0, 0.0, 0.0, 5.0],
            [-5.0, 1.0],
            0.0,
        )
    }

    #[test]
    fn two_stage_controller_passes_a_wide_gate_and_reaches_the_origin() {
        let gate = quiet();
        let e = gate
            .simulate(&[0.0, 0.1], &two_stage(), &mut rng(0), None)
            .expect("valid inputs");
        assert_eq!(e.switch_step, Some(53));
        assert!(!e.crashed);
        assert_eq!(e.steps, 100);
        let q = 0.9f64;
        let y53 = 2.5 + 2.5 * q.powi(53);
        let y_final = y53 * 0.75f64.powi(47);
        assert_eq!(e.final_state[0], 0.0);
        assert!(
            close(e.final_state[1], y_final, 1e-9),
            "{:?}",
            e.final_state
        );
        // Phase 1: a = [-5, 1 - 2 e_n], n = 0..52.
        let phase1 = 53.0 * 25.0 + 53.0 - 4.0 * 2.5 * (1.0 - q.powi(53)) / (1.0 - q)
            + 4.0 * 6.25 * (1.0 - (q * q).powi(53)) / (1.0 - q * q);
        // Phase 2: a = [-5, 1 - 5 y_m], y_m = y53 0.75^m, m = 0..46.
        let r = 0.75f64;
        let phase2 = 47.0 * 25.0 + 47.0 - 10.0 * y53 * (1.0 - r.powi(47)) / (1.0 - r)
            + 25.0 * y53 * y53 * (1.0 - (r * r).powi(47)) / (1.0 - r * r);
        assert!(
            close(e.action_cost, phase1 + phase2, 1e-9),
            "{}",
            e.action_cost
        );
        let out = gate
            .rollout(&[0.0, 0.1], &two_stage(), &mut rng(0), None)
            .expect("valid inputs");
        assert!(out.success);
        let expected = 100.0 * (-y_final).exp() - 1e-4 * (phase1 + phase2);
        assert!(
            close(out.reward, expected, 1e-9),
            "{} vs {expected}",
            out.reward
        );
    }

    #[test]
    fn two_stage_controller_crashes_into_a_gate_beside_its_path() {
        let gate = quiet();
        let mut trace = Vec::new();
        let e = gate
            .simulate(&[1.0, 0.1], &two_stage(), &mut rng(0), Some(&mut trace))
            .expect("valid inputs");
        assert!(e.crashed);
        assert_eq!(e.steps, 54);
        assert_eq!(e.final_state, [0.0, 2.5]);
        assert_eq!(trace.len(), 55);
        let out = gate
            .rollout(&[1.0, 0.1], &two_stage(), &mut rng(0), None)
            .expect("valid inputs");
        assert!(!out.success);
        let y53 = 2.5 + 2.5 * 0.9f64.powi(53);
        let phase1 = 53.0 * 25.0 + 53.0 - 4.0 * 2.5 * (1.0 - 0.9f64.powi(53)) / 0.1
            + 4.0 * 6.25 * (1.0 - 0.81f64.powi(53)) / 0.19;
        let last = 25.0 + (1.0 - 5.0 * y53).powi(2);
        let expected = 100.0 * (-2.5f64).exp() - 1e-4 * (phase1 + last);
        assert!(
            close(out.reward, expected, 1e-9),
            "{} vs {expected}",
            out.reward
        );
    }

    /// PD_2 pushes the mass back up (dy = +0.1 per step): PD_1 must not take over again.
    #[test]
    fn controller_two_acts_for_good_after_the_switch() {
        let gate = quiet();
        let t = theta([0.0; 4], [-5.0, 0.0], 0.0, [0.0; 4], [-5.0, 3.0], 0.0);
        let mut trace = Vec::new();
        let e = gate
            .simulate(&[0.0, 0.1], &t, &mut rng(0), Some(&mut trace))
            .expect("valid inputs");
        assert_eq!(e.switch_step, Some(50));
        assert!(!e.crashed);
        assert!(
            close(e.final_state[1], 2.5 + 50.0 * 0.1, 1e-9),
            "{:?}",
            e.final_state
        );
        // Strictly increasing after the switch.
        assert!(trace[51..].windows(2).all(|w| w[1][1] > w[0][1]));
        // An upward step through the wall line is never checked: no crash even far from the gate.
        let e = gate
            .simulate(&[-4.0, 0.1], &t, &mut rng(0), None)
            .expect("valid inputs");
        assert!(!e.crashed);
    }

    #[test]
    fn rewards_match_hand_values() {
        let thesis = Reward {
            kind: RewardKind::Thesis,
            kappa: 100.0,
            nu: 1e-4,
        };
        assert_eq!(thesis.evaluate(0.0, 0.0), 100.0);
        assert!(close(
            thesis.evaluate(1.0, 1e4),
            100.0 / std::f64::consts::E - 1.0,
            1e-12
        ));
        assert_eq!(thesis.evaluate(2.0, 2e6), -100.0); // 13.5 - 200 clipped
        assert!(close(
            thesis.evaluate(0.5, 1.5e6),
            100.0 * (-0.5f64).exp() - 150.0,
            1e-12
        ));
        assert_eq!(thesis.evaluate(f64::INFINITY, f64::INFINITY), -100.0);
        let authors = Reward {
            kind: RewardKind::Authors,
            kappa: 10.0,
            nu: 1e-4,
        };
        assert_eq!(authors.evaluate(0.0, 0.0), 110.0);
        assert!(close(
            authors.evaluate(1.0, 1e4),
            100.0 + 10.0 / std::f64::consts::E - 1.0,
            1e-12
        ));
        assert_eq!(authors.evaluate(0.0, 1e7), 0.0);
        assert_eq!(authors.evaluate(1e3, 0.0), 100.0 + 10.0 * (-300.0f64).exp());
        assert!(thesis.evaluate(f64::NAN, 0.0).is_nan());
        assert!(authors.evaluate(f64::NAN, 0.0).is_nan());
    }

    #[test]
    fn config_variants_pick_their_reward() {
        let thesis = Gate::new(&GateConfig::thesis()).expect("valid");
        assert_eq!(thesis.reward().kappa, 100.0);
        assert_eq!(thesis.theta_dim(), 14);
        let authors = Gate::new(&GateConfig::authors()).expect("valid");
        assert_eq!(authors.reward().kind, RewardKind::Authors);
        assert_eq!(authors.reward().kappa, 10.0);
        assert_eq!(authors.theta_dim(), 16);
        let custom = Gate::new(&GateConfig {
            kappa: Some(10.0),
            nu: Some(1e-3),
            ..GateConfig::thesis()
        })
        .expect("valid");
        assert_eq!(custom.reward().kappa, 10.0);
        assert_eq!(custom.reward().nu, 1e-3);
        // The authors' layout ignores theta[14..16].
        let mut t = two_stage();
        t.extend_from_slice(&[7.0, -7.0]);
        let quiet_authors = Gate::new(&GateConfig {
            noise_std: 0.0,
            ..GateConfig::authors()
        })
        .expect("valid");
        let a = quiet_authors
            .simulate(&[0.0, 0.1], &t, &mut rng(0), None)
            .expect("ok");
        let b = quiet()
            .simulate(&[0.0, 0.1], &two_stage(), &mut rng(0), None)
            .expect("ok");
        assert_eq!(a, b);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let gate = quiet();
        let r = gate.rollout(&[0.0, 0.1], &[0.0; 13], &mut rng(0), None);
        assert_eq!(
            r,
            Err(EnvError::WrongLength {
                what: "theta",
                expected: 14,
                actual: 13
            })
        );
        let r = gate.rollout(&[0.0], &[0.0; 14], &mut rng(0), None);
        assert!(matches!(
            r,
            Err(EnvError::WrongLength {
                what: "context",
                ..
            })
        ));
        let mut t = [0.0; 14];
        t[6] = f64::NAN;
        let r = gate.rollout(&[0.0, 0.1], &t, &mut rng(0), None);
        assert!(matches!(
            r,
            Err(EnvError::NotFinite {
                what: "theta",
                index: 6,
                ..
            })
        ));
        let r = gate.rollout(&[f64::INFINITY, 0.1], &[0.0; 14], &mut rng(0), None);
        assert!(matches!(
            r,
            Err(EnvError::NotFinite {
                what: "context",
                index: 0,
                ..
            })
        ));
        let authors = Gate::new(&GateConfig::authors()).expect("valid");
        assert!(
            authors
                .rollout(&[0.0, 0.1], &[0.0; 14], &mut rng(0), None)
                .is_err()
        );
        assert!(ControllerPair::from_theta(&[0.0; 3]).is_err());
    }

    /// Overflowing controllers stop with an infinite action cost: the reward is the clip floor.
    #[test]
    fn diverging_controller_gets_the_floor() {
        let gate = quiet();
        let t = theta(
            [-1e300, 0.0, 0.0, -1e300],
            [0.0; 2],
            0.0,
            [0.0; 4],
            [0.0; 2],
            0.0,
        );
        let e = gate
            .simulate(&[0.0, 0.1], &t, &mut rng(0), None)
            .expect("valid inputs");
        assert!(e.diverged);
        let out = gate
            .rollout(&[0.0, 0.1], &t, &mut rng(0), None)
            .expect("valid inputs");
        assert_eq!(out.reward, -100.0);
        assert!(!out.success);
        let authors = Gate::new(&GateConfig {
            noise_std: 0.0,
            ..GateConfig::authors()
        })
        .expect("valid");
        let mut t16 = t.clone();
        t16.extend_from_slice(&[0.0, 0.0]);
        let out = authors
            .rollout(&[0.0, 0.1], &t16, &mut rng(0), None)
            .expect("valid");
        assert_eq!(out.reward, 0.0);
    }

    #[test]
    fn same_stream_same_episode() {
        let gate = Gate::new(&GateConfig::authors()).expect("valid");
        let mut t = two_stage();
        t.extend_from_slice(&[0.0, 0.0]);
        let run = |seed: u64| {
            let mut trace = Vec::new();
            let mut r = sprl_core::seed::stream(seed, sprl_core::seed::Stream::Episode, 3, 7);
            let out = gate
                .rollout(&[0.0, 0.3], &t, &mut r, Some(&mut trace))
                .expect("valid");
            (out, trace)
        };
        let (a, ta) = run(1);
        let (b, tb) = run(1);
        assert_eq!(a, b);
        assert_eq!(ta, tb);
        let (c, tc) = run(2);
        assert_ne!(ta, tc);
        assert_ne!(a.reward, c.reward);
    }

    /// The documented draw order: per step, x then y standard normal, scaled by noise_std.
    #[test]
    fn noise_is_drawn_x_then_y_per_step() {
        let std = 0.05;
        let gate = Gate::new(&GateConfig {
            noise_std: std,
            ..GateConfig::thesis()
        })
        .expect("valid");
        let mut trace = Vec::new();
        gate.simulate(&[12.5, 0.5], &[0.0; 14], &mut rng(9), Some(&mut trace))
            .expect("valid");
        let mut r = rng(9);
        let mut s = START;
        for p in trace.iter().skip(1).take(5) {
            let nx: f64 = r.sample(StandardNormal);
            let ny: f64 = r.sample(StandardNormal);
            s = [
                s[0] + 0.05 * (5.0 + std * nx),
                s[1] + 0.05 * (-1.0 + std * ny),
            ];
            assert_eq!([p[0], p[1]], s);
        }
    }

    #[test]
    fn bad_config_names_the_parameter() {
        let cases: Vec<(GateConfig, &str, &str)> = vec![
            (
                GateConfig {
                    dt: 0.0,
                    ..GateConfig::thesis()
                },
                "dt",
                "0",
            ),
            (
                GateConfig {
                    dt: -0.05,
                    ..GateConfig::thesis()
                },
                "dt",
                "-0.05",
            ),
            (
                GateConfig {
                    dt: f64::NAN,
                    ..GateConfig::thesis()
                },
                "dt",
                "NaN",
            ),
            (
                GateConfig {
                    steps: 0,
                    ..GateConfig::thesis()
                },
                "steps",
                "0",
            ),
            (
                GateConfig {
                    noise_std: -1.0,
                    ..GateConfig::thesis()
                },
                "noise_std",
                "-1",
            ),
            (
                GateConfig {
                    noise_std: f64::INFINITY,
                    ..GateConfig::thesis()
                },
                "noise_std",
                "inf",
            ),
            (
                GateConfig {
                    theta_dim: 15,
                    ..GateConfig::thesis()
                },
                "theta_dim",
                "15",
            ),
            (
                GateConfig {
                    kappa: Some(f64::NAN),
                    ..GateConfig::thesis()
                },
                "kappa",
                "NaN",
            ),
            (
                GateConfig {
                    nu: Some(-1e-4),
                    ..GateConfig::thesis()
                },
                "nu",
                "-0.0001",
            ),
        ];
        for (config, parameter, value) in cases {
            let err = Gate::new(&config).expect_err(parameter);
            assert_eq!(err.parameter, parameter);
            assert_eq!(err.value, value);
            assert!(err.to_string().contains(parameter));
        }
    }

    #[test]
    fn config_parses_from_the_setting_files() {
        for (file, expected) in [
            ("gate-precision.yaml", GateConfig::thesis()),
            ("gate-precision-authors.yaml", GateConfig::authors()),
        ] {
            let path = format!(
                "{}/../launch_scripts/params/{file}",
                env!("CARGO_MANIFEST_DIR")
            );
            let Ok(text) = std::fs::read_to_string(&path) else {
                // Settings are written by another part of the project; only test those present.
                assert_ne!(file, "gate-precision.yaml", "{path} is missing");
                continue;
            };
            let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).expect("valid YAML");
            let mut section = doc["environment"]["ros__parameters"].clone();
            let map = section.as_mapping_mut().expect("a mapping");
            assert_eq!(map.remove("env"), Some("gate".into()));
            let config: GateConfig = serde_yaml_ng::from_value(section).expect("a gate config");
            assert_eq!(config.reward, expected.reward);
            assert!(close(config.noise_std, expected.noise_std, 1e-12));
            assert_eq!((config.steps, config.dt), (expected.steps, expected.dt));
            Gate::new(&config).expect("valid");
        }
        let unknown = "{reward: thesis, noise_std: 0.0, steps: 100, dt: 0.05, dtt: 1.0}";
        let err = serde_yaml_ng::from_str::<GateConfig>(unknown).expect_err("unknown field");
        assert!(err.to_string().contains("dtt"), "{err}");
        let bad_kind = "{reward: paper, noise_std: 0.0, steps: 100, dt: 0.05}";
        assert!(serde_yaml_ng::from_str::<GateConfig>(bad_kind).is_err());
        let minimal: GateConfig =
            serde_yaml_ng::from_str("{reward: authors, noise_std: 0.05, steps: 100, dt: 0.05}")
                .expect("defaults");
        assert_eq!(minimal.theta_dim, 14);
        assert_eq!(minimal.kappa, None);
    }

    /// Worst-case f32 error of the crossing x the Rapier cast reports, in length units: the ray
    /// is f32 in the gate frame; the time of impact carries the rounding of the origin's height
    /// above the box centre (`|o_y| + 1e-3`), amplified by `|d_x / d_y|` for flat steps.
    fn f32_tolerance(gate_x: f64, half_width: f64, from: [f64; 2], to: [f64; 2]) -> f64 {
        let o = [from[0] - gate_x, from[1] - WALL_Y];
        let d = [to[0] - from[0], to[1] - from[1]];
        let eps = f64::from(f32::EPSILON);
        let thickness = GateWall::half_thickness_for(gate_x, from, to);
        8.0 * eps
            * ((1.0 + half_width.abs() + o[0].abs() + d[0].abs())
                + d[0].abs() * (thickness + o[1].abs()) / d[1].abs())
    }

    /// Random downward-crossing steps: Rapier's ray cast agrees with the closed form, except
    /// within the f32 tolerance of a gate edge.
    #[test]
    fn rapier_agrees_with_the_analytic_crossing_on_random_steps() {
        let mut r = rng(42);
        let (mut crashes, mut passes, mut edge) = (0, 0, 0);
        for i in 0..20_000 {
            let gate_x = r.random_range(-5.0..5.0);
            let half_width = r.random_range(0.01..1.0);
            let wall = GateWall::new(gate_x, half_width, BASE_HALF_THICKNESS);
            // Mostly near the gate; some steps very flat, some long.
            let scale = [0.1, 1.0, 10.0, 1e3][i % 4];
            let from = [
                gate_x + scale * r.random_range(-1.0..1.0),
                WALL_Y + scale * r.random_range(0.0..1.0) * r.random_range(0.0..1.0),
            ];
            let flat = if i % 7 == 0 { 1e-6 } else { 1.0 };
            let to = [
                from[0] + scale * r.random_range(-2.0..2.0),
                WALL_Y - flat * scale * r.random_range(1e-9..1.0),
            ];
            let exact = analytic_crossing(gate_x, half_width, from, to).expect("crosses");
            let got = wall.check(from, to).expect("crosses");
            let tol = f32_tolerance(gate_x, half_width, from, to);
            let x = crossing_x(from, to).expect("crosses");
            let margin = ((x - gate_x).abs() - half_width).abs();
            match (exact, got) {
                (Crossing::Crash { x: a }, Crossing::Crash { x: b }) => {
                    assert!(
                        (a - b).abs() <= tol,
                        "x {a} vs {b}, tol {tol}: {from:?} -> {to:?}"
                    );
                    crashes += 1;
                }
                (Crossing::Pass, Crossing::Pass) => passes += 1,
                _ => {
                    assert!(
                        margin <= tol,
                        "{exact:?} vs {got:?}, margin {margin}, tol {tol}: {gate_x}, {half_width}, {from:?} -> {to:?}"
                    );
                    edge += 1;
                }
            }
        }
        eprintln!("{crashes} crashes, {passes} passes, {edge} edge cases");
        assert!(
            crashes > 5_000 && passes > 1_000,
            "{crashes} crashes, {passes} passes"
        );
        assert!(edge < 20, "{edge} edge cases");
    }

    /// Hand-placed steps: through the gap and then sideways into the wall's side face below the
    /// line (a pass), exactly through a tile boundary, upwards through the wall (not checked),
    /// and outside the f32 range of the colliders.
    #[test]
    fn rapier_wall_special_cases() {
        let wall = GateWall::new(0.0, 0.1, BASE_HALF_THICKNESS);
        // Crosses at x = 3 * 0.01 / 0.51 = 0.0588 < 0.1, then hits the right box's side face.
        assert_eq!(wall.check([0.0, 2.51], [3.0, 2.0]), Some(Crossing::Pass));
        assert_eq!(wall.check([5.0, 2.0], [5.0, 3.0]), None);
        assert_eq!(wall.check([5.0, 2.6], [5.0, 2.5]), None);
        // Starting on the line (alpha = 0): crash at the start's x.
        assert_eq!(
            wall.check([3.0, 2.5], [3.5, 2.4]),
            Some(Crossing::Crash { x: 3.0 })
        );
        // Across the boundary between the first and second tiles (gate frame x = 1.1).
        match wall.check([1.1, 2.6], [1.1, 2.4]) {
            Some(Crossing::Crash { x }) => assert!((x - 1.1).abs() < 1e-6),
            other => panic!("{other:?}"),
        }
        // Far out on the last tiles.
        for x0 in [1e5, -3e8, 7e13] {
            match wall.check([x0, 2.6], [x0, 2.4]) {
                Some(Crossing::Crash { x }) => assert!((x - x0).abs() <= 1e-6 * x0.abs()),
                other => panic!("{x0}: {other:?}"),
            }
        }
        // Beyond RAPIER_RANGE the closed form decides.
        assert_eq!(
            wall.check([2e15, 2.6], [2e15, 2.4]),
            Some(Crossing::Crash { x: 2e15 })
        );
        // The colliders: four boxes per side, top faces on the wall line.
        assert_eq!(wall.colliders().len(), 8);
        for (_, co) in wall.colliders().iter() {
            let aabb = co.compute_aabb();
            assert!((aabb.maxs.y).abs() < 1e-7, "{aabb:?}");
            assert!(
                aabb.mins.x >= 0.1 - 1e-6 || aabb.maxs.x <= -0.1 + 1e-6,
                "{aabb:?}"
            );
        }
    }

    /// Whole rollouts, Rapier vs closed form: thousands of random contexts and controllers (near
    /// a working controller, and uniform in the authors' theta bounds +-10). The outcomes agree
    /// unless a crossing came within the f32 tolerance of a gate edge.
    #[test]
    fn rapier_rollouts_agree_with_analytic_rollouts() {
        let gate = Gate::new(&GateConfig::thesis()).expect("valid");
        let mut r = rng(7);
        let base = two_stage();
        let (mut crashed, mut passed, mut skipped) = (0, 0, 0);
        for i in 0..6_000 {
            let context = [r.random_range(-5.0..5.0), r.random_range(0.1..0.5)];
            let t: Vec<f64> = if i % 2 == 0 {
                let mut t = base.clone();
                t[6] = context[0] + r.random_range(-1.0..1.0);
                for v in t.iter_mut() {
                    *v += r.random_range(-0.5..0.5);
                }
                t
            } else {
                (0..14).map(|_| r.random_range(-10.0..10.0)).collect()
            };
            let mut trace_a = Vec::new();
            let mut trace_r = Vec::new();
            let a = gate
                .simulate_analytic(&context, &t, &mut rng(i), Some(&mut trace_a))
                .expect("valid");
            let b = gate
                .simulate(&context, &t, &mut rng(i), Some(&mut trace_r))
                .expect("valid");
            // The closest approach of any downward crossing to a gate edge, and its tolerance.
            let near_edge = trace_a.windows(2).any(|w| {
                let (from, to) = ([w[0][0], w[0][1]], [w[1][0], w[1][1]]);
                crossing_x(from, to).is_some_and(|x| {
                    let margin = ((x - context[0]).abs() - context[1]).abs();
                    margin <= f32_tolerance(context[0], context[1], from, to)
                })
            });
            if near_edge {
                skipped += 1;
                continue;
            }
            assert_eq!(
                a.crashed,
                b.crashed,
                "rollout {i}: {context:?} {t:?}\n{:?}\n{:?}",
                &trace_a[trace_a.len().saturating_sub(3)..],
                &trace_r[trace_r.len().saturating_sub(3)..]
            );
            assert_eq!(a.steps, b.steps, "rollout {i}");
            assert_eq!(a.action_cost, b.action_cost, "rollout {i}");
            if a.crashed {
                crashed += 1;
                // The trace holds the crash point, not the step's end: bound the f32 error with
                // the partial step from the last state to the crash point, times a margin.
                let from = [trace_a[trace_a.len() - 2][0], trace_a[trace_a.len() - 2][1]];
                let tol = 4.0 * f32_tolerance(context[0], context[1], from, a.final_state);
                assert!(
                    (a.final_state[0] - b.final_state[0]).abs() <= tol,
                    "rollout {i}: {:?} vs {:?}",
                    a.final_state,
                    b.final_state
                );
                assert_eq!(b.final_state[1], WALL_Y);
            } else {
                passed += 1;
                assert_eq!(a.final_state, b.final_state, "rollout {i}");
            }
        }
        eprintln!("{crashed} crashed, {passed} passed, {skipped} near an edge");
        assert!(
            crashed > 1_000 && passed > 500,
            "{crashed} crashed, {passed} passed"
        );
        assert!(skipped < 10, "{skipped} rollouts near an edge");
    }
}
