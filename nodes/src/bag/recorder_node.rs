//! The `recorder` node: records the DDS graph to a rosbag2 bag, as `ros2 bag record --all`
//! does, in the layout `sprl train` records (metadata.yaml version 9, MCAP with profile `ros2`,
//! `ros2msg` schemas, `cdr` channels with `offered_qos_profiles`).
//!
//! - Topics are found by DDS discovery (the writers other participants announce), not from a
//!   list: every ROS topic whose type has a known definition (the `sprl_msgs` types and
//!   `visualization_msgs/msg/MarkerArray`,
//!   [`crate::bag::bus_recorder::known_definitions`]) is subscribed to as soon as its first writer is
//!   seen. Topics of other types (`rosout`, `parameter_events`, ...) are named once in the log
//!   and not recorded: without their definition the bag could not describe them.
//! - The subscription asks for what the first writers offer (reliable only from reliable
//!   writers, transient-local only from transient-local ones, so that it matches them and
//!   receives the latched samples published before it joined). Its history depth is how far
//!   the recorder may fall behind without losing a sample and, because rustdds keeps that
//!   many samples of each topic for good, what the topic costs in memory: 4,096 for the
//!   per-episode topics, 128 for the others (`PER_EPISODE_DEPTH`, `PER_ITERATION_DEPTH`).
//! - Each message is stored as its received CDR bytes, without the zero bytes RTPS pads a
//!   payload with to a multiple of 4 (RustDDS writers do not announce them; they are found by
//!   decoding the message, and only removed when the bytes before them re-encode exactly); its
//!   log time is the receive time, its publish time the writer's source timestamp.
//! - The offered QoS recorded for a topic of the graph (a name of [`crate::transport`] in the
//!   recorder's namespace, with its type and the offered reliability and durability) is the
//!   graph's profile, as `sprl train` records it. For other topics it is what discovery
//!   reported of each writer; discovery does not carry the history, which is recorded as
//!   `unknown`, depth 0 (what rosbag2 writes for it).
//! - When the command line names the setting (`--params-file`, or `-p setting:=`), the bag's
//!   custom data holds the setting, seed and run id like a bag of `sprl train`, so that
//!   `sprl bag verify` recomputes it.
//! - Given the run id (`-p run_id:=`, as every node of the graph gets it), it records only
//!   that run's messages: what another run or a user's tool publishes on the same topics is
//!   counted ([`RecordReport::foreign`]) and left out, so that a foreign participant changes
//!   nothing in the bag.
//! - It stops after the run's last iteration summary (`iteration + 1 == iterations`) and a
//!   `linger` for messages still on their way, on SIGINT or SIGTERM, or after `max_seconds`;
//!   in every case the bag is finished cleanly. The bag is flushed every second, so a kill
//!   loses at most the last second (`sprl bag recover` rebuilds it). A message the bag refuses
//!   is logged and skipped; what was recorded before stays.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use serde_yaml_ng::Value;
use sprl_core::config::Setting;
use sprl_msgs::foreign::definitions::MARKER_ARRAY;
use sprl_msgs::foreign::visualization_msgs::MarkerArray;
use sprl_msgs::{SprlMessage, msg};
use sprl_rosbag::{BagError, BagWriter, BagWriterOptions, MessageTimes, TopicId};

use crate::args::RosArgs;
use crate::bag::bus_recorder::{
    CUSTOM_RUN_ID, CUSTOM_SEED, CUSTOM_SETTING, CUSTOM_SETTING_NAME, known_definitions,
    known_type_hash,
};
use crate::bag::qos::{discovered_qos, offered_qos};
use crate::node_params::RecorderParams;
use crate::node_params::ShellParams;
use crate::shell::{CommandLine, StartupError};
use crate::transport::{
    self, Delivery, DiscoveredWriter, NodeSpec, RawReceived, RawSub, Transport, TransportError,
};

/// The node's default name.
pub const NODE_NAME: &str = "recorder";

/// How often the recorder looks for new writers.
const DISCOVERY_PERIOD: Duration = Duration::from_millis(200);

/// How often the bag is flushed while messages arrive.
const FLUSH_PERIOD: Duration = Duration::from_secs(1);

/// History depth of the recorder's subscriptions to the per-episode topics (episode requests,
/// results and retries): [`transport::EPISODE_HISTORY`], as the graph's own readers of them.
///
/// The depth of a subscription is both what the topic costs the recorder in memory and how far
/// the recorder may fall behind before it loses a sample. rustdds keeps a topic's received
/// samples in one cache per participant and topic, whose limit is the largest of the
/// `KeepLast` depths and `RESOURCE_LIMITS max_samples` (64 when none is given) of the topic and
/// the readers created on it, and never shrinks (rustdds 0.15.1 `src/structure/dds_cache.rs`
/// 180-212, called from `src/dds/participant.rs` 1580 and `src/dds/pubsub.rs` 1171; what remote
/// writers offer is not used). The cache evicts by count only, oldest first and whether or not
/// the reader took the samples (`remove_changes_before`, dds_cache.rs 489-551, always called
/// with `Timestamp::ZERO`, dds_cache.rs 107 and 340); a take only moves the reader's read
/// pointer (`src/dds/with_key/simpledatareader.rs` 381-384). So each topic holds its last
/// `depth` samples for the whole run, and a sample evicted before it was taken is gone: the
/// reader acknowledged it on arrival, so the writer does not send it again.
const PER_EPISODE_DEPTH: usize = transport::EPISODE_HISTORY;

