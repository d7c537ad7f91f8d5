//! Pre-serialized samples: any topic published or received as its CDR bytes, through rustdds
//! directly (ros2-client's typed publishers and subscriptions encode and decode on their own).

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds;
use ros2_client::{Name, QosProfile};

use super::discovered::message_type_name;
use super::error::TransportError;
use super::node::Transport;
use super::node::create_error;
use super::typed::{FIRST_ACK_TIMEOUT, PUBLISH_ATTEMPTS};
use crate::entities_info::Endpoint;
use crate::names::NameError;

/// A serialized sample as rosbag2 stores it: the 4-byte CDR encapsulation header (`00 01 00 00`
/// little-endian, `00 00 00 00` big-endian) followed by the CDR body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample(pub Vec<u8>);

/// The byte order a CDR sample's encapsulation header announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CdrByteOrder {
    /// `00 01`: CDR little-endian.
    Little,
    /// `00 00`: CDR big-endian.
    Big,
}

impl CdrByteOrder {
    /// The byte order of `sample` (header included), if its first two bytes are plain CDR.
    pub fn of(sample: &[u8]) -> Option<CdrByteOrder> {
        match sample.get(..2) {
            Some([0x00, 0x01]) => Some(CdrByteOrder::Little),
            Some([0x00, 0x00]) => Some(CdrByteOrder::Big),
            _ => None,
        }
    }
}

/// The rustdds serializer adapter of raw little-endian samples: the body is sent as it is and
/// rustdds writes the encapsulation header (with zero options, as RTPS 2.3 asks of senders).
#[derive(Debug)]
pub struct RawLittleEndian;

/// Like [`RawLittleEndian`], for big-endian samples.
#[derive(Debug)]
pub struct RawBigEndian;

fn raw_body(sample: &RawSample) -> rustdds::bytes::Bytes {
    rustdds::bytes::Bytes::copy_from_slice(sample.0.get(4..).unwrap_or_default())
}

impl rustdds::no_key::SerializerAdapter<RawSample> for RawLittleEndian {
    type Error = std::convert::Infallible;

    fn output_encoding() -> rustdds::RepresentationIdentifier {
        rustdds::RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawSample) -> Result<rustdds::bytes::Bytes, Self::Error> {
        Ok(raw_body(value))
    }
}

impl rustdds::no_key::SerializerAdapter<RawSample> for RawBigEndian {
    type Error = std::convert::Infallible;

    fn output_encoding() -> rustdds::RepresentationIdentifier {
        rustdds::RepresentationIdentifier::CDR_BE
    }

    fn to_bytes(value: &RawSample) -> Result<rustdds::bytes::Bytes, Self::Error> {
        Ok(raw_body(value))
    }
}

/// The rustdds deserializer adapter that keeps a received sample as its bytes: the
/// representation identifier the sample arrived with, two zero option bytes, the body.
#[derive(Debug)]
pub struct RawAdapter;

/// [`RawAdapter`]'s decoder.
#[derive(Debug, Clone, Copy)]
pub struct RawDecoder;

const RAW_ENCODINGS: [rustdds::RepresentationIdentifier; 2] = [
    rustdds::RepresentationIdentifier::CDR_LE,
    rustdds::RepresentationIdentifier::CDR_BE,
];

impl rustdds::no_key::DeserializerAdapter<RawSample> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [rustdds::RepresentationIdentifier] {
        &RAW_ENCODINGS
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl<'de> rustdds::no_key::Decode<'de, RawSample> for RawDecoder {
    type Error = std::convert::Infallible;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: rustdds::RepresentationIdentifier,
    ) -> Result<RawSample, Self::Error> {
        let mut data = Vec::with_capacity(input_bytes.len() + 4);
        data.extend_from_slice(&encoding.to_bytes());
        data.extend_from_slice(&[0, 0]);
        data.extend_from_slice(input_bytes);
        Ok(RawSample(data))
    }
}

impl rustdds::no_key::DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// A publisher of pre-serialized samples (see [`RawSample`]) that knows its topic.
pub struct RawPub {
    writer: RawWriter,
    pub(super) topic: String,
    order: CdrByteOrder,
    matched: std::cell::Cell<i32>,
    /// Whether the first sample is still to be published (and acknowledged alone).
    first: std::cell::Cell<bool>,
}

