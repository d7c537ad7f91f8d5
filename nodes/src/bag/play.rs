//! `sprl bag play`: republishes a recorded bag over DDS, as `ros2 bag play` does.
//!
//! Every message goes out as its recorded CDR bytes (never decoded and re-encoded) on its
//! recorded topic with its recorded type name, through a raw publisher per topic
//! ([`crate::transport::RawPub`]) whose QoS is the recorded one: the channel's
//! `offered_qos_profiles` (reliability, durability, history depth, deadline, lifespan,
//! liveliness lease). The messages keep their recorded relative timing (log times), scaled by
//! `1 / rate`, across all files of the bag.
//!
//! With several recorded profiles per topic (several publishers), the player offers what all of
//! them offered, as rosbag2 does: reliable only if every one was reliable, transient-local only
//! if every one was, the deepest history. A profile without a usable depth (`system_default`,
//! `unknown`, depth 0: e.g. a writer found by DDS discovery, which does not carry the history)
//! gets [`DEFAULT_DEPTH`](crate::bag::qos::DEFAULT_DEPTH) ([`crate::bag::qos::recorded_qos`]).
//!
//! Each pass streams the bag's files in order, one chunk at a time
//! ([`BagInfo::stream_messages`]); only a bag whose files are not in log-time order is held in
//! memory and sorted (stably), as the first pass over it finds.
//!
//! The first sample of each topic goes out alone, as from every raw publisher
//! ([`RawPub::publish`](crate::transport::RawPub::publish)): the player waits until every
//! matched subscription acknowledged it before the next message. A Cyclone DDS reader that has
//! not yet had a heartbeat of a RustDDS writer lost a block of samples at the start of a burst
//! for good without it (the writer saw them acknowledged): 8 of 24 replays of a 1200-result
//! bag, 6 to 20 results from about the 10th on, under load.
//!
//! No sample is replaced before the readers have it: a reliable keep-last-`N` topic waits for
//! every matched subscription's acknowledgments (at most [`REPLACE_ACK_TIMEOUT`]) before the
//! sample that would replace one of its `N` unacknowledged ones ([`AckWindow`]). So a slow
//! reader (an rclpy subscriber under load) receives every recorded sample of the keep-last-1
//! topics (summary, policy, context distribution) at any `--rate`; when the readers do not
//! acknowledge in time the topic is listed in the report and no longer paced.
//!
//! With a namespace, topics recorded under the graph's namespace `/sprl` are republished under
//! that namespace instead (`/sprl/policy` becomes `/run2/policy`, which a graph started with
//! `-r __ns:=/run2` subscribes to); topics outside `/sprl` keep their names.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ros2_client::QosProfile;
use ros2_client::qos::Reliability;
use sprl_rosbag::{BagError, BagInfo};

use crate::bag::ack_window::AckWindow;
use crate::bag::qos::recorded_qos;
use crate::names::{self, NameError};
use crate::transport::{
    CdrByteOrder, DEFAULT_NAMESPACE, NodeSpec, RawPub, RawSample, Transport, TransportError,
};

/// How long the player waits, after the last message, for reliable subscriptions to
/// acknowledge everything.
const ACK_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the player waits, before a sample that would replace an unacknowledged one in a
/// keep-last history ([`AckWindow`]), for the matched readers' acknowledgments.
pub const REPLACE_ACK_TIMEOUT: Duration = Duration::from_secs(5);
/// How long the writers stay after the last sample and its acknowledgments.
const LINGER: Duration = Duration::from_secs(1);

/// The node name of the player.
pub const NODE_NAME: &str = "bag_play";