/// History depth of the recorder's subscriptions to every other topic: those of one sample per
/// iteration (policy, context distribution, summary, weights, markers, context batches).
///
/// With a depth of 4,096 for these too the recorder held the last 4,096 of each, about 47 KB
/// per iteration (markers 25 KB, weights 16 KB, policy 2 KB, context batch 1.7 KB for
/// gate-precision), so it grew by about 45 MiB per 1,000 iterations until iteration 4,096 and
/// only then stayed flat (README, "Soak"). 128 samples hold as many iterations as the
/// episode topics' depth does at four batches per iteration ([`transport::EPISODE_HISTORY`]),
/// and they are at least [`transport::BATCH_BACKLOG`], so that the latched context batches a
/// late recorder receives at once all fit.
const PER_ITERATION_DEPTH: usize = 128;

// The two promises of PER_ITERATION_DEPTH: the latched backlog fits, and its iterations are
// those the episode topics' depth holds at four batches per iteration.
const _: () = assert!(PER_ITERATION_DEPTH >= transport::BATCH_BACKLOG);
const _: () = assert!(PER_ITERATION_DEPTH * 4 == PER_EPISODE_DEPTH);

/// Why the recorder could not start or stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The command line, a parameter or the setting it names.
    #[error(transparent)]
    Startup(#[from] StartupError),
    /// The bag directory already holds files.
    #[error("bag directory {0} already holds files; choose another with -p bag:=DIR")]
    BagExists(PathBuf),
    /// The bag could not be written.
    #[error("bag {path}: {source}")]
    Bag {
        /// The bag directory.
        path: PathBuf,
        /// The cause.
        source: Box<BagError>,
    },
    /// DDS.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// `max_seconds` passed before the run's last summary (the bag is finished).
    #[error(
        "stopped after max_seconds = {0:?} without the run's last summary (the bag is finished)"
    )]
    Timeout(Duration),
    /// Nothing of the run arrived for `peer_timeout` before its last summary (the bag is
    /// finished).
    #[error(
        "recorded nothing for {0:?} (peer_timeout) before the run's last summary: the graph's \
         nodes are gone or stalled (the bag is finished)"
    )]
    Silent(Duration),
    /// The bag to continue cannot be read, or is of another run.
    #[error("continue_from {path}: {reason}")]
    Continue {
        /// The bag to continue.
        path: PathBuf,
        /// Why not.
        reason: String,
    },
}

/// What the recorder does, from its command line.
#[derive(Debug, Clone)]
pub struct RecorderSpec {
    /// Node name, namespace, remaps, domain.
    pub node: NodeSpec,
    /// The bag directory (`-p bag:=`); `None`: `bags/<run id>`, the run id of `-p run_id:=`,
    /// else of the setting and seed, else of the first message recorded.
    pub bag: Option<PathBuf>,
    /// The run id (`-p run_id:=`, or the setting's default run id when a setting is named).
    pub run_id: Option<String>,
    /// The bag's custom data (setting, seed, run id) when the command line names a setting.
    pub custom_data: BTreeMap<String, String>,
    /// Stop after the last iteration summary.
    pub stop_after_summary: bool,
    /// How long to go on recording after the last summary.
    pub linger: Duration,
    /// Give up after this long (`None`: never).
    pub max_time: Option<Duration>,
    /// With `stop_after_summary`, give up once nothing of the run has been recorded for this
    /// long after a first message (`-p peer_timeout:=S`; `None`: never).
    pub peer_timeout: Option<Duration>,
    /// Start a new bag file `<bag>_<n+1>.mcap` past this many bytes (`-p max_file_size:=N`;
    /// 0, the default, never splits).
    pub max_file_size: Option<u64>,
    /// A bag of the same run whose messages go to the new bag first (`-p continue_from:=BAG`).
    pub continue_from: Option<PathBuf>,
}

impl RecorderSpec {
    /// Reads the command line (without the program name): `--ros-args -p bag:=DIR -p
    /// run_id:=ID -p max_seconds:=S -p linger:=S -p stop_after_summary:=false -r __ns:=/x -r
    /// __node:=y`. The rest of a graph node's command line is accepted too: the first
    /// `--params-file` and `-p setting:=` name the setting, `-p seed:=` its seed, and
    /// section-prefixed rules (`-p update.iterations:=3`) override it; further parameter files
    /// may set the recorder's parameters.
    pub fn from_args<I, S>(args: I) -> Result<Self, RecorderError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let line = CommandLine::read(args, NODE_NAME, None, RecorderParams::default().mapping())?;
        let p = RecorderParams::read(&line.own).map_err(StartupError::from)?;
        Self::new(&p, line.setting()?.as_ref(), line.node_spec(Vec::new())?)
    }

    /// The recorder of its parameters `p`, the run's `setting` if it knows it (for the run id
    /// and the bag's custom data) and its node's name, namespace, remaps and domain: what
    /// [`RecorderSpec::from_args`] reads from a command line, given directly.
    pub fn new(
        p: &RecorderParams,
        setting: Option<&Setting>,
        node: NodeSpec,
    ) -> Result<Self, RecorderError> {
        let seconds = |key: &str, x: f64| -> Result<f64, RecorderError> {
            if x < 0.0 {
                let reason = "expected a non-negative number of seconds";
                return Err(
                    StartupError::from(ShellParams::bad(key, &Value::from(x), reason)).into(),
                );
            }
            Ok(x)
        };
        let seed = p.seed;
        let max_file_size = (p.max_file_size > 0).then_some(p.max_file_size);
        let stop_after_summary = p.stop_after_summary;
        let run_id = match (p.run_id.clone(), setting) {
            (id, _) if !id.is_empty() => Some(id),
            (_, Some(s)) => Some(crate::shell::default_run_id(s, seed)),
            (_, None) => None,
        };
        let mut custom_data = BTreeMap::new();
        if let (Some(s), Some(id)) = (setting, &run_id) {
            custom_data.insert(CUSTOM_SETTING.to_string(), s.to_yaml());
            custom_data.insert(CUSTOM_SETTING_NAME.to_string(), s.name().to_string());
            custom_data.insert(CUSTOM_SEED.to_string(), seed.to_string());
            custom_data.insert(CUSTOM_RUN_ID.to_string(), id.clone());
        }
        let bag = Some(p.bag.clone())
            .filter(|b| !b.is_empty())
            .map(PathBuf::from);
        let max = seconds("max_seconds", p.max_seconds)?;
        let silent = seconds("peer_timeout", p.peer_timeout)?;
        Ok(Self {
            node,
            bag,
            run_id,
            custom_data,
            stop_after_summary,
            linger: Duration::from_secs_f64(seconds("linger", p.linger)?),
            max_time: (max > 0.0).then(|| Duration::from_secs_f64(max)),
            peer_timeout: (silent > 0.0 && stop_after_summary)
                .then(|| Duration::from_secs_f64(silent)),
            max_file_size,
            continue_from: Some(p.continue_from.clone())
                .filter(|b| !b.is_empty())
                .map(PathBuf::from),
        })
    }
}

