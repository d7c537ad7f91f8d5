//! Writing a rosbag2 bag: a directory of MCAP files plus `metadata.yaml`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use crate::BagError;
use crate::metadata::{BagMetadata, Span, TopicEntry, compose};
use crate::qos::parse_offered_qos;

/// MCAP header profile of ROS 2 bags.
pub const PROFILE: &str = "ros2";
/// Schema encoding of `.msg` definitions.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding of ROS 2 messages.
pub const MESSAGE_ENCODING: &str = "cdr";
/// Name of the MCAP metadata record rosbag2 writes.
pub const ROSBAG2_METADATA_RECORD: &str = "rosbag2";
/// Key of the serialized bag metadata in that record.
pub const SERIALIZED_METADATA_KEY: &str = "serialized_metadata";
/// Channel metadata key of the offered QoS profiles.
pub const QOS_KEY: &str = "offered_qos_profiles";
/// Channel metadata key of the type hash (written by rosbag2 since Jazzy).
pub const TYPE_HASH_KEY: &str = "topic_type_hash";

/// Settings of a [`BagWriter`].
#[derive(Debug, Clone)]
pub struct BagWriterOptions {
    /// Uncompressed message bytes per chunk before the chunk is closed, compressed, written and
    /// handed to the operating system. After a SIGKILL everything up to the last closed chunk
    /// is recoverable, so this bounds what a crash loses. Default 256 KiB.
    pub chunk_size: u64,
    /// Start a new file `<run>_<n+1>.mcap` once a file reaches this many bytes (checked when a
    /// chunk closes, so files overshoot by up to one compressed chunk plus the summary and the
    /// `rosbag2` metadata record). Default: no splitting.
    pub max_file_size: Option<u64>,
    /// zstd level; 0 is zstd's default (3). Default 0.
    pub compression_level: u32,
    /// Free key/value data stored in metadata.yaml's `custom_data` (seed, setting, revision...).
    pub custom_data: BTreeMap<String, String>,
    /// `ros_distro` of metadata.yaml; empty when the recorder is not a ROS installation.
    pub ros_distro: String,
}

impl Default for BagWriterOptions {
    fn default() -> Self {
        Self {
            chunk_size: 256 * 1024,
            max_file_size: None,
            compression_level: 0,
            custom_data: BTreeMap::new(),
            ros_distro: String::new(),
        }
    }
}

/// A topic to record: everything the bag stores about it, none of it tied to a transport.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSpec {
    /// Absolute ROS topic name, e.g. `/sprl/episode_result`.
    pub name: String,
    /// ROS type name `package/msg/Type`.
    pub type_name: String,
    /// Full `ros2msg` definition: the type's `.msg` text, then for each dependency a line of
    /// 80 `=`, a line `MSG: pkg/msg/Type` and that type's `.msg` text.
    pub definition: String,
    /// Offered QoS profiles as rosbag2 YAML text (see [`crate::qos::offered_qos_yaml`]).
    pub offered_qos_profiles: String,
    /// RIHS01 type hash if known, else empty.
    pub type_description_hash: String,
}

/// Handle of an added topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TopicId(usize);

/// Receive and send time of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageTimes {
    /// When the recorder received it, nanoseconds since the Unix epoch (rosbag2's
    /// `recv_timestamp`; the bag's time axis).
    pub log_time: u64,
    /// When the publisher sent it (rosbag2's `send_timestamp`); use `log_time` when unknown.
    pub publish_time: u64,
}

/// The wall clock in nanoseconds since the Unix epoch: the bag's time axis, for a recorder's
/// receive times (0 before 1970).
pub fn wall_clock_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

struct Topic {
    spec: TopicSpec,
    entry: TopicEntry,
    count: u64,
    sequence: u32,
}

struct OpenFile {
    path: PathBuf,
    relative: String,
    mcap: Writer<BufWriter<File>>,
    /// MCAP channel id per topic, indexed by `TopicId`.
    channels: Vec<u16>,
    span: Span,
    bytes_in_chunk: u64,
}

/// Writes one bag directory `bags/<run>/`: `<run>_0.mcap`, `<run>_1.mcap`... and
/// `metadata.yaml`.
///
/// Call [`finish`](Self::finish) and handle its error: dropping the writer closes the MCAP file
/// but leaves metadata.yaml stale (from the last split), which [`crate::recover`] repairs.
///
/// While it writes, the directory holds a lock file naming this process, so `recover` refuses
/// to touch a bag that is still being recorded.
pub struct BagWriter {
    dir: PathBuf,
    run_name: String,
    options: BagWriterOptions,
    topics: Vec<Topic>,
    by_name: BTreeMap<String, usize>,
    definitions: BTreeMap<String, String>,
    file: Option<OpenFile>,
    closed: Vec<(String, Span)>,
    failed: Option<String>,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter")
            .field("dir", &self.dir)
            .field("topics", &self.topics.len())
            .field("closed_files", &self.closed.len())
            .field("failed", &self.failed)
            .finish_non_exhaustive()
    }
}

