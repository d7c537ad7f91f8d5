//! Pre-serialized samples: publishers and subscriptions of any topic as its CDR bytes, through
//! rustdds directly (ros2-client's typed publishers and subscriptions encode and decode on
//! their own); the node makes them ([`Transport::raw_publisher`], [`Transport::raw_subscription`]).
//!
//! [`Transport::raw_publisher`]: super::Transport::raw_publisher
//! [`Transport::raw_subscription`]: super::Transport::raw_subscription

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds;

use super::error::TransportError;
use super::sample::{CdrByteOrder, RawAdapter, RawBigEndian, RawLittleEndian, RawSample};

/// How long a publisher waits for the acknowledgments of its first sample ([`RawPub::publish`]).
pub const FIRST_ACK_TIMEOUT: Duration = Duration::from_secs(5);

/// How many times a reliable publish that finds the send window full is retried (each waits
/// [`PUBLISH_WAIT`](super::topics::PUBLISH_WAIT)) before it counts as failed.
pub(super) const PUBLISH_ATTEMPTS: usize = 50;

/// The capacity of a rustdds 0.15.1 writer's status channel (`dds/pubsub.rs:483`,
/// `sync_status_channel(4)`). A full channel drops the newest event without a word
/// (`dds/statusevents.rs:138`), and each `PublicationMatched` event carries the count at its
/// time: a writer that matches more readers than that before they are taken reports the
/// fourth's count for ever (the discovery waits that ended with "matched 4 of 5 compatible
/// readers" and "4 of 6").
pub const WRITER_STATUS_CAPACITY: usize = 4;

/// A publisher of pre-serialized samples (see [`RawSample`]) that knows its topic.
pub struct RawPub {
    writer: RawWriter,
    topic: String,
    order: CdrByteOrder,
    matched: std::cell::Cell<i32>,
    /// Whether the writer's status channel was found full ([`WRITER_STATUS_CAPACITY`]), so
    /// that match events may have been dropped and `matched` is only a lower bound.
    missed_events: std::cell::Cell<bool>,
    /// Whether the first sample is still to be published (and acknowledged alone).
    first: std::cell::Cell<bool>,
}

pub(super) enum RawWriter {
    Little(rustdds::no_key::DataWriter<RawSample, RawLittleEndian>),
    Big(rustdds::no_key::DataWriter<RawSample, RawBigEndian>),
}

impl std::fmt::Debug for RawPub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawPub")
            .field("topic", &self.topic)
            .field("order", &self.order)
            .finish()
    }
}