/// What was recorded.
#[derive(Debug, Clone, Default)]
pub struct RecordReport {
    /// The bag directory (`None` if nothing arrived, so no bag was created).
    pub bag: Option<PathBuf>,
    /// Messages recorded per topic (topics subscribed to but silent included).
    pub counts: BTreeMap<String, u64>,
    /// Messages the bag refused (logged).
    pub refused: u64,
    /// Messages of another run (a run id other than the recorder's `run_id`), not recorded.
    pub foreign: u64,
    /// Samples never handed to the recorder, per topic (topics without any left out): the
    /// gaps in the sequence numbers of each writer's samples after the first one received
    /// (see `Gaps`). Nonzero when the recorder fell further behind than its subscription's depth
    /// (or a best-effort sample was lost).
    pub missed: BTreeMap<String, u64>,
    /// The most samples taken from a topic at once: how far the recorder fell behind, to
    /// compare with its subscription's depth (4,096 for the per-episode topics, 128 for the others).
    pub largest_backlog: BTreeMap<String, usize>,
    /// Why it stopped.
    pub stopped_by: &'static str,
}

/// The graph's topics: relative name, ROS type and delivery.
fn graph_topics() -> [(&'static str, String, Delivery); 9] {
    fn one<T: SprlMessage>(spec: &transport::TopicSpec<T>) -> (&'static str, String, Delivery) {
        (spec.name, T::ros_type_name(), spec.delivery)
    }
    [
        one(&transport::CONTEXTS),
        one(&transport::EPISODE_REQUESTS),
        one(&transport::EPISODE_RESULTS),
        one(&transport::EPISODE_RETRIES),
        one(&transport::CONTEXT_DISTRIBUTION),
        one(&transport::POLICY),
        one(&transport::SUMMARY),
        one(&transport::WEIGHTS),
        (
            transport::MARKERS.name,
            MARKER_ARRAY.to_string(),
            transport::MARKERS.delivery,
        ),
    ]
}

/// A graph topic's QoS, by the type and name it has in `namespace`.
fn graph_delivery(namespace: &str, topic: &str, type_name: &str) -> Option<Delivery> {
    graph_topics()
        .into_iter()
        .find(|(name, ty, _)| {
            ty == type_name
                && crate::names::resolve(name, namespace, NODE_NAME)
                    .ok()
                    .as_deref()
                    == Some(topic)
        })
        .map(|(_, _, d)| d)
}

/// The offered QoS YAML to record for `topic`, offered by `writers`.
fn offered_qos_text(
    namespace: &str,
    topic: &str,
    type_name: &str,
    writers: &[&DiscoveredWriter],
) -> String {
    if let Some(d) = graph_delivery(namespace, topic, type_name) {
        let graph = d.qos();
        let agrees = writers.iter().all(|w| {
            matches!(
                (w.qos.reliability, graph.reliability),
                (Reliability::Reliable { .. }, Reliability::Reliable { .. })
                    | (Reliability::BestEffort, Reliability::BestEffort)
            ) && w.qos.durability == graph.durability
        });
        if agrees {
            return offered_qos(d);
        }
    }
    let offered: Vec<&QosProfile> = writers.iter().map(|w| &w.qos).collect();
    discovered_qos(&offered)
}

/// The history depth the recorder subscribes to a topic of `type_name` with:
/// [`PER_EPISODE_DEPTH`] for the graph's per-episode types (in any namespace),
/// [`PER_ITERATION_DEPTH`] for the others.
fn subscription_depth(type_name: &str) -> usize {
    let per_episode = graph_topics()
        .iter()
        .any(|(_, ty, d)| ty == type_name && *d == Delivery::PerEpisode);
    if per_episode {
        PER_EPISODE_DEPTH
    } else {
        PER_ITERATION_DEPTH
    }
}

/// The QoS the recorder subscribes with: what every writer in `writers` offers, with the
/// history depth of [`subscription_depth`] for their type `type_name`.
fn requested_qos(type_name: &str, writers: &[&DiscoveredWriter]) -> QosProfile {
    let reliable = writers
        .iter()
        .all(|w| matches!(w.qos.reliability, Reliability::Reliable { .. }));
    let transient = writers
        .iter()
        .all(|w| w.qos.durability == Durability::TransientLocal);
    QosProfile::publisher_default()
        .reliability(if reliable {
            Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_millis(200)),
            }
        } else {
            Reliability::BestEffort
        })
        .durability(if transient {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(History::KeepLast {
            depth: subscription_depth(type_name),
        })
}

/// Whether a writer offering `offered` matches a subscription requesting `requested`
/// (reliability and durability: the policies that decide matching).
fn offer_matches(offered: &QosProfile, requested: &QosProfile) -> bool {
    let reliability = matches!(requested.reliability, Reliability::BestEffort)
        || matches!(offered.reliability, Reliability::Reliable { .. });
    let durability = requested.durability == Durability::Volatile
        || offered.durability == Durability::TransientLocal;
    reliability && durability
}

/// `data` without the trailing zero bytes RTPS padded it with, if the message of type
/// `type_name` it holds decodes and re-encodes to exactly the bytes before them; else `data`.
pub fn without_padding(type_name: &str, data: &[u8]) -> Vec<u8> {
    fn exact<T: serde::Serialize + serde::de::DeserializeOwned>(data: &[u8]) -> Option<usize> {
        let m: T = sprl_msgs::decode(data).ok()?;
        let again = sprl_msgs::encode(&m).ok()?;
        let n = again.len();
        (n <= data.len()
            && data.len() - n < 4
            && data[..n] == again[..]
            && data[n..].iter().all(|b| *b == 0))
        .then_some(n)
    }
    // Only little-endian samples re-encode to the same bytes (`encode` writes little-endian).
    if data.get(..2) != Some(&[0x00, 0x01]) {
        return data.to_vec();
    }
    let n = match type_name.strip_prefix("sprl_msgs/msg/") {
        Some("ContextBatch") => exact::<msg::ContextBatch>(data),
        Some("EpisodeRequestBatch") => exact::<msg::EpisodeRequestBatch>(data),
        Some("EpisodeResultBatch") => exact::<msg::EpisodeResultBatch>(data),
        Some("EpisodeRetry") => exact::<msg::EpisodeRetry>(data),
        Some("Weights") => exact::<msg::Weights>(data),
        Some("Policy") => exact::<msg::Policy>(data),
        Some("ContextDistribution") => exact::<msg::ContextDistribution>(data),
        Some("IterationSummary") => exact::<msg::IterationSummary>(data),
        _ if type_name == MARKER_ARRAY => exact::<MarkerArray>(data),
        _ => None,
    };
    data[..n.unwrap_or(data.len())].to_vec()
}

/// The leading `string run_id` every `sprl_msgs` message starts with.
fn leading_run_id(data: &[u8]) -> Option<String> {
    let len = data.get(4..8)?;
    let len = match data.get(..2)? {
        [0x00, 0x01] => u32::from_le_bytes(len.try_into().ok()?),
        [0x00, 0x00] => u32::from_be_bytes(len.try_into().ok()?),
        _ => return None,
    } as usize;
    let text = data.get(8..8 + len.checked_sub(1)?)?;
    String::from_utf8(text.to_vec())
        .ok()
        .filter(|s| !s.is_empty())
}

/// A topic being recorded.
struct Recorded {
    type_name: String,
    qos: QosProfile,
    sub: RawSub,
    spec: sprl_rosbag::TopicSpec,
    id: Option<TopicId>,
    count: u64,
    gaps: Gaps,
    largest_backlog: usize,
}

/// The samples of a topic's writers that never reached the recorder, found by their sequence
/// numbers: each writer numbers its samples 1, 2, 3, ..., so a jump past the next number
/// between two samples taken from it means that the ones between were not handed out (evicted
/// from rustdds's topic cache before they were taken, see [`PER_EPISODE_DEPTH`], or lost on
/// a best-effort topic). Samples before a writer's first one received are not counted: a
/// volatile writer does not send what it wrote before it matched the recorder.
#[derive(Debug, Default)]
struct Gaps {
    /// The sequence number expected next from each writer.
    next: BTreeMap<String, i64>,
    /// Samples missed so far.
    missed: u64,
}

impl Gaps {
    /// Notes a sample numbered `sequence_number` of `writer`; returns how many samples of that
    /// writer were skipped just before it.
    fn observe(&mut self, writer: &str, sequence_number: i64) -> u64 {
        let next = sequence_number.saturating_add(1);
        let skipped = match self.next.get_mut(writer) {
            None => {
                self.next.insert(writer.to_string(), next);
                0
            }
            Some(expected) => {
                let skipped = u64::try_from(sequence_number - *expected).unwrap_or(0);
                *expected = (*expected).max(next);
                skipped
            }
        };
        self.missed += skipped;
        skipped
    }
}

/// The bag, once it exists.
struct Bag {
    writer: BagWriter,
    path: PathBuf,
    dirty: bool,
    last_flush: Instant,
    last_log_time: u64,
}

impl Bag {
    fn create(path: &Path, spec: &RecorderSpec) -> Result<Bag, RecorderError> {
        if std::fs::read_dir(path).is_ok_and(|mut e| e.next().is_some()) {
            return Err(RecorderError::BagExists(path.to_path_buf()));
        }
        let writer = BagWriter::create(
            path,
            BagWriterOptions {
                custom_data: spec.custom_data.clone(),
                max_file_size: spec.max_file_size,
                ..BagWriterOptions::default()
            },
        )
        .map_err(|source| RecorderError::Bag {
            path: path.to_path_buf(),
            source: Box::new(source),
        })?;
        tracing::info!(bag = %path.display(), "recording");
        Ok(Bag {
            writer,
            path: path.to_path_buf(),
            dirty: false,
            last_flush: Instant::now(),
            last_log_time: 0,
        })
    }

    fn error(&self) -> impl FnOnce(BagError) -> RecorderError + '_ {
        |source| RecorderError::Bag {
            path: self.path.clone(),
            source: Box::new(source),
        }
    }

    fn add(&mut self, spec: &sprl_rosbag::TopicSpec) -> Result<TopicId, RecorderError> {
        self.writer
            .add_topic(spec.clone())
            .map_err(|source| RecorderError::Bag {
                path: self.path.clone(),
                source: Box::new(source),
            })
    }
}

