//! When a node may publish its first sample: the discovery state of the domain as one node's
//! participant sees it ([`Snapshot`]), and the rules that decide that it has settled
//! ([`Settle`]). Pure logic over snapshots; [`crate::settle`] takes them from DDS.
//!
//! Why: a volatile sample goes only to the readers its writer has matched when it is written,
//! and a reader is matched only once its SEDP announcement has arrived, which for a Fast DDS
//! participant (rclpy) comes about a second after its SPDP one. So before its first sample a
//! node waits until
//! - every node it publishes for (its own graph's update node, recorder, ...; by name, from
//!   the nodes each participant announces on `ros_discovery_info`, never any subscription) has
//!   a compatible reader on the topic ([`Blocker::NodeMissing`]);
//! - each of its writers has matched every compatible reader discovery reports on its topic,
//!   foreign ones included, so that a tool that was there first gets everything
//!   ([`Blocker::Unmatched`]);
//! - every endpoint a ROS 2 participant lists in its `ros_discovery_info` has been discovered
//!   ([`Blocker::Incomplete`]): the SEDP of a participant whose node list has arrived is still
//!   on its way (participants none of whose endpoints is known any more have left);
//! - and the set of discovered endpoints has not changed for [`SettleParams::quiet`], at least
//!   [`SettleParams::min`] after the node joined (a participant none of whose endpoints has
//!   arrived yet is invisible: only time tells it is not there).

use std::collections::BTreeSet;
use std::time::Duration;

/// A DDS GUID: 12 bytes of participant prefix, 4 of entity id.
pub type Guid = [u8; 16];

/// The participant part of a GUID.
pub fn participant_of(guid: &Guid) -> [u8; 12] {
    let mut p = [0; 12];
    p.copy_from_slice(&guid[..12]);
    p
}

/// A reader discovery reports (of any participant, this one's included).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reader {
    /// Its GUID.
    pub guid: Guid,
    /// Its DDS topic name (`rt/sprl/policy`).
    pub topic: String,
    /// Whether what it requests is compatible with what this node's writer on `topic`
    /// offers (false when this node has no writer there).
    pub compatible: bool,
}

/// A ROS 2 node as its participant announces it on `ros_discovery_info`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AnnouncedNode {
    /// Fully qualified name (`/sprl/recorder`).
    pub name: String,
    /// Its readers' GUIDs.
    pub readers: Vec<Guid>,
    /// Its writers' GUIDs.
    pub writers: Vec<Guid>,
}

/// What one participant announces on `ros_discovery_info` (its latest sample).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AnnouncedParticipant {
    /// Its GUID prefix.
    pub participant: [u8; 12],
    /// Its nodes.
    pub nodes: Vec<AnnouncedNode>,
}

/// One of this node's writers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OwnWriter {
    /// Its DDS topic name.
    pub topic: String,
    /// How many readers it has matched.
    pub matched: usize,
    /// Whether `matched` is only a lower bound (its status events were dropped): then the
    /// writer is taken to have matched what discovery reports, once that has been quiet.
    pub matched_at_least: bool,
    /// The nodes (fully qualified names) that must have a compatible reader on the topic.
    pub wanted: Vec<String>,
}

/// The discovery state seen from one participant at one moment.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Snapshot {
    /// This node's own participant.
    pub local: [u8; 12],
    /// Every discovered reader.
    pub readers: Vec<Reader>,
    /// Every discovered writer's GUID.
    pub writers: Vec<Guid>,
    /// The latest `ros_discovery_info` of every participant that sent one.
    pub participants: Vec<AnnouncedParticipant>,
    /// This node's writers.
    pub own: Vec<OwnWriter>,
}

/// Something that keeps a node from publishing yet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Blocker {
    /// A node to publish for has no compatible reader on the topic (yet).
    NodeMissing {
        /// DDS topic name.
        topic: String,
        /// The node's fully qualified name.
        node: String,
    },
    /// A writer has matched fewer readers than discovery reports compatible ones.
    Unmatched {
        /// DDS topic name.
        topic: String,
        /// Matched readers.
        matched: usize,
        /// Compatible readers discovered.
        compatible: usize,
    },
    /// A node's `ros_discovery_info` lists endpoints that discovery has not reported yet.
    Incomplete {
        /// The node's fully qualified name.
        node: String,
        /// How many of its endpoints are still unknown.
        missing: usize,
    },
}

impl std::fmt::Display for Blocker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Blocker::NodeMissing { topic, node } => {
                write!(f, "{node} has no compatible reader of {topic}")
            }
            Blocker::Unmatched {
                topic,
                matched,
                compatible,
            } => write!(
                f,
                "the writer of {topic} matched {matched} of {compatible} compatible readers"
            ),
            Blocker::Incomplete { node, missing } => write!(
                f,
                "{missing} endpoints {node} announced are not discovered yet"
            ),
        }
    }
}

