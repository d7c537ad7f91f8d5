//! The 7-joint Fetch-like arm on Rapier: free reaching (thesis 5.2, [`Reacher`]) and
//! reaching among obstacles on a table (thesis 5.3, [`ReacherObstacle`]).
//!
//! An episode turns `theta` into per-step end-effector displacements through normalised
//! Gaussian basis functions over time ([`basis`], thesis 5.2), moves the gripper by them
//! through Rapier's inverse kinematics ([`arm`]) and scores the final position with the
//! thesis' reward (ch. 5 intro)
//!
//! ```text
//! r(theta, c) = kappa exp(-||x_f - x_g(c)||) - nu sum_i a_i^T a_i
//! ```
//!
//! where `a_i` are the basis-function actions before clipping (as in the authors' code).
//! Success is a final distance below `success_distance` (0.05, the gym metric), and for the
//! obstacle task additionally no contact with an obstacle.
//!
//! The arm is kinematic: the gripper goes where the IK puts it, with no dynamics (the thesis:
//! "the controls do not need to take the dynamics of the robot into account"). The thesis
//! used MuJoCo's FetchReach; the deviations are listed on [`Reacher`] and [`ReacherObstacle`].
//!
//! Episodes are deterministic functions of `(context, theta)`: nothing is random, and every
//! episode starts from a clone of a prebuilt arm, so no state carries over between episodes
//! or threads.

pub mod arm;
pub mod basis;
pub mod obstacles;

use rapier3d::math::{Pose, Vector};
use serde::{Deserialize, Serialize};
use sprl_core::env::{EnvError, Environment, Outcome, Point};
use sprl_core::scene::Trace;
use sprl_core::seed::StreamRng;

use crate::BuildError;
use arm::{Arm, IkSettings, JOINTS};
use basis::TimeBasis;
use obstacles::{Obstacles, Rect};

/// FetchReach's reset joint angles (rad), shoulder pan to wrist roll.
pub const REACHER_RESET: [f32; JOINTS] = [0.01, -0.8256, -0.0036, 1.4439, 0.0031, 0.9532, 0.0055];
/// The reach-avoid task's reset joint angles (rad).
pub const OBSTACLE_RESET: [f32; JOINTS] = [0.6424, -0.5642, -0.1435, 1.1246, 0.1305, 1.019, 0.5052];
/// Goal of the obstacle task (m): the far end of the table.
pub const OBSTACLE_GOAL: [f64; 3] = [1.30, 0.35, 0.50];
/// Lowest height of the grip point in the free reacher (m): FetchReach's table top (0.4)
/// plus the closed fingers' reach below the grip point (0.0185).
pub const REACHER_GRIP_FLOOR: f64 = 0.4185;

/// Share of a commanded displacement that MuJoCo's FetchReach gripper covers in one step.
///
/// Gym's Fetch moves a mocap body to the gripper's position plus the displacement and lets
/// a soft weld (`solref 0.02 1`) pull the gripper after it for one step (20 substeps of
/// 2 ms); every step starts over from the gripper, so the lag does not accumulate but cuts
/// each step to a constant share. Measured by replaying constant actions in gym's Fetch model
/// (the authors' copy, psclklnk/self-paced-rl `sprl/util/gym_envs/assets/fetch`, in a
/// FetchReach scene) with the `mujoco` Python bindings 4.0.1: 0.653 to 0.663 along
/// +-x, +-y, +-z for actions 0.2 and 1 (steps 8 to 20), 0.60 in the first step. A kinematic
/// gripper that reaches its target moved 1.5 times as far per action as the thesis' arm:
/// with this share, final positions of 60 random 50-step episodes (theta ~ N(0, 0.01 I))
/// agree with MuJoCo's within 4.5 mm (median; 42 mm without).
pub const FETCH_REACH_FOLLOW: f64 = 0.66;

/// [`FETCH_REACH_FOLLOW`] for the authors' reach-avoid model (5 substeps of 8 ms per step):
/// 0.65 to 0.68 measured along +-x and +-y for actions 0.05 to 1 (steps 10 to 20). With it,
/// whether an obstacle is touched agreed with MuJoCo's in 113 of 120 random episodes
/// (theta ~ N(0, s^2 I), s = 0.3, 1, 2), without it in 101.
pub const REACH_AVOID_FOLLOW: f64 = 0.68;