/// A topic of the bag a restarted recorder continues, already in its new bag.
#[derive(Debug)]
struct Continued {
    type_name: String,
    id: TopicId,
    count: u64,
}

/// Writes every message of the bag at `from` (its intact part: a recorder killed mid-run left
/// it unfinished) to `b`, in the old bag's order with its times, after checking that it is
/// of the run `run_id`; returns its topics.
fn continue_bag(
    from: &Path,
    run_id: Option<&str>,
    b: &mut Bag,
) -> Result<BTreeMap<String, Continued>, RecorderError> {
    let refuse = |reason: String| RecorderError::Continue {
        path: from.to_path_buf(),
        reason,
    };
    let mut messages: Vec<(String, MessageTimes, Vec<u8>)> = Vec::new();
    let info = sprl_rosbag::BagInfo::read_with_messages(from, |m| {
        let times = MessageTimes {
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        messages.push((m.topic.to_string(), times, m.data.to_vec()));
    })
    .map_err(|e| refuse(e.to_string()))?;
    let recorded_id = match &info.metadata {
        sprl_rosbag::MetadataState::Present(m) => m
            .custom_data
            .as_ref()
            .and_then(|c| c.get(CUSTOM_RUN_ID).cloned()),
        _ => None,
    };
    if let (Some(want), Some(have)) = (run_id, recorded_id.as_deref())
        && want != have
    {
        return Err(refuse(format!(
            "it holds run {have}, this recorder records {want}"
        )));
    }
    let mut topics = BTreeMap::new();
    for t in &info.topics {
        let spec = sprl_rosbag::TopicSpec {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            definition: t.definition.clone(),
            offered_qos_profiles: t.offered_qos_profiles.clone(),
            type_description_hash: known_type_hash(&t.type_name).unwrap_or_default(),
        };
        let id = b.add(&spec)?;
        topics.insert(
            t.name.clone(),
            Continued {
                type_name: t.type_name.clone(),
                id,
                count: 0,
            },
        );
    }
    for (topic, times, data) in &messages {
        let Some(t) = topics.get_mut(topic) else {
            continue;
        };
        b.writer.write(t.id, *times, data).map_err(b.error())?;
        t.count += 1;
        b.last_log_time = b.last_log_time.max(times.log_time);
    }
    b.writer.flush().map_err(b.error())?;
    tracing::info!(
        bag = %from.display(),
        messages = messages.len(),
        "continued: the old bag's messages are in the new one"
    );
    Ok(topics)
}

/// Records until the run's last summary (and `linger`), `stop`, or `max_time`.
pub fn record(spec: &RecorderSpec, stop: &AtomicBool) -> Result<RecordReport, RecorderError> {
    let known: BTreeMap<String, String> = known_definitions().into_iter().collect();
    let mut bag = match (&spec.bag, &spec.run_id) {
        (Some(path), _) => Some(Bag::create(path, spec)?),
        (None, Some(id)) => Some(Bag::create(&Path::new("bags").join(id), spec)?),
        (None, None) => None,
    };
    let mut continued = match (&spec.continue_from, bag.as_mut()) {
        (Some(from), Some(b)) => continue_bag(from, spec.run_id.as_deref(), b)?,
        (Some(from), None) => {
            return Err(RecorderError::Continue {
                path: from.clone(),
                reason: "name the new bag (-p bag:=DIR) or the run (-p run_id:=ID) as well".into(),
            });
        }
        (None, _) => BTreeMap::new(),
    };
    let mut transport = Transport::new(spec.node.clone())?;
    let namespace = spec.node.namespace.clone();
    let mut topics: BTreeMap<String, Recorded> = BTreeMap::new();
    let mut skipped: BTreeSet<(String, String)> = BTreeSet::new();
    let mut writers_seen: BTreeSet<String> = BTreeSet::new();
    let mut last_discovery: Option<Instant> = None;
    let mut last_summary: Option<Instant> = None;
    let mut refused = 0u64;
    let mut foreign = 0u64;
    let mut foreign_topics: BTreeSet<String> = BTreeSet::new();
    let started = Instant::now();
    let mut last_recorded: Option<Instant> = None;
    let stopped_by = loop {
        if stop.load(Ordering::SeqCst) {
            break "signal";
        }
        if let Some(t) = last_summary
            && t.elapsed() >= spec.linger
        {
            break "last summary";
        }
        if let Some(max) = spec.max_time
            && started.elapsed() > max
        {
            break "max_seconds";
        }
        if let (Some(limit), Some(t)) = (spec.peer_timeout, last_recorded)
            && last_summary.is_none()
            && t.elapsed() > limit
        {
            break "peer_timeout";
        }
        if last_discovery.is_none_or(|t| t.elapsed() >= DISCOVERY_PERIOD) {
            last_discovery = Some(Instant::now());
            let writers = transport.discovered_writers();
            for w in &writers {
                if !writers_seen.insert(w.guid.clone()) {
                    continue;
                }
                if let Some(t) = topics.get(&w.topic) {
                    if t.type_name != w.type_name {
                        tracing::warn!(
                            topic = %w.topic,
                            "a writer of type {} on a topic recorded as {}: not recorded",
                            w.type_name,
                            t.type_name
                        );
                    } else if !offer_matches(&w.qos, &t.qos) {
                        tracing::warn!(
                            topic = %w.topic,
                            writer = %w.guid,
                            "a writer whose QoS ({:?}, {:?}) does not match the recorder's \
                             subscription ({:?}, {:?}): its samples are not recorded",
                            w.qos.reliability,
                            w.qos.durability,
                            t.qos.reliability,
                            t.qos.durability
                        );
                    }
                    continue;
                }
                if continued
                    .get(&w.topic)
                    .is_some_and(|c| c.type_name != w.type_name)
                {
                    if skipped.insert((w.topic.clone(), w.type_name.clone())) {
                        tracing::warn!(
                            topic = %w.topic,
                            type_name = %w.type_name,
                            "not recorded: the continued bag has this topic with another type"
                        );
                    }
                    continue;
                }
                let Some(definition) = known.get(&w.type_name) else {
                    if skipped.insert((w.topic.clone(), w.type_name.clone())) {
                        tracing::info!(
                            topic = %w.topic,
                            type_name = %w.type_name,
                            "not recorded: no definition of its type is known"
                        );
                    }
                    continue;
                };
                let same: Vec<&DiscoveredWriter> = writers
                    .iter()
                    .filter(|o| o.topic == w.topic && o.type_name == w.type_name)
                    .collect();
                for o in &same {
                    writers_seen.insert(o.guid.clone());
                }
                let qos = requested_qos(&w.type_name, &same);
                let sub = transport.raw_subscription(&w.topic, &w.type_name, &qos)?;
                let bag_spec = sprl_rosbag::TopicSpec {
                    name: w.topic.clone(),
                    type_name: w.type_name.clone(),
                    definition: definition.clone(),
                    offered_qos_profiles: offered_qos_text(
                        &namespace,
                        &w.topic,
                        &w.type_name,
                        &same,
                    ),
                    type_description_hash: known_type_hash(&w.type_name).unwrap_or_default(),
                };
                let old = continued.remove(&w.topic);
                let id = match (bag.as_mut(), &old) {
                    (_, Some(c)) => Some(c.id),
                    (Some(b), None) => Some(b.add(&bag_spec)?),
                    (None, None) => None,
                };
                tracing::info!(topic = %w.topic, type_name = %w.type_name, qos = ?qos, "subscribed");
                topics.insert(
                    w.topic.clone(),
                    Recorded {
                        type_name: w.type_name.clone(),
                        qos: qos.clone(),
                        sub,
                        spec: bag_spec,
                        id,
                        count: old.map_or(0, |c| c.count),
                        gaps: Gaps::default(),
                        largest_backlog: 0,
                    },
                );
            }
        }
        let mut busy = false;
        for (name, t) in topics.iter_mut() {
            let backlog = t.sub.drain();
            t.largest_backlog = t.largest_backlog.max(backlog.len());
            for received in backlog {
                busy = true;
                let RawReceived {
                    sample,
                    source_time_ns,
                    writer,
                    sequence_number,
                } = received;
                let skipped = t.gaps.observe(&writer, sequence_number);
                if skipped > 0 {
                    tracing::warn!(
                        topic = %name,
                        writer = %writer,
                        sequence_number,
                        depth = ?t.qos.history,
                        "{skipped} samples before this one never reached the recorder \
                         (it fell further behind than its subscription's depth): not recorded"
                    );
                }
                let data = without_padding(&t.type_name, &sample.0);
                // A foreign participant changes nothing: what another run (or a user's tool)
                // publishes on the graph's topics is not part of this run's record.
                // The markers carry no run id: they are recorded as they come (with another
                // run in the same namespace they would mix; README, "Looking at a run").
                let has_run_id = t.type_name != MARKER_ARRAY;
                if let Some(run) = &spec.run_id
                    && has_run_id
                    && leading_run_id(&data).as_deref() != Some(run.as_str())
                {
                    foreign += 1;
                    if foreign_topics.insert(name.clone()) {
                        tracing::info!(
                            topic = %name,
                            "messages of another run than {run:?} are not recorded"
                        );
                    }
                    continue;
                }
                if bag.is_none() {
                    let Some(id) = leading_run_id(&data) else {
                        tracing::warn!(
                            topic = %name,
                            len = data.len(),
                            "no run id at the start of the first message: not recorded"
                        );
                        refused += 1;
                        continue;
                    };
                    bag = Some(Bag::create(&Path::new("bags").join(&id), spec)?);
                }
                let Some(b) = bag.as_mut() else { continue };
                let id = match t.id {
                    Some(id) => id,
                    None => {
                        let id = b.add(&t.spec)?;
                        t.id = Some(id);
                        id
                    }
                };
                let log_time = sprl_rosbag::wall_clock_ns().max(b.last_log_time);
                b.last_log_time = log_time;
                let times = MessageTimes {
                    log_time,
                    publish_time: source_time_ns.unwrap_or(log_time),
                };
                match b.writer.write(id, times, &data) {
                    Ok(()) => {
                        t.count += 1;
                        b.dirty = true;
                        last_recorded = Some(Instant::now());
                    }
                    Err(e @ BagError::MissingEncapsulation { .. }) => {
                        refused += 1;
                        tracing::warn!(topic = %name, "message {} not recorded: {e}", t.count);
                        continue;
                    }
                    Err(e) => return Err(b.error()(e)),
                }
                if t.type_name == msg::IterationSummary::ros_type_name()
                    && spec.stop_after_summary
                    && sprl_msgs::decode::<msg::IterationSummary>(&data)
                        .is_ok_and(|s| s.iteration + 1 >= i64::from(s.iterations))
                    && last_summary.is_none()
                {
                    tracing::info!(topic = %name, "the run's last summary; finishing");
                    last_summary = Some(Instant::now());
                }
            }
        }
        if let Some(b) = bag.as_mut()
            && b.dirty
            && b.last_flush.elapsed() >= FLUSH_PERIOD
        {
            b.writer.flush().map_err(b.error())?;
            b.dirty = false;
            b.last_flush = Instant::now();
        }
        if !busy {
            transport::idle();
        }
    };
    let counts: BTreeMap<String, u64> = topics.iter().map(|(n, t)| (n.clone(), t.count)).collect();
    let missed: BTreeMap<String, u64> = topics
        .iter()
        .filter(|(_, t)| t.gaps.missed > 0)
        .map(|(n, t)| (n.clone(), t.gaps.missed))
        .collect();
    let largest_backlog: BTreeMap<String, usize> = topics
        .iter()
        .map(|(n, t)| (n.clone(), t.largest_backlog))
        .collect();
    let path = match bag {
        Some(mut b) => {
            // Topics subscribed to but silent are in the bag too.
            for t in topics.values().filter(|t| t.id.is_none()) {
                b.add(&t.spec)?;
            }
            let path = b.path.clone();
            b.writer.finish().map_err(|source| RecorderError::Bag {
                path: path.clone(),
                source: Box::new(source),
            })?;
            Some(path)
        }
        None => None,
    };
    let report = RecordReport {
        bag: path,
        counts,
        refused,
        foreign,
        missed,
        largest_backlog,
        stopped_by,
    };
    if stopped_by == "max_seconds" {
        log_report(&report);
        return Err(RecorderError::Timeout(spec.max_time.unwrap_or_default()));
    }
    if stopped_by == "peer_timeout" {
        log_report(&report);
        return Err(RecorderError::Silent(spec.peer_timeout.unwrap_or_default()));
    }
    Ok(report)
}

/// Logs where the bag went and how many messages each topic got.
pub fn log_report(report: &RecordReport) {
    let total: u64 = report.counts.values().sum();
    let missed: u64 = report.missed.values().sum();
    match &report.bag {
        Some(b) => tracing::info!(
            bag = %b.display(),
            messages = total,
            refused = report.refused,
            foreign = report.foreign,
            missed,
            stopped_by = report.stopped_by,
            "bag finished"
        ),
        None => tracing::warn!(
            stopped_by = report.stopped_by,
            "nothing arrived; no bag written"
        ),
    }
    for (topic, n) in &report.counts {
        tracing::info!(
            topic = %topic,
            messages = n,
            missed = report.missed.get(topic).copied().unwrap_or(0),
            largest_backlog = report.largest_backlog.get(topic).copied().unwrap_or(0),
            "recorded"
        );
    }
}

/// The whole `recorder` binary: command line, logging, SIGINT/SIGTERM, recording; the exit
/// code reports failure (2 for a bad command line).
pub fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let levels = RosArgs::parse(args.clone())
        .map(|a| a.log_levels)
        .unwrap_or_default();
    crate::shell::init_logging(&levels);
    let spec = match RecorderSpec::from_args(args) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("recorder: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        if let Err(e) = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst)) {
            tracing::error!("recorder: installing the SIGINT/SIGTERM handler: {e}");
            return std::process::ExitCode::FAILURE;
        }
    }
    tracing::info!(
        node = %format!("{}/{}", spec.node.namespace, spec.node.name),
        domain = spec.node.domain_id,
        "starting"
    );
    match record(&spec, &stop) {
        Ok(report) => {
            log_report(&report);
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            tracing::error!("recorder: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_of_a_graph_node_names_the_run() {
        let s = RecorderSpec::from_args(
            "--ros-args -p setting:=gate-precision -p update.iterations:=3 -p seed:=4 \
             -p policy:theta_dim:=3 -r __ns:=/runs/a"
                .split_whitespace(),
        )
        .unwrap();
        assert_eq!(s.run_id.as_deref(), Some("gate-precision-sprl-seed4"));
        assert_eq!(s.node.namespace, "/runs/a");
        assert_eq!(s.node.name, "recorder");
        assert_eq!(s.custom_data[CUSTOM_SEED], "4");
        assert!(s.custom_data[CUSTOM_SETTING].contains("iterations: 3"));
        assert!(s.stop_after_summary);

        let s = RecorderSpec::from_args(
            "--ros-args -p bag:=/tmp/b -p max_seconds:=5 -p stop_after_summary:=false"
                .split_whitespace(),
        )
        .unwrap();
        assert_eq!(s.bag.as_deref(), Some(Path::new("/tmp/b")));
        assert_eq!(s.run_id, None);
        assert!(s.custom_data.is_empty());
        assert_eq!(s.max_time, Some(Duration::from_secs(5)));
        assert!(!s.stop_after_summary);

        for bad in [
            "--ros-args -p bogus:=1",
            "--ros-args -p linger:=-1",
            "--ros-args -p stop_after_summary:=3",
            "stray",
        ] {
            assert!(
                RecorderSpec::from_args(bad.split_whitespace()).is_err(),
                "{bad}"
            );
        }
        let e = RecorderSpec::from_args("--ros-args -p bogus:=1".split_whitespace()).unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
    }

    #[test]
    fn padding_is_removed_only_where_the_message_ends() {
        let m = msg::EpisodeResultBatch {
            run_id: "r".into(),
            iteration: 2,
            episodes: vec![3],
            rewards: vec![1.5],
            successes: vec![true],
            worker: "w".into(),
        };
        let exact = sprl_msgs::encode(&m).unwrap();
        let mut padded = exact.clone();
        padded.resize(exact.len().next_multiple_of(4), 0);
        let t = msg::EpisodeResultBatch::ros_type_name();
        assert_eq!(without_padding(&t, &padded), exact);
        assert_eq!(without_padding(&t, &exact), exact);
        // Not a message of that type: kept as received.
        let junk = vec![0, 1, 0, 0, 9, 9];
        assert_eq!(without_padding(&t, &junk), junk);
        assert_eq!(leading_run_id(&exact).as_deref(), Some("r"));
        assert_eq!(leading_run_id(&[0, 1, 0, 0, 0, 0, 0, 0]), None);
    }

    #[test]
    fn only_the_per_episode_topics_get_the_deep_history() {
        for ty in [
            msg::EpisodeRequestBatch::ros_type_name(),
            msg::EpisodeResultBatch::ros_type_name(),
            msg::EpisodeRetry::ros_type_name(),
        ] {
            assert_eq!(subscription_depth(&ty), PER_EPISODE_DEPTH, "{ty}");
        }
        for ty in [
            msg::ContextBatch::ros_type_name(),
            msg::Policy::ros_type_name(),
            msg::ContextDistribution::ros_type_name(),
            msg::IterationSummary::ros_type_name(),
            msg::Weights::ros_type_name(),
            MARKER_ARRAY.to_string(),
        ] {
            assert_eq!(subscription_depth(&ty), PER_ITERATION_DEPTH, "{ty}");
        }
        let w = DiscoveredWriter {
            guid: "g".into(),
            topic: "/sprl/markers".into(),
            type_name: MARKER_ARRAY.into(),
            qos: transport::latched_qos(),
        };
        assert_eq!(
            requested_qos(MARKER_ARRAY, &[&w]).history,
            History::KeepLast {
                depth: PER_ITERATION_DEPTH
            }
        );
    }

    #[test]
    fn gaps_in_a_writers_sequence_numbers_are_counted() {
        let mut g = Gaps::default();
        // A writer's first sample may come late (a volatile writer matched mid-run).
        assert_eq!(g.observe("a", 7), 0);
        assert_eq!(g.observe("a", 8), 0);
        assert_eq!(g.observe("b", 1), 0);
        assert_eq!(g.observe("a", 12), 3);
        // A repeat or an older sample is no gap and does not move the expectation back.
        assert_eq!(g.observe("a", 10), 0);
        assert_eq!(g.observe("a", 13), 0);
        assert_eq!(g.observe("b", 3), 1);
        assert_eq!(g.missed, 4);
    }

    /// What the recorder's bound and its loss count rest on, over DDS (domain 153): rustdds
    /// keeps only the last `depth` samples of a topic that the reader has not taken (so a
    /// topic's cache holds at most that many, whatever the writer sends), and the ones it
    /// dropped show as gaps in the writer's sequence numbers.
    #[test]
    fn a_subscription_keeps_its_depth_of_untaken_samples_and_the_dropped_show_as_gaps() {
        let node = |name: &str| NodeSpec {
            name: name.into(),
            namespace: "/recorder_depth_test".into(),
            remaps: Vec::new(),
            domain_id: 153,
            parameters: Vec::new(),
            parameter_check: None,
        };
        let ty = msg::Policy::ros_type_name();
        let mut writer_side = Transport::new(node("writer")).expect("writer node");
        let mut reader_side = Transport::new(node("reader")).expect("reader node");
        let pubr = writer_side
            .raw_publisher(
                "policy_depth",
                &ty,
                &transport::per_episode_qos(),
                transport::CdrByteOrder::Little,
            )
            .expect("publisher");
        let w = DiscoveredWriter {
            guid: "g".into(),
            topic: "/recorder_depth_test/policy_depth".into(),
            type_name: ty.clone(),
            qos: transport::per_episode_qos(),
        };
        let sub = reader_side
            .raw_subscription("policy_depth", &ty, &requested_qos(&ty, &[&w]))
            .expect("subscription");
        assert!(pubr.wait_for_subscriptions(1, Duration::from_secs(20)));
        // 2 KB samples, as large as a policy.
        let sample = |i: u32| {
            let mut b = vec![0x00, 0x01, 0x00, 0x00];
            b.extend(i.to_le_bytes());
            b.resize(2000, 7);
            transport::RawSample(b)
        };
        let mut gaps = Gaps::default();
        let take = |gaps: &mut Gaps| -> Vec<u32> {
            sub.drain()
                .into_iter()
                .map(|r| {
                    gaps.observe(&r.writer, r.sequence_number);
                    u32::from_le_bytes(r.sample.0[4..8].try_into().expect("4 bytes"))
                })
                .collect()
        };
        // The first sample is taken at once, as the recorder does.
        pubr.publish(sample(0)).expect("publish");
        let start = Instant::now();
        let mut first = Vec::new();
        while first.is_empty() && start.elapsed() < Duration::from_secs(10) {
            first = take(&mut gaps);
            std::thread::sleep(Duration::from_millis(10));
        }
        assert_eq!(first, vec![0]);
        // Then 3 x depth samples that nobody takes until all are acknowledged.
        let n = 3 * PER_ITERATION_DEPTH as u32;
        for i in 1..=n {
            pubr.publish(sample(i)).expect("publish");
        }
        assert!(
            pubr.wait_for_acknowledgments(Duration::from_secs(20))
                .expect("acknowledgments")
        );
        let kept = take(&mut gaps);
        // rustdds evicts at every 8th sample of this size (and every 4 s): between depth and
        // depth + 8 are left, the newest, in order.
        assert!(
            (PER_ITERATION_DEPTH..=PER_ITERATION_DEPTH + 8).contains(&kept.len()),
            "{} kept",
            kept.len()
        );
        let expected: Vec<u32> = (n + 1 - kept.len() as u32..=n).collect();
        assert_eq!(kept, expected);
        assert_eq!(gaps.missed, u64::from(n) - kept.len() as u64);
    }

    #[test]
    fn graph_topics_get_the_graphs_qos() {
        let t = msg::Policy::ros_type_name();
        assert_eq!(
            graph_delivery("/sprl", "/sprl/policy", &t),
            Some(Delivery::Latched)
        );
        assert_eq!(graph_delivery("/x", "/sprl/policy", &t), None);
        assert_eq!(
            graph_delivery(
                "/sprl",
                "/sprl/episode_requests",
                &msg::EpisodeRequestBatch::ros_type_name()
            ),
            Some(Delivery::PerEpisode)
        );
        let w = DiscoveredWriter {
            guid: "g".into(),
            topic: "/other/policy".into(),
            type_name: t.clone(),
            qos: transport::latched_qos(),
        };
        let text = offered_qos_text("/sprl", "/other/policy", &t, &[&w]);
        assert!(text.contains("history: unknown"), "{text}");
        assert!(text.contains("durability: transient_local"), "{text}");
        let q = requested_qos(&t, &[&w]);
        assert_eq!(q.durability, Durability::TransientLocal);
        assert!(offer_matches(&w.qos, &q));
        assert!(!offer_matches(&transport::per_episode_qos(), &q));
        assert!(offer_matches(&w.qos, &transport::per_episode_qos()));
        assert_eq!(
            offered_qos_text("/sprl", "/sprl/policy", &t, &[&w]),
            offered_qos(Delivery::Latched)
        );
    }
}