impl Snapshot {
    /// Every endpoint GUID discovery reports: what must stay unchanged for the quiet period.
    pub fn endpoints(&self) -> BTreeSet<Guid> {
        self.readers
            .iter()
            .map(|r| r.guid)
            .chain(self.writers.iter().copied())
            .collect()
    }

    /// The participants that announce a node named `node`.
    fn hosts_of(&self, node: &str) -> BTreeSet<[u8; 12]> {
        self.participants
            .iter()
            .filter(|p| p.nodes.iter().any(|n| n.name == node))
            .map(|p| p.participant)
            .collect()
    }

    /// What keeps the node from publishing, apart from time; empty once it may.
    pub fn blockers(&self) -> Vec<Blocker> {
        let mut out = Vec::new();
        for w in &self.own {
            let compatible: Vec<&Reader> = self
                .readers
                .iter()
                .filter(|r| r.topic == w.topic && r.compatible)
                .collect();
            for node in &w.wanted {
                let hosts = self.hosts_of(node);
                if !compatible
                    .iter()
                    .any(|r| hosts.contains(&participant_of(&r.guid)))
                {
                    out.push(Blocker::NodeMissing {
                        topic: w.topic.clone(),
                        node: node.clone(),
                    });
                }
            }
            if w.matched < compatible.len() && !w.matched_at_least {
                out.push(Blocker::Unmatched {
                    topic: w.topic.clone(),
                    matched: w.matched,
                    compatible: compatible.len(),
                });
            }
        }
        let known = self.endpoints();
        // A participant none of whose endpoints is known any more has left (its last
        // announcement stays behind); this node's own participant needs no discovering.
        let alive = |p: &AnnouncedParticipant| {
            p.participant != self.local && known.iter().any(|g| participant_of(g) == p.participant)
        };
        for p in self.participants.iter().filter(|p| alive(p)) {
            for n in &p.nodes {
                let missing = n
                    .readers
                    .iter()
                    .chain(&n.writers)
                    .filter(|g| !known.contains(*g))
                    .count();
                if missing > 0 {
                    out.push(Blocker::Incomplete {
                        node: n.name.clone(),
                        missing,
                    });
                }
            }
        }
        out
    }
}

/// How long discovery must settle before a node's first sample, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettleParams {
    /// The discovered endpoints must not have changed for this long.
    pub quiet: Duration,
    /// At least this long after the node joined the domain.
    pub min: Duration,
    /// After this long the node warns and publishes anyway.
    pub timeout: Duration,
}

/// A settle parameter out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("node parameter `{name}` = {value}: {reason}")]
pub struct SettleParamError {
    /// The parameter.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// What is wrong.
    pub reason: &'static str,
}

/// The node parameter `name` as a duration: a finite number of seconds, at least 0.
pub fn seconds_parameter(name: &'static str, value: f64) -> Result<Duration, SettleParamError> {
    if !value.is_finite() || value < 0.0 {
        return Err(SettleParamError {
            name,
            value,
            reason: "must be a finite number of seconds, at least 0",
        });
    }
    Ok(Duration::from_secs_f64(value))
}

impl SettleParams {
    /// Checks `discovery_quiet`, `discovery_min` and `discovery_timeout` (seconds): finite, not
    /// negative, and the first two below the timeout (else the node would never settle).
    pub fn new(quiet: f64, min: f64, timeout: f64) -> Result<SettleParams, SettleParamError> {
        let check = seconds_parameter;
        let timeout_d = check("discovery_timeout", timeout)?;
        let quiet_d = check("discovery_quiet", quiet)?;
        let min_d = check("discovery_min", min)?;
        for (name, value, d) in [
            ("discovery_quiet", quiet, quiet_d),
            ("discovery_min", min, min_d),
        ] {
            if d >= timeout_d && d > Duration::ZERO {
                return Err(SettleParamError {
                    name,
                    value,
                    reason: "must be below discovery_timeout",
                });
            }
        }
        Ok(SettleParams {
            quiet: quiet_d,
            min: min_d,
            timeout: timeout_d,
        })
    }
}

/// Where the wait stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// The node may publish.
    Settled,
    /// Nothing blocks, but the endpoints changed less than the quiet period ago, or the node
    /// joined less than the minimum ago; this much longer at least.
    Quiet(Duration),
    /// These block.
    Blocked(Vec<Blocker>),
}

