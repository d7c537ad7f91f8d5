//! The `.msg` definitions of the standard types in [`super`], written from the ROS 2 Kilted
//! interface definitions (fields, constants and defaults; the upstream comments are left out),
//! and what is derived from them: the dependencies of a type, the `ros2msg` schema text a bag
//! stores ([`schema_dependencies`]) and the RIHS01 type hash ([`type_hash`]).
//!
//! Nested types are written fully qualified (`geometry_msgs/Point`), which `.msg` allows, so
//! that a reader resolves each one without knowing the package it appears in.

use crate::type_description::{TypeDescription, TypeDescriptionError};

/// The ROS 2 type name of `visualization_msgs/msg/MarkerArray`.
pub const MARKER_ARRAY: &str = "visualization_msgs/msg/MarkerArray";

/// The DDS type name of `visualization_msgs/msg/MarkerArray`.
pub const MARKER_ARRAY_DDS: &str = "visualization_msgs::msg::dds_::MarkerArray_";

/// Every type known here: (`pkg/msg/Type`, `.msg` text).
pub const DEFINITIONS: &[(&str, &str)] = &[
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
    (
        "builtin_interfaces/msg/Duration",
        "int32 sec\nuint32 nanosec\n",
    ),
    (
        "std_msgs/msg/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    (
        "std_msgs/msg/ColorRGBA",
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    ),
    (
        "geometry_msgs/msg/Point",
        "float64 x\nfloat64 y\nfloat64 z\n",
    ),
    (
        "geometry_msgs/msg/Vector3",
        "float64 x\nfloat64 y\nfloat64 z\n",
    ),
    (
        "geometry_msgs/msg/Quaternion",
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ),
    (
        "geometry_msgs/msg/Pose",
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    ),
    (
        "sensor_msgs/msg/CompressedImage",
        "std_msgs/Header header\nstring format\nuint8[] data\n",
    ),
    (
        "visualization_msgs/msg/UVCoordinate",
        "float32 u\nfloat32 v\n",
    ),
    (
        "visualization_msgs/msg/MeshFile",
        "string filename\nuint8[] data\n",
    ),
    (
        "visualization_msgs/msg/Marker",
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
         int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
         int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n\
         int32 ARROW_STRIP=12\n\
         int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
         std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
         geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
         builtin_interfaces/Duration lifetime\nbool frame_locked\n\
         geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n\
         string texture_resource\nsensor_msgs/CompressedImage texture\n\
         visualization_msgs/UVCoordinate[] uv_coordinates\nstring text\n\
         string mesh_resource\nvisualization_msgs/MeshFile mesh_file\n\
         bool mesh_use_embedded_materials\n",
    ),
    (MARKER_ARRAY, "visualization_msgs/Marker[] markers\n"),
];

/// The `.msg` text of `type_name` (`pkg/msg/Type`).
pub fn definition(type_name: &str) -> Option<&'static str> {
    DEFINITIONS
        .iter()
        .find(|(n, _)| *n == type_name)
        .map(|(_, text)| *text)
}

/// The fields `(name, type)` of a `.msg` text, in order: every line but comments, blank
/// lines and constants (`type NAME=value`); a default value after the name is left out.
pub fn fields(text: &str) -> Vec<(&str, &str)> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .filter_map(|l| {
            let mut words = l.split_whitespace();
            let ros_type = words.next()?;
            let name = words.next()?;
            (!name.contains('=') && !ros_type.contains('=')).then_some((name, ros_type))
        })
        .collect()
}

/// `pkg/Type` or `pkg/msg/Type` as `pkg/msg/Type`; `None` for a primitive or string.
fn nested_name(ros_type: &str) -> Option<String> {
    let element = ros_type.split('[').next().unwrap_or(ros_type);
    let (package, name) = element.split_once('/')?;
    Some(format!(
        "{package}/msg/{}",
        name.strip_prefix("msg/").unwrap_or(name)
    ))
}

