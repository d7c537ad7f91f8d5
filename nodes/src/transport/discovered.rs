//! The graph as DDS discovery shows it: ROS 2 names of DDS topics and types, and the writers
//! of other participants.

use ros2_client::QosProfile;

use super::error::TransportError;

/// A ROS 2 message type name `pkg/msg/Type` as ros2-client's [`MessageTypeName`].
///
/// [`MessageTypeName`]: ros2_client::MessageTypeName
pub fn message_type_name(ros_type: &str) -> Result<ros2_client::MessageTypeName, TransportError> {
    match ros_type.split('/').collect::<Vec<_>>().as_slice() {
        [package, "msg", name] if !package.is_empty() && !name.is_empty() => {
            Ok(ros2_client::MessageTypeName::new(package, name))
        }
        _ => Err(TransportError::TypeName(ros_type.to_string())),
    }
}

/// The ROS 2 topic name of a DDS topic name (`rt/sprl/policy` -> `/sprl/policy`); `None` for
/// DDS topics that are not ROS topics (services `rq/`, `rr/`, `ros_discovery_info`, ...).
pub fn ros_topic_from_dds(dds_name: &str) -> Option<String> {
    dds_name
        .strip_prefix("rt/")
        .filter(|rest| !rest.is_empty())
        .map(|rest| format!("/{rest}"))
}

/// The ROS 2 type name of a DDS type name (`sprl_msgs::msg::dds_::Policy_` ->
/// `sprl_msgs/msg/Policy`); `None` if it does not follow the ROS 2 mapping.
pub fn ros_type_from_dds(dds_type: &str) -> Option<String> {
    let parts: Vec<&str> = dds_type.split("::").collect();
    match parts.as_slice() {
        [package, kind, "dds_", name] if !package.is_empty() => {
            let name = name.strip_suffix('_').filter(|n| !n.is_empty())?;
            Some(format!("{package}/{kind}/{name}"))
        }
        _ => None,
    }
}

/// A writer of another participant, found by DDS discovery.
#[derive(Debug, Clone)]
pub struct DiscoveredWriter {
    /// Its GUID, as text (to tell writers apart).
    pub guid: String,
    /// The ROS 2 topic name (`/sprl/policy`).
    pub topic: String,
    /// The ROS 2 type name (`sprl_msgs/msg/Policy`).
    pub type_name: String,
    /// The QoS it offers. DDS discovery does not carry the history: it is reported as
    /// keep-last 1 and must not be relied upon.
    pub qos: QosProfile,
}
