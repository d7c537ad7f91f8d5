//! # sprl-msgs
//!
//! The Rust types of the `sprl_msgs` ROS 2 interface package that sits beside this crate
//! (`package.xml`, `CMakeLists.txt`, `msg/*.msg`). The `.msg` files are the single source of
//! truth: `build.rs` generates one struct per file, fields in the file's order (the order CDR
//! puts them on the wire) and documented by the file's comments. Each type carries its `.msg`
//! text as [`SprlMessage::DEFINITION`] (also an inherent `DEFINITION` constant), which is what
//! ROS 2 tools and the MCAP recorder store as the schema, and its RIHS01 type hash as
//! [`SprlMessage::TYPE_HASH`] (computed at build time by [`type_description`], equal to the
//! hash rosidl generates for the same file).
//!
//! On DDS a message `X` travels as type `sprl_msgs::msg::dds_::X_` ([`SprlMessage::dds_type_name`])
//! in CDR little-endian with the 4-byte encapsulation header `00 01 00 00` ([`encode`], [`decode`]).
//!
//! ```
//! use sprl_msgs::{msg::EpisodeResultBatch, SprlMessage};
//! let results = EpisodeResultBatch {
//!     run_id: "r".into(),
//!     iteration: 3,
//!     episodes: vec![7],
//!     rewards: vec![1.5],
//!     successes: vec![true],
//!     ..Default::default()
//! };
//! let bytes = sprl_msgs::encode(&results).unwrap();
//! assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
//! assert_eq!(sprl_msgs::decode::<EpisodeResultBatch>(&bytes).unwrap(), results);
//! assert!(EpisodeResultBatch::DEFINITION.contains("float64[] rewards"));
//! assert_eq!(
//!     EpisodeResultBatch::dds_type_name(),
//!     "sprl_msgs::msg::dds_::EpisodeResultBatch_"
//! );
//! assert!(EpisodeResultBatch::TYPE_HASH.starts_with("RIHS01_"));
//! ```

use rustdds::{RepresentationIdentifier, serialization};

/// The messages of the package, one type per `msg/*.msg` file.
pub mod msg {
    include!(concat!(env!("OUT_DIR"), "/messages.rs"));
}

pub use msg::*;

mod field_path;
pub mod foreign;
pub mod type_description;

/// The ROS 2 package name of these interfaces.
pub const PACKAGE: &str = "sprl_msgs";

/// One field of a message as declared in its `.msg` file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldSpec {
    /// The field name.
    pub name: &'static str,
    /// The ROS 2 type as written in the `.msg` file (`float64[]`, `uint32`, `string`, ...).
    pub ros_type: &'static str,
}

/// A float field that holds NaN or an infinity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFinite {
    /// The field name.
    pub field: &'static str,
    /// The index within a sequence field, `None` for a scalar.
    pub index: Option<usize>,
    /// The offending value.
    pub value: f64,
}

/// What every message of the package offers, whatever its fields.
pub trait SprlMessage: ros2_client::Message + Clone + std::fmt::Debug + Send + 'static {
    /// The message name (`EpisodeResultBatch`).
    const NAME: &'static str;
    /// The text of the message's `.msg` file.
    const DEFINITION: &'static str;
    /// The fields in declaration (and wire) order.
    const FIELDS: &'static [FieldSpec];
    /// The RIHS01 type hash of the `.msg` file (REP 2011; [`type_description`]), the one
    /// rosidl generates for it, which ROS 2 tools show and rosbag2 records per topic.
    const TYPE_HASH: &'static str;
    /// The run this message belongs to.
    fn run_id(&self) -> &str;
    /// The iteration this message belongs to.
    fn iteration(&self) -> i64;
    /// The first float field (or sequence element) that is not finite, if any.
    fn first_non_finite(&self) -> Option<NonFinite>;

    /// The ROS 2 type name, `sprl_msgs/msg/NAME`.
    fn ros_type_name() -> String {
        format!("{PACKAGE}/msg/{}", Self::NAME)
    }
    /// The DDS type name, `sprl_msgs::msg::dds_::NAME_`.
    fn dds_type_name() -> String {
        format!("{PACKAGE}::msg::dds_::{}_", Self::NAME)
    }
    /// The type name as `ros2-client` wants it when creating a topic.
    fn message_type_name() -> ros2_client::MessageTypeName {
        ros2_client::MessageTypeName::new(PACKAGE, Self::NAME)
    }
}