/// Every type `type_name` references, directly or not, once each, in depth-first order of
/// first use, with its `.msg` text: what follows the type's own text in the `ros2msg` schema
/// (`sprl_rosbag::full_definition`). A referenced type without a definition here is named
/// in the error.
pub fn schema_dependencies(
    type_name: &str,
) -> Result<Vec<(&'static str, &'static str)>, TypeDescriptionError> {
    fn visit(
        name: &str,
        out: &mut Vec<(&'static str, &'static str)>,
        root: &str,
    ) -> Result<(), TypeDescriptionError> {
        let text =
            definition(name).ok_or_else(|| TypeDescriptionError::UnknownType(name.to_string()))?;
        for (_, ros_type) in fields(text) {
            let Some(nested) = nested_name(ros_type) else {
                continue;
            };
            if nested == root || out.iter().any(|(n, _)| *n == nested) {
                continue;
            }
            let (known, nested_text) = DEFINITIONS
                .iter()
                .find(|(n, _)| *n == nested)
                .copied()
                .ok_or_else(|| TypeDescriptionError::UnknownType(nested.clone()))?;
            out.push((known, nested_text));
            visit(known, out, root)?;
        }
        Ok(())
    }
    let mut out = Vec::new();
    visit(type_name, &mut out, type_name)?;
    Ok(out)
}

/// The type description of `type_name` with everything it references.
pub fn type_description(type_name: &str) -> Result<TypeDescription, TypeDescriptionError> {
    TypeDescription::of_message(type_name, &|name| definition(name).map(fields))
}

/// The RIHS01 type hash of `type_name` (REP 2011), as rosidl computes it.
pub fn type_hash(type_name: &str) -> Result<String, TypeDescriptionError> {
    Ok(type_description(type_name)?.type_hash())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hashes rosidl generated for these types in the `ros-visualization-msgs` 5.5.1,
    /// `ros-geometry-msgs` 5.5.1, `ros-std-msgs` 5.5.1, `ros-sensor-msgs` 5.5.1 and
    /// `ros-builtin-interfaces` 2.3.0 wheels (Kilted; `share/<pkg>/msg/<Type>.json`,
    /// `type_hashes`). `tests/ros2_type_hash.rs` compares with the installed files.
    const ROSIDL: &[(&str, &str)] = &[
        (
            MARKER_ARRAY,
            "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
        ),
        (
            "visualization_msgs/msg/Marker",
            "RIHS01_45b13ccf791f225962bf74e746f9644518855d783a6f42ba0cc14fde2b4f3ce0",
        ),
        (
            "geometry_msgs/msg/Pose",
            "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa",
        ),
        (
            "std_msgs/msg/Header",
            "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
        ),
        (
            "builtin_interfaces/msg/Duration",
            "RIHS01_e8d009f659816f758b75334ee1a9ca5b5c0b859843261f14c7f937349599d93b",
        ),
        (
            "sensor_msgs/msg/CompressedImage",
            "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a",
        ),
    ];

    #[test]
    fn hashes_are_rosidls() {
        for (name, hash) in ROSIDL {
            assert_eq!(type_hash(name).unwrap(), *hash, "{name}");
        }
    }

    #[test]
    fn constants_and_defaults_are_not_fields() {
        let marker = fields(definition("visualization_msgs/msg/Marker").unwrap());
        assert_eq!(marker.len(), 19);
        assert_eq!(marker[0], ("header", "std_msgs/Header"));
        assert_eq!(marker[3], ("type", "int32"));
        let q = fields(definition("geometry_msgs/msg/Quaternion").unwrap());
        assert_eq!(q[3], ("w", "float64"));
    }

    #[test]
    fn dependencies_come_once_in_depth_first_order() {
        let deps: Vec<&str> = schema_dependencies(MARKER_ARRAY)
            .unwrap()
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        assert_eq!(
            deps,
            [
                "visualization_msgs/msg/Marker",
                "std_msgs/msg/Header",
                "builtin_interfaces/msg/Time",
                "geometry_msgs/msg/Pose",
                "geometry_msgs/msg/Point",
                "geometry_msgs/msg/Quaternion",
                "geometry_msgs/msg/Vector3",
                "std_msgs/msg/ColorRGBA",
                "builtin_interfaces/msg/Duration",
                "sensor_msgs/msg/CompressedImage",
                "visualization_msgs/msg/UVCoordinate",
                "visualization_msgs/msg/MeshFile",
            ]
        );
    }

    #[test]
    fn an_unknown_nested_type_is_named() {
        let e = TypeDescription::of_message("p/msg/A", &|n| {
            (n == "p/msg/A").then(|| vec![("b", "q/B")])
        })
        .unwrap_err();
        assert!(e.to_string().contains("q/msg/B"), "{e}");
    }
}