impl RawPub {
    /// A publisher of `writer` on the resolved `topic`, of samples in `order`.
    pub(super) fn new(writer: RawWriter, topic: String, order: CdrByteOrder) -> RawPub {
        RawPub {
            writer,
            topic,
            order,
            matched: std::cell::Cell::new(0),
            missed_events: std::cell::Cell::new(false),
            first: std::cell::Cell::new(true),
        }
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Matched subscriptions (of any participant), from the writer's status events: a lower
    /// bound where [`RawPub::may_have_missed_matches`].
    pub fn subscription_count(&self) -> usize {
        use rustdds::{DataWriterStatus, StatusEvented};
        let mut events = 0;
        loop {
            let status = match &self.writer {
                RawWriter::Little(w) => w.try_recv_status(),
                RawWriter::Big(w) => w.try_recv_status(),
            };
            match status {
                Some(DataWriterStatus::PublicationMatched { current, .. }) => {
                    events += 1;
                    self.matched.set(current.count());
                }
                Some(_) => events += 1,
                None => break,
            }
        }
        if events >= WRITER_STATUS_CAPACITY {
            self.missed_events.set(true);
        }
        self.matched.get().max(0) as usize
    }

    /// Whether the writer's status channel has been found full: rustdds then drops the newest
    /// events, so a writer that matched five readers at once may have told of four, and
    /// [`RawPub::subscription_count`] stays below the truth for good.
    pub fn may_have_missed_matches(&self) -> bool {
        self.missed_events.get()
    }

    /// [`RawPub::subscription_count`] and [`RawPub::may_have_missed_matches`], for the
    /// discovery wait.
    pub fn matched(&self) -> (usize, bool) {
        let count = self.subscription_count();
        (count, self.may_have_missed_matches())
    }

    /// Waits until at least `count` subscriptions are matched, or `timeout` passes; returns
    /// whether they are.
    pub fn wait_for_subscriptions(&self, count: usize, timeout: Duration) -> bool {
        let start = Instant::now();
        while self.subscription_count() < count {
            if start.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        true
    }

    /// Publishes `sample` (header and body), waiting for room in a full reliable send window.
    /// The header must announce this publisher's byte order.
    ///
    /// The first sample goes alone: the publisher waits up to [`FIRST_ACK_TIMEOUT`] for every
    /// matched reader to acknowledge it before it publishes more. A Cyclone DDS reader
    /// (rmw_cyclonedds, PyPI `cyclonedds`) that has had no heartbeat of a RustDDS writer, which
    /// sends none before its first sample, loses a block of the first burst for good although
    /// the writer sees it acknowledged (README, "Not done yet"); after an acknowledged first
    /// sample it is in step with the writer and a later loss is repaired.
    pub fn publish(&self, sample: RawSample) -> Result<(), TransportError> {
        self.publish_stamped(sample, None)
    }

    /// [`Self::publish`] with the sample's source timestamp (as ros2-client's publishers
    /// send the time of writing), or none.
    pub(super) fn publish_stamped(
        &self,
        sample: RawSample,
        source_timestamp: Option<rustdds::Timestamp>,
    ) -> Result<(), TransportError> {
        if CdrByteOrder::of(&sample.0) != Some(self.order) || sample.0.len() < 4 {
            return Err(TransportError::RawHeader {
                topic: self.topic.clone(),
                head: sample.0.iter().take(4).copied().collect(),
                expected: self.order,
            });
        }
        let mut sample = sample;
        let mut attempts = 0;
        loop {
            let written = match &self.writer {
                RawWriter::Little(w) => w.write(sample, source_timestamp),
                RawWriter::Big(w) => w.write(sample, source_timestamp),
            };
            match written {
                Ok(()) => break,
                Err(rustdds::dds::WriteError::WouldBlock { data }) => {
                    attempts += 1;
                    if attempts == PUBLISH_ATTEMPTS {
                        return Err(TransportError::Publish {
                            topic: self.topic.clone(),
                            reason: format!(
                                "the send window stayed full for {PUBLISH_ATTEMPTS} attempts"
                            ),
                        });
                    }
                    tracing::debug!(topic = %self.topic, "send window full, retrying");
                    sample = data;
                }
                Err(e) => {
                    return Err(TransportError::Publish {
                        topic: self.topic.clone(),
                        reason: e.to_string(),
                    });
                }
            }
        }
        if self.first.replace(false) && !self.wait_for_acknowledgments(FIRST_ACK_TIMEOUT)? {
            tracing::warn!(
                topic = %self.topic,
                "first sample not acknowledged within {FIRST_ACK_TIMEOUT:?}; going on"
            );
        }
        Ok(())
    }

    /// Waits until every matched reliable subscription acknowledged everything published, at
    /// most `timeout`; returns whether they did.
    pub fn wait_for_acknowledgments(&self, timeout: Duration) -> Result<bool, TransportError> {
        let outcome = match &self.writer {
            RawWriter::Little(w) => w.wait_for_acknowledgments(timeout),
            RawWriter::Big(w) => w.wait_for_acknowledgments(timeout),
        };
        outcome.map_err(|e| TransportError::Publish {
            topic: self.topic.clone(),
            reason: format!("waiting for acknowledgments: {e}"),
        })
    }
}

/// A subscription that hands out samples as their bytes (see [`RawSample`]).
pub struct RawSub {
    pub(super) reader: rustdds::no_key::SimpleDataReader<RawSample, RawAdapter>,
    topic: String,
}

impl std::fmt::Debug for RawSub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawSub")
            .field("topic", &self.topic)
            .finish()
    }
}

/// A received raw sample with its times.
#[derive(Debug, Clone)]
pub struct RawReceived {
    /// Header and body.
    pub sample: RawSample,
    /// The writer's source timestamp, nanoseconds since the Unix epoch, if it sent one.
    pub source_time_ns: Option<u64>,
    /// The writer's GUID, as text.
    pub writer: String,
    /// The sample's RTPS sequence number with its writer: consecutive for the samples one
    /// writer sends, so a jump between two samples taken from the same writer means the ones
    /// between were never handed out (the recorder counts them, see
    /// `crate::bag::recorder_node`).
    pub sequence_number: i64,
}

/// Nanoseconds since the Unix epoch of an RTPS timestamp (seconds and 2^-32 fractions).
fn timestamp_ns(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let seconds = ticks >> 32;
    let fraction = ticks & 0xffff_ffff;
    seconds * 1_000_000_000 + ((fraction * 1_000_000_000) >> 32)
}

impl RawSub {
    /// A subscription of `reader` on the resolved `topic`.
    pub(super) fn new(
        reader: rustdds::no_key::SimpleDataReader<RawSample, RawAdapter>,
        topic: String,
    ) -> RawSub {
        RawSub { reader, topic }
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The next received sample, if any. A sample rustdds cannot hand out is logged with the
    /// topic and dropped.
    pub fn try_take(&self) -> Option<RawReceived> {
        self.reader.drain_read_notifications();
        loop {
            match self.reader.try_take_one() {
                Ok(Some(change)) => {
                    let source_time_ns = change
                        .source_timestamp()
                        .filter(|t| *t != rustdds::Timestamp::INVALID)
                        .map(timestamp_ns);
                    return Some(RawReceived {
                        source_time_ns,
                        sequence_number: i64::from(change.sequence_number),
                        writer: format!("{:?}", change.writer_guid),
                        sample: change.into_value(),
                    });
                }
                Ok(None) => return None,
                Err(e) => tracing::warn!(topic = %self.topic, "dropped an unreadable sample: {e}"),
            }
        }
    }

    /// All samples received so far.
    pub fn drain(&self) -> Vec<RawReceived> {
        std::iter::from_fn(|| self.try_take()).collect()
    }
}