/// A message that could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// The bytes are shorter than the 4-byte encapsulation header.
    #[error("{len} bytes is too short for a CDR encapsulation header")]
    TooShort {
        /// The number of bytes received.
        len: usize,
    },
    /// The encapsulation header names a representation other than plain CDR.
    #[error("unsupported CDR representation {0:02x?}")]
    Representation([u8; 2]),
    /// The CDR serialiser failed.
    #[error("CDR: {0}")]
    Cdr(#[from] serialization::Error),
    /// The body does not decode as the message type: the field being read and the byte
    /// offset (from the start of the sample, header included) where decoding stopped.
    #[error("CDR {message}: field `{field}` at byte {offset} of {len}: {source}")]
    Field {
        /// The Rust type being decoded.
        message: &'static str,
        /// The path of the field within the message (`markers[2].points[0].x`; `.` for the
        /// message itself).
        field: String,
        /// The decoder's position in the sample (the 4-byte header included) when it stopped:
        /// where input ran out, or just past a value that was read and refused (a boolean
        /// other than 0 or 1, a string that is not UTF-8).
        offset: usize,
        /// The sample's length, header included.
        len: usize,
        /// The decoder's message.
        source: serialization::Error,
    },
}

/// Serialises a message as DDS and rosbag2 carry it: the encapsulation header `00 01 00 00`
/// (CDR little-endian) followed by the CDR body.
pub fn encode<T: serde::Serialize>(message: &T) -> Result<Vec<u8>, CdrError> {
    let mut bytes = vec![0x00, 0x01, 0x00, 0x00];
    serialization::to_writer_with_rep_id(&mut bytes, message, RepresentationIdentifier::CDR_LE)?;
    Ok(bytes)
}

/// Parses a message from its encapsulation header and CDR body (either byte order).
///
/// Any input is safe: a malformed sample is an error naming the field and byte offset where
/// decoding stopped ([`CdrError::Field`]). A length prefix allocates nothing beyond what the
/// input holds: the CDR decoder checks a string's length against the remaining input before
/// copying it, and gives serde no sequence size hint, so a `Vec` grows only with the elements
/// actually read (msgs/tests/cdr_allocation.rs). Bytes after the message (CDR padding) are
/// ignored.
pub fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort { len: bytes.len() });
    }
    let body = &bytes[4..];
    match [bytes[0], bytes[1]] {
        [0x00, 0x01] => decode_body::<T, byteorder::LittleEndian>(body),
        [0x00, 0x00] => decode_body::<T, byteorder::BigEndian>(body),
        other => Err(CdrError::Representation(other)),
    }
}

fn decode_body<T: serde::de::DeserializeOwned, BO: byteorder::ByteOrder>(
    body: &[u8],
) -> Result<T, CdrError> {
    let mut cdr = serialization::CdrDeserializer::<BO>::new(body);
    let mut track = serde_path_to_error::Track::new();
    let result = serde::Deserialize::deserialize(serde_path_to_error::Deserializer::new(
        &mut cdr, &mut track,
    ));
    result.map_err(|source| CdrError::Field {
        message: std::any::type_name::<T>(),
        field: {
            let indices: Vec<usize> = track
                .path()
                .iter()
                .filter_map(|segment| match segment {
                    serde_path_to_error::Segment::Seq { index } => Some(*index),
                    _ => None,
                })
                .collect();
            field_path::name::<T>(&indices)
        },
        offset: 4 + cdr.bytes_consumed(),
        len: 4 + body.len(),
        source,
    })
}
