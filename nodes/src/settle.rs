//! The DDS side of [`crate::discovery`]: a node's view of the domain's discovery (rustdds's
//! discovered readers and writers, and the `ros_discovery_info` every ROS 2 participant
//! publishes, which says which nodes a participant holds) and the wait before a node's first
//! sample until it has settled.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use ros2_client::QosProfile;
use ros2_client::dds::rustdds;
use rustdds::no_key::SimpleDataReader;
use rustdds::{CDRDeserializerAdapter, QosPolicyBuilder, TopicKind};
use serde::Deserialize;

use crate::discovery::{
    AnnouncedNode, AnnouncedParticipant, Blocker, Guid, JoinWait, OwnWriter, Reader, Settle,
    SettleParams, Snapshot, Verdict,
};
use crate::transport::{Transport, TransportError};

/// `ros_discovery_info`'s DDS topic and type (rmw_dds_common).
const DISCOVERY_TOPIC: &str = "ros_discovery_info";
const DISCOVERY_TYPE: &str = "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_";

/// How often the wait looks at discovery.
const POLL: Duration = Duration::from_millis(20);

/// `rmw_dds_common/msg/NodeEntitiesInfo` (Gid is `uint8[16] data` since Iron).
#[derive(Debug, Deserialize)]
struct WireNode {
    node_namespace: String,
    node_name: String,
    reader_gid_seq: Vec<[u8; 16]>,
    writer_gid_seq: Vec<[u8; 16]>,
}

/// `rmw_dds_common/msg/ParticipantEntitiesInfo`.
#[derive(Debug, Deserialize)]
struct WireParticipant {
    gid: [u8; 16],
    node_entities_info_seq: Vec<WireNode>,
}

fn announced(p: WireParticipant) -> AnnouncedParticipant {
    AnnouncedParticipant {
        participant: crate::discovery::participant_of(&p.gid),
        nodes: p
            .node_entities_info_seq
            .into_iter()
            .map(|n| AnnouncedNode {
                name: crate::discovery::qualify(&n.node_name, &n.node_namespace),
                readers: n.reader_gid_seq,
                writers: n.writer_gid_seq,
            })
            .collect(),
    }
}

/// A writer whose readers the wait settles: its DDS topic and type, the QoS it offers, how to
/// count its matched readers, and the nodes that must read it.
pub struct SettlingWriter<'a> {
    /// DDS topic name (`rt/sprl/episode_results`).
    pub topic: String,
    /// DDS type name (`sprl_msgs::msg::dds_::EpisodeResultBatch_`).
    pub type_name: String,
    /// The QoS the writer offers.
    pub qos: QosProfile,
    /// Its matched readers now, and whether that count is only a lower bound
    /// ([`crate::transport::RawPub::matched`]).
    pub matched: Box<dyn Fn() -> (usize, bool) + 'a>,
    /// Fully qualified names of the nodes that must have a compatible reader.
    pub wanted: Vec<String>,
}

impl std::fmt::Debug for SettlingWriter<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SettlingWriter")
            .field("topic", &self.topic)
            .field("wanted", &self.wanted)
            .finish()
    }
}

/// One node's view of discovery. Drop it before its [`Transport`] (it holds a reader of the
/// transport's participant).
pub struct DiscoveryWatch {
    participant: rustdds::DomainParticipant,
    reader: SimpleDataReader<WireParticipant, CDRDeserializerAdapter<WireParticipant>>,
    announced: BTreeMap<[u8; 12], AnnouncedParticipant>,
}

impl std::fmt::Debug for DiscoveryWatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DiscoveryWatch")
            .field("announced", &self.announced.len())
            .finish()
    }
}

/// How a wait ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SettleOutcome {
    /// Discovery settled after this long.
    Settled(Duration),
    /// The timeout passed; these still blocked (empty: the endpoints were still changing).
    TimedOut(Vec<Blocker>),
    /// The stop condition held first.
    Stopped,
}

impl DiscoveryWatch {
    /// Starts following `ros_discovery_info` in `transport`'s participant.
    pub fn new(transport: &Transport) -> Result<DiscoveryWatch, TransportError> {
        let participant = transport.domain_participant();
        let create = |e: rustdds::dds::CreateError| TransportError::Create {
            what: format!("a reader of {DISCOVERY_TOPIC}"),
            reason: e.to_string(),
        };
        let qos = QosPolicyBuilder::new()
            .reliability(rustdds::policy::Reliability::Reliable {
                max_blocking_time: rustdds::Duration::ZERO,
            })
            .durability(rustdds::policy::Durability::TransientLocal)
            .history(rustdds::policy::History::KeepLast { depth: 256 })
            .build();
        let topic = participant
            .create_topic(
                DISCOVERY_TOPIC.to_string(),
                DISCOVERY_TYPE.to_string(),
                &qos,
                TopicKind::NoKey,
            )
            .map_err(create)?;
        let reader = participant
            .create_subscriber(&qos)
            .map_err(create)?
            .create_simple_datareader_no_key::<WireParticipant, CDRDeserializerAdapter<_>>(
                &topic,
                Some(qos.clone()),
            )
            .map_err(create)?;
        Ok(DiscoveryWatch {
            participant,
            reader,
            announced: BTreeMap::new(),
        })
    }

