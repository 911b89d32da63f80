//! `metadata.yaml` of a rosbag2 bag directory, version 9 as Jazzy writes it, and the same
//! structure as the `serialized_metadata` entry of the `rosbag2` MCAP metadata record.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize};

use crate::BagError;
use crate::qos::{self, QosProfile};

/// The metadata version this crate writes (rosbag2 Jazzy).
pub const METADATA_VERSION: u32 = 9;
/// The file every rosbag2 bag directory holds.
pub const METADATA_FILE: &str = "metadata.yaml";

/// A span of time in nanoseconds (`duration: {nanoseconds: N}`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

/// A wall-clock instant (`starting_time: {nanoseconds_since_epoch: N}`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

/// One topic's description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    /// ROS type, `pkg/msg/Type`.
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    #[serde(deserialize_with = "qos_list_or_string", default)]
    pub offered_qos_profiles: Vec<QosProfile>,
    /// `RIHS01_<sha256 hex>` when the publisher announced it, else empty.
    #[serde(default)]
    pub type_description_hash: String,
}

/// A topic and how many messages of it the bag holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicInformation {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

/// One storage file of the bag.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileInformation {
    /// Relative to the bag directory.
    pub path: String,
    pub starting_time: SinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// The whole bag description (`rosbag2_bagfile_information`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: SinceEpoch,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicInformation>,
    /// File-level compression (rosbag2's `--compression-format`). MCAP chunk compression is
    /// internal to the storage file, so rosbag2 leaves this empty for it, and so do we.
    #[serde(default)]
    pub compression_format: String,
    #[serde(default)]
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub files: Vec<FileInformation>,
    #[serde(default)]
    pub custom_data: Option<BTreeMap<String, String>>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Serialize, Deserialize)]
struct MetadataDocument {
    rosbag2_bagfile_information: BagMetadata,
}

/// Accepts version 9's sequence of profiles and older versions' YAML string of them.
fn qos_list_or_string<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<QosProfile>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        List(Vec<QosProfile>),
        Text(String),
    }
    match Option::<Either>::deserialize(d)? {
        None => Ok(Vec::new()),
        Some(Either::List(l)) => Ok(l),
        // Pre-9 text wrote policies as integers; a bag we cannot parse still reads, QoS-less.
        Some(Either::Text(t)) => Ok(qos::profiles_from_yaml(&t).unwrap_or_default()),
    }
}

impl BagMetadata {
    /// Empty metadata for an MCAP bag.
    pub fn new_mcap() -> BagMetadata {
        BagMetadata {
            version: METADATA_VERSION,
            storage_identifier: "mcap".to_string(),
            duration: Nanoseconds::default(),
            starting_time: SinceEpoch::default(),
            message_count: 0,
            topics_with_message_count: Vec::new(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: Vec::new(),
            files: Vec::new(),
            custom_data: None,
            ros_distro: "jazzy".to_string(),
        }
    }

    /// `metadata.yaml` text.
    pub fn to_yaml_document(&self) -> Result<String, BagError> {
        let doc = MetadataDocument {
            rosbag2_bagfile_information: self.clone(),
        };
        serde_yaml_ng::to_string(&doc).map_err(|e| BagError::Yaml(e.to_string()))
    }

    /// The bare structure, as rosbag2 stores it in the MCAP `rosbag2` metadata record.
    pub fn to_yaml_record(&self) -> Result<String, BagError> {
        serde_yaml_ng::to_string(self).map_err(|e| BagError::Yaml(e.to_string()))
    }

    /// Parses `metadata.yaml` text.
    pub fn from_yaml_document(text: &str) -> Result<BagMetadata, BagError> {
        let doc: MetadataDocument = serde_yaml_ng::from_str(text)
            .map_err(|e| BagError::Yaml(format!("{METADATA_FILE}: {e}")))?;
        Ok(doc.rosbag2_bagfile_information)
    }

    /// Reads `DIR/metadata.yaml`.
    pub fn read(dir: &Path) -> Result<BagMetadata, BagError> {
        let path = dir.join(METADATA_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| BagError::io(&path, e))?;
        BagMetadata::from_yaml_document(&text)
    }

    /// Writes `DIR/metadata.yaml` atomically (temp file + rename), so a crash mid-write never
    /// leaves a half file.
    pub fn write(&self, dir: &Path) -> Result<(), BagError> {
        let path = dir.join(METADATA_FILE);
        let tmp = dir.join(format!(".{METADATA_FILE}.tmp"));
        std::fs::write(&tmp, self.to_yaml_document()?).map_err(|e| BagError::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| BagError::io(&path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qos::{Durability, Reliability};

    fn sample() -> BagMetadata {
        let mut m = BagMetadata::new_mcap();
        m.message_count = 3;
        m.starting_time.nanoseconds_since_epoch = 1_700_000_000_000_000_000;
        m.duration.nanoseconds = 2_000;
        m.topics_with_message_count.push(TopicInformation {
            topic_metadata: TopicMetadata {
                name: "/odom".into(),
                type_name: "nav_msgs/msg/Odometry".into(),
                serialization_format: "cdr".into(),
                offered_qos_profiles: vec![QosProfile::offered(
                    Reliability::Reliable,
                    Durability::Volatile,
                )],
                type_description_hash: String::new(),
            },
            message_count: 3,
        });
        m.relative_file_paths.push("b_0.mcap".into());
        m
    }

    #[test]
    fn document_has_every_version_9_field() {
        let text = sample().to_yaml_document().unwrap();
        for key in [
            "rosbag2_bagfile_information:",
            "version: 9",
            "storage_identifier: mcap",
            "nanoseconds: 2000",
            "nanoseconds_since_epoch: 1700000000000000000",
            "message_count: 3",
            "topics_with_message_count:",
            "topic_metadata:",
            "type: nav_msgs/msg/Odometry",
            "serialization_format: cdr",
            "offered_qos_profiles:",
            "type_description_hash:",
            "compression_format:",
            "compression_mode:",
            "relative_file_paths:",
            "files:",
            "custom_data:",
            "ros_distro: jazzy",
        ] {
            assert!(text.contains(key), "missing {key} in\n{text}");
        }
        assert_eq!(BagMetadata::from_yaml_document(&text).unwrap(), sample());
    }

    #[test]
    fn version_8_qos_string_still_reads() {
        let text = sample()
            .to_yaml_document()
            .unwrap()
            .replace("version: 9", "version: 8");
        let mut doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).unwrap();
        doc["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"] =
            serde_yaml_ng::Value::String("- history: 3\n".into());
        let back = serde_yaml_ng::to_string(&doc).unwrap();
        let m = BagMetadata::from_yaml_document(&back).unwrap();
        assert_eq!(m.version, 8);
        assert!(
            m.topics_with_message_count[0]
                .topic_metadata
                .offered_qos_profiles
                .is_empty()
        );
    }

    #[test]
    fn broken_yaml_is_an_error_not_a_panic() {
        assert!(BagMetadata::from_yaml_document("rosbag2_bagfile_information: [").is_err());
        assert!(BagMetadata::from_yaml_document("hello: 1").is_err());
    }
}
