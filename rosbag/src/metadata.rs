//! rosbag2's `metadata.yaml` (`rosbag2_bagfile_information`, version 9), and the same document
//! without its outer key as stored in the MCAP metadata record `rosbag2` (key
//! `serialized_metadata`).
//!
//! Field names and order follow rosbag2_storage's YAML encoder. rosbags requires `version`,
//! `storage_identifier`, `relative_file_paths`, `duration`, `starting_time`, `message_count` and
//! `topics_with_message_count`; rosbag2 itself also reads `compression_format`,
//! `compression_mode`, `files`, `custom_data` and `ros_distro` for version 9.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_yaml_ng::Value;

use crate::BagError;

/// The metadata version written.
pub const METADATA_VERSION: u32 = 9;
/// The storage identifier of MCAP bags.
pub const STORAGE_IDENTIFIER: &str = "mcap";
/// The name of the bag's metadata file.
pub const METADATA_FILE: &str = "metadata.yaml";

/// `metadata.yaml` as a whole.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetadataFile {
    /// The one top-level key.
    pub rosbag2_bagfile_information: BagMetadata,
}

/// A duration in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Nanoseconds {
    /// Nanoseconds.
    pub nanoseconds: u64,
}

/// A time since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StartingTime {
    /// Nanoseconds since 1970-01-01 UTC.
    pub nanoseconds_since_epoch: u64,
}

/// The bag's metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    /// Format version (9 when written here).
    pub version: u32,
    /// `mcap`.
    pub storage_identifier: String,
    /// Last minus first message log time.
    pub duration: Nanoseconds,
    /// First message log time.
    pub starting_time: StartingTime,
    /// Messages in all files.
    pub message_count: u64,
    /// One entry per topic.
    pub topics_with_message_count: Vec<TopicWithMessageCount>,
    /// Whole-file or per-message compression format; empty (MCAP compresses chunks itself).
    #[serde(default)]
    pub compression_format: String,
    /// Whole-file or per-message compression mode; empty.
    #[serde(default)]
    pub compression_mode: String,
    /// The MCAP files, relative to the bag directory, in order.
    pub relative_file_paths: Vec<String>,
    /// Per-file times and counts.
    #[serde(default)]
    pub files: Vec<FileInformation>,
    /// Free key/value data of the recorder.
    #[serde(default)]
    pub custom_data: Option<BTreeMap<String, String>>,
    /// ROS distribution name of the recorder, if any.
    #[serde(default)]
    pub ros_distro: String,
}

/// A topic and its message count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithMessageCount {
    /// The topic.
    pub topic_metadata: TopicMetadata,
    /// Its messages in all files.
    pub message_count: u64,
}

/// What rosbag2 records about a topic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    /// Topic name, e.g. `/sprl/episode_result`.
    pub name: String,
    /// Type name, e.g. `sprl_msgs/msg/EpisodeResult`.
    #[serde(rename = "type")]
    pub type_name: String,
    /// `cdr`.
    pub serialization_format: String,
    /// Version 9: a YAML list of profiles; older versions: a YAML string.
    #[serde(default)]
    pub offered_qos_profiles: Value,
    /// RIHS01 type hash, or empty when unknown.
    #[serde(default)]
    pub type_description_hash: String,
}

/// One MCAP file of the bag.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileInformation {
    /// Relative path.
    pub path: String,
    /// First message log time in this file.
    pub starting_time: StartingTime,
    /// Last minus first log time in this file.
    pub duration: Nanoseconds,
    /// Messages in this file.
    pub message_count: u64,
}

/// Counts and times of messages, accumulated as they are written or read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Span {
    pub count: u64,
    /// First and last log time, if any message.
    pub times: Option<(u64, u64)>,
}

