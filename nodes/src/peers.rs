//! Which nodes a node waits for, and when it stops waiting: pure logic over what discovery
//! reports ([`crate::settle::DiscoveryWatch::publishing_nodes`] takes it from DDS).
//!
//! Why: a node of the graph started on its own (on another host, say) has nobody to stop it
//! when a node it depends on dies; without a bound it would wait for ever. So every node but
//! the update node (whose bound is its retries) fails once it has received nothing for
//! `peer_timeout`, naming what it waited for and the nodes that publish it. The names come
//! from `ros_discovery_info` (which node owns which writer), remembered over the run: a node
//! that has gone from discovery is still named, marked as gone, and one that is still there is
//! marked so too (a process killed without a goodbye stays in discovery until its lease ends,
//! 50 to 60 s with rustdds).

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use crate::discovery::{AnnouncedParticipant, Guid};

/// The nodes (fully qualified names) that own a discovered writer on each DDS topic: the
/// writers are `(GUID, DDS topic)` as discovery reports them, the owners come from the
/// participants' `ros_discovery_info`. A writer no node announces is left out.
pub fn publishing_nodes(
    writers: &[(Guid, String)],
    participants: &[AnnouncedParticipant],
) -> BTreeMap<String, BTreeSet<String>> {
    let mut owner: BTreeMap<Guid, &str> = BTreeMap::new();
    for p in participants {
        for n in &p.nodes {
            for w in &n.writers {
                owner.insert(*w, &n.name);
            }
        }
    }
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (guid, topic) in writers {
        if let Some(name) = owner.get(guid) {
            out.entry(topic.clone())
                .or_default()
                .insert((*name).to_string());
        }
    }
    out
}

/// Every node seen publishing on each topic during the run, and which of them discovery
/// reported at the last look.
#[derive(Debug, Clone, Default)]
pub struct Publishers {
    seen: BTreeMap<String, BTreeSet<String>>,
    now: BTreeMap<String, BTreeSet<String>>,
}

/// One publisher of a topic, as [`Publishers::of`] reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Publisher {
    /// Fully qualified node name.
    pub node: String,
    /// Whether discovery still reports a writer of it on the topic.
    pub present: bool,
}

impl std::fmt::Display for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.present {
            write!(
                f,
                "{} (in discovery: running, or killed less than a lease ago)",
                self.node
            )
        } else {
            write!(f, "{} (gone from discovery)", self.node)
        }
    }
}

impl Publishers {
    /// Takes what discovery reports now ([`publishing_nodes`]).
    pub fn observe(&mut self, now: BTreeMap<String, BTreeSet<String>>) {
        for (topic, nodes) in &now {
            self.seen
                .entry(topic.clone())
                .or_default()
                .extend(nodes.iter().cloned());
        }
        self.now = now;
    }

    /// The publishers of DDS topic `topic` seen so far, by name.
    pub fn of(&self, topic: &str) -> Vec<Publisher> {
        let now = self.now.get(topic);
        self.seen
            .get(topic)
            .into_iter()
            .flatten()
            .map(|node| Publisher {
                node: node.clone(),
                present: now.is_some_and(|n| n.contains(node)),
            })
            .collect()
    }

    /// "its publishers: A (gone from discovery), B (...)" for `topics`, or that none was seen.
    pub fn describe(&self, topics: &[String]) -> String {
        let mut parts = Vec::new();
        for t in topics {
            let p = self.of(t);
            let ros = t.strip_prefix("rt").unwrap_or(t);
            if p.is_empty() {
                parts.push(format!("no node was seen publishing {ros}"));
            } else {
                let list: Vec<String> = p.iter().map(ToString::to_string).collect();
                parts.push(format!("{ros} is published by {}", list.join(", ")));
            }
        }
        parts.join("; ")
    }
}

/// How long a node has gone without receiving anything, against its `peer_timeout`.
#[derive(Debug, Clone)]
pub struct Silence {
    limit: Option<Duration>,
    heard: Instant,
}

