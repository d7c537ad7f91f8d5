//! rosbag2-compatible MCAP bags: writing, inspecting and recovering.
//!
//! A bag is a directory `bags/<run>/` holding `<run>_0.mcap` (then `_1`, `_2`... past a size
//! limit) and `metadata.yaml` (`rosbag2_bagfile_information`, version 9), as `ros2 bag record
//! -s mcap` writes it: MCAP header profile `ros2`, schemas of encoding `ros2msg` with the full
//! definition text, channels of encoding `cdr` with `offered_qos_profiles` metadata, messages
//! stored with their 4-byte CDR encapsulation header, zstd-compressed chunks, and a `rosbag2`
//! metadata record before each file's summary.
//!
//! The API knows nothing of DDS: a topic is a name, a type name, a definition text and QoS YAML;
//! a message is CDR bytes and two times.
//!
//! ```no_run
//! use sprl_rosbag::{BagWriter, BagWriterOptions, MessageTimes, TopicSpec};
//! use sprl_rosbag::qos::{offered_qos_yaml, Durability, QosProfile, Reliability};
//!
//! # fn main() -> Result<(), sprl_rosbag::BagError> {
//! let mut bag = BagWriter::create("bags/demo", BagWriterOptions::default())?;
//! let topic = bag.add_topic(TopicSpec {
//!     name: "/counter".into(),
//!     type_name: "std_msgs/msg/Int32".into(),
//!     definition: "int32 data\n".into(),
//!     offered_qos_profiles: offered_qos_yaml(&[QosProfile::keep_last(
//!         10,
//!         Reliability::Reliable,
//!         Durability::Volatile,
//!     )]),
//!     type_description_hash: String::new(),
//! })?;
//! let cdr = [0, 1, 0, 0, 42, 0, 0, 0]; // little-endian CDR of Int32 { data: 42 }
//! bag.write(topic, MessageTimes { log_time: 1, publish_time: 1 }, &cdr)?;
//! bag.finish()?;
//! # Ok(())
//! # }
//! ```
//!
//! Reading: [`BagInfo::read`] verifies every chunk and names damage by file and byte offset;
//! [`recover`] rebuilds a bag whose recorder was killed.

mod chunk;
mod error;
mod info;
pub mod lock;
pub mod metadata;
pub mod qos;
mod recover;
mod scan;
mod writer;

pub use error::{BagError, Damage, DamageKind};
pub use info::{BagInfo, BagMessage, FileInfo, MetadataState, TopicInfo};
pub use metadata::BagMetadata;
pub use recover::{FileRecovery, RecoverAction, RecoverReport, recover};
pub use writer::{
    BagWriter, BagWriterOptions, MESSAGE_ENCODING, MessageTimes, PROFILE, SCHEMA_ENCODING, TopicId,
    TopicSpec, wall_clock_ns,
};

/// The line that separates a definition from each dependency's in `ros2msg` schema text.
pub const DEFINITION_SEPARATOR: &str =
    "================================================================================";

/// Joins a type's `.msg` text and its dependencies' (type name, `.msg` text) into the full
/// `ros2msg` schema text.
pub fn full_definition(own: &str, dependencies: &[(&str, &str)]) -> String {
    let mut text = own.trim_end().to_string();
    text.push('\n');
    for (name, msg) in dependencies {
        text.push_str(DEFINITION_SEPARATOR);
        text.push_str("\nMSG: ");
        text.push_str(name);
        text.push('\n');
        text.push_str(msg.trim_end());
        text.push('\n');
    }
    text
}

#[cfg(test)]
mod tests {
    #[test]
    fn separator_is_80_equals() {
        assert_eq!(super::DEFINITION_SEPARATOR.len(), 80);
        assert!(super::DEFINITION_SEPARATOR.chars().all(|c| c == '='));
    }

    #[test]
    fn full_definition_layout() {
        let text = super::full_definition(
            "Header header\nfloat64 x\n",
            &[(
                "std_msgs/msg/Header",
                "builtin_interfaces/Time stamp\nstring frame_id",
            )],
        );
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "Header header");
        assert_eq!(lines[2], super::DEFINITION_SEPARATOR);
        assert_eq!(lines[3], "MSG: std_msgs/msg/Header");
        assert_eq!(lines[5], "string frame_id");
    }
}
