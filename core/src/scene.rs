//! What a marker shows of an environment besides its learning state: the fixed geometry of
//! a task (walls, obstacles, the goal) for a context ([`Scenery`]), and what one episode
//! went through ([`Trace`]). Both are plain data in the environment's world frame (metres
//! for the arm; the gate's plane coordinates with `z = 0` for the point mass).

use crate::env::Point;

/// What kind of thing a [`SceneBox`] is (its colour in a drawing).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxKind {
    /// A wall the mover must not cross (the gate's wall, the table's edges).
    Wall,
    /// An obstacle that the context sizes.
    Obstacle,
    /// A support surface (the table top).
    Surface,
}

/// A box of a task's geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneBox {
    /// What it is.
    pub kind: BoxKind,
    /// Centre (world frame).
    pub centre: Point,
    /// Half-extents along the box's own axes.
    pub half_extents: [f64; 3],
    /// Rotation about the world z axis (rad).
    pub yaw: f64,
}

/// The geometry of one task (one context).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// Boxes: walls, obstacles, surfaces, in a fixed order and number for every context of
    /// an environment.
    pub boxes: Vec<SceneBox>,
    /// Where the mover should end up.
    pub goal: Point,
    /// Where the mover starts.
    pub start: Point,
}

/// The geometry of an environment's tasks, for drawings and markers.
pub trait Scenery: Send + Sync + std::fmt::Debug {
    /// The scene of the task with `context` (a context of the environment's dimension).
    fn scene(&self, context: &[f64]) -> Scene;
}

/// What one episode went through, recorded only when asked
/// ([`crate::env::Environment::rollout_traced`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// The mover's positions: the start and one per step (the gate's point mass, the arm's
    /// grip point).
    pub path: Vec<Point>,
    /// The arm's posture at the end of the episode: the origins of its links from the root
    /// to the wrist, then the grip point (empty for an environment without links).
    pub links: Vec<Point>,
}

/// One evaluation episode with what it went through ([`crate::roles::Evaluator::evaluate_traced`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TracedEpisode {
    /// Its index among the evaluation contexts (its noise stream is
    /// `(evaluation seed, EvalNoise, iteration, episode)`).
    pub episode: usize,
    /// The context.
    pub context: Vec<f64>,
    /// The parameters sampled from the policy.
    pub theta: Vec<f64>,
    /// The outcome, as counted in the evaluation.
    pub outcome: crate::env::Outcome,
    /// The path and final posture.
    pub trace: Trace,
}

/// The traced episodes of one evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluationTraces {
    /// The update after which the policy was evaluated.
    pub iteration: i64,
    /// The first evaluation episodes, in order.
    pub episodes: Vec<TracedEpisode>,
}