/// The `environment` section of the `reacher` setting (thesis 5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReacherConfig {
    /// Steps per episode `N` (thesis 5.2 / FetchReach: 50).
    pub steps: usize,
    /// Number of basis functions `L` (thesis 5.2: 10); `theta` has `3 L` entries.
    pub basis_functions: usize,
    /// Basis centres spread over `[-offset, 1 + offset]` in normalised time (authors: 0.2).
    pub basis_offset: f64,
    /// Kernel variance `w` in normalised time (authors: `(1 + offset) / (2 L)`, 0.06 for L = 10).
    pub basis_width: f64,
    /// Reward scale `kappa` (thesis 5.2: 10).
    pub kappa: f64,
    /// Action penalty `nu` (thesis 5.2: 1e-2).
    pub nu: f64,
    /// Gripper displacement per unit action and step (m; gym Fetch: 0.05). Actions are
    /// clipped to `[-1, 1]` first.
    pub action_scale: f64,
    /// Share of the commanded displacement the gripper covers in one step
    /// ([`FETCH_REACH_FOLLOW`] for MuJoCo's FetchReach; 1 for a gripper that reaches its
    /// target).
    pub follow_fraction: f64,
    /// Success when the final distance is below this (m; thesis/gym: 0.05).
    pub success_distance: f64,
    /// Inverse kinematics per step.
    pub ik: IkConfig,
}

impl ReacherConfig {
    /// The thesis' setting (5.2): 50 steps, L = 10, kappa 10, nu 1e-2; the authors' basis
    /// (offset 0.2, variance 1.2 / (2 L)); MuJoCo's follow fraction.
    pub fn thesis() -> ReacherConfig {
        ReacherConfig {
            steps: 50,
            basis_functions: 10,
            basis_offset: 0.2,
            basis_width: 1.2 / 20.0,
            kappa: 10.0,
            nu: 1.0e-2,
            action_scale: 0.05,
            follow_fraction: FETCH_REACH_FOLLOW,
            success_distance: 0.05,
            ik: IkConfig::default(),
        }
    }
}

impl Default for IkConfig {
    /// Damping 0.1, up to 10 iterations, 0.1 mm tolerance.
    fn default() -> Self {
        IkConfig {
            damping: 0.1,
            iterations: 10,
            tolerance: 1.0e-4,
        }
    }
}

impl ObstacleConfig {
    /// The thesis' setting (5.3): L = 20, kappa 20, nu 1e-2; the authors' 150 steps, height
    /// holding and basis.
    pub fn thesis() -> ObstacleConfig {
        ObstacleConfig {
            steps: 150,
            basis_functions: 20,
            basis_offset: 0.2,
            basis_width: 1.2 / 40.0,
            kappa: 20.0,
            nu: 1.0e-2,
            action_scale: 0.05,
            follow_fraction: REACH_AVOID_FOLLOW,
            success_distance: 0.05,
            hold_height: 0.5,
            hold_gain: 2.0,
            stop_at_goal: true,
            ik: IkConfig::default(),
        }
    }

    /// The authors' code: as [`ObstacleConfig::thesis`] with nu = 0.1.
    pub fn authors() -> ObstacleConfig {
        ObstacleConfig {
            nu: 0.1,
            ..ObstacleConfig::thesis()
        }
    }
}

