//! Raw endpoints under their node in the ROS 2 graph information.
//!
//! ROS 2 tools learn which node an endpoint belongs to from the `ros_discovery_info` topic
//! (`rmw_dds_common/msg/ParticipantEntitiesInfo`): each participant publishes the list of its
//! nodes with the GIDs of their readers and writers, and a reader keeps, per participant, the
//! last list it received. `ros2-client` publishes that list for the endpoints made through its
//! `Node`, but the project's raw publishers and subscriptions (the recorder's, `sprl bag
//! play`'s: [`crate::transport::RawPub`], [`crate::transport::RawSub`]) are made through
//! `rustdds` directly, and `ros2-client` 0.12.1 offers no public way to add them to its list
//! (`Node::add_reader`/`add_writer` are private, node.rs:775-787).
//!
//! So a node with raw endpoints announces the list itself: the list `ros2-client` publishes
//! ([`ros2_client::Context::participant_entities_info`]) with the raw endpoints (and this
//! writer) added to the node, on a second writer of `ros_discovery_info` of the same
//! participant. Two writers of one participant's list would fight over what a reader keeps:
//! `ros2-client`'s list is sent whenever the node makes an endpoint, and a reader that joins
//! later gets the last list of each writer in no particular order. The announcer therefore
//! sends its list after every change (every endpoint made through the
//! [`crate::transport::Transport`]) and again every [`ANNOUNCE_PERIOD`], so every reader ends
//! up with the complete list within one period, and keeps it (`ros2-client` sends nothing once
//! the node has made its endpoints). A late joiner may see the raw endpoints without a node
//! for up to one period.

use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds;
use ros2_client::entities_info::ParticipantEntitiesInfo;
use ros2_client::{Context, Gid};

/// How often the list is announced again.
pub const ANNOUNCE_PERIOD: Duration = Duration::from_secs(1);

/// How long dropping an [`Announcer`] waits for its thread.
const JOIN_TIMEOUT: Duration = Duration::from_secs(2);

/// An endpoint to list under the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// A reader (subscription).
    Reader(Gid),
    /// A writer (publisher).
    Writer(Gid),
}

/// The node's extra endpoints, and what to announce once ros2-client's list changed.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
struct Extra {
    readers: Vec<Gid>,
    writers: Vec<Gid>,
}

impl Extra {
    fn add(&mut self, endpoint: Endpoint) {
        let (list, gid) = match endpoint {
            Endpoint::Reader(g) => (&mut self.readers, g),
            Endpoint::Writer(g) => (&mut self.writers, g),
        };
        if !list.contains(&gid) {
            list.push(gid);
        }
    }
}

/// `base` (ros2-client's list of the participant) with `extra` added to the node `node_fqn`;
/// `None` when that node is not in the list (it is being created or dropped).
fn completed(
    base: &ParticipantEntitiesInfo,
    node_fqn: &str,
    extra: &Extra,
) -> Option<ParticipantEntitiesInfo> {
    let mut found = false;
    let nodes = base
        .nodes()
        .iter()
        .map(|n| {
            let mut n = n.clone();
            if n.fully_qualified_name() == node_fqn {
                found = true;
                for r in &extra.readers {
                    n.add_reader(*r);
                }
                for w in &extra.writers {
                    n.add_writer(*w);
                }
            }
            n
        })
        .collect();
    found.then(|| ParticipantEntitiesInfo::new(base.gid(), nodes))
}

/// What [`Announcer::new`] could not do.
#[derive(Debug, thiserror::Error)]
#[error("announcing the node's endpoints on ros_discovery_info: {0}")]
pub struct AnnounceError(String);

/// Announces a node's endpoints on `ros_discovery_info` from a thread of its own (see the
/// module documentation). Dropping it stops the thread and removes its writer; drop it before
/// the node and context.
pub struct Announcer {
    /// `Some(endpoint)` adds one; `None` only announces again (ros2-client just sent its list).
    sender: Option<mpsc::Sender<Option<Endpoint>>>,
    thread: Option<std::thread::JoinHandle<()>>,
    node_fqn: String,
}

impl std::fmt::Debug for Announcer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Announcer")
            .field("node", &self.node_fqn)
            .finish_non_exhaustive()
    }
}