/// Follows the snapshots of one wait; times are since the node joined.
#[derive(Debug, Clone)]
pub struct Settle {
    params: SettleParams,
    endpoints: BTreeSet<Guid>,
    changed: Duration,
}

impl Settle {
    /// A wait with `params`, nothing observed yet.
    pub fn new(params: SettleParams) -> Settle {
        Settle {
            params,
            endpoints: BTreeSet::new(),
            changed: Duration::ZERO,
        }
    }

    /// Takes the snapshot seen `now` after joining and says where the wait stands.
    pub fn observe(&mut self, now: Duration, snapshot: &Snapshot) -> Verdict {
        let endpoints = snapshot.endpoints();
        if endpoints != self.endpoints {
            self.endpoints = endpoints;
            self.changed = now;
        }
        let blockers = snapshot.blockers();
        if !blockers.is_empty() {
            return Verdict::Blocked(blockers);
        }
        let until = (self.changed + self.params.quiet).max(self.params.min);
        if now < until {
            return Verdict::Quiet(until - now);
        }
        Verdict::Settled
    }

    /// Whether the wait has lasted its timeout at `now`.
    pub fn timed_out(&self, now: Duration) -> bool {
        now >= self.params.timeout
    }
}

/// Before a node creates its first endpoint: the participants its own participant has heard
/// endpoints from must have stayed the same for [`JOIN_QUIET`], at least [`JOIN_MIN`] after it
/// joined, [`JOIN_TIMEOUT`] at most.
///
/// Why: an endpoint's SEDP announcement written before a remote participant knows ours goes
/// out unanswered and reaches it only as a repair, once it has asked for it. Under load that
/// repair path failed about 1 run in 10 with rclpy on Fast DDS 3.2 (`tests/ros2_graph.rs`,
/// CPU hog, captures of the discovery traffic): Fast DDS asked for the announcement of the
/// node's first writer, acknowledged it, and its reader never matched that writer for the
/// whole run. A remote participant sends us its own endpoints only once it has matched our
/// SEDP endpoints, that is once it knows our participant; so waiting until no new
/// participant's endpoints have arrived for a while lets the ones already there learn of us
/// first, and our announcements then go straight to readers that expect them.
#[derive(Debug, Clone, Default)]
pub struct JoinWait {
    participants: BTreeSet<[u8; 12]>,
    changed: Duration,
}

/// See [`JoinWait`].
pub const JOIN_QUIET: Duration = Duration::from_millis(500);
/// See [`JoinWait`].
pub const JOIN_MIN: Duration = Duration::from_millis(1000);
/// See [`JoinWait`].
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(3);

impl JoinWait {
    /// Takes the participants (GUID prefixes, our own left out) whose endpoints have been
    /// discovered `now` after joining; true once the node may create its endpoints.
    pub fn observe(&mut self, now: Duration, participants: BTreeSet<[u8; 12]>) -> bool {
        if participants != self.participants {
            self.participants = participants;
            self.changed = now;
        }
        now >= JOIN_TIMEOUT || now >= (self.changed + JOIN_QUIET).max(JOIN_MIN)
    }
}