/// The `environment` section of the `reacher-obstacle` settings (thesis 5.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Steps per episode `N` (authors: 150 steps of 0.04 s).
    pub steps: usize,
    /// Number of basis functions `L` (thesis 5.3: 20); `theta` has `2 L` entries.
    pub basis_functions: usize,
    /// Basis centres spread over `[-offset, 1 + offset]` (authors: 0.2).
    pub basis_offset: f64,
    /// Kernel variance (authors: `(1 + offset) / (2 L)`, 0.03 for L = 20).
    pub basis_width: f64,
    /// Reward scale `kappa` (thesis 5.3: 20; authors' code: 20).
    pub kappa: f64,
    /// Action penalty `nu` (thesis 5.3: 1e-2; authors' code: 0.1).
    pub nu: f64,
    /// Gripper displacement per unit action and step (m; 0.05).
    pub action_scale: f64,
    /// Share of the commanded displacement the gripper covers in one step
    /// ([`REACH_AVOID_FOLLOW`] for the authors' MuJoCo model; 1 for a gripper that reaches
    /// its target).
    pub follow_fraction: f64,
    /// Success distance (m; 0.05), and no obstacle contact.
    pub success_distance: f64,
    /// Height the grip point is held at (m; authors: 0.5).
    pub hold_height: f64,
    /// Gain of the height-holding term: the z action is `gain (hold_height - z)` (authors: 2).
    pub hold_gain: f64,
    /// Freeze the arm once the goal is within the success distance (authors: true). Contact
    /// with an obstacle always freezes it (thesis 5.3).
    pub stop_at_goal: bool,
    /// Inverse kinematics per step.
    pub ik: IkConfig,
}

/// Inverse kinematics settings (Rapier's damped least squares, [`arm::IkSettings`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IkConfig {
    /// Damping of the least-squares step (NOTES: about 0.1).
    pub damping: f64,
    /// Maximum solver iterations per step.
    pub iterations: usize,
    /// Linear tolerance (m) at which the solver stops early; the angular one is 10x (rad).
    pub tolerance: f64,
}

fn bad(parameter: &str, value: impl std::fmt::Display, reason: &str) -> BuildError {
    BuildError {
        parameter: parameter.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

fn positive(parameter: &str, v: f64) -> Result<(), BuildError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(parameter, v, "must be a positive finite number"))
    }
}

fn non_negative(parameter: &str, v: f64) -> Result<(), BuildError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(parameter, v, "must be a non-negative finite number"))
    }
}

/// The settings both tasks share, borrowed from either configuration for validation.
struct Movement<'a> {
    steps: usize,
    functions: usize,
    offset: f64,
    width: f64,
    kappa: f64,
    nu: f64,
    action_scale: f64,
    follow_fraction: f64,
    success_distance: f64,
    ik: &'a IkConfig,
}

/// Validates the shared settings; builds the basis and the IK settings.
fn movement(m: Movement<'_>) -> Result<(TimeBasis, IkSettings), BuildError> {
    let Movement {
        steps,
        functions,
        offset,
        width,
        kappa,
        nu,
        action_scale,
        follow_fraction,
        success_distance,
        ik,
    } = m;
    if steps < 2 {
        return Err(bad("steps", steps, "must be at least 2"));
    }
    if functions < 2 {
        return Err(bad("basis_functions", functions, "must be at least 2"));
    }
    non_negative("basis_offset", offset)?;
    positive("basis_width", width)?;
    if !kappa.is_finite() {
        return Err(bad("kappa", kappa, "must be finite"));
    }
    non_negative("nu", nu)?;
    positive("action_scale", action_scale)?;
    if !(follow_fraction > 0.0 && follow_fraction <= 1.0) {
        return Err(bad("follow_fraction", follow_fraction, "must be in (0, 1]"));
    }
    positive("success_distance", success_distance)?;
    positive("ik.damping", ik.damping)?;
    positive("ik.tolerance", ik.tolerance)?;
    if ik.iterations == 0 {
        return Err(bad("ik.iterations", ik.iterations, "must be at least 1"));
    }
    Ok((
        TimeBasis::new(steps, functions, offset, width),
        IkSettings {
            damping: ik.damping as f32,
            iterations: ik.iterations,
            tolerance: ik.tolerance as f32,
        },
    ))
}

/// The arm's posture as a chain of points: each link's origin from the root (torso) to the
/// wrist, then the grip point.
pub fn link_chain(arm: &Arm) -> Vec<Point> {
    let mut chain: Vec<Point> = arm
        .link_poses()
        .iter()
        .map(|p| to_point(p.translation))
        .collect();
    chain.push(to_point(arm.grip()));
    chain
}

fn to_point(v: Vector) -> Point {
    [v.x as f64, v.y as f64, v.z as f64]
}