/// What to play and how.
#[derive(Debug, Clone)]
pub struct PlayOptions {
    /// Time scale: 2 plays twice as fast, 0.5 at half speed. Positive and finite.
    pub rate: f64,
    /// Only these topics (recorded names, or names relative to `/sprl`); `None`: all.
    pub topics: Option<Vec<String>>,
    /// Start again from the first message after the last, until stopped.
    pub looped: bool,
    /// Republish the topics recorded under `/sprl` under this namespace instead.
    pub namespace: Option<String>,
    /// The DDS domain.
    pub domain_id: u16,
    /// Before the first message, wait until every publisher has this many matched
    /// subscriptions (0: do not wait).
    pub wait_for_subscribers: usize,
    /// The longest that wait may take.
    pub wait_timeout: Duration,
    /// Then wait this long before the first message (so that the subscriptions, too, have
    /// matched the new publishers: a sample replaced in a shallow history before a
    /// subscription matched is never delivered to it).
    pub delay: Duration,
    /// Set (e.g. by a signal handler) to stop playing at the next message.
    pub stop: Arc<AtomicBool>,
}

impl PlayOptions {
    /// Rate 1, all topics, once, recorded names, `ROS_DOMAIN_ID`'s domain given as `domain_id`.
    pub fn new(domain_id: u16) -> Self {
        Self {
            rate: 1.0,
            topics: None,
            looped: false,
            namespace: None,
            domain_id,
            wait_for_subscribers: 0,
            wait_timeout: Duration::from_secs(10),
            delay: Duration::ZERO,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// Why a bag could not be played.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    /// The time scale is not a positive finite number.
    #[error("--rate {0}: the time scale must be a positive finite number")]
    Rate(f64),
    /// Topics asked for that the bag does not hold.
    #[error(
        "{bag}: no topic {} in this bag; its topics are: {}",
        unknown.join(", "),
        available.join(", ")
    )]
    UnknownTopics {
        /// The bag.
        bag: PathBuf,
        /// The names asked for that are not there.
        unknown: Vec<String>,
        /// The bag's topics.
        available: Vec<String>,
    },
    /// The bag could not be read.
    #[error("{bag}: {source}")]
    Bag {
        /// The bag.
        bag: PathBuf,
        /// The cause.
        source: Box<BagError>,
    },
    /// The bag is damaged: nothing is played.
    #[error("{bag}: {source} (run `sprl bag recover {}` first)", bag.display())]
    Damaged {
        /// The bag.
        bag: PathBuf,
        /// The first damage, with its file and byte offset.
        source: Box<BagError>,
    },
    /// A topic's recorded QoS cannot be read.
    #[error("{bag}: {source}")]
    Qos {
        /// The bag.
        bag: PathBuf,
        /// What is wrong, naming the topic.
        source: Box<BagError>,
    },
    /// A topic is not recorded as CDR.
    #[error("{bag}: topic {topic} is recorded as {format:?}, not cdr: cannot republish it raw")]
    NotCdr {
        /// The bag.
        bag: PathBuf,
        /// The topic.
        topic: String,
        /// Its serialization format.
        format: String,
    },
    /// A message does not start with a plain CDR encapsulation header.
    #[error(
        "{bag}: topic {topic}, message {index} (log time {log_time} ns): starts with {head:02x?}, \
         not a CDR encapsulation header (00 00 or 00 01)"
    )]
    Header {
        /// The bag.
        bag: PathBuf,
        /// The topic.
        topic: String,
        /// Its index on the topic (0-based, in bag order).
        index: u64,
        /// Its log time.
        log_time: u64,
        /// Its first bytes.
        head: Vec<u8>,
    },
    /// The selected topics hold no messages.
    #[error("{bag}: no messages on the selected topics ({})", topics.join(", "))]
    Empty {
        /// The bag.
        bag: PathBuf,
        /// The selected topics.
        topics: Vec<String>,
    },
    /// `--namespace` is not an absolute ROS namespace.
    #[error("--namespace: {0}")]
    Namespace(NameError),
    /// DDS.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Not enough subscribers matched in time.
    #[error("{topic}: {found} of {wanted} subscriptions matched within {timeout:?}")]
    NoSubscribers {
        /// The published topic.
        topic: String,
        /// Matched.
        found: usize,
        /// Wanted.
        wanted: usize,
        /// The wait.
        timeout: Duration,
    },
}

