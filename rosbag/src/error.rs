//! The one error type of this crate, and the description of damage found in a bag file.

use std::fmt;
use std::path::PathBuf;

/// What is wrong at one byte offset of an MCAP file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DamageKind {
    /// The file does not start with the 8 MCAP magic bytes (or is shorter than that).
    BadMagic,
    /// Fewer than the 9 bytes of a record's opcode and length are left.
    TruncatedRecordHeader {
        /// Bytes left in the file.
        available: u64,
    },
    /// A record's length runs past the end of the file.
    TruncatedRecord {
        /// The record's opcode.
        opcode: u8,
        /// The record's declared body length.
        needed: u64,
        /// Bytes left in the file after its 9-byte header.
        available: u64,
    },
    /// The file ends at a record boundary before the data-end record, summary and footer:
    /// the writer never finished (killed, or still running).
    EndsWithoutSummary,
    /// A record's body did not parse.
    BadRecord {
        /// The record's opcode.
        opcode: u8,
        /// The parser's message.
        reason: String,
    },
    /// A chunk did not decompress, or its records did not parse, or its CRC did not match.
    BadChunk {
        /// The reader's message.
        reason: String,
    },
    /// The data section's CRC in the data-end record does not match the bytes.
    BadDataCrc {
        /// CRC stored in the file.
        saved: u32,
        /// CRC of the bytes read.
        calculated: u32,
    },
    /// The summary section's CRC in the footer does not match the bytes (its indexes and
    /// statistics changed after they were written).
    BadSummaryCrc {
        /// CRC stored in the footer.
        saved: u32,
        /// CRC of the bytes read.
        calculated: u32,
    },
    /// A message refers to a channel never defined before it.
    UnknownChannel {
        /// The channel id.
        channel_id: u16,
    },
    /// The footer is not followed by the closing magic bytes.
    BadEndMagic,
    /// Bytes follow the closing magic.
    BytesAfterEnd {
        /// How many.
        extra: u64,
    },
}

impl fmt::Display for DamageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadMagic => write!(f, "missing MCAP magic"),
            Self::TruncatedRecordHeader { available } => {
                write!(f, "truncated record header ({available} of 9 bytes)")
            }
            Self::TruncatedRecord {
                opcode,
                needed,
                available,
            } => write!(
                f,
                "truncated {} record (needs {needed} bytes, {available} left)",
                opcode_name(*opcode)
            ),
            Self::EndsWithoutSummary => {
                write!(
                    f,
                    "file ends without data end, summary and footer (writer did not finish)"
                )
            }
            Self::BadRecord { opcode, reason } => {
                write!(f, "unreadable {} record: {reason}", opcode_name(*opcode))
            }
            Self::BadChunk { reason } => write!(f, "unreadable chunk: {reason}"),
            Self::BadDataCrc { saved, calculated } => write!(
                f,
                "data section CRC mismatch (stored {saved:08x}, computed {calculated:08x})"
            ),
            Self::BadSummaryCrc { saved, calculated } => write!(
                f,
                "summary section CRC mismatch (stored {saved:08x}, computed {calculated:08x})"
            ),
            Self::UnknownChannel { channel_id } => {
                write!(f, "message on undefined channel {channel_id}")
            }
            Self::BadEndMagic => write!(f, "footer not followed by the closing magic"),
            Self::BytesAfterEnd { extra } => write!(f, "{extra} bytes after the closing magic"),
        }
    }
}

/// Damage at one place of one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Byte offset, from the start of the file, of the record (or point) that is bad.
    pub offset: u64,
    /// What is wrong there.
    pub kind: DamageKind,
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} at byte offset {}", self.kind, self.offset)
    }
}

/// The MCAP record name of an opcode, for messages.
pub(crate) fn opcode_name(opcode: u8) -> String {
    let name = match opcode {
        0x01 => "header",
        0x02 => "footer",
        0x03 => "schema",
        0x04 => "channel",
        0x05 => "message",
        0x06 => "chunk",
        0x07 => "message index",
        0x08 => "chunk index",
        0x09 => "attachment",
        0x0A => "attachment index",
        0x0B => "statistics",
        0x0C => "metadata",
        0x0D => "metadata index",
        0x0E => "summary offset",
        0x0F => "data end",
        _ => return format!("opcode 0x{opcode:02x}"),
    };
    name.to_string()
}