fn distance(a: Point, b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn penalty<const D: usize>(actions: &[[f64; D]]) -> f64 {
    actions
        .iter()
        .map(|a| a.iter().map(|x| x * x).sum::<f64>())
        .sum()
}

fn finish(reward: f64, success: bool, final_pos: Point) -> Result<Outcome, EnvError> {
    if !reward.is_finite() || final_pos.iter().any(|x| !x.is_finite()) {
        return Err(EnvError::Diverged(format!(
            "reward {reward}, final gripper position {final_pos:?}"
        )));
    }
    Ok(Outcome { reward, success })
}

/// Free reaching of a 3-D goal with the Fetch-like arm (thesis 5.2).
///
/// Context: the goal position (m, world frame, FetchReach's box
/// `[1.19, 1.49] x [0.60, 0.90] x [0.38, 0.68]`). `theta`: `L x 3` (row-major) basis weights.
/// Each step the gripper's target is its current position plus `follow_fraction` times
/// `action_scale` times the clipped action; the grip point is kept above FetchReach's table
/// top ([`REACHER_GRIP_FLOOR`]), the one contact of the original task that matters here.
///
/// Deviation from MuJoCo's FetchReach: the gripper goes kinematically to its target, which
/// [`FETCH_REACH_FOLLOW`] places where MuJoCo's lagging weld takes it; on the table top it
/// slides without friction; the arm never touches the table otherwise.
#[derive(Debug)]
pub struct Reacher {
    config: ReacherConfig,
    basis: TimeBasis,
    arm: Arm,
}

impl Reacher {
    /// Builds the environment, validating the configuration.
    pub fn new(config: &ReacherConfig) -> Result<Reacher, BuildError> {
        let c = config;
        let (basis, ik) = movement(Movement {
            steps: c.steps,
            functions: c.basis_functions,
            offset: c.basis_offset,
            width: c.basis_width,
            kappa: c.kappa,
            nu: c.nu,
            action_scale: c.action_scale,
            follow_fraction: c.follow_fraction,
            success_distance: c.success_distance,
            ik: &c.ik,
        })?;
        Ok(Reacher {
            config: config.clone(),
            basis,
            arm: Arm::new(&REACHER_RESET, ik),
        })
    }

    /// The grip point's start position (m).
    pub fn start(&self) -> Point {
        to_point(self.arm.grip())
    }

    /// The per-step actions `theta^T psi(t_i)` (before clipping).
    pub fn actions(&self, theta: &[f64]) -> Result<Vec<[f64; 3]>, EnvError> {
        sprl_core::env::check_vector("theta", theta, self.theta_dim())?;
        Ok(self.basis.actions::<3>(theta))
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
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError> {
        self.run(context, theta, trace).map(|(o, _)| o)
    }

    /// The path and the arm's final posture ([`link_chain`]).
    fn rollout_traced(
        &self,
        context: &[f64],
        theta: &[f64],
        _rng: &mut StreamRng,
    ) -> Result<(Outcome, Trace), EnvError> {
        let mut path = Vec::new();
        let (outcome, arm) = self.run(context, theta, Some(&mut path))?;
        let links = link_chain(&arm);
        Ok((outcome, Trace { path, links }))
    }
}

impl Reacher {
    /// One episode; also hands back the arm at its end.
    fn run(
        &self,
        context: &[f64],
        theta: &[f64],
        mut trace: Option<&mut Vec<Point>>,
    ) -> Result<(Outcome, Arm), EnvError> {
        self.check_inputs(context, theta)?;
        let goal = [context[0], context[1], context[2]];
        let actions = self.basis.actions::<3>(theta);
        let scale = self.config.follow_fraction * self.config.action_scale;
        let mut arm = self.arm.clone();
        let mut p = to_point(arm.grip());
        if let Some(t) = trace.as_deref_mut() {
            t.push(p);
        }
        for a in &actions {
            let target = [
                p[0] + scale * a[0].clamp(-1.0, 1.0),
                p[1] + scale * a[1].clamp(-1.0, 1.0),
                (p[2] + scale * a[2].clamp(-1.0, 1.0)).max(REACHER_GRIP_FLOOR),
            ];
            arm.move_grip_to(Vector::new(
                target[0] as f32,
                target[1] as f32,
                target[2] as f32,
            ));
            p = to_point(arm.grip());
            if let Some(t) = trace.as_deref_mut() {
                t.push(p);
            }
        }
        let d = distance(p, goal);
        let reward = self.config.kappa * (-d).exp() - self.config.nu * penalty(&actions);
        Ok((finish(reward, d < self.config.success_distance, p)?, arm))
    }
}

/// Reaching along a table among four box obstacles (thesis 5.3, the authors' reach-avoid).
///
/// Context: the half-lengths (m) of the two obstacles that vary ([`obstacles::obstacle_rects`];
/// bounds [0.01, 0.09]). `theta`: `L x 2` (row-major) basis weights for the gripper's xy
/// motion; its height is held at `hold_height` by the proportional z action
/// `hold_gain (hold_height - z)`. The goal is fixed at [`OBSTACLE_GOAL`].
///
/// A contact between any arm link and any obstacle freezes the arm for the rest of the
/// episode (thesis 5.3: "the movement is stopped if one of the four obstacles is touched");
/// so does reaching the goal (authors' code). On contact the gripper is put back to where its
/// fingers first touched the obstacle within the step, as the obstacle would stop it.
///
/// Deviations from the authors' MuJoCo model: kinematic motion instead of a mocap weld (its
/// lag is modelled by [`REACH_AVOID_FOLLOW`]); the table's walls clamp the gripper's target
/// into [`obstacles::grip_region`] instead of pushing the arm back physically; collision
/// shapes are boxes and capsules instead of meshes; contacts are tested once per step
/// (fingers: swept over the step) rather than at MuJoCo's 5 substeps.
#[derive(Debug)]
pub struct ReacherObstacle {
    config: ObstacleConfig,
    basis: TimeBasis,
    /// The arm with the table, walls and obstacles installed (at a default context).
    arm: Arm,
    obstacles: Obstacles,
}

/// Top-down view of one obstacle task, for figures (thesis fig. 5.5 and 5.7): plain data
/// in the world xy-plane (m).
#[derive(Debug, Clone, PartialEq)]
pub struct TopDown {
    /// The table top.
    pub table: Rect,
    /// The walls on its near, far and back edges.
    pub walls: [Rect; 3],
    /// Obstacles A and B (sized by the context), then the fixed C and D.
    pub obstacles: [Rect; 4],
    /// Start of the grip point.
    pub start: [f64; 2],
    /// The goal.
    pub goal: [f64; 2],
}

impl ReacherObstacle {
    /// Builds the environment, validating the configuration.
    pub fn new(config: &ObstacleConfig) -> Result<ReacherObstacle, BuildError> {
        let c = config;
        let (basis, ik) = movement(Movement {
            steps: c.steps,
            functions: c.basis_functions,
            offset: c.basis_offset,
            width: c.basis_width,
            kappa: c.kappa,
            nu: c.nu,
            action_scale: c.action_scale,
            follow_fraction: c.follow_fraction,
            success_distance: c.success_distance,
            ik: &c.ik,
        })?;
        positive("hold_height", c.hold_height)?;
        non_negative("hold_gain", c.hold_gain)?;
        let mut arm = Arm::new(&OBSTACLE_RESET, ik);
        let obstacles = Obstacles::install(&mut arm.colliders, [0.05, 0.05]);
        Ok(ReacherObstacle {
            config: config.clone(),
            basis,
            arm,
            obstacles,
        })
    }

    /// The grip point's start position (m).
    pub fn start(&self) -> Point {
        to_point(self.arm.grip())
    }

    /// The per-step xy actions `theta^T psi(t_i)` (before clipping).
    pub fn actions(&self, theta: &[f64]) -> Result<Vec<[f64; 2]>, EnvError> {
        sprl_core::env::check_vector("theta", theta, self.theta_dim())?;
        Ok(self.basis.actions::<2>(theta))
    }

    /// The top-down scene for context `c` (fig. 5.7).
    pub fn top_down(&self, c: [f64; 2]) -> TopDown {
        let s = self.start();
        let wall = |i: usize| {
            let (centre, half) = obstacles::WALLS[i];
            Rect {
                centre: [centre[0], centre[1]],
                half_extents: [half[0], half[1]],
                yaw: 0.0,
            }
        };
        TopDown {
            table: obstacles::table_rect(),
            walls: [wall(0), wall(1), wall(2)],
            obstacles: obstacles::obstacle_rects(c),
            start: [s[0], s[1]],
            goal: [OBSTACLE_GOAL[0], OBSTACLE_GOAL[1]],
        }
    }

    /// Runs one episode and also reports whether an obstacle was touched.
    pub fn rollout_detailed(
        &self,
        context: &[f64],
        theta: &[f64],
        trace: Option<&mut Vec<Point>>,
    ) -> Result<(Outcome, bool), EnvError> {
        self.run(context, theta, trace)
            .map(|(o, collided, _)| (o, collided))
    }

    /// One episode: its outcome, whether an obstacle was touched, and the arm at its end.
    fn run(
        &self,
        context: &[f64],
        theta: &[f64],
        mut trace: Option<&mut Vec<Point>>,
    ) -> Result<(Outcome, bool, Arm), EnvError> {
        self.check_inputs(context, theta)?;
        let cfg = &self.config;
        let actions = self.basis.actions::<2>(theta);
        let mut arm = self.arm.clone();
        self.obstacles
            .set_context(&mut arm.colliders, [context[0], context[1]]);
        let ([x_min, x_max], y_max) = obstacles::grip_region();
        let start = to_point(arm.grip());
        // Never pull the gripper out of its start position: the walls' region is widened to
        // contain it.
        let (x_min, x_max, y_max) = (
            x_min.min(start[0]),
            x_max.max(start[0]),
            y_max.max(start[1]),
        );
        let mut p = start;
        if let Some(t) = trace.as_deref_mut() {
            t.push(p);
        }
        let mut frozen = false;
        let mut collided = false;
        let scale = cfg.follow_fraction * cfg.action_scale;
        for a in &actions {
            if !frozen {
                let dz = (cfg.hold_gain * (cfg.hold_height - p[2])).clamp(-1.0, 1.0);
                let target = [
                    (p[0] + scale * a[0].clamp(-1.0, 1.0)).clamp(x_min, x_max),
                    (p[1] + scale * a[1].clamp(-1.0, 1.0)).min(y_max),
                    p[2] + scale * dz,
                ];
                let fingers_before: Pose = *arm.colliders[arm.finger_collider].position();
                arm.move_grip_to(Vector::new(
                    target[0] as f32,
                    target[1] as f32,
                    target[2] as f32,
                ));
                let reached = to_point(arm.grip());
                if let Some(t) = self.obstacles.contact(&arm, &fingers_before) {
                    let t = t as f64;
                    for k in 0..3 {
                        p[k] += t * (reached[k] - p[k]);
                    }
                    collided = true;
                    frozen = true;
                } else {
                    p = reached;
                    frozen = cfg.stop_at_goal && distance(p, OBSTACLE_GOAL) < cfg.success_distance;
                }
            }
            if let Some(t) = trace.as_deref_mut() {
                t.push(p);
            }
        }
        let d = distance(p, OBSTACLE_GOAL);
        let reward = cfg.kappa * (-d).exp() - cfg.nu * penalty(&actions);
        let outcome = finish(reward, d < cfg.success_distance && !collided, p)?;
        Ok((outcome, collided, arm))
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
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError> {
        self.rollout_detailed(context, theta, trace).map(|(o, _)| o)
    }

    /// The path and the arm's final posture ([`link_chain`]).
    fn rollout_traced(
        &self,
        context: &[f64],
        theta: &[f64],
        _rng: &mut StreamRng,
    ) -> Result<(Outcome, Trace), EnvError> {
        let mut path = Vec::new();
        let (outcome, _, arm) = self.run(context, theta, Some(&mut path))?;
        let links = link_chain(&arm);
        Ok((outcome, Trace { path, links }))
    }
}