/// What was played.
#[derive(Debug, Clone, Default)]
pub struct PlayReport {
    /// Messages published per published topic name.
    pub published: BTreeMap<String, u64>,
    /// Passes through the bag begun (1 without `--loop`).
    pub passes: u64,
    /// Last minus first log time of the played messages.
    pub recorded_span: Duration,
    /// Wall time from the first message to the end of the last pass.
    pub wall: Duration,
    /// Stopped by [`PlayOptions::stop`] before the end.
    pub interrupted: bool,
    /// Publishers whose reliable subscriptions did not acknowledge everything in time.
    pub unacknowledged: Vec<String>,
}

impl fmt::Display for PlayReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let total: u64 = self.published.values().sum();
        writeln!(
            f,
            "published {total} messages in {:.3} s ({} pass(es) of a {:.3} s recording){}",
            self.wall.as_secs_f64(),
            self.passes,
            self.recorded_span.as_secs_f64(),
            if self.interrupted {
                "; interrupted"
            } else {
                ""
            }
        )?;
        for (topic, n) in &self.published {
            writeln!(f, "  {topic}: {n}")?;
        }
        for topic in &self.unacknowledged {
            writeln!(f, "  {topic}: not every sample was acknowledged")?;
        }
        Ok(())
    }
}

/// One recorded topic to play.
#[derive(Debug)]
struct PlayTopic {
    recorded: String,
    published: String,
    type_name: String,
    qos: QosProfile,
    order: Option<CdrByteOrder>,
}

/// One message to play.
#[derive(Debug)]
struct PlayMessage {
    log_time: u64,
    topic: usize,
    data: Vec<u8>,
}

/// The name `recorded` is republished under, with `namespace` in place of `/sprl`.
pub fn published_name(recorded: &str, namespace: Option<&str>) -> String {
    let Some(ns) = namespace else {
        return recorded.to_string();
    };
    match recorded
        .strip_prefix(DEFAULT_NAMESPACE)
        .and_then(|rest| rest.strip_prefix('/'))
    {
        Some(rest) if ns == "/" => format!("/{rest}"),
        Some(rest) => format!("{ns}/{rest}"),
        None => recorded.to_string(),
    }
}

