//! The markers of an update ([`sprl_core::markers`]) as the standard
//! `visualization_msgs/msg/MarkerArray`: every marker in the fixed frame
//! [`sprl_core::markers::FRAME_ID`] with a zero stamp (no transform needed), action ADD, a
//! zero lifetime (it stays until the next array replaces it), not frame-locked; yaw as a
//! quaternion about z.

use sprl_core::markers::{FRAME_ID, Marker, Shape};
use sprl_msgs::foreign::builtin_interfaces::{Duration, Time};
use sprl_msgs::foreign::definitions::{self, MARKER_ARRAY};
use sprl_msgs::foreign::geometry_msgs::{Point, Pose, Quaternion, Vector3};
use sprl_msgs::foreign::std_msgs::{ColorRGBA, Header};
use sprl_msgs::foreign::visualization_msgs::{self as vis, marker_action, marker_type};

fn shape(s: Shape) -> i32 {
    match s {
        Shape::Cube => marker_type::CUBE,
        Shape::Sphere => marker_type::SPHERE,
        Shape::LineStrip => marker_type::LINE_STRIP,
        Shape::SphereList => marker_type::SPHERE_LIST,
        Shape::Points => marker_type::POINTS,
        Shape::Text => marker_type::TEXT_VIEW_FACING,
    }
}

fn point(p: [f64; 3]) -> Point {
    Point {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// One marker as a `visualization_msgs/msg/Marker`.
pub fn marker_to_msg(m: &Marker) -> vis::Marker {
    let (s, c) = (0.5 * m.yaw).sin_cos();
    let [r, g, b, a] = m.color.0;
    vis::Marker {
        header: Header {
            stamp: Time::default(),
            frame_id: FRAME_ID.to_string(),
        },
        ns: m.ns.to_string(),
        id: m.id,
        marker_type: shape(m.shape),
        action: marker_action::ADD,
        pose: Pose {
            position: point(m.position),
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: s,
                w: c,
            },
        },
        scale: Vector3 {
            x: m.scale[0],
            y: m.scale[1],
            z: m.scale[2],
        },
        color: ColorRGBA { r, g, b, a },
        lifetime: Duration::default(),
        frame_locked: false,
        points: m.points.iter().map(|p| point(*p)).collect(),
        colors: Vec::new(),
        text: m.text.clone(),
        ..vis::Marker::default()
    }
}

/// The markers of one update as one array, in order.
pub fn markers_to_msg(markers: &[Marker]) -> vis::MarkerArray {
    vis::MarkerArray {
        markers: markers.iter().map(marker_to_msg).collect(),
    }
}

/// The `ros2msg` schema text of `visualization_msgs/msg/MarkerArray` as a bag stores it: its
/// definition, then each type it references after a separator line.
pub fn marker_array_schema() -> String {
    let deps = definitions::schema_dependencies(MARKER_ARRAY)
        .expect("every type MarkerArray references is defined");
    sprl_rosbag::full_definition(
        definitions::definition(MARKER_ARRAY).expect("MarkerArray is defined"),
        &deps,
    )
}

/// The RIHS01 type hash of `visualization_msgs/msg/MarkerArray`.
pub fn marker_array_hash() -> String {
    definitions::type_hash(MARKER_ARRAY).expect("every type MarkerArray references is defined")
}

#[cfg(test)]
mod tests {
    use super::*;
    use sprl_core::markers::Rgba;

    #[test]
    fn a_marker_carries_frame_key_and_geometry() {
        let m = Marker {
            ns: "target_task",
            id: 3,
            shape: Shape::Cube,
            position: [1.0, 2.0, 0.5],
            yaw: std::f64::consts::FRAC_PI_2,
            scale: [0.2, 0.05, 0.1],
            color: Rgba([1.0, 0.0, 0.0, 0.5]),
            points: vec![],
            text: String::new(),
        };
        let msg = marker_to_msg(&m);
        assert_eq!(msg.header.frame_id, "map");
        assert_eq!(msg.header.stamp, Time::default());
        assert_eq!((msg.ns.as_str(), msg.id), ("target_task", 3));
        assert_eq!(msg.marker_type, marker_type::CUBE);
        let q = msg.pose.orientation;
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-12 && (q.w - 0.5f64.sqrt()).abs() < 1e-12);
        let bytes = sprl_msgs::encode(&markers_to_msg(&[m])).unwrap();
        let back: vis::MarkerArray = sprl_msgs::decode(&bytes).unwrap();
        assert_eq!(back.markers[0], msg);
    }

    #[test]
    fn the_schema_lists_every_dependency_once() {
        let s = marker_array_schema();
        assert!(s.starts_with("visualization_msgs/Marker[] markers\n"));
        assert_eq!(s.matches("\nMSG: ").count(), 12);
        assert!(s.contains("\nMSG: geometry_msgs/msg/Point\nfloat64 x\n"));
        assert_eq!(
            marker_array_hash(),
            "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf"
        );
    }
}
