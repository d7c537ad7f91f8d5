//! The DDS side of a node: one `ros2-client` context and node per process, the topics of the
//! graph with their QoS, and typed publishers and subscriptions that log what goes wrong with
//! the topic's name. Subscriptions are ros2-client's; publishers are rustdds writers of the
//! node's participant ([`Transport::publisher`]), which can wait for acknowledgments.
//!
//! `ros2-client` reads neither `ROS_DOMAIN_ID` nor the ROS command line; [`NodeSpec`] carries
//! both, resolved by [`crate::args`] and [`domain_id_from_env`].

mod discovered;
mod error;
mod node;
mod raw;
mod sample;
mod topics;
mod typed;

pub use discovered::{DiscoveredWriter, message_type_name, ros_topic_from_dds, ros_type_from_dds};
pub use error::TransportError;
pub use node::{
    DiscoveryRange, MatchWait, NodeSpec, ParameterCheck, ParameterCheckFn, Transport,
    discovery_range_from_env, domain_id_from_env, parse_discovery_range, parse_domain_id,
};
pub use raw::{FIRST_ACK_TIMEOUT, RawPub, RawReceived, RawSub, WRITER_STATUS_CAPACITY};
pub use sample::{CdrByteOrder, RawAdapter, RawBigEndian, RawDecoder, RawLittleEndian, RawSample};
pub use topics::{
    BATCH_BACKLOG, CONTEXT_DISTRIBUTION, CONTEXTS, DEFAULT_NAMESPACE, Delivery, EPISODE_HISTORY,
    EPISODE_REQUESTS, EPISODE_RESULTS, EPISODE_RETRIES, MARKERS, PER_ITERATION_READER_DEPTH,
    POLICY, RESULT_INTERVAL, SUMMARY, TopicSpec, WEIGHTS, backlog_qos, latched_qos,
    per_episode_qos,
};
pub use typed::{Acknowledged, Hold, Pub, Sub, WAKEUP_CAP, Wakeup, idle};