/// Everything that can go wrong writing, reading or recovering a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// Internal: a message callback of [`crate::BagInfo::stream_messages`] asked to stop;
    /// that function turns it into its `ControlFlow::Break` result, so no caller sees it.
    #[doc(hidden)]
    #[error("reading stopped by the caller")]
    StoppedByCaller,
    /// An operating-system I/O error on a path.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library refused a write.
    #[error("{path}: MCAP write failed: {source}")]
    Mcap {
        /// The MCAP file being written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: mcap::McapError,
    },
    /// The bag directory exists and already holds files.
    #[error("bag directory {path} already exists and is not empty")]
    DirectoryNotEmpty {
        /// The directory.
        path: PathBuf,
    },
    /// The last component of the bag directory is not usable as a run name.
    #[error("bag directory {path} has no usable name for its files")]
    BadRunName {
        /// The directory.
        path: PathBuf,
    },
    /// A topic name that ROS 2 would not accept.
    #[error("invalid topic name {name:?}: {reason}")]
    InvalidTopicName {
        /// The name given.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A type name not of the form `package/msg/Type`.
    #[error("topic {topic}: invalid type name {type_name:?} (expected package/msg/Type)")]
    InvalidTypeName {
        /// The topic.
        topic: String,
        /// The type name given.
        type_name: String,
    },
    /// An empty message definition.
    #[error("topic {topic}: empty message definition for {type_name}")]
    EmptyDefinition {
        /// The topic.
        topic: String,
        /// Its type.
        type_name: String,
    },
    /// The offered QoS profiles are not a YAML sequence of mappings, or a profile's policy or
    /// duration is not one rosbag2 writes.
    #[error("topic {topic}: offered_qos_profiles is not a YAML list of QoS profiles: {reason}")]
    InvalidQos {
        /// The topic.
        topic: String,
        /// What the YAML parser or the check said.
        reason: String,
    },
    /// The same topic added twice with different type, definition or QoS.
    #[error("topic {topic} was already added with a different {what}")]
    ConflictingTopic {
        /// The topic.
        topic: String,
        /// Which part differs.
        what: &'static str,
    },
    /// The same type name given with two different definitions.
    #[error("type {type_name} was already added with a different definition (topic {topic})")]
    ConflictingDefinition {
        /// The type.
        type_name: String,
        /// The topic whose definition differs.
        topic: String,
    },
    /// A topic id not handed out by this writer.
    #[error("unknown topic id {id} ({known} topics added)")]
    UnknownTopic {
        /// The id given.
        id: usize,
        /// How many topics exist.
        known: usize,
    },
    /// A message that does not start with a 4-byte CDR encapsulation header.
    #[error(
        "topic {topic}: a message of {len} bytes does not start with a CDR encapsulation header \
         (first bytes {head:02x?})"
    )]
    MissingEncapsulation {
        /// The topic.
        topic: String,
        /// The message length.
        len: usize,
        /// Its first (up to 4) bytes.
        head: Vec<u8>,
    },
    /// A write after an earlier failure: the file is in an unknown state.
    #[error("the bag writer failed earlier ({first}); refusing further writes")]
    WriterFailed {
        /// The first error's message.
        first: String,
    },
    /// The bag is still being recorded by a live process.
    #[error("{path} is being recorded by process {pid}; stop it first")]
    RecordingInProgress {
        /// The bag directory.
        path: PathBuf,
        /// The recorder's pid.
        pid: u32,
    },
    /// A damaged MCAP file.
    #[error("{path}: {damage}")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// Where and what.
        damage: Damage,
    },
    /// The path is not a bag directory or MCAP file.
    #[error("{path} is not a bag: {reason}")]
    NotABag {
        /// The path given.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A topic was recorded with another version of its message definition.
    #[error(
        "topic {topic}: recorded {type_name} differs from the current definition at line \
         {line}: recorded {recorded:?}, current {current:?}"
    )]
    DefinitionMismatch {
        /// The topic.
        topic: String,
        /// Its type.
        type_name: String,
        /// 1-based line of the first difference.
        line: usize,
        /// That line in the bag.
        recorded: String,
        /// That line now.
        current: String,
    },
    /// metadata.yaml could not be parsed.
    #[error("{path}: unreadable metadata: {reason}")]
    BadMetadata {
        /// The metadata.yaml file.
        path: PathBuf,
        /// The parser's message.
        reason: String,
    },
    /// Metadata could not be turned into YAML.
    #[error("could not serialize bag metadata: {0}")]
    Yaml(#[from] serde_yaml_ng::Error),
}

impl BagError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }

    pub(crate) fn mcap(path: impl Into<PathBuf>) -> impl FnOnce(mcap::McapError) -> Self {
        let path = path.into();
        move |source| Self::Mcap { path, source }
    }
}