    /// Reads what arrived on `ros_discovery_info`, keeping each participant's latest.
    fn take_announcements(&mut self) {
        self.reader.drain_read_notifications();
        loop {
            match self.reader.try_take_one() {
                Ok(Some(change)) => {
                    let p = announced(change.into_value());
                    self.announced.insert(p.participant, p);
                }
                Ok(None) => break,
                Err(e) => tracing::debug!("an unreadable {DISCOVERY_TOPIC} sample: {e}"),
            }
        }
    }

    /// The nodes that own a discovered writer, by DDS topic ([`crate::peers::publishing_nodes`]).
    pub fn publishing_nodes(&mut self) -> BTreeMap<String, BTreeSet<String>> {
        self.take_announcements();
        let writers: Vec<(Guid, String)> = self
            .participant
            .discovered_writers()
            .into_iter()
            .map(|w| {
                (
                    w.writer_proxy.remote_writer_guid.to_bytes(),
                    w.publication_topic_data.topic_name.clone(),
                )
            })
            .collect();
        let participants: Vec<AnnouncedParticipant> = self.announced.values().cloned().collect();
        crate::peers::publishing_nodes(&writers, &participants)
    }

    /// The discovery state now, for `writers`.
    pub fn snapshot(&mut self, writers: &[SettlingWriter<'_>]) -> Snapshot {
        self.take_announcements();
        let offered: Vec<(&SettlingWriter, rustdds::QosPolicies)> = writers
            .iter()
            .map(|w| (w, rustdds::QosPolicies::from(&w.qos)))
            .collect();
        let readers = self
            .participant
            .discovered_readers()
            .into_iter()
            .map(|r| {
                let data = &r.subscription_topic_data;
                let requested = data.qos();
                let compatible = offered.iter().any(|(w, offer)| {
                    w.topic == data.topic_name
                        && &w.type_name == data.type_name()
                        && offer.compliance_failure_wrt(&requested).is_none()
                });
                Reader {
                    guid: r.reader_proxy.remote_reader_guid.to_bytes(),
                    topic: data.topic_name.clone(),
                    compatible,
                }
            })
            .collect();
        let writers_seen: Vec<Guid> = self
            .participant
            .discovered_writers()
            .into_iter()
            .map(|w| w.writer_proxy.remote_writer_guid.to_bytes())
            .collect();
        use rustdds::RTPSEntity;
        Snapshot {
            local: crate::discovery::participant_of(&self.participant.guid().to_bytes()),
            readers,
            writers: writers_seen,
            participants: self.announced.values().cloned().collect(),
            own: writers
                .iter()
                .map(|w| {
                    let (matched, at_least) = (w.matched)();
                    OwnWriter {
                        topic: w.topic.clone(),
                        matched,
                        matched_at_least: at_least,
                        wanted: w.wanted.clone(),
                    }
                })
                .collect(),
        }
    }

    /// Waits until discovery has settled for `writers` ([`crate::discovery`]), `params.timeout`
    /// after `joined` at most, or until `stop()` (called every poll, where a node also takes
    /// in what its subscriptions received meanwhile) says to stop.
    pub fn settle(
        &mut self,
        writers: &[SettlingWriter<'_>],
        params: SettleParams,
        joined: Instant,
        stop: &dyn Fn() -> bool,
    ) -> SettleOutcome {
        let mut settle = Settle::new(params);
        loop {
            let now = joined.elapsed();
            let snapshot = self.snapshot(writers);
            let verdict = settle.observe(now, &snapshot);
            if verdict == Verdict::Settled {
                return SettleOutcome::Settled(now);
            }
            if stop() {
                return SettleOutcome::Stopped;
            }
            if settle.timed_out(now) {
                return SettleOutcome::TimedOut(match verdict {
                    Verdict::Blocked(b) => b,
                    _ => Vec::new(),
                });
            }
            std::thread::sleep(POLL);
        }
    }
}

/// Waits after `participant` joined (at `joined`) until it may create endpoints
/// ([`JoinWait`]); returns how long after joining that was.
pub fn wait_to_join(participant: &rustdds::DomainParticipant, joined: Instant) -> Duration {
    use rustdds::RTPSEntity;
    let own = crate::discovery::participant_of(&participant.guid().to_bytes());
    let mut wait = JoinWait::default();
    loop {
        let heard: std::collections::BTreeSet<[u8; 12]> = participant
            .discovered_readers()
            .iter()
            .map(|r| r.reader_proxy.remote_reader_guid.to_bytes())
            .chain(
                participant
                    .discovered_writers()
                    .iter()
                    .map(|w| w.writer_proxy.remote_writer_guid.to_bytes()),
            )
            .map(|g| crate::discovery::participant_of(&g))
            .filter(|p| *p != own)
            .collect();
        let now = joined.elapsed();
        if wait.observe(now, heard) {
            return now;
        }
        std::thread::sleep(POLL);
    }
}
