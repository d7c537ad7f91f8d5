//! QoS between ROS 2 and rosbag2 in one place: a ROS 2 profile as the `offered_qos_profiles`
//! YAML a bag stores (the graph's topics, [`offered_qos`], as `sprl train` and the recorder
//! node record them; writers found by discovery, [`discovered_qos`]), and the profile a player
//! offers for what a bag recorded ([`recorded_qos`]). The YAML itself is
//! [`sprl_rosbag::qos`]'s serde types.

use std::time::Duration;

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Liveliness, Reliability, WhenFull};
use sprl_rosbag::BagError;
use sprl_rosbag::qos::{self as bag, QosDuration, offered_qos_yaml, recorded_qos_profiles};

use crate::transport::{self, Delivery};

/// History depth a player gives a topic whose recorded profiles give none.
pub const DEFAULT_DEPTH: usize = transport::EPISODE_HISTORY;

/// How long a player's reliable publish waits for room in the send window before it is
/// retried.
pub const PUBLISH_WAIT: Duration = Duration::from_millis(200);

/// A ROS 2 profile as rosbag2 writes it (liveliness automatic, as every node here offers it).
pub fn bag_profile(qos: &QosProfile) -> bag::QosProfile {
    let duration = |d: Option<Duration>| match d {
        None => QosDuration::INFINITE,
        Some(d) => QosDuration {
            sec: d.as_secs(),
            nsec: u64::from(d.subsec_nanos()),
        },
    };
    let (history, depth) = match qos.history {
        History::KeepLast { depth } => (bag::History::KeepLast, depth as u32),
        History::KeepAll => (bag::History::KeepAll, 0),
    };
    bag::QosProfile {
        history,
        depth,
        deadline: duration(qos.deadline),
        lifespan: duration(qos.lifespan),
        liveliness_lease_duration: duration(qos.liveliness_lease),
        ..bag::QosProfile::keep_last(
            depth,
            match qos.reliability {
                Reliability::Reliable { .. } => bag::Reliability::Reliable,
                Reliability::BestEffort => bag::Reliability::BestEffort,
            },
            match qos.durability {
                Durability::TransientLocal => bag::Durability::TransientLocal,
                Durability::Volatile => bag::Durability::Volatile,
            },
        )
    }
}

/// The QoS a graph topic's publishers offer, as rosbag2 YAML.
pub fn offered_qos(delivery: Delivery) -> String {
    offered_qos_yaml(&[bag_profile(&delivery.qos())])
}

/// What discovery reported of each writer, as rosbag2 YAML: discovery does not carry the
/// history, recorded as `unknown`, depth 0 (what rosbag2 writes for it).
pub fn discovered_qos(writers: &[&QosProfile]) -> String {
    let profiles: Vec<bag::QosProfile> = writers
        .iter()
        .map(|q| bag::QosProfile {
            history: bag::History::Unknown,
            depth: 0,
            ..bag_profile(q)
        })
        .collect();
    offered_qos_yaml(&profiles)
}

/// A recorded duration; `None` for infinite or zero (the middleware's default).
fn duration(d: Option<QosDuration>) -> Option<Duration> {
    let d = d?;
    ((d.sec, d.nsec) != (0, 0) && d.sec < QosDuration::INFINITE.sec)
        .then(|| Duration::from_secs(d.sec) + Duration::from_nanos(d.nsec.min(999_999_999)))
}