/// Plays the bag at `bag` with `options` (see the module documentation). Reads and checks the
/// whole bag before the first message goes out.
pub fn play(bag: &Path, options: &PlayOptions) -> Result<PlayReport, PlayError> {
    if !(options.rate > 0.0) || !options.rate.is_finite() {
        return Err(PlayError::Rate(options.rate));
    }
    if let Some(ns) = &options.namespace {
        names::check_namespace(ns).map_err(PlayError::Namespace)?;
    }
    let bag_path = bag.to_path_buf();
    let bag_error = |source| PlayError::Bag {
        bag: bag_path.clone(),
        source: Box::new(source),
    };
    // The chosen topics by their recorded names (relative ones under `/sprl`).
    let resolved: Option<Vec<String>> = options.topics.as_ref().map(|wanted| {
        wanted
            .iter()
            .map(|w| {
                if w.starts_with('/') {
                    w.clone()
                } else {
                    format!("{DEFAULT_NAMESPACE}/{w}")
                }
            })
            .collect()
    });
    let (info, seen) = first_pass(bag, resolved.as_deref()).map_err(bag_error)?;
    info.check().map_err(|source| PlayError::Damaged {
        bag: bag_path.clone(),
        source: Box::new(source),
    })?;
    for p in &info.problems {
        tracing::warn!(bag = %bag.display(), "{p}");
    }

    let available: Vec<String> = info.topics.iter().map(|t| t.name.clone()).collect();
    let selected: Vec<String> = match (&options.topics, resolved) {
        (Some(wanted), Some(resolved)) => {
            let unknown: Vec<String> = wanted
                .iter()
                .zip(&resolved)
                .filter(|(_, r)| !available.contains(r))
                .map(|(w, _)| w.clone())
                .collect();
            if !unknown.is_empty() {
                return Err(PlayError::UnknownTopics {
                    bag: bag_path,
                    unknown,
                    available,
                });
            }
            resolved
        }
        _ => available.clone(),
    };

    let mut topics: Vec<PlayTopic> = Vec::new();
    let mut index_of: BTreeMap<String, usize> = BTreeMap::new();
    for t in info.topics.iter().filter(|t| selected.contains(&t.name)) {
        if t.serialization_format != sprl_rosbag::MESSAGE_ENCODING {
            return Err(PlayError::NotCdr {
                bag: bag_path,
                topic: t.name.clone(),
                format: t.serialization_format.clone(),
            });
        }
        let qos =
            recorded_qos(&t.name, &t.offered_qos_profiles).map_err(|source| PlayError::Qos {
                bag: bag_path.clone(),
                source: Box::new(source),
            })?;
        index_of.insert(t.name.clone(), topics.len());
        topics.push(PlayTopic {
            recorded: t.name.clone(),
            published: published_name(&t.name, options.namespace.as_deref()),
            type_name: t.type_name.clone(),
            qos,
            order: None,
        });
    }

    let Survey { first, last, held } = survey(bag, seen, &index_of, &mut topics, selected)?;

    let namespace = options
        .namespace
        .clone()
        .unwrap_or_else(|| DEFAULT_NAMESPACE.to_string());
    let mut transport = Transport::new(NodeSpec {
        name: NODE_NAME.to_string(),
        namespace,
        remaps: Vec::new(),
        domain_id: options.domain_id,
        parameters: Vec::new(),
        parameter_check: None,
    })?;
    let mut publishers: Vec<Option<RawPub>> = Vec::new();
    for t in &topics {
        let Some(order) = t.order else {
            tracing::info!(topic = %t.recorded, "no messages recorded; not published");
            publishers.push(None);
            continue;
        };
        let p = transport.raw_publisher(&t.published, &t.type_name, &t.qos, order)?;
        tracing::info!(
            topic = %t.published,
            recorded = %t.recorded,
            type_name = %t.type_name,
            qos = ?t.qos,
            "publishing"
        );
        publishers.push(Some(p));
    }
    if options.wait_for_subscribers > 0 {
        let start = Instant::now();
        for p in publishers.iter().flatten() {
            let left = options.wait_timeout.saturating_sub(start.elapsed());
            if !p.wait_for_subscriptions(options.wait_for_subscribers, left) {
                return Err(PlayError::NoSubscribers {
                    topic: p.topic().to_string(),
                    found: p.subscription_count(),
                    wanted: options.wait_for_subscribers,
                    timeout: options.wait_timeout,
                });
            }
        }
    }

    if !sleep_until(Instant::now() + options.delay, &options.stop) {
        return Ok(PlayReport {
            interrupted: true,
            ..PlayReport::default()
        });
    }

    let mut report = PlayReport {
        recorded_span: Duration::from_nanos(last - first),
        ..PlayReport::default()
    };
    let started = Instant::now();
    // Per topic: the samples its keep-last history holds unacknowledged.
    let mut windows: Vec<AckWindow> = topics.iter().map(|t| AckWindow::for_qos(&t.qos)).collect();
    loop {
        report.passes += 1;
        let pass_start = Instant::now();
        let mut failed = None;
        // Publishes one message at its time; `Break` once stopped or failed.
        let mut send = |topic: usize, log_time: u64, data: &[u8]| -> ControlFlow<()> {
            let offset = Duration::from_secs_f64((log_time - first) as f64 / 1e9 / options.rate);
            if !sleep_until(pass_start + offset, &options.stop) {
                report.interrupted = true;
                return ControlFlow::Break(());
            }
            let (Some(p), t) = (&publishers[topic], &topics[topic]) else {
                return ControlFlow::Continue(());
            };
            let window = &mut windows[topic];
            let sent = (|| {
                if window.must_wait() {
                    if p.wait_for_acknowledgments(REPLACE_ACK_TIMEOUT)? {
                        window.acknowledged();
                    } else {
                        tracing::warn!(
                            topic = %p.topic(),
                            "samples not acknowledged within {REPLACE_ACK_TIMEOUT:?}; \
                             no longer waiting for them on this topic"
                        );
                        window.give_up();
                        report.unacknowledged.push(p.topic().to_string());
                    }
                }
                p.publish(RawSample(data.to_vec()))?;
                window.published();
                *report.published.entry(t.published.clone()).or_default() += 1;
                Ok::<(), TransportError>(())
            })();
            match sent {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => {
                    failed = Some(e);
                    ControlFlow::Break(())
                }
            }
        };
        match &held {
            Some(messages) => {
                for m in messages {
                    if send(m.topic, m.log_time, &m.data).is_break() {
                        break;
                    }
                }
            }
            None => {
                // A `Break` comes with `report.interrupted` or `failed` set.
                let _ = BagInfo::stream_messages(bag, |m| match index_of.get(m.topic) {
                    Some(&topic) => send(topic, m.log_time, m.data),
                    None => ControlFlow::Continue(()),
                })
                .map_err(bag_error)?;
            }
        }
        if let Some(e) = failed {
            return Err(e.into());
        }
        if report.interrupted || !options.looped || options.stop.load(Ordering::SeqCst) {
            report.interrupted |= options.stop.load(Ordering::SeqCst);
            break;
        }
    }
    report.wall = started.elapsed();
    for (p, t) in publishers.iter().zip(&topics) {
        let Some(p) = p else { continue };
        if matches!(t.qos.reliability, Reliability::Reliable { .. })
            && !report.unacknowledged.iter().any(|u| u == p.topic())
            && !p.wait_for_acknowledgments(ACK_TIMEOUT)?
        {
            tracing::warn!(topic = %p.topic(), "not every sample acknowledged within {ACK_TIMEOUT:?}");
            report.unacknowledged.push(p.topic().to_string());
        }
    }
    // RustDDS may report a sample acknowledged before every matched reader has it (seen: the
    // last summary of a played bag missing at a subscriber); let reliable delivery finish
    // before the writers go away, as the graph's nodes do.
    if !report.interrupted {
        std::thread::sleep(LINGER);
    }
    Ok(report)
}

