//! An environment drawn as plain shapes in a plane, so the trajectory figure needs no
//! knowledge of any environment. Each environment's drawing module turns a context into a
//! [`Scene`]; [`scene_for`] picks the module by the environment's name.

use plotters::style::RGBColor;
use sprl_core::env::Point;

/// One shape of a scene, in the scene's plane coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A polyline.
    Line {
        /// Vertices.
        points: Vec<(f64, f64)>,
        /// Colour.
        color: RGBColor,
        /// Width in pixels.
        width: u32,
    },
    /// A filled polygon.
    Filled {
        /// Vertices.
        points: Vec<(f64, f64)>,
        /// Colour.
        color: RGBColor,
    },
    /// A filled dot (a start position).
    Dot {
        /// Centre.
        at: (f64, f64),
        /// Colour.
        color: RGBColor,
        /// Radius in pixels.
        radius: u32,
    },
    /// A cross (a goal).
    Cross {
        /// Centre.
        at: (f64, f64),
        /// Colour.
        color: RGBColor,
        /// Half-size in pixels.
        size: u32,
    },
}

/// An environment for one context, drawn as shapes.
#[derive(Debug, Clone)]
pub struct Scene {
    /// X axis range of the plot.
    pub x_range: (f64, f64),
    /// Y axis range of the plot.
    pub y_range: (f64, f64),
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Drawn below the trajectories, in order.
    pub background: Vec<Shape>,
    /// Drawn above the trajectories (start and goal markers).
    pub foreground: Vec<Shape>,
    /// Maps a trajectory point (environment world frame) into the plane.
    pub project: fn(Point) -> (f64, f64),
}

/// Draws environments of one kind for given contexts.
pub trait SceneDrawer: std::fmt::Debug {
    /// The scene of `context`.
    fn scene(&self, context: &[f64]) -> Scene;
}

/// The drawer of the environment a setting's `environment` section configures, or `None`
/// for an environment without a top-down drawing (the free 3-D reacher: the thesis shows
/// no trajectories for it either) or a section that does not build.
pub fn scene_for(environment: &sprl_envs::EnvConfig) -> Option<Box<dyn SceneDrawer>> {
    match environment {
        sprl_envs::EnvConfig::Gate(_) => Some(Box::new(super::gate::GateDrawer::default())),
        sprl_envs::EnvConfig::ReacherObstacle(c) => super::reacher::ObstacleDrawer::new(c)
            .ok()
            .map(|d| Box::new(d) as Box<dyn SceneDrawer>),
        sprl_envs::EnvConfig::Reacher(_) => None,
    }
}