impl Silence {
    /// A clock that runs out `limit` after the last [`Silence::heard`] (`None`: never),
    /// starting `now`.
    pub fn new(limit: Option<Duration>, now: Instant) -> Silence {
        Silence { limit, heard: now }
    }

    /// Something arrived at `now`.
    pub fn heard(&mut self, now: Instant) {
        self.heard = self.heard.max(now);
    }

    /// The limit, once nothing has arrived for longer than it at `now`.
    pub fn exceeded(&self, now: Instant) -> Option<Duration> {
        self.limit
            .filter(|l| now.saturating_duration_since(self.heard) > *l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discovery::AnnouncedNode;
    use crate::discovery::tests::guid;

    fn participant(p: u8, name: &str, writers: &[u8]) -> AnnouncedParticipant {
        AnnouncedParticipant {
            participant: crate::discovery::participant_of(&guid(p, 0)),
            nodes: vec![AnnouncedNode {
                name: name.into(),
                readers: Vec::new(),
                writers: writers.iter().map(|e| guid(p, *e)).collect(),
            }],
        }
    }

    #[test]
    fn writers_are_named_by_the_node_that_announces_them() {
        let participants = [
            participant(1, "/sprl/curriculum", &[3]),
            participant(2, "/sprl/policy", &[3, 4]),
        ];
        let writers = [
            (guid(1, 3), "rt/sprl/contexts".to_string()),
            (guid(2, 3), "rt/sprl/episode_requests".to_string()),
            // Announced by nobody: left out.
            (guid(9, 3), "rt/sprl/contexts".to_string()),
        ];
        let by_topic = publishing_nodes(&writers, &participants);
        assert_eq!(
            by_topic["rt/sprl/contexts"],
            BTreeSet::from(["/sprl/curriculum".to_string()])
        );
        assert_eq!(
            by_topic["rt/sprl/episode_requests"],
            BTreeSet::from(["/sprl/policy".to_string()])
        );
        assert_eq!(by_topic.len(), 2);
    }

    #[test]
    fn a_publisher_that_left_discovery_is_still_named_as_gone() {
        let mut p = Publishers::default();
        let contexts = "rt/sprl/contexts".to_string();
        let both = BTreeSet::from(["/sprl/a".to_string(), "/sprl/b".to_string()]);
        p.observe(BTreeMap::from([(contexts.clone(), both)]));
        p.observe(BTreeMap::from([(
            contexts.clone(),
            BTreeSet::from(["/sprl/b".to_string()]),
        )]));
        assert_eq!(
            p.of(&contexts),
            [
                Publisher {
                    node: "/sprl/a".into(),
                    present: false
                },
                Publisher {
                    node: "/sprl/b".into(),
                    present: true
                }
            ]
        );
        let text = p.describe(&[contexts, "rt/sprl/policy".to_string()]);
        assert!(
            text.starts_with(
                "/sprl/contexts is published by /sprl/a (gone from discovery), /sprl/b (in \
                 discovery: running, or killed less than a lease ago)"
            ),
            "{text}"
        );
        assert!(
            text.ends_with("; no node was seen publishing /sprl/policy"),
            "{text}"
        );
    }

    #[test]
    fn silence_runs_out_only_after_the_limit_without_anything_heard() {
        let t0 = Instant::now();
        let mut s = Silence::new(Some(Duration::from_secs(2)), t0);
        assert_eq!(s.exceeded(t0 + Duration::from_secs(2)), None);
        s.heard(t0 + Duration::from_secs(1));
        assert_eq!(s.exceeded(t0 + Duration::from_millis(2500)), None);
        assert_eq!(
            s.exceeded(t0 + Duration::from_millis(3100)),
            Some(Duration::from_secs(2))
        );
        let never = Silence::new(None, t0);
        assert_eq!(never.exceeded(t0 + Duration::from_secs(1_000_000)), None);
    }
}
