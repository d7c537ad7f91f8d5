//! Recording a run to a rosbag2 bag: every message of the in-process bus
//! ([`sprl_core::bus::BusMessage`]) converted to its `sprl_msgs` type with [`crate::convert`],
//! encoded as CDR and written on the topic the DDS graph carries it on (namespace `/sprl`),
//! with the QoS of [`crate::transport`] ([`crate::bag::qos::offered_qos`]). An update fans out to `weights`, `policy`,
//! `context_distribution` and `summary`, in the order the update node publishes them, and the
//! bag is flushed after it, so a completed iteration survives a kill of the recorder. The
//! markers of an update (`visualization_msgs/msg/MarkerArray`, [`crate::marker_msgs`]) come
//! just before it on `markers`, a topic the bag has only when the setting's `update.markers`
//! is on.
//!
//! The bag's `custom_data` carries what a reader needs to recompute the run
//! ([`crate::bag::replay`]): the resolved setting, its name, the seed and the run id.

use std::collections::BTreeMap;
use std::path::Path;

use sprl_core::bus::BusMessage;
use sprl_core::config::Setting;
use sprl_core::sink::{Sink, SinkError};
use sprl_msgs::foreign::definitions::MARKER_ARRAY;
use sprl_msgs::{CdrError, SprlMessage, msg};
use sprl_rosbag::{BagError, BagMetadata, BagWriter, BagWriterOptions, MessageTimes, TopicId};

use crate::bag::qos::offered_qos;
use crate::convert::{self, SummaryContext};
use crate::marker_msgs;
use crate::transport::{self, TopicSpec};
use crate::wire::UpdateMessages;

/// `custom_data` key of the resolved setting (a loadable parameter file).
pub const CUSTOM_SETTING: &str = "sprl.setting";
/// `custom_data` key of the setting's name.
pub const CUSTOM_SETTING_NAME: &str = "sprl.setting_name";
/// `custom_data` key of the run's seed.
pub const CUSTOM_SEED: &str = "sprl.seed";
/// `custom_data` key of the run id the messages carry.
pub const CUSTOM_RUN_ID: &str = "sprl.run_id";
/// `custom_data` key naming the bag a resumed run continued (absent otherwise).
pub const CUSTOM_RESUMED_FROM: &str = "sprl.resumed_from";

/// What the recorder could not do.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The bag could not be written.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A message could not be encoded.
    #[error("encoding a message for {topic}: {source}")]
    Encode {
        /// The topic.
        topic: String,
        /// The cause.
        source: CdrError,
    },
    /// A copied message names a topic this recorder does not write.
    #[error("no topic {0} in this recording")]
    UnknownTopic(String),
}

/// The absolute name of a graph topic in the default namespace, e.g. `/sprl/policy`.
pub fn topic_name<T>(spec: &TopicSpec<T>) -> String {
    format!("{}/{}", transport::DEFAULT_NAMESPACE, spec.name)
}

/// The bag's description of a graph topic.
pub fn bag_topic<T: SprlMessage>(spec: &TopicSpec<T>) -> sprl_rosbag::TopicSpec {
    sprl_rosbag::TopicSpec {
        name: topic_name(spec),
        type_name: T::ros_type_name(),
        definition: sprl_rosbag::full_definition(T::DEFINITION, &[]),
        offered_qos_profiles: offered_qos(spec.delivery),
        type_description_hash: T::TYPE_HASH.to_string(),
    }
}

/// The bag's description of the markers topic (`visualization_msgs/msg/MarkerArray` with its
/// full `ros2msg` schema).
pub fn markers_bag_topic() -> sprl_rosbag::TopicSpec {
    sprl_rosbag::TopicSpec {
        name: topic_name(&transport::MARKERS),
        type_name: MARKER_ARRAY.to_string(),
        definition: marker_msgs::marker_array_schema(),
        offered_qos_profiles: offered_qos(transport::MARKERS.delivery),
        type_description_hash: marker_msgs::marker_array_hash(),
    }
}

/// A message type the graph publishes: its ROS type name, full `ros2msg` schema and RIHS01
/// type hash.
struct KnownType {
    name: String,
    definition: String,
    hash: String,
}

/// Every message type the graph publishes: those of the package, and the markers'.
fn known_types() -> [KnownType; 9] {
    fn one<T: SprlMessage>() -> KnownType {
        KnownType {
            name: T::ros_type_name(),
            definition: sprl_rosbag::full_definition(T::DEFINITION, &[]),
            hash: T::TYPE_HASH.to_string(),
        }
    }
    [
        one::<msg::ContextBatch>(),
        one::<msg::EpisodeRequestBatch>(),
        one::<msg::EpisodeResultBatch>(),
        one::<msg::EpisodeRetry>(),
        one::<msg::Weights>(),
        one::<msg::Policy>(),
        one::<msg::ContextDistribution>(),
        one::<msg::IterationSummary>(),
        KnownType {
            name: MARKER_ARRAY.to_string(),
            definition: marker_msgs::marker_array_schema(),
            hash: marker_msgs::marker_array_hash(),
        },
    ]
}

