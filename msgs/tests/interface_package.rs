//! The ROS 2 interface package beside the crate is complete and the generated Rust types are
//! the `.msg` files: same messages, same fields in the same order with the same types, and
//! `DEFINITION` is the file's text. The `.msg` files are parsed here independently of `build.rs`.

use sprl_msgs::msg::*;
use sprl_msgs::{FieldSpec, MESSAGE_NAMES, SprlMessage};
use std::path::{Path, PathBuf};

fn package_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn msg_files() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(package_dir().join("msg"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "msg"))
        .map(|p| p.file_stem().unwrap().to_str().unwrap().to_string())
        .collect();
    names.sort();
    names
}

/// (type, name) pairs of a .msg text: every non-comment, non-blank line.
fn declared_fields(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty())
        .map(|l| {
            let mut it = l.split_whitespace();
            (
                it.next().unwrap().to_string(),
                it.next().unwrap().to_string(),
            )
        })
        .collect()
}

fn check<T: SprlMessage + serde::Serialize + Default>() {
    let path = package_dir().join("msg").join(format!("{}.msg", T::NAME));
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(T::DEFINITION, text, "{}", T::NAME);
    let declared = declared_fields(&text);
    let generated: Vec<(String, String)> = T::FIELDS
        .iter()
        .map(|FieldSpec { name, ros_type }| (ros_type.to_string(), name.to_string()))
        .collect();
    assert_eq!(generated, declared, "{}", T::NAME);
    // The serde field order (what CDR writes) is the declared order.
    let json = serde_json_like_field_order(&T::default());
    let names: Vec<String> = declared.iter().map(|(_, n)| n.clone()).collect();
    assert_eq!(json, names, "{}", T::NAME);
}

/// Field names in the order serde serialises them (JSON text keeps the order).
fn serde_json_like_field_order<T: serde::Serialize>(value: &T) -> Vec<String> {
    let text = serde_json::to_string(value).unwrap();
    let object: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&text).unwrap();
    let mut names: Vec<(usize, String)> = object
        .keys()
        .map(|k| (text.find(&format!("\"{k}\":")).unwrap(), k.clone()))
        .collect();
    names.sort();
    names.into_iter().map(|(_, k)| k).collect()
}

#[test]
fn every_msg_file_is_a_rust_type_with_the_same_fields() {
    assert_eq!(MESSAGE_NAMES, msg_files().as_slice());
    check::<ContextBatch>();
    check::<ContextDistribution>();
    check::<EpisodeRequestBatch>();
    check::<EpisodeResultBatch>();
    check::<EpisodeRetry>();
    check::<IterationSummary>();
    check::<Policy>();
    check::<Weights>();
    assert_eq!(
        MESSAGE_NAMES.len(),
        8,
        "a new .msg needs a check::<T>() line here"
    );
}

#[test]
fn cmakelists_generates_every_msg_file() {
    let cmake = std::fs::read_to_string(package_dir().join("CMakeLists.txt")).unwrap();
    assert!(cmake.contains("project(sprl_msgs)"));
    assert!(cmake.contains("rosidl_generate_interfaces(${PROJECT_NAME}"));
    let listed: Vec<String> = cmake
        .lines()
        .filter_map(|l| l.trim().strip_prefix("\"msg/"))
        .map(|l| l.trim_end_matches('"').trim_end_matches(".msg").to_string())
        .collect();
    assert_eq!(listed, msg_files());
}

#[test]
fn package_xml_is_a_format_3_interface_package() {
    let xml = std::fs::read_to_string(package_dir().join("package.xml")).unwrap();
    for needle in [
        "<package format=\"3\">",
        "<name>sprl_msgs</name>",
        "<buildtool_depend>rosidl_default_generators</buildtool_depend>",
        "<exec_depend>rosidl_default_runtime</exec_depend>",
        "<member_of_group>rosidl_interface_packages</member_of_group>",
        "<build_type>ament_cmake</build_type>",
    ] {
        assert!(xml.contains(needle), "package.xml lacks {needle}");
    }
}

#[test]
fn type_names_follow_the_ros2_dds_mapping() {
    assert_eq!(Policy::ros_type_name(), "sprl_msgs/msg/Policy");
    assert_eq!(Policy::dds_type_name(), "sprl_msgs::msg::dds_::Policy_");
    assert_eq!(
        Policy::message_type_name().dds_msg_type(),
        Policy::dds_type_name()
    );
}