/// What the first pass over a bag found for the selected topics.
#[derive(Debug)]
struct Survey {
    /// First log time.
    first: u64,
    /// Last log time.
    last: u64,
    /// The messages in log-time order when the files do not give them so (else each pass
    /// streams them).
    held: Option<Vec<PlayMessage>>,
}

/// What the first pass over a bag saw of the messages of the chosen topics, in file order.
#[derive(Debug)]
struct Seen {
    /// Each topic's byte order (of its first message).
    orders: BTreeMap<String, CdrByteOrder>,
    /// Each topic's messages so far.
    counts: BTreeMap<String, u64>,
    /// The first message whose encapsulation header is missing or differs from its topic's:
    /// topic, index on the topic, log time, first bytes. Nothing after it is looked at.
    bad: Option<(String, u64, u64, Vec<u8>)>,
    /// First and last log time.
    span: Option<(u64, u64)>,
    /// Whether the log times never decrease.
    in_order: bool,
}

impl Seen {
    /// Takes the next message of a chosen topic.
    fn add(&mut self, m: &sprl_rosbag::BagMessage<'_>) {
        if self.bad.is_some() {
            return;
        }
        let count = self.counts.entry(m.topic.to_string()).or_default();
        let order = CdrByteOrder::of(m.data).filter(|_| m.data.len() >= 4);
        let known = self.orders.get(m.topic).copied();
        match order {
            Some(o) if known.is_none_or(|k| k == o) => {
                self.orders.insert(m.topic.to_string(), o);
            }
            _ => {
                let head = m.data.iter().take(4).copied().collect();
                self.bad = Some((m.topic.to_string(), *count, m.log_time, head));
                return;
            }
        }
        *count += 1;
        self.span = Some(match self.span {
            None => (m.log_time, m.log_time),
            Some((first, last)) => {
                self.in_order &= m.log_time >= last;
                (first.min(m.log_time), last.max(m.log_time))
            }
        });
    }
}

/// Reads the bag once ([`BagInfo::read_with_messages`]): its summary, and what [`Seen`] needs
/// of the messages of `chosen` (every topic if `None`).
fn first_pass(bag: &Path, chosen: Option<&[String]>) -> Result<(BagInfo, Seen), BagError> {
    let mut seen = Seen {
        orders: BTreeMap::new(),
        counts: BTreeMap::new(),
        bad: None,
        span: None,
        in_order: true,
    };
    let info = BagInfo::read_with_messages(bag, |m| {
        if chosen.is_none_or(|c| c.iter().any(|t| t == m.topic)) {
            seen.add(&m);
        }
    })?;
    Ok((info, seen))
}