impl BagWriter {
    /// Creates the bag directory (which must not exist or be empty) and its first file; the
    /// files are named after the directory's last component. Writes a preliminary
    /// metadata.yaml (no messages) so the bag's custom data survives a crash.
    pub fn create(dir: impl AsRef<Path>, options: BagWriterOptions) -> Result<Self, BagError> {
        let dir = dir.as_ref().to_path_buf();
        let run_name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| !n.is_empty() && *n != "." && *n != "..")
            .ok_or_else(|| BagError::BadRunName { path: dir.clone() })?
            .to_string();
        if dir.exists() {
            let mut entries = std::fs::read_dir(&dir).map_err(BagError::io(&dir))?;
            if entries.next().is_some() {
                return Err(BagError::DirectoryNotEmpty { path: dir });
            }
        } else {
            std::fs::create_dir_all(&dir).map_err(BagError::io(&dir))?;
        }
        let mut writer = Self {
            dir,
            run_name,
            options,
            topics: Vec::new(),
            by_name: BTreeMap::new(),
            definitions: BTreeMap::new(),
            file: None,
            closed: Vec::new(),
            failed: None,
        };
        crate::lock::acquire(&writer.dir)?;
        writer.open_file()?;
        writer.metadata().write(&writer.dir)?;
        Ok(writer)
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds a topic, or returns the id of an identical one added before.
    pub fn add_topic(&mut self, spec: TopicSpec) -> Result<TopicId, BagError> {
        self.check_not_failed()?;
        validate_topic_name(&spec.name)?;
        validate_type_name(&spec.name, &spec.type_name)?;
        if spec.definition.trim().is_empty() {
            return Err(BagError::EmptyDefinition {
                topic: spec.name,
                type_name: spec.type_name,
            });
        }
        let qos = parse_offered_qos(&spec.name, &spec.offered_qos_profiles)?;
        if let Some(&i) = self.by_name.get(&spec.name) {
            let old = &self.topics[i].spec;
            let what = if old.type_name != spec.type_name {
                "type"
            } else if old.definition != spec.definition {
                "definition"
            } else if old.offered_qos_profiles != spec.offered_qos_profiles {
                "QoS"
            } else if old.type_description_hash != spec.type_description_hash {
                "type hash"
            } else {
                return Ok(TopicId(i));
            };
            return Err(BagError::ConflictingTopic {
                topic: spec.name,
                what,
            });
        }
        if let Some(def) = self.definitions.get(&spec.type_name)
            && *def != spec.definition
        {
            return Err(BagError::ConflictingDefinition {
                type_name: spec.type_name,
                topic: spec.name,
            });
        }
        let id = self.topics.len();
        let entry = TopicEntry {
            name: spec.name.clone(),
            type_name: spec.type_name.clone(),
            serialization_format: MESSAGE_ENCODING.to_string(),
            offered_qos_profiles: qos,
            type_description_hash: spec.type_description_hash.clone(),
        };
        self.definitions
            .insert(spec.type_name.clone(), spec.definition.clone());
        self.by_name.insert(spec.name.clone(), id);
        self.topics.push(Topic {
            spec,
            entry,
            count: 0,
            sequence: 0,
        });
        let result = self.register_in_file(id);
        self.guard(result)?;
        Ok(TopicId(id))
    }

    /// Writes one message: `cdr` is the serialized message with its 4-byte CDR encapsulation
    /// header (e.g. `00 01 00 00` for little-endian CDR), stored as given.
    pub fn write(
        &mut self,
        topic: TopicId,
        times: MessageTimes,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        self.check_not_failed()?;
        let Some(t) = self.topics.get(topic.0) else {
            return Err(BagError::UnknownTopic {
                id: topic.0,
                known: self.topics.len(),
            });
        };
        if !has_encapsulation_header(cdr) {
            return Err(BagError::MissingEncapsulation {
                topic: t.spec.name.clone(),
                len: cdr.len(),
                head: cdr[..cdr.len().min(4)].to_vec(),
            });
        }
        let result = self.write_inner(topic.0, times, cdr);
        self.guard(result)
    }

