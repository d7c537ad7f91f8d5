//! One shape to draw, in the terms of `visualization_msgs/Marker` but without its transport
//! fields (frame, stamp, action and lifetime are the same for all, see [`super`]).

use crate::env::Point;

/// The shapes the markers use (`visualization_msgs/Marker` types).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A box of size `scale` at `position`, turned by `yaw`.
    Cube,
    /// A sphere of diameter `scale` at `position`.
    Sphere,
    /// A polyline through `points`, `scale[0]` wide.
    LineStrip,
    /// A sphere of diameter `scale` at each of `points`.
    SphereList,
    /// A square of side `scale[0]` at each of `points`.
    Points,
    /// `text`, `scale[2]` high, at `position`, facing the viewer.
    Text,
}

/// A colour: red, green, blue, opacity in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rgba(pub [f32; 4]);

/// One shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Namespace ([`super::ns`]).
    pub ns: &'static str,
    /// Id within the namespace, the same for the same shape in every iteration.
    pub id: i32,
    /// The shape.
    pub shape: Shape,
    /// Position of the shape (identity for list shapes, whose points are absolute).
    pub position: Point,
    /// Rotation about the z axis (rad).
    pub yaw: f64,
    /// Size (see [`Shape`]).
    pub scale: [f64; 3],
    /// Colour.
    pub color: Rgba,
    /// The points of list and strip shapes (empty otherwise).
    pub points: Vec<Point>,
    /// The text of a [`Shape::Text`] (empty otherwise).
    pub text: String,
}
