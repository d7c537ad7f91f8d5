//! `visualization_msgs`: markers, which RViz and Foxglove draw.

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::Duration;
use super::geometry_msgs::{Point, Pose, Vector3};
use super::sensor_msgs::CompressedImage;
use super::std_msgs::{ColorRGBA, Header};

/// `visualization_msgs/msg/UVCoordinate`: a texture coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile`: a mesh given inline.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MeshFile {
    /// The file name (its extension says the format).
    pub filename: String,
    /// The file's bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker`: one shape to draw. A tool keys markers by `(ns, id)`: a
/// marker with a key it already shows replaces that one.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Marker {
    /// Frame and time of the marker.
    pub header: Header,
    /// Namespace of the id.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// The shape, one of the `Marker` constants ([`marker_type`]).
    #[serde(rename = "type")]
    pub marker_type: i32,
    /// ADD (also MODIFY), DELETE or DELETEALL ([`marker_action`]).
    pub action: i32,
    /// Pose of the shape (of the points' frame for list types).
    pub pose: Pose,
    /// Size (m); for lines, `x` is the width; for points, `x` and `y` are width and height.
    pub scale: Vector3,
    /// Colour of the whole marker (unless `colors` is given).
    pub color: ColorRGBA,
    /// How long the marker stays after its last update; zero: until replaced or deleted.
    pub lifetime: Duration,
    /// Whether the marker moves with its frame after it was received.
    pub frame_locked: bool,
    /// The points of list and strip types.
    pub points: Vec<Point>,
    /// Per-point colours (empty: `color` for all).
    pub colors: Vec<ColorRGBA>,
    /// A texture's resource name.
    pub texture_resource: String,
    /// A texture given inline.
    pub texture: CompressedImage,
    /// Texture coordinates of a triangle list.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// The text of a TEXT_VIEW_FACING marker.
    pub text: String,
    /// A mesh's resource name.
    pub mesh_resource: String,
    /// A mesh given inline.
    pub mesh_file: MeshFile,
    /// Whether a mesh uses its own materials.
    pub mesh_use_embedded_materials: bool,
}

/// The shape constants of `Marker` (`type`).
pub mod marker_type {
    /// An arrow.
    pub const ARROW: i32 = 0;
    /// A box.
    pub const CUBE: i32 = 1;
    /// A sphere (ellipsoid).
    pub const SPHERE: i32 = 2;
    /// A cylinder.
    pub const CYLINDER: i32 = 3;
    /// A polyline through `points`.
    pub const LINE_STRIP: i32 = 4;
    /// Line segments between pairs of `points`.
    pub const LINE_LIST: i32 = 5;
    /// A box at each of `points`.
    pub const CUBE_LIST: i32 = 6;
    /// A sphere at each of `points`.
    pub const SPHERE_LIST: i32 = 7;
    /// A square at each of `points`.
    pub const POINTS: i32 = 8;
    /// Text that faces the viewer.
    pub const TEXT_VIEW_FACING: i32 = 9;
}

/// The action constants of `Marker` (`action`).
pub mod marker_action {
    /// Add or replace.
    pub const ADD: i32 = 0;
    /// Delete the marker of this `(ns, id)`.
    pub const DELETE: i32 = 2;
    /// Delete every marker (of this namespace, if given).
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/msg/MarkerArray`: markers published together.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers, applied in order.
    pub markers: Vec<Marker>,
}

impl ros2_client::Message for MarkerArray {}
