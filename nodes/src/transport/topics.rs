//! The topics of the graph with their QoS: relative names, message types, and the three
//! delivery profiles (per episode, latched, backlog).

use std::marker::PhantomData;
use std::time::Duration;

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use sprl_msgs::foreign::visualization_msgs::MarkerArray;
use sprl_msgs::msg::*;

/// The namespace of the graph unless `-r __ns:=` says otherwise.
pub const DEFAULT_NAMESPACE: &str = "/sprl";

/// History depth of the episode topics (request and result batches, retries), for the readers,
/// which keep what they have not yet taken: a batch per iteration and node (more after
/// retries, or from a slow environment node, [`RESULT_INTERVAL`]), so at four per iteration
/// still 128 iterations, as many as [`PER_ITERATION_READER_DEPTH`]. rustdds keeps a topic's
/// last `depth` samples for the whole run (`bag::recorder_node`), so the depth is also memory:
/// 512 gate request batches (100 episodes of 16 floats, 13 KB) are 6.5 MB. The graph's writers
/// keep every unacknowledged sample up to their send window (`SEND_WINDOW`) whatever their
/// depth (rustdds's reliable writers retain until acknowledged).
pub const EPISODE_HISTORY: usize = 512;

const _: () = assert!(EPISODE_HISTORY >= 4 * PER_ITERATION_READER_DEPTH);

/// The longest an environment node holds results back while it executes its share of a
/// request batch: after this long it publishes what it has, so that the update node, whose
/// `episode_timeout` restarts with each new result, sees progress.
pub const RESULT_INTERVAL: Duration = Duration::from_millis(200);

/// How long a reliable `publish` waits for room in the send window before it is retried.
pub(super) const PUBLISH_WAIT: Duration = Duration::from_millis(200);

/// Reliable, volatile, deep history: traffic where every sample matters (episode requests,
/// results, retries).
pub const fn per_episode_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(PUBLISH_WAIT),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: EPISODE_HISTORY,
        })
}

/// Reliable, transient-local, depth 1: the latest state of learning (policy, context
/// distribution, summary, weights), which a late joiner receives at once.
pub const fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(PUBLISH_WAIT),
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// History depth of the context batches: the pre-fill batches the curriculum publishes at once
/// (9 for the gate) and then some, kept for a policy node that joins late.
pub const BATCH_BACKLOG: usize = 64;

/// Reliable, transient-local, the last [`BATCH_BACKLOG`] samples: the context batches, of
/// which several are published at once at the start (the pre-fill) and none may be missed by a
/// policy node that joins late.
pub const fn backlog_qos() -> QosProfile {
    latched_qos().history(History::KeepLast {
        depth: BATCH_BACKLOG,
    })
}

/// Which of the QoS profiles a topic uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// [`per_episode_qos`].
    PerEpisode,
    /// [`latched_qos`].
    Latched,
    /// [`backlog_qos`].
    Backlog,
}

/// History depth of the graph's own readers of the latched and backlog topics: one sample
/// per iteration, so 128 hold far more than a node ever falls behind, and samples of a foreign
/// participant on the same topic cannot push the run's own out of a depth-1 history before the
/// node takes them (history is not part of QoS matching: the writers keep their depth).
pub const PER_ITERATION_READER_DEPTH: usize = 128;

const _: () = assert!(PER_ITERATION_READER_DEPTH >= BATCH_BACKLOG);

impl Delivery {
    /// The QoS profile (of the writers, and of a reader that wants what they keep).
    pub const fn qos(self) -> QosProfile {
        match self {
            Delivery::PerEpisode => per_episode_qos(),
            Delivery::Latched => latched_qos(),
            Delivery::Backlog => backlog_qos(),
        }
    }

    /// The QoS profile of the graph's own readers: [`Delivery::qos`], with a history of
    /// [`PER_ITERATION_READER_DEPTH`] for the latched and backlog topics.
    pub const fn reader_qos(self) -> QosProfile {
        match self {
            Delivery::PerEpisode => self.qos(),
            Delivery::Latched | Delivery::Backlog => self.qos().history(History::KeepLast {
                depth: PER_ITERATION_READER_DEPTH,
            }),
        }
    }
}

/// A topic of the graph: relative name, message type, QoS.
#[derive(Debug)]
pub struct TopicSpec<T> {
    /// The topic name relative to the node's namespace.
    pub name: &'static str,
    /// Its QoS.
    pub delivery: Delivery,
    message: PhantomData<fn() -> T>,
}

impl<T> TopicSpec<T> {
    const fn new(name: &'static str, delivery: Delivery) -> Self {
        TopicSpec {
            name,
            delivery,
            message: PhantomData,
        }
    }
}

/// The contexts of an iteration, curriculum to policy.
pub const CONTEXTS: TopicSpec<ContextBatch> = TopicSpec::new("contexts", Delivery::Backlog);
/// Episodes to execute, policy to environments (and to update, which keeps them with the results).
pub const EPISODE_REQUESTS: TopicSpec<EpisodeRequestBatch> =
    TopicSpec::new("episode_requests", Delivery::PerEpisode);
/// Episode outcomes, environments to update.
pub const EPISODE_RESULTS: TopicSpec<EpisodeResultBatch> =
    TopicSpec::new("episode_results", Delivery::PerEpisode);
/// Episodes the update node still misses, update to policy.
pub const EPISODE_RETRIES: TopicSpec<EpisodeRetry> =
    TopicSpec::new("episode_retries", Delivery::PerEpisode);
/// The context distribution of the next iteration, update to curriculum.
pub const CONTEXT_DISTRIBUTION: TopicSpec<ContextDistribution> =
    TopicSpec::new("context_distribution", Delivery::Latched);
/// The policy of the next iteration, update to policy.
pub const POLICY: TopicSpec<Policy> = TopicSpec::new("policy", Delivery::Latched);
/// What each update found, update to tools.
pub const SUMMARY: TopicSpec<IterationSummary> = TopicSpec::new("summary", Delivery::Latched);
/// The sample weights of each update, update to tools.
pub const WEIGHTS: TopicSpec<Weights> = TopicSpec::new("weights", Delivery::Latched);
/// The markers of each update (`visualization_msgs/msg/MarkerArray`), update to RViz and
/// Foxglove: latched, so a tool that connects late draws the latest picture at once.
pub const MARKERS: TopicSpec<MarkerArray> = TopicSpec::new("markers", Delivery::Latched);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_episode_and_latched_profiles_are_what_the_issue_asks() {
        let e = per_episode_qos();
        assert!(matches!(e.reliability, Reliability::Reliable { .. }));
        assert_eq!(e.durability, Durability::Volatile);
        assert_eq!(
            e.history,
            History::KeepLast {
                depth: EPISODE_HISTORY
            }
        );
        let l = latched_qos();
        assert!(matches!(l.reliability, Reliability::Reliable { .. }));
        assert_eq!(l.durability, Durability::TransientLocal);
        assert_eq!(l.history, History::KeepLast { depth: 1 });
        for latched in [
            CONTEXT_DISTRIBUTION.delivery,
            POLICY.delivery,
            SUMMARY.delivery,
        ] {
            assert_eq!(latched, Delivery::Latched);
        }
        for per_episode in [EPISODE_REQUESTS.delivery, EPISODE_RESULTS.delivery] {
            assert_eq!(per_episode, Delivery::PerEpisode);
        }
    }
}