/// The RIHS01 type hash of a message type the graph publishes (`sprl_msgs/msg/X`,
/// `visualization_msgs/msg/MarkerArray`), if it is one.
pub fn known_type_hash(type_name: &str) -> Option<String> {
    known_types()
        .into_iter()
        .find(|t| t.name == type_name)
        .map(|t| t.hash)
}

/// (type name, full definition) of every message type the graph publishes, for
/// [`sprl_rosbag::BagInfo::check_definitions`].
pub fn known_definitions() -> Vec<(String, String)> {
    known_types()
        .into_iter()
        .map(|t| (t.name, t.definition))
        .collect()
}

/// Who the recorded run is: what goes into the bag's `custom_data`.
#[derive(Debug, Clone)]
pub struct RunIdentity<'a> {
    /// The resolved setting.
    pub setting: &'a Setting,
    /// The seed.
    pub seed: u64,
    /// The run id every message carries.
    pub run_id: &'a str,
    /// The bag this run continues, if it is resumed.
    pub resumed_from: Option<&'a Path>,
}

#[derive(Debug, Clone, Copy)]
struct Topics {
    contexts: TopicId,
    requests: TopicId,
    results: TopicId,
    weights: TopicId,
    policy: TopicId,
    distribution: TopicId,
    summary: TopicId,
    markers: Option<TopicId>,
}

/// Records the bus of one run to a bag directory.
#[derive(Debug)]
pub struct Recorder {
    bag: BagWriter,
    topics: Topics,
    by_name: BTreeMap<String, TopicId>,
    run_id: String,
    iterations: u32,
    algorithm: String,
    epsilon: f64,
    context_dim: usize,
    messages: u64,
}

impl Recorder {
    /// Creates the bag at `dir` (which must not exist or be empty) with the graph's topics.
    pub fn create(dir: &Path, run: RunIdentity<'_>) -> Result<Self, RecordError> {
        Self::create_split(dir, run, None)
    }

    /// [`Recorder::create`], starting a new file `<bag>_<n+1>.mcap` once a file reaches
    /// `max_file_size` bytes (`None`: one file).
    pub fn create_split(
        dir: &Path,
        run: RunIdentity<'_>,
        max_file_size: Option<u64>,
    ) -> Result<Self, RecordError> {
        let mut custom = BTreeMap::new();
        custom.insert(CUSTOM_SETTING.to_string(), run.setting.to_yaml());
        custom.insert(
            CUSTOM_SETTING_NAME.to_string(),
            run.setting.name().to_string(),
        );
        custom.insert(CUSTOM_SEED.to_string(), run.seed.to_string());
        custom.insert(CUSTOM_RUN_ID.to_string(), run.run_id.to_string());
        if let Some(from) = run.resumed_from {
            custom.insert(CUSTOM_RESUMED_FROM.to_string(), from.display().to_string());
        }
        let mut bag = BagWriter::create(
            dir,
            BagWriterOptions {
                custom_data: custom,
                max_file_size,
                ..BagWriterOptions::default()
            },
        )?;
        let topics = Topics {
            contexts: bag.add_topic(bag_topic(&transport::CONTEXTS))?,
            requests: bag.add_topic(bag_topic(&transport::EPISODE_REQUESTS))?,
            results: bag.add_topic(bag_topic(&transport::EPISODE_RESULTS))?,
            weights: bag.add_topic(bag_topic(&transport::WEIGHTS))?,
            policy: bag.add_topic(bag_topic(&transport::POLICY))?,
            distribution: bag.add_topic(bag_topic(&transport::CONTEXT_DISTRIBUTION))?,
            summary: bag.add_topic(bag_topic(&transport::SUMMARY))?,
            markers: if run.setting.update().markers {
                Some(bag.add_topic(markers_bag_topic())?)
            } else {
                None
            },
        };
        let by_name = [
            (topic_name(&transport::CONTEXTS), topics.contexts),
            (topic_name(&transport::EPISODE_REQUESTS), topics.requests),
            (topic_name(&transport::EPISODE_RESULTS), topics.results),
            (topic_name(&transport::WEIGHTS), topics.weights),
            (topic_name(&transport::POLICY), topics.policy),
            (
                topic_name(&transport::CONTEXT_DISTRIBUTION),
                topics.distribution,
            ),
            (topic_name(&transport::SUMMARY), topics.summary),
        ]
        .into_iter()
        .chain(
            topics
                .markers
                .map(|id| (topic_name(&transport::MARKERS), id)),
        )
        .collect();
        let u = run.setting.update();
        Ok(Self {
            bag,
            topics,
            by_name,
            run_id: run.run_id.to_string(),
            iterations: u.iterations as u32,
            algorithm: u.algorithm.to_string(),
            epsilon: u.epsilon,
            context_dim: run.setting.context_dim(),
            messages: 0,
        })
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        self.bag.dir()
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.messages
    }