enum RawWriter {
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
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Matched subscriptions (of any participant), from the writer's status events.
    pub fn subscription_count(&self) -> usize {
        use rustdds::{DataWriterStatus, StatusEvented};
        loop {
            let status = match &self.writer {
                RawWriter::Little(w) => w.try_recv_status(),
                RawWriter::Big(w) => w.try_recv_status(),
            };
            match status {
                Some(DataWriterStatus::PublicationMatched { current, .. }) => {
                    self.matched.set(current.count());
                }
                Some(_) => {}
                None => break,
            }
        }
        self.matched.get().max(0) as usize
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
    reader: rustdds::no_key::SimpleDataReader<RawSample, RawAdapter>,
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
}

/// Nanoseconds since the Unix epoch of an RTPS timestamp (seconds and 2^-32 fractions).
fn timestamp_ns(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let seconds = ticks >> 32;
    let fraction = ticks & 0xffff_ffff;
    seconds * 1_000_000_000 + ((fraction * 1_000_000_000) >> 32)
}

impl RawSub {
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

impl Transport {
    /// The DDS topic for a raw publisher or subscription: `topic` resolved for this node.
    fn raw_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<(String, rustdds::Topic), TransportError> {
        let resolved = self.resolve(topic)?;
        let name = Name::parse(&resolved).map_err(|_| NameError {
            name: resolved.clone(),
            reason: "rejected by ros2-client",
        })?;
        let dds_topic = self
            .node_mut()
            .create_topic(&name, message_type_name(type_name)?, qos)
            .map_err(create_error(format!("topic {resolved}")))?;
        Ok((resolved, dds_topic))
    }

    /// A publisher of pre-serialized samples of `byte_order` on `topic` (resolved for this
    /// node) of ROS type `type_name` (`pkg/msg/Type`) with `qos`. It is a DDS writer of this
    /// node's participant, listed under the node in the ROS graph information
    /// ([`crate::entities_info`]).
    pub fn raw_publisher(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
        byte_order: CdrByteOrder,
    ) -> Result<RawPub, TransportError> {
        self.raw_writer(topic, type_name, qos, byte_order, None)
    }

    /// [`Self::raw_publisher`], with a reliable send window of `window` unacknowledged samples
    /// (rustdds's default without).
    pub(super) fn raw_writer(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
        byte_order: CdrByteOrder,
        window: Option<i32>,
    ) -> Result<RawPub, TransportError> {
        let (resolved, dds_topic) = self.raw_topic(topic, type_name, qos)?;
        let mut policies = rustdds::QosPolicies::from(qos);
        if let Some(max_samples) = window {
            // rustdds bounds the unacknowledged samples of a reliable writer by
            // RESOURCE_LIMITS max_samples; not part of what discovery matches on.
            policies = policies.modify_by(
                &rustdds::QosPolicyBuilder::new()
                    .resource_limits(rustdds::policy::ResourceLimits {
                        max_samples,
                        max_instances: 1,
                        max_samples_per_instance: max_samples,
                    })
                    .build(),
            );
        }
        let raw_error = |e: rustdds::dds::CreateError| TransportError::Create {
            what: format!("a raw publisher on {resolved}"),
            reason: e.to_string(),
        };
        let publisher = self
            ._context
            .domain_participant()
            .create_publisher(&policies)
            .map_err(raw_error)?;
        let writer = match byte_order {
            CdrByteOrder::Little => RawWriter::Little(
                publisher
                    .create_datawriter_no_key::<RawSample, RawLittleEndian>(
                        &dds_topic,
                        Some(policies),
                    )
                    .map_err(raw_error)?,
            ),
            CdrByteOrder::Big => RawWriter::Big(
                publisher
                    .create_datawriter_no_key::<RawSample, RawBigEndian>(&dds_topic, Some(policies))
                    .map_err(raw_error)?,
            ),
        };
        self.list_under_node(Endpoint::Writer(ros2_client::Gid::from(match &writer {
            RawWriter::Little(w) => rustdds::RTPSEntity::guid(w),
            RawWriter::Big(w) => rustdds::RTPSEntity::guid(w),
        })))?;
        Ok(RawPub {
            writer,
            topic: resolved,
            order: byte_order,
            matched: std::cell::Cell::new(0),
            first: std::cell::Cell::new(true),
        })
    }

    /// A subscription to `topic` (resolved for this node) of ROS type `type_name` with `qos`
    /// that hands out the samples' bytes; listed under the node like [`Self::raw_publisher`].
    pub fn raw_subscription(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<RawSub, TransportError> {
        let (resolved, dds_topic) = self.raw_topic(topic, type_name, qos)?;
        let policies = rustdds::QosPolicies::from(qos);
        let raw_error = |e: rustdds::dds::CreateError| TransportError::Create {
            what: format!("a raw subscription to {resolved}"),
            reason: e.to_string(),
        };
        let reader = self
            ._context
            .domain_participant()
            .create_subscriber(&policies)
            .map_err(raw_error)?
            .create_simple_datareader_no_key::<RawSample, RawAdapter>(&dds_topic, Some(policies))
            .map_err(raw_error)?;
        self.list_under_node(Endpoint::Reader(ros2_client::Gid::from(
            rustdds::RTPSEntity::guid(&reader),
        )))?;
        Ok(RawSub {
            reader,
            topic: resolved,
        })
    }
}