/// From what the first pass saw: the header error if any, each topic's byte order, the time
/// span, and, if the files do not give the messages in log-time order, the messages read
/// into memory and sorted stably by log time.
fn survey(
    bag: &Path,
    seen: Seen,
    index_of: &BTreeMap<String, usize>,
    topics: &mut [PlayTopic],
    selected: Vec<String>,
) -> Result<Survey, PlayError> {
    let bag_path = bag.to_path_buf();
    let bag_error = |source| PlayError::Bag {
        bag: bag_path.clone(),
        source: Box::new(source),
    };
    if let Some((topic, index, log_time, head)) = seen.bad {
        return Err(PlayError::Header {
            bag: bag_path,
            topic,
            index,
            log_time,
            head,
        });
    }
    for t in topics.iter_mut() {
        t.order = seen.orders.get(&t.recorded).copied();
    }
    let Some((first, last)) = seen.span else {
        return Err(PlayError::Empty {
            bag: bag_path,
            topics: selected,
        });
    };
    let in_order = seen.in_order;
    let held = if in_order {
        None
    } else {
        // Split files or merged recordings out of log-time order: sort (stably).
        tracing::info!(
            bag = %bag.display(),
            "messages are not in log-time order across the files; playing them sorted from memory"
        );
        let mut messages = Vec::new();
        let _ = BagInfo::stream_messages(bag, |m| {
            if let Some(&topic) = index_of.get(m.topic) {
                messages.push(PlayMessage {
                    log_time: m.log_time,
                    topic,
                    data: m.data.to_vec(),
                });
            }
            ControlFlow::Continue(())
        })
        .map_err(bag_error)?;
        messages.sort_by_key(|m| m.log_time);
        Some(messages)
    };
    Ok(Survey { first, last, held })
}

