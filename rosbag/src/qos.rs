//! Offered QoS profiles in rosbag2's YAML form (metadata version 9).
//!
//! A bag stores, per topic, the list of QoS profiles the publishers offered: as a YAML string in
//! the MCAP channel metadata key `offered_qos_profiles`, and as a YAML list in metadata.yaml.
//! Version 9 spells the policies as lower-case words (`keep_last`, `reliable`, `volatile`,
//! `automatic`) and durations as `{sec, nsec}`, with "infinite" as 9223372036 s 854775807 ns
//! (`RMW_DURATION_INFINITE`).
//!
//! The writer takes that YAML text from the caller (any transport can produce it); this module
//! builds it for the common case and checks text given by hand.

use serde::{Deserialize, Serialize};
use serde_yaml_ng::Value;

use crate::BagError;

/// History policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum History {
    /// The middleware's default.
    SystemDefault,
    /// Keep the last `depth` samples.
    KeepLast,
    /// Keep all samples.
    KeepAll,
}

/// Reliability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    /// The middleware's default.
    SystemDefault,
    /// Retransmit until acknowledged.
    Reliable,
    /// Send once.
    BestEffort,
}

/// Durability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Durability {
    /// The middleware's default.
    SystemDefault,
    /// Late joiners receive the last samples.
    TransientLocal,
    /// Late joiners receive nothing old.
    Volatile,
}

/// Liveliness policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Liveliness {
    /// The middleware's default.
    SystemDefault,
    /// Asserted by the middleware.
    Automatic,
    /// Asserted by publishing on the topic.
    ManualByTopic,
}

/// A ROS duration as rosbag2 writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosDuration {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, below 1e9 (except for the infinite value).
    pub nsec: u64,
}

impl QosDuration {
    /// `RMW_DURATION_INFINITE`: i64::MAX nanoseconds split into seconds and nanoseconds.
    pub const INFINITE: Self = Self {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
}

/// One offered QoS profile, in the field order rosbag2 writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosProfile {
    /// History policy.
    pub history: History,
    /// Queue depth (used with `KeepLast`).
    pub depth: u32,
    /// Reliability policy.
    pub reliability: Reliability,
    /// Durability policy.
    pub durability: Durability,
    /// Deadline.
    pub deadline: QosDuration,
    /// Lifespan.
    pub lifespan: QosDuration,
    /// Liveliness policy.
    pub liveliness: Liveliness,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: QosDuration,
    /// Whether ROS name mangling (`rt/` prefixes) is off.
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    /// Keep-last `depth`, with the given reliability and durability, infinite durations,
    /// automatic liveliness.
    pub fn keep_last(depth: u32, reliability: Reliability, durability: Durability) -> Self {
        Self {
            history: History::KeepLast,
            depth,
            reliability,
            durability,
            deadline: QosDuration::INFINITE,
            lifespan: QosDuration::INFINITE,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: QosDuration::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// The YAML text of a list of offered profiles, as stored in the MCAP channel metadata.
pub fn offered_qos_yaml(profiles: &[QosProfile]) -> String {
    if profiles.is_empty() {
        return String::new();
    }
    // Serialising plain structs of enums, integers and booleans cannot fail.
    serde_yaml_ng::to_string(profiles).unwrap_or_default()
}

/// Parses offered-QoS YAML text into the YAML list metadata.yaml stores; empty text is an
/// empty list. Each entry must be a mapping; unknown keys are kept as they are.
pub(crate) fn parse_offered_qos(topic: &str, text: &str) -> Result<Value, BagError> {
    if text.trim().is_empty() {
        return Ok(Value::Sequence(Vec::new()));
    }
    let value: Value = serde_yaml_ng::from_str(text).map_err(|e| BagError::InvalidQos {
        topic: topic.to_string(),
        reason: e.to_string(),
    })?;
    match &value {
        Value::Sequence(items) => {
            if let Some(i) = items.iter().position(|v| !v.is_mapping()) {
                return Err(BagError::InvalidQos {
                    topic: topic.to_string(),
                    reason: format!("entry {i} is not a mapping"),
                });
            }
            Ok(value)
        }
        _ => Err(BagError::InvalidQos {
            topic: topic.to_string(),
            reason: "not a list".to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rosbag2_v9_spelling() {
        let text = offered_qos_yaml(&[QosProfile::keep_last(
            10,
            Reliability::Reliable,
            Durability::TransientLocal,
        )]);
        assert!(text.starts_with("- history: keep_last\n"), "{text}");
        for line in [
            "  depth: 10\n",
            "  reliability: reliable\n",
            "  durability: transient_local\n",
            "  liveliness: automatic\n",
            "    sec: 9223372036\n",
            "    nsec: 854775807\n",
            "  avoid_ros_namespace_conventions: false\n",
        ] {
            assert!(text.contains(line), "missing {line:?} in\n{text}");
        }
        let parsed = parse_offered_qos("/t", &text).unwrap();
        let back: Vec<QosProfile> = serde_yaml_ng::from_value(parsed).unwrap();
        assert_eq!(back[0].durability, Durability::TransientLocal);
    }

    #[test]
    fn rejects_non_lists() {
        assert!(parse_offered_qos("/t", "history: keep_last").is_err());
        assert!(parse_offered_qos("/t", "- 3").is_err());
        assert!(parse_offered_qos("/t", "[").is_err());
        assert_eq!(
            parse_offered_qos("/t", "").unwrap(),
            Value::Sequence(vec![])
        );
    }
}