    fn put<T: serde::Serialize>(
        &mut self,
        topic: TopicId,
        name: &str,
        m: &T,
        time: u64,
    ) -> Result<(), RecordError> {
        let cdr = sprl_msgs::encode(m).map_err(|source| RecordError::Encode {
            topic: name.to_string(),
            source,
        })?;
        self.bag.write(
            topic,
            MessageTimes {
                log_time: time,
                publish_time: time,
            },
            &cdr,
        )?;
        self.messages += 1;
        Ok(())
    }

    /// Records one bus message (the wall clock as receive and send time); after an update,
    /// flushes the bag.
    pub fn record(&mut self, message: BusMessage<'_>) -> Result<(), RecordError> {
        let t = sprl_rosbag::wall_clock_ns();
        let run_id = self.run_id.clone();
        let topics = self.topics;
        match message {
            BusMessage::Contexts(b) => {
                let m = convert::contexts_to_msg(&run_id, b, self.context_dim);
                self.put(topics.contexts, transport::CONTEXTS.name, &m, t)
            }
            // The policy node publishes an iteration's requests as one batch, an environment
            // node its results; an empty batch is never published.
            BusMessage::Requests(rs) => match rs.first() {
                None => Ok(()),
                Some(first) => {
                    let m = convert::requests_to_msg(
                        &run_id,
                        first.iteration,
                        rs.iter().map(|r| (r, 0)),
                    );
                    self.put(topics.requests, transport::EPISODE_REQUESTS.name, &m, t)
                }
            },
            BusMessage::Results(rs) => match rs.first() {
                None => Ok(()),
                Some(first) => {
                    let m = convert::results_to_msg(&run_id, first.iteration, rs, "in-process");
                    self.put(topics.results, transport::EPISODE_RESULTS.name, &m, t)
                }
            },
            BusMessage::Markers { markers, .. } => {
                let Some(id) = topics.markers else {
                    return Ok(());
                };
                let m = marker_msgs::markers_to_msg(markers);
                self.put(id, transport::MARKERS.name, &m, t)
            }
            BusMessage::Update(u) => {
                let algorithm = self.algorithm.clone();
                let m = UpdateMessages::of(
                    SummaryContext {
                        run_id: &run_id,
                        iterations: self.iterations,
                        algorithm: &algorithm,
                        epsilon: self.epsilon,
                    },
                    u,
                );
                self.put(topics.weights, transport::WEIGHTS.name, &m.weights, t)?;
                self.put(topics.policy, transport::POLICY.name, &m.policy, t)?;
                self.put(
                    topics.distribution,
                    transport::CONTEXT_DISTRIBUTION.name,
                    &m.distribution,
                    t,
                )?;
                self.put(topics.summary, transport::SUMMARY.name, &m.summary, t)?;
                self.bag.flush()?;
                Ok(())
            }
        }
    }

    /// Writes an already encoded message on the topic named `topic` with its recorded times
    /// (a resumed run copies the messages of the bag it continues).
    pub fn copy(
        &mut self,
        topic: &str,
        times: MessageTimes,
        cdr: &[u8],
    ) -> Result<(), RecordError> {
        let id = *self
            .by_name
            .get(topic)
            .ok_or_else(|| RecordError::UnknownTopic(topic.to_string()))?;
        self.bag.write(id, times, cdr)?;
        self.messages += 1;
        Ok(())
    }

    /// Hands everything written so far to the operating system.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        Ok(self.bag.flush()?)
    }

    /// Finishes the bag (summary, footer, metadata.yaml, lock released).
    pub fn finish(self) -> Result<BagMetadata, RecordError> {
        Ok(self.bag.finish()?)
    }
}

/// The recorder as a sink of the in-process runner: every message goes to the bag.
impl Sink for Recorder {
    fn accept(&mut self, message: BusMessage<'_>) -> Result<(), SinkError> {
        self.record(message).map_err(|e| SinkError::Record {
            bag: self.dir().to_path_buf(),
            source: Box::new(e),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_are_the_graphs_with_their_qos() {
        let requests = bag_topic(&transport::EPISODE_REQUESTS);
        assert_eq!(requests.name, "/sprl/episode_requests");
        assert_eq!(requests.type_name, "sprl_msgs/msg/EpisodeRequestBatch");
        assert!(requests.definition.contains("float64[] theta"));
        assert!(
            requests
                .offered_qos_profiles
                .contains(&format!("depth: {}\n", transport::EPISODE_HISTORY))
        );
        assert!(
            requests
                .offered_qos_profiles
                .contains("durability: volatile\n")
        );
        let policy = bag_topic(&transport::POLICY);
        assert_eq!(policy.name, "/sprl/policy");
        assert!(policy.offered_qos_profiles.contains("depth: 1\n"));
        assert!(
            policy
                .offered_qos_profiles
                .contains("durability: transient_local\n")
        );
        let contexts = bag_topic(&transport::CONTEXTS);
        assert!(
            contexts
                .offered_qos_profiles
                .contains(&format!("depth: {}\n", transport::BATCH_BACKLOG))
        );
        // The graph resolves the same names in its default namespace.
        let resolved = crate::names::resolve(
            transport::SUMMARY.name,
            transport::DEFAULT_NAMESPACE,
            "update",
        );
        assert_eq!(resolved.ok().as_deref(), Some("/sprl/summary"));
    }
}