impl Announcer {
    /// A writer of `ros_discovery_info` on `context`'s participant, for the node `node_fqn`.
    pub fn new(context: &Context, node_fqn: &str) -> Result<Announcer, AnnounceError> {
        use ros2_client::builtin_topics::ros_discovery;
        use rustdds::RTPSEntity;
        let participant = context.domain_participant();
        let error = |e: rustdds::dds::CreateError| AnnounceError(e.to_string());
        let topic = participant
            .create_topic(
                ros_discovery::TOPIC_NAME.to_string(),
                ros_discovery::TYPE_NAME.to_string(),
                &ros_discovery::QOS_PUB,
                rustdds::TopicKind::NoKey,
            )
            .map_err(error)?;
        let writer = participant
            .create_publisher(&ros_discovery::QOS_PUB)
            .map_err(error)?
            .create_datawriter_no_key_cdr::<ParticipantEntitiesInfo>(
                &topic,
                Some(ros_discovery::QOS_PUB.clone()),
            )
            .map_err(error)?;
        let mut extra = Extra::default();
        extra.add(Endpoint::Writer(Gid::from(writer.guid())));
        let (sender, receiver) = mpsc::channel::<Option<Endpoint>>();
        let context = context.clone();
        let fqn = node_fqn.to_string();
        let thread = std::thread::Builder::new()
            .name("ros-entities".into())
            .spawn(move || {
                let mut last = None;
                loop {
                    match receiver.recv_timeout(ANNOUNCE_PERIOD) {
                        Ok(first) => {
                            // Take whatever else is queued before announcing once.
                            for endpoint in std::iter::once(first)
                                .chain(std::iter::from_fn(|| receiver.try_recv().ok()))
                                .flatten()
                            {
                                extra.add(endpoint);
                            }
                        }
                        Err(RecvTimeoutError::Timeout) => {}
                        Err(RecvTimeoutError::Disconnected) => break,
                    }
                    let Some(info) = completed(&context.participant_entities_info(), &fqn, &extra)
                    else {
                        continue;
                    };
                    if let Err(e) = writer.write(info, None) {
                        // Said once per failure streak: the next period tries again.
                        if last.is_none_or(|t: Instant| t.elapsed() > 10 * ANNOUNCE_PERIOD) {
                            tracing::warn!(node = %fqn, "announcing the node's endpoints: {e}");
                            last = Some(Instant::now());
                        }
                    }
                }
                drop(writer);
            })
            .map_err(|e| AnnounceError(e.to_string()))?;
        Ok(Announcer {
            sender: Some(sender),
            thread: Some(thread),
            node_fqn: node_fqn.to_string(),
        })
    }

    /// Lists `endpoint` under the node from now on, and announces the list at once.
    pub fn add(&self, endpoint: Endpoint) {
        self.send(Some(endpoint));
    }

    /// Announces the list again at once: call it after ros2-client sent its own (whenever the
    /// node made an endpoint).
    pub fn refresh(&self) {
        self.send(None);
    }

    fn send(&self, change: Option<Endpoint>) {
        if let Some(s) = &self.sender {
            // The thread only ends when the sender is dropped.
            let _ = s.send(change);
        }
    }
}

impl Drop for Announcer {
    fn drop(&mut self) {
        drop(self.sender.take());
        let Some(thread) = self.thread.take() else {
            return;
        };
        let start = Instant::now();
        while !thread.is_finished() {
            if start.elapsed() > JOIN_TIMEOUT {
                tracing::warn!(
                    node = %self.node_fqn,
                    "the ros_discovery_info thread did not stop within {JOIN_TIMEOUT:?}"
                );
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let _ = thread.join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::NodeName;
    use ros2_client::entities_info::NodeEntitiesInfo;

    fn gid(n: u8) -> Gid {
        Gid::from([n; 16])
    }

    #[test]
    fn the_extra_endpoints_join_their_node_only() {
        let mut mine = NodeEntitiesInfo::new(NodeName::new("/sprl", "recorder").unwrap());
        mine.add_writer(gid(1));
        let other = NodeEntitiesInfo::new(NodeName::new("/sprl", "update").unwrap());
        let base = ParticipantEntitiesInfo::new(gid(9), vec![mine.clone(), other.clone()]);
        let mut extra = Extra::default();
        extra.add(Endpoint::Reader(gid(2)));
        extra.add(Endpoint::Reader(gid(2)));
        extra.add(Endpoint::Writer(gid(3)));
        let done = completed(&base, "/sprl/recorder", &extra).unwrap();
        assert_eq!(done.gid(), gid(9));
        let mut expected = mine;
        expected.add_reader(gid(2));
        expected.add_writer(gid(3));
        assert_eq!(done.nodes(), &vec![expected, other]);
        assert!(completed(&base, "/sprl/play", &extra).is_none());
    }
}
