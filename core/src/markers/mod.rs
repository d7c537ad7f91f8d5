//! Markers of a run, for RViz and Foxglove: plain shapes in one fixed frame that show, after
//! every update, the task geometry at the target (filled boxes) and at the current mean context
//! (outlines), the context
//! distribution's 1- and 2-sigma ellipses beside the target's, this iteration's sampled
//! contexts, and a few evaluation episodes (paths; for the arm also its final posture).
//!
//! Pure: [`MarkerBuilder`] turns an update, the iteration's contexts and the latest traced
//! evaluation into [`Marker`]s; the nodes convert them into `visualization_msgs/MarkerArray`
//! and publish and record them on `/sprl/markers`. Nothing here changes what is learned.
//!
//! Conventions (README, "Looking at a run"):
//! - every marker is in the fixed frame [`FRAME_ID`] (`map`, the environment's world frame:
//!   the gate's plane with `z = 0`, the arm's world in metres), with a zero stamp, so a tool
//!   needs no transform;
//! - the key `(namespace, id)` of each shape is the same in every iteration ([`ns`]), so a
//!   tool replaces a shape rather than adding one; lifetimes are zero (a shape stays until
//!   replaced), and every array is complete, so a tool that jumps to any message of a bag
//!   shows the whole picture (the trajectories are those of the latest evaluation);
//! - two-dimensional context spaces are drawn in a "context view" beside the scene: the
//!   context box mapped affinely onto a square to the right of the task ([`ContextView`]).

mod builder;
mod ellipse;
mod marker;
mod view;

pub use builder::{MarkerBuilder, TRACED_EPISODES};
pub use ellipse::{ELLIPSE_SEGMENTS, sigma_ellipse};
pub use marker::{Marker, Rgba, Shape};
pub use view::ContextView;

/// The fixed frame of every marker.
pub const FRAME_ID: &str = "map";

/// The namespaces of the markers (each with ids from 0).
pub mod ns {
    /// The boxes and the goal of the task at the target's mean context.
    pub const TARGET_SCENE: &str = "target_task";
    /// The boxes (outlines of their tops) and the goal of the task at the current context
    /// distribution's mean.
    pub const MEAN_SCENE: &str = "current_task";
    /// The context box's outline in the context view.
    pub const CONTEXT_VIEW: &str = "context_space";
    /// Sigma ellipses: 0 and 1 current (1 and 2 sigma), 2 and 3 target.
    pub const ELLIPSES: &str = "context_ellipses";
    /// This iteration's sampled contexts.
    pub const CONTEXTS: &str = "sampled_contexts";
    /// Paths of the traced evaluation episodes, one id per episode.
    pub const TRAJECTORIES: &str = "eval_trajectories";
    /// The arm's links at the end of each traced evaluation episode.
    pub const ARM: &str = "eval_arm";
    /// The text label (iteration, metrics).
    pub const LABEL: &str = "label";
}
