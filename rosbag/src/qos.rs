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

/// A QoS policy enum, written as its rosbag2 word and read from the word or from its integer
/// (older bags, and rmw's enum order: the `n`-th word is the value `n`).
macro_rules! policy {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $variant:ident = $word:literal),* $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $name {
            $($(#[$vdoc])* $variant),*
        }

        impl $name {
            /// Every value in rmw's order, with its word.
            pub const WORDS: &'static [($name, &'static str)] = &[$(($name::$variant, $word)),*];

            /// The rosbag2 word.
            pub fn word(self) -> &'static str {
                Self::WORDS
                    .iter()
                    .find(|(v, _)| *v == self)
                    .map_or("", |(_, w)| w)
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.word())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                d.deserialize_any(PolicyVisitor::<$name>(std::marker::PhantomData))
            }
        }

        impl Policy for $name {
            const NAME: &'static str = stringify!($name);
            fn words() -> &'static [(Self, &'static str)] {
                Self::WORDS
            }
        }
    };
}

/// What [`PolicyVisitor`] needs of a policy enum.
trait Policy: Copy + 'static {
    const NAME: &'static str;
    fn words() -> &'static [(Self, &'static str)];
}

struct PolicyVisitor<T>(std::marker::PhantomData<T>);

impl<T: Policy> serde::de::Visitor<'_> for PolicyVisitor<T> {
    type Value = T;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let words: Vec<&str> = T::words().iter().map(|(_, w)| *w).collect();
        write!(
            f,
            "a {} policy: one of {} or its index",
            T::NAME.to_lowercase(),
            words.join(", ")
        )
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<T, E> {
        T::words()
            .iter()
            .find(|(_, w)| *w == v)
            .map(|(p, _)| *p)
            .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(v), &self))
    }

    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<T, E> {
        usize::try_from(v)
            .ok()
            .and_then(|k| T::words().get(k))
            .map(|(p, _)| *p)
            .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Unsigned(v), &self))
    }

    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<T, E> {
        u64::try_from(v)
            .map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
            .and_then(|v| self.visit_u64(v))
    }
}

policy! {
    /// History policy.
    History {
        /// The middleware's default.
        SystemDefault = "system_default",
        /// Keep the last `depth` samples.
        KeepLast = "keep_last",
        /// Keep all samples.
        KeepAll = "keep_all",
        /// Not known (discovery does not carry a writer's history).
        Unknown = "unknown",
    }
}

policy! {
    /// Reliability policy.
    Reliability {
        /// The middleware's default.
        SystemDefault = "system_default",
        /// Retransmit until acknowledged.
        Reliable = "reliable",
        /// Send once.
        BestEffort = "best_effort",
        /// Not known.
        Unknown = "unknown",
        /// Whatever matches the endpoints found (a subscription's request).
        BestAvailable = "best_available",
    }
}

policy! {
    /// Durability policy.
    Durability {
        /// The middleware's default.
        SystemDefault = "system_default",
        /// Late joiners receive the last samples.
        TransientLocal = "transient_local",
        /// Late joiners receive nothing old.
        Volatile = "volatile",
        /// Not known.
        Unknown = "unknown",
        /// Whatever matches the endpoints found (a subscription's request).
        BestAvailable = "best_available",
    }
}

policy! {
    /// Liveliness policy.
    Liveliness {
        /// The middleware's default.
        SystemDefault = "system_default",
        /// Asserted by the middleware.
        Automatic = "automatic",
        /// Asserted by the node (deprecated in ROS 2).
        ManualByNode = "manual_by_node",
        /// Asserted by publishing on the topic.
        ManualByTopic = "manual_by_topic",
        /// Not known.
        Unknown = "unknown",
        /// Whatever matches the endpoints found (a subscription's request).
        BestAvailable = "best_available",
    }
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

/// One offered profile as a bag recorded it: every field optional (bags of other tools leave
/// some out), policies as words or integers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(default)]
pub struct RecordedQosProfile {
    /// History policy.
    pub history: Option<History>,
    /// Queue depth.
    pub depth: Option<u64>,
    /// Reliability policy.
    pub reliability: Option<Reliability>,
    /// Durability policy.
    pub durability: Option<Durability>,
    /// Deadline.
    pub deadline: Option<QosDuration>,
    /// Lifespan.
    pub lifespan: Option<QosDuration>,
    /// Liveliness policy.
    pub liveliness: Option<Liveliness>,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: Option<QosDuration>,
}

/// Reads the offered-QoS YAML text of a recorded topic; empty text is no profile.
pub fn recorded_qos_profiles(topic: &str, text: &str) -> Result<Vec<RecordedQosProfile>, BagError> {
    let list = parse_offered_qos(topic, text)?;
    serde_yaml_ng::from_value(list).map_err(|e| BagError::InvalidQos {
        topic: topic.to_string(),
        reason: e.to_string(),
    })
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
    fn recorded_profiles_read_words_integers_and_missing_fields() {
        let text = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n\
                    - history: unknown\n  reliability: best_available\n  lifespan:\n    sec: 2\n    nsec: 500\n";
        let p = recorded_qos_profiles("/t", text).unwrap();
        assert_eq!(p[0].history, Some(History::KeepLast));
        assert_eq!(p[0].depth, Some(5));
        assert_eq!(p[0].reliability, Some(Reliability::BestEffort));
        assert_eq!(p[0].durability, Some(Durability::TransientLocal));
        assert_eq!(p[1].history, Some(History::Unknown));
        assert_eq!(p[1].reliability, Some(Reliability::BestAvailable));
        assert_eq!(p[1].durability, None);
        assert_eq!(p[1].lifespan, Some(QosDuration { sec: 2, nsec: 500 }));
        assert!(recorded_qos_profiles("/t", "").unwrap().is_empty());
        let e = recorded_qos_profiles("/t", "- reliability: sometimes\n").unwrap_err();
        assert!(e.to_string().contains("sometimes"), "{e}");
        assert!(recorded_qos_profiles("/t", "- durability: 9\n").is_err());
        assert!(recorded_qos_profiles("/t", "- lifespan:\n    sec: 2\n").is_err());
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