/// `name` as a fully qualified node name: absolute names as they are, relative ones in
/// `namespace`.
pub fn qualify(name: &str, namespace: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{}/{name}", namespace.trim_end_matches('/'))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A GUID of participant `participant`, entity `entity` (for tests here and in
    /// [`crate::peers`]).
    pub(crate) fn guid(participant: u8, entity: u8) -> Guid {
        let mut g = [0; 16];
        g[0] = participant;
        g[15] = entity;
        g
    }

    fn prefix(participant: u8) -> [u8; 12] {
        participant_of(&guid(participant, 0))
    }

    fn reader(participant: u8, entity: u8, topic: &str, compatible: bool) -> Reader {
        Reader {
            guid: guid(participant, entity),
            topic: topic.into(),
            compatible,
        }
    }

    fn node(participant: u8, name: &str, readers: &[u8]) -> AnnouncedParticipant {
        AnnouncedParticipant {
            participant: prefix(participant),
            nodes: vec![AnnouncedNode {
                name: name.into(),
                readers: readers.iter().map(|e| guid(participant, *e)).collect(),
                writers: Vec::new(),
            }],
        }
    }

    fn writer(matched: usize, wanted: &[&str]) -> OwnWriter {
        OwnWriter {
            topic: "rt/sprl/episode_results".into(),
            matched,
            matched_at_least: false,
            wanted: wanted.iter().map(|s| s.to_string()).collect(),
        }
    }

    const RESULTS: &str = "rt/sprl/episode_results";

    #[test]
    fn a_foreign_reader_does_not_stand_in_for_the_recorder() {
        // The update node (participant 1) and a foreign tool (3) read the results; the recorder
        // (2) has announced its node but its reader is not discovered yet.
        let s = Snapshot {
            readers: vec![reader(1, 1, RESULTS, true), reader(3, 1, RESULTS, true)],
            participants: vec![
                node(1, "/sprl/update", &[1]),
                node(2, "/sprl/recorder", &[]),
                node(3, "/tools/listener", &[1]),
            ],
            own: vec![writer(2, &["/sprl/update", "/sprl/recorder"])],
            ..Snapshot::default()
        };
        assert_eq!(
            s.blockers(),
            [Blocker::NodeMissing {
                topic: RESULTS.into(),
                node: "/sprl/recorder".into()
            }]
        );
        let mut s = s;
        s.readers.push(reader(2, 7, RESULTS, true));
        s.own[0].matched = 3;
        assert_eq!(s.blockers(), []);
    }

    #[test]
    fn a_reader_of_another_topic_or_incompatible_qos_does_not_count_for_a_node() {
        let s = Snapshot {
            readers: vec![
                reader(2, 1, "rt/sprl/summary", true),
                reader(2, 2, RESULTS, false),
            ],
            participants: vec![node(2, "/sprl/recorder", &[1, 2])],
            own: vec![writer(0, &["/sprl/recorder"])],
            ..Snapshot::default()
        };
        assert_eq!(
            s.blockers(),
            [Blocker::NodeMissing {
                topic: RESULTS.into(),
                node: "/sprl/recorder".into()
            }]
        );
    }

    #[test]
    fn every_compatible_reader_must_be_matched_foreign_ones_too() {
        let s = Snapshot {
            readers: vec![
                reader(1, 1, RESULTS, true),
                reader(3, 1, RESULTS, true),
                // Incompatible (it asks for transient-local): it never matches, so it is not
                // waited for.
                reader(4, 1, RESULTS, false),
            ],
            participants: vec![node(1, "/sprl/update", &[1])],
            own: vec![writer(1, &["/sprl/update"])],
            ..Snapshot::default()
        };
        assert_eq!(
            s.blockers(),
            [Blocker::Unmatched {
                topic: RESULTS.into(),
                matched: 1,
                compatible: 2
            }]
        );
    }

    #[test]
    fn a_writer_whose_match_events_were_dropped_waits_for_discovery_only() {
        // rustdds dropped the fifth match event: the writer says 4 of the 5 compatible
        // readers, as a lower bound; discovery's other conditions still hold the wait.
        let readers: Vec<_> = (1..=5).map(|p| reader(p, 1, RESULTS, true)).collect();
        let mut w = writer(4, &["/sprl/update"]);
        w.matched_at_least = true;
        let s = Snapshot {
            readers: readers.clone(),
            participants: vec![node(1, "/sprl/update", &[1])],
            own: vec![w.clone()],
            ..Snapshot::default()
        };
        assert_eq!(s.blockers(), []);
        // Not a way around the wanted nodes: one that has no reader still blocks.
        w.wanted.push("/sprl/policy".into());
        let s = Snapshot {
            readers,
            participants: vec![node(1, "/sprl/update", &[1])],
            own: vec![w],
            ..Snapshot::default()
        };
        assert_eq!(
            s.blockers(),
            [Blocker::NodeMissing {
                topic: RESULTS.into(),
                node: "/sprl/policy".into()
            }]
        );
    }

    #[test]
    fn announced_but_undiscovered_endpoints_block() {
        let s = Snapshot {
            readers: vec![reader(3, 1, RESULTS, true)],
            writers: vec![guid(3, 9)],
            participants: vec![AnnouncedParticipant {
                participant: prefix(3),
                nodes: vec![AnnouncedNode {
                    name: "/tools/listener".into(),
                    readers: vec![guid(3, 1), guid(3, 2), guid(3, 3)],
                    writers: vec![guid(3, 9)],
                }],
            }],
            own: vec![writer(1, &[])],
            ..Snapshot::default()
        };
        assert_eq!(
            s.blockers(),
            [Blocker::Incomplete {
                node: "/tools/listener".into(),
                missing: 2
            }]
        );
    }

    #[test]
    fn departed_participants_and_the_own_one_are_not_waited_for() {
        // Participant 3 left (none of its endpoints is known); 1 is this node's own, whose
        // announced endpoints discovery need not report.
        let s = Snapshot {
            local: prefix(1),
            readers: vec![reader(2, 1, RESULTS, true)],
            participants: vec![
                node(1, "/sprl/environment_0", &[4, 5]),
                node(2, "/sprl/update", &[1]),
                node(3, "/tools/gone", &[1, 2]),
            ],
            own: vec![writer(1, &["/sprl/update"])],
            ..Snapshot::default()
        };
        assert_eq!(s.blockers(), []);
    }

    fn params(quiet: f64, min: f64) -> SettleParams {
        SettleParams::new(quiet, min, 10.0).unwrap()
    }

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn the_endpoints_must_stay_unchanged_for_the_quiet_period_after_the_minimum() {
        let mut settle = Settle::new(params(0.5, 1.0));
        let mut s = Snapshot {
            readers: vec![reader(1, 1, RESULTS, true)],
            own: vec![writer(1, &[])],
            ..Snapshot::default()
        };
        // First seen at 100 ms: quiet until 600 ms, but the minimum is 1 s.
        assert_eq!(settle.observe(ms(100), &s), Verdict::Quiet(ms(900)));
        assert_eq!(settle.observe(ms(999), &s), Verdict::Quiet(ms(1)));
        // A new writer appears at 1000 ms: quiet again until 1500 ms.
        s.writers.push(guid(5, 1));
        assert_eq!(settle.observe(ms(1000), &s), Verdict::Quiet(ms(500)));
        assert_eq!(settle.observe(ms(1499), &s), Verdict::Quiet(ms(1)));
        assert_eq!(settle.observe(ms(1500), &s), Verdict::Settled);
        // A blocker wins over time.
        s.readers.push(reader(6, 1, RESULTS, true));
        assert!(matches!(
            settle.observe(ms(3000), &s),
            Verdict::Blocked(b) if b.len() == 1
        ));
        assert!(!settle.timed_out(ms(9999)));
        assert!(settle.timed_out(ms(10_000)));
    }

    #[test]
    fn zero_quiet_and_minimum_settle_at_once() {
        let mut settle = Settle::new(params(0.0, 0.0));
        assert_eq!(
            settle.observe(ms(0), &Snapshot::default()),
            Verdict::Settled
        );
    }

    #[test]
    fn bad_settle_parameters_are_refused_naming_the_value() {
        let e = SettleParams::new(-1.0, 0.0, 10.0).unwrap_err();
        assert_eq!(e.name, "discovery_quiet");
        assert!(e.to_string().contains("-1"), "{e}");
        let e = SettleParams::new(0.5, 12.0, 10.0).unwrap_err();
        assert_eq!(e.name, "discovery_min");
        assert!(e.to_string().contains("below discovery_timeout"), "{e}");
        let e = SettleParams::new(0.5, 1.0, f64::NAN).unwrap_err();
        assert_eq!(e.name, "discovery_timeout");
        assert!(SettleParams::new(0.0, 0.0, 0.0).is_ok());
    }

    #[test]
    fn node_names_are_qualified_in_the_namespace() {
        assert_eq!(qualify("recorder", "/sprl"), "/sprl/recorder");
        assert_eq!(qualify("recorder", "/"), "/recorder");
        assert_eq!(qualify("/other/update", "/sprl"), "/other/update");
    }

    #[test]
    fn a_join_waits_the_minimum_then_until_no_new_participant_for_the_quiet_period() {
        let ms = Duration::from_millis;
        let mut w = JoinWait::default();
        let one: BTreeSet<[u8; 12]> = [[1; 12]].into();
        let two: BTreeSet<[u8; 12]> = [[1; 12], [2; 12]].into();
        assert!(!w.observe(ms(0), BTreeSet::new()));
        assert!(!w.observe(ms(400), one.clone()));
        assert!(!w.observe(ms(899), one.clone()));
        assert!(
            w.observe(ms(1000), one.clone()),
            "quiet since 400 ms, past the minimum"
        );
        let mut w = JoinWait::default();
        assert!(!w.observe(ms(900), one.clone()));
        assert!(!w.observe(ms(1300), one.clone()), "quiet only 400 ms");
        assert!(
            !w.observe(ms(1350), two.clone()),
            "a new participant restarts the quiet"
        );
        assert!(!w.observe(ms(1800), two.clone()));
        assert!(w.observe(ms(1850), two.clone()));
        let mut w = JoinWait::default();
        assert!(
            w.observe(JOIN_MIN, BTreeSet::new()),
            "nobody there: the minimum only"
        );
        let mut w = JoinWait::default();
        for k in 0..30u64 {
            let changing: BTreeSet<[u8; 12]> = [[k as u8; 12]].into();
            let done = w.observe(ms(100 * k), changing);
            assert_eq!(done, ms(100 * k) >= JOIN_TIMEOUT, "at {} ms", 100 * k);
        }
    }
}