/// The QoS to offer for the topic `topic` recorded with the `offered_qos_profiles` YAML
/// `text`: with several profiles (several publishers) what all of them offered, as rosbag2
/// does: reliable only if every one was reliable, transient-local only if every one was, the
/// deepest history; durations from the first. A profile without a usable depth
/// (`system_default`, `unknown`, depth 0) gives [`DEFAULT_DEPTH`].
pub fn recorded_qos(topic: &str, text: &str) -> Result<QosProfile, BagError> {
    let reliable = Reliability::Reliable {
        when_full: WhenFull::Wait(PUBLISH_WAIT),
    };
    let mut qos = QosProfile::publisher_default()
        .reliability(reliable)
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: DEFAULT_DEPTH,
        });
    let profiles = recorded_qos_profiles(topic, text)?;
    let Some(first) = profiles.first() else {
        return Ok(qos);
    };
    qos.deadline = duration(first.deadline);
    qos.lifespan = duration(first.lifespan);
    qos.liveliness = Liveliness::Automatic;
    qos.liveliness_lease = duration(first.liveliness_lease_duration);
    let all_reliable = profiles
        .iter()
        .all(|p| p.reliability != Some(bag::Reliability::BestEffort));
    let all_transient = profiles
        .iter()
        .all(|p| p.durability == Some(bag::Durability::TransientLocal));
    let keep_all = profiles
        .iter()
        .any(|p| p.history == Some(bag::History::KeepAll));
    let depth = profiles
        .iter()
        .filter(|p| p.history == Some(bag::History::KeepLast))
        .map(|p| p.depth.unwrap_or(0) as usize)
        .max()
        .unwrap_or(0);
    qos.reliability = if all_reliable {
        reliable
    } else {
        Reliability::BestEffort
    };
    qos.durability = if all_transient {
        Durability::TransientLocal
    } else {
        Durability::Volatile
    };
    qos.history = if keep_all {
        History::KeepAll
    } else if depth > 0 {
        History::KeepLast { depth }
    } else {
        History::KeepLast {
            depth: DEFAULT_DEPTH,
        }
    };
    Ok(qos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_graphs_profiles_in_rosbag2_words() {
        let text = offered_qos(Delivery::PerEpisode);
        assert_eq!(
            text,
            offered_qos_yaml(&[bag::QosProfile::keep_last(
                transport::EPISODE_HISTORY as u32,
                bag::Reliability::Reliable,
                bag::Durability::Volatile,
            )])
        );
        let text = discovered_qos(&[&transport::latched_qos()]);
        assert!(
            text.starts_with("- history: unknown\n  depth: 0\n"),
            "{text}"
        );
        assert!(text.contains("durability: transient_local"), "{text}");
    }

    #[test]
    fn recorded_profiles_give_the_offered_qos() {
        let text = offered_qos_yaml(&[bag::QosProfile::keep_last(
            64,
            bag::Reliability::Reliable,
            bag::Durability::TransientLocal,
        )]);
        let q = recorded_qos("/t", &text).unwrap();
        assert!(matches!(q.reliability, Reliability::Reliable { .. }));
        assert_eq!(q.durability, Durability::TransientLocal);
        assert_eq!(q.history, History::KeepLast { depth: 64 });
        assert_eq!(q.deadline, None);
        assert_eq!(q.lifespan, None);

        // Two publishers: what both offered; older bags spell policies as integers.
        let text = "- history: 1\n  depth: 5\n  reliability: 1\n  durability: 1\n\
                    - history: keep_last\n  depth: 10\n  reliability: best_effort\n  durability: transient_local\n";
        let q = recorded_qos("/t", text).unwrap();
        assert_eq!(q.reliability, Reliability::BestEffort);
        assert_eq!(q.durability, Durability::TransientLocal);
        assert_eq!(q.history, History::KeepLast { depth: 10 });

        // Discovered writers carry no history.
        let q = recorded_qos(
            "/t",
            "- history: unknown\n  depth: 0\n  reliability: reliable\n",
        )
        .unwrap();
        assert_eq!(
            q.history,
            History::KeepLast {
                depth: DEFAULT_DEPTH
            }
        );
        assert_eq!(q.durability, Durability::Volatile);
        let q = recorded_qos(
            "/t",
            "- reliability: reliable\n  lifespan:\n    sec: 2\n    nsec: 500\n",
        )
        .unwrap();
        assert_eq!(q.lifespan, Some(Duration::new(2, 500)));

        assert!(recorded_qos("/t", "- reliability: sometimes\n").is_err());
        assert!(recorded_qos("/t", "history: keep_last").is_err());
    }
}