impl Span {
    pub fn add(&mut self, log_time: u64) {
        self.count += 1;
        self.times = Some(match self.times {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
    }

    pub fn merge(&mut self, other: &Span) {
        self.count += other.count;
        self.times = match (self.times, other.times) {
            (None, t) | (t, None) => t,
            (Some((a, b)), Some((c, d))) => Some((a.min(c), b.max(d))),
        };
    }

    fn start(&self) -> StartingTime {
        StartingTime {
            nanoseconds_since_epoch: self.times.map_or(0, |t| t.0),
        }
    }

    fn duration(&self) -> Nanoseconds {
        Nanoseconds {
            nanoseconds: self.times.map_or(0, |t| t.1 - t.0),
        }
    }
}

/// Everything metadata.yaml says about a topic, without the count.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TopicEntry {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos_profiles: Value,
    pub type_description_hash: String,
}

/// Builds the metadata of a bag from its topics (with counts) and files (with spans).
pub(crate) fn compose(
    topics: &[(TopicEntry, u64)],
    files: &[(String, Span)],
    custom_data: &BTreeMap<String, String>,
    ros_distro: &str,
) -> BagMetadata {
    let mut total = Span::default();
    for (_, span) in files {
        total.merge(span);
    }
    BagMetadata {
        version: METADATA_VERSION,
        storage_identifier: STORAGE_IDENTIFIER.to_string(),
        duration: total.duration(),
        starting_time: total.start(),
        message_count: total.count,
        topics_with_message_count: topics
            .iter()
            .map(|(t, count)| TopicWithMessageCount {
                topic_metadata: TopicMetadata {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    serialization_format: t.serialization_format.clone(),
                    offered_qos_profiles: t.offered_qos_profiles.clone(),
                    type_description_hash: t.type_description_hash.clone(),
                },
                message_count: *count,
            })
            .collect(),
        compression_format: String::new(),
        compression_mode: String::new(),
        relative_file_paths: files.iter().map(|(p, _)| p.clone()).collect(),
        files: files
            .iter()
            .map(|(p, s)| FileInformation {
                path: p.clone(),
                starting_time: s.start(),
                duration: s.duration(),
                message_count: s.count,
            })
            .collect(),
        custom_data: Some(custom_data.clone()),
        ros_distro: ros_distro.to_string(),
    }
}

impl BagMetadata {
    /// The YAML of `metadata.yaml`.
    pub fn to_metadata_yaml(&self) -> Result<String, BagError> {
        Ok(serde_yaml_ng::to_string(&MetadataFile {
            rosbag2_bagfile_information: self.clone(),
        })?)
    }

    /// The YAML stored in the MCAP `rosbag2` metadata record (no outer key).
    pub fn to_serialized_metadata(&self) -> Result<String, BagError> {
        Ok(serde_yaml_ng::to_string(self)?)
    }

    /// Reads `metadata.yaml` from a bag directory.
    pub fn read(bag_dir: &Path) -> Result<Self, BagError> {
        let path = bag_dir.join(METADATA_FILE);
        let text = std::fs::read_to_string(&path).map_err(BagError::io(&path))?;
        let file: MetadataFile =
            serde_yaml_ng::from_str(&text).map_err(|e| BagError::BadMetadata {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        Ok(file.rosbag2_bagfile_information)
    }

    /// Writes `metadata.yaml` into a bag directory: to a temporary file, synced, then renamed
    /// over the old one, so a crash leaves either the old or the new file.
    pub fn write(&self, bag_dir: &Path) -> Result<(), BagError> {
        let text = self.to_metadata_yaml()?;
        let tmp = bag_dir.join(format!("{METADATA_FILE}.tmp"));
        let path = bag_dir.join(METADATA_FILE);
        {
            use std::io::Write;
            let mut f = std::fs::File::create(&tmp).map_err(BagError::io(&tmp))?;
            f.write_all(text.as_bytes()).map_err(BagError::io(&tmp))?;
            f.sync_all().map_err(BagError::io(&tmp))?;
        }
        std::fs::rename(&tmp, &path).map_err(BagError::io(&path))?;
        Ok(())
    }
}