    /// Closes the current chunk and hands everything written so far to the operating system,
    /// so it survives a kill of this process. Chunks also close by themselves at
    /// [`BagWriterOptions::chunk_size`]; call this at natural boundaries (end of an iteration).
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.check_not_failed()?;
        let result = self.close_chunk();
        self.guard(result)
    }

    /// Finishes the last file (rosbag2 metadata record, summary, footer), syncs it and writes
    /// the final metadata.yaml. Returns that metadata.
    pub fn finish(mut self) -> Result<BagMetadata, BagError> {
        self.check_not_failed()?;
        let result = self.finish_file();
        self.guard(result)?;
        let metadata = self.metadata();
        metadata.write(&self.dir)?;
        crate::lock::release(&self.dir)?;
        Ok(metadata)
    }

    /// The metadata of everything written so far.
    pub fn metadata(&self) -> BagMetadata {
        let topics: Vec<(TopicEntry, u64)> = self
            .topics
            .iter()
            .map(|t| (t.entry.clone(), t.count))
            .collect();
        let mut files = self.closed.clone();
        if let Some(f) = &self.file {
            files.push((f.relative.clone(), f.span));
        }
        compose(
            &topics,
            &files,
            &self.options.custom_data,
            &self.options.ros_distro,
        )
    }

    fn check_not_failed(&self) -> Result<(), BagError> {
        match &self.failed {
            Some(first) => Err(BagError::WriterFailed {
                first: first.clone(),
            }),
            None => Ok(()),
        }
    }

    /// Remembers the first failure of an operation that may have left a file half-written.
    fn guard<T>(&mut self, result: Result<T, BagError>) -> Result<T, BagError> {
        if let Err(e) = &result
            && self.failed.is_none()
        {
            self.failed = Some(e.to_string());
        }
        result
    }

    fn write_inner(&mut self, id: usize, times: MessageTimes, cdr: &[u8]) -> Result<(), BagError> {
        let topic = &mut self.topics[id];
        let sequence = topic.sequence;
        topic.sequence = topic.sequence.wrapping_add(1);
        let file = self.file.as_mut().expect("a file is open until finish");
        let header = MessageHeader {
            channel_id: file.channels[id],
            sequence,
            log_time: times.log_time,
            publish_time: times.publish_time,
        };
        file.mcap
            .write_to_known_channel(&header, cdr)
            .map_err(BagError::mcap(&file.path))?;
        file.span.add(times.log_time);
        // Record header (9) + message header (22) + data.
        file.bytes_in_chunk += 31 + cdr.len() as u64;
        self.topics[id].count += 1;
        if file.bytes_in_chunk >= self.options.chunk_size {
            self.close_chunk()?;
        }
        Ok(())
    }

    fn close_chunk(&mut self) -> Result<(), BagError> {
        let file = self.file.as_mut().expect("a file is open until finish");
        file.mcap.flush().map_err(BagError::mcap(&file.path))?;
        file.bytes_in_chunk = 0;
        if let Some(limit) = self.options.max_file_size {
            let size = std::fs::metadata(&file.path)
                .map_err(BagError::io(&file.path))?
                .len();
            if size >= limit && file.span.count > 0 {
                self.finish_file()?;
                self.open_file()?;
                // A split is a good moment to refresh metadata.yaml: a crash now loses
                // nothing of the closed files' accounting.
                self.metadata().write(&self.dir)?;
            }
        }
        Ok(())
    }

    fn open_file(&mut self) -> Result<(), BagError> {
        let index = self.closed.len();
        let relative = format!("{}_{index}.mcap", self.run_name);
        let path = self.dir.join(&relative);
        let out = File::create_new(&path).map_err(BagError::io(&path))?;
        let options = WriteOptions::new()
            .profile(PROFILE)
            .library(format!(
                "sprl-rosbag/{} ({})",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .compression(Some(Compression::Zstd))
            .compression_level(self.options.compression_level)
            .compression_threads(0)
            // Chunks are closed here (by size or flush), never by the MCAP writer, and are
            // buffered whole so a kill never leaves a half-patched chunk header.
            .chunk_size(None)
            .disable_seeking(true);
        let mcap = options
            .create(BufWriter::new(out))
            .map_err(BagError::mcap(&path))?;
        self.file = Some(OpenFile {
            path,
            relative,
            mcap,
            channels: Vec::new(),
            span: Span::default(),
            bytes_in_chunk: 0,
        });
        for id in 0..self.topics.len() {
            self.register_in_file(id)?;
        }
        Ok(())
    }

    fn register_in_file(&mut self, id: usize) -> Result<(), BagError> {
        let spec = &self.topics[id].spec;
        let file = self.file.as_mut().expect("a file is open until finish");
        debug_assert_eq!(file.channels.len(), id);
        let schema_id = file
            .mcap
            .add_schema(&spec.type_name, SCHEMA_ENCODING, spec.definition.as_bytes())
            .map_err(BagError::mcap(&file.path))?;
        let mut metadata = BTreeMap::new();
        metadata.insert(QOS_KEY.to_string(), spec.offered_qos_profiles.clone());
        metadata.insert(
            TYPE_HASH_KEY.to_string(),
            spec.type_description_hash.clone(),
        );
        let channel_id = file
            .mcap
            .add_channel(schema_id, &spec.name, MESSAGE_ENCODING, &metadata)
            .map_err(BagError::mcap(&file.path))?;
        file.channels.push(channel_id);
        Ok(())
    }

    fn finish_file(&mut self) -> Result<(), BagError> {
        let metadata = self.metadata().to_serialized_metadata()?;
        let mut file = self.file.take().expect("a file is open until finish");
        let mut record = BTreeMap::new();
        record.insert(SERIALIZED_METADATA_KEY.to_string(), metadata);
        file.mcap
            .write_metadata(&Metadata {
                name: ROSBAG2_METADATA_RECORD.to_string(),
                metadata: record,
            })
            .map_err(BagError::mcap(&file.path))?;
        file.mcap.finish().map_err(BagError::mcap(&file.path))?;
        let out = file
            .mcap
            .into_inner()
            .into_inner()
            .map_err(|e| BagError::Io {
                path: file.path.clone(),
                source: e.into_error(),
            })?;
        out.sync_all().map_err(BagError::io(&file.path))?;
        self.closed.push((file.relative, file.span));
        Ok(())
    }
}

impl Drop for BagWriter {
    /// The MCAP writer closes its file when dropped; nobody writes this bag any more, so the
    /// recording lock goes too (metadata.yaml stays stale until `recover`). A killed process
    /// runs no destructor and leaves the lock naming a dead process.
    fn drop(&mut self) {
        let _ = crate::lock::release(&self.dir);
    }
}

/// A ROS 2 topic name: absolute, of `[A-Za-z0-9_/~{}]`, no `//`, no trailing `/`.
fn validate_topic_name(name: &str) -> Result<(), BagError> {
    let fail = |reason| {
        Err(BagError::InvalidTopicName {
            name: name.to_string(),
            reason,
        })
    };
    if !name.starts_with('/') {
        return fail("must start with '/'");
    }
    if name.len() > 1 && name.ends_with('/') {
        return fail("must not end with '/'");
    }
    if name.contains("//") {
        return fail("must not contain '//'");
    }
    if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
    {
        return fail("only letters, digits, '_' and '/' allowed");
    }
    if name
        .split('/')
        .any(|part| part.starts_with(|c: char| c.is_ascii_digit()))
    {
        return fail("a name component must not start with a digit");
    }
    Ok(())
}

/// `package/msg/Type` (also `srv` and `action` interfaces).
fn validate_type_name(topic: &str, type_name: &str) -> Result<(), BagError> {
    let parts: Vec<&str> = type_name.split('/').collect();
    let ok = parts.len() == 3
        && parts
            .iter()
            .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        && matches!(parts[1], "msg" | "srv" | "action");
    if ok {
        Ok(())
    } else {
        Err(BagError::InvalidTypeName {
            topic: topic.to_string(),
            type_name: type_name.to_string(),
        })
    }
}

/// The 4-byte RTPS encapsulation header: `00 0x` with x a known representation id (CDR,
/// PL_CDR, XCDR2 in either byte order), then 2 option bytes.
fn has_encapsulation_header(data: &[u8]) -> bool {
    data.len() >= 4 && data[0] == 0 && data[1] <= 0x0b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names() {
        assert!(validate_topic_name("/sprl/episode_result").is_ok());
        assert!(validate_topic_name("/a").is_ok());
        for bad in ["a", "/a/", "/a//b", "/a b", "/1a", "/a-b"] {
            assert!(validate_topic_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn type_names() {
        assert!(validate_type_name("/t", "sprl_msgs/msg/Weights").is_ok());
        for bad in [
            "Weights",
            "sprl_msgs/Weights",
            "sprl_msgs/foo/Weights",
            "a//b",
        ] {
            assert!(validate_type_name("/t", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn encapsulation() {
        assert!(has_encapsulation_header(&[0, 1, 0, 0]));
        assert!(has_encapsulation_header(&[0, 0, 0, 0, 7]));
        assert!(!has_encapsulation_header(&[0, 1, 0]));
        assert!(!has_encapsulation_header(&[1, 0, 0, 0]));
        assert!(!has_encapsulation_header(&[0, 0x20, 0, 0]));
    }
}