/// Sleeps until `deadline` in short steps; false if `stop` was set meanwhile.
fn sleep_until(deadline: Instant, stop: &AtomicBool) -> bool {
    loop {
        if stop.load(Ordering::SeqCst) {
            return false;
        }
        let now = Instant::now();
        if now >= deadline {
            return true;
        }
        std::thread::sleep((deadline - now).min(Duration::from_millis(50)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-topic bag in a fresh directory whose messages have `log_times`, in this order
    /// (each message: a CDR header, its log time and its index, little-endian), each file at
    /// most `max_file_size` bytes; returns its directory.
    fn bag_with_times(name: &str, log_times: &[u64], max_file_size: Option<u64>) -> PathBuf {
        bag_with(name, log_times, max_file_size, &|_| [0, 1, 0, 0])
    }

    /// [`bag_with_times`], message `k` starting with the encapsulation header `head(k)`.
    fn bag_with(
        name: &str,
        log_times: &[u64],
        max_file_size: Option<u64>,
        head: &dyn Fn(usize) -> [u8; 4],
    ) -> PathBuf {
        use sprl_rosbag::{BagWriter, BagWriterOptions, MessageTimes, TopicSpec, qos};
        let dir = std::env::temp_dir().join(format!("sprl-play-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut w = BagWriter::create(
            &dir,
            BagWriterOptions {
                chunk_size: 256,
                max_file_size,
                ..BagWriterOptions::default()
            },
        )
        .unwrap();
        let id = w
            .add_topic(TopicSpec {
                name: "/sprl/x".into(),
                type_name: "sprl_msgs/msg/X".into(),
                definition: "uint64 t\n".into(),
                offered_qos_profiles: qos::offered_qos_yaml(&[qos::QosProfile::keep_last(
                    10,
                    qos::Reliability::Reliable,
                    qos::Durability::Volatile,
                )]),
                type_description_hash: String::new(),
            })
            .unwrap();
        for (k, &t) in log_times.iter().enumerate() {
            let mut data = head(k).to_vec();
            data.extend_from_slice(&t.to_le_bytes());
            data.extend_from_slice(&(k as u64).to_le_bytes());
            let times = MessageTimes {
                log_time: t,
                publish_time: t,
            };
            w.write(id, times, &data).unwrap();
        }
        w.finish().unwrap();
        dir
    }

    fn surveyed(bag: &Path) -> Result<(Survey, Vec<PlayTopic>), PlayError> {
        let mut topics = vec![PlayTopic {
            recorded: "/sprl/x".into(),
            published: "/sprl/x".into(),
            type_name: "sprl_msgs/msg/X".into(),
            qos: crate::transport::per_episode_qos(),
            order: None,
        }];
        let index_of = BTreeMap::from([("/sprl/x".to_string(), 0)]);
        let chosen = vec!["/sprl/x".to_string()];
        let (_, seen) = first_pass(bag, Some(&chosen)).unwrap();
        let s = survey(bag, seen, &index_of, &mut topics, chosen)?;
        Ok((s, topics))
    }

    #[test]
    fn a_bag_in_log_time_order_is_streamed_and_one_out_of_order_is_sorted_in_memory() {
        let times: Vec<u64> = (1..=200).map(|i| 1_000 * i).collect();
        let bag = bag_with_times("ordered", &times, Some(1024));
        let files = std::fs::read_dir(&bag).unwrap().count();
        assert!(files >= 3, "{files} entries in {}", bag.display());
        let (s, topics) = surveyed(&bag).unwrap();
        assert_eq!((s.first, s.last), (1_000, 200_000));
        assert!(s.held.is_none(), "an ordered bag is streamed");
        assert_eq!(topics[0].order, Some(CdrByteOrder::Little));

        // Later files earlier than the first one, and a second message at an existing time.
        let mut shuffled: Vec<u64> = (101..=200).chain(1..=100).map(|i| 1_000 * i).collect();
        shuffled.insert(150, 1_000 * 50);
        let bag = bag_with_times("unordered", &shuffled, Some(1024));
        let (s, _) = surveyed(&bag).unwrap();
        assert_eq!((s.first, s.last), (1_000, 200_000));
        let held = s.held.expect("an unordered bag is held and sorted");
        let got: Vec<u64> = held.iter().map(|m| m.log_time).collect();
        let mut want = shuffled.clone();
        want.sort();
        assert_eq!(got, want);
        assert!(
            held.iter()
                .all(|m| m.data[4..12] == m.log_time.to_le_bytes())
        );
        // Stable: the two messages at t = 50 000 keep their file order (written as messages
        // 149 and 150, counting from 0).
        let written = |m: &PlayMessage| u64::from_le_bytes(m.data[12..20].try_into().unwrap());
        let at_50: Vec<u64> = held
            .iter()
            .filter(|m| m.log_time == 50_000)
            .map(written)
            .collect();
        assert_eq!(at_50, [149, 150]);

        let e = surveyed(&bag_with_times("empty", &[], None)).unwrap_err();
        assert!(matches!(e, PlayError::Empty { .. }), "{e}");
    }

    #[test]
    fn a_topic_whose_byte_order_changes_is_refused_naming_the_message() {
        // Messages 0 to 2 little-endian, 3 on big-endian: named by its index and log time.
        let heads = |k: usize| if k < 3 { [0, 1, 0, 0] } else { [0, 0, 0, 0] };
        let bag = bag_with("byte-order", &[10, 20, 30, 40, 50], None, &heads);
        match surveyed(&bag).unwrap_err() {
            PlayError::Header {
                topic,
                index,
                log_time,
                head,
                ..
            } => assert_eq!(
                (topic.as_str(), index, log_time, head),
                ("/sprl/x", 3, 40, vec![0; 4])
            ),
            e => panic!("{e}"),
        }
    }

    #[test]
    fn names_move_to_the_namespace() {
        assert_eq!(published_name("/sprl/policy", None), "/sprl/policy");
        assert_eq!(
            published_name("/sprl/policy", Some("/run2")),
            "/run2/policy"
        );
        assert_eq!(published_name("/sprl/policy", Some("/")), "/policy");
        assert_eq!(published_name("/tools/x", Some("/run2")), "/tools/x");
        assert_eq!(published_name("/sprlx/y", Some("/run2")), "/sprlx/y");
    }
}
