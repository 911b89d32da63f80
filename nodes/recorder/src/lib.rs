//! The recorder's bag core, with no DDS in it: rosbag2 (Jazzy) bag directories with MCAP
//! storage — writing ([`BagWriter`]), reading and scanning damaged files ([`reader`]),
//! `info` text ([`info`]), `reindex` ([`reader::reindex`]), and playback timing ([`play`]);
//! and the raw-CDR view of the DDS graph that recording and the viz bridge share ([`graph`]).

pub mod graph;
pub mod info;
pub mod metadata;
pub mod names;
pub mod node_params;
pub mod play;
pub mod qos;
pub mod reader;
pub mod timefmt;
pub mod writer;

use std::path::Path;

pub use metadata::BagMetadata;
pub use qos::QosProfile;
pub use reader::{BagMessage, BagReader};
pub use writer::{BagWriter, ChunkCompression, TopicId, TopicSpec, WriterOptions};

/// Everything that can go wrong with a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// A file or directory could not be read or written.
    #[error("{path}: {error}")]
    Io { path: String, error: std::io::Error },
    /// A file is not an MCAP file at all.
    #[error("{0}: not an MCAP file (bad magic bytes)")]
    NotMcap(String),
    /// An MCAP file that is not a ROS 2 bag (wrong profile or message encoding).
    #[error("{path}: not a ROS 2 bag: {reason}")]
    Foreign { path: String, reason: String },
    /// The MCAP library rejected a record.
    #[error("MCAP")]
    Mcap(#[from] mcap::McapError),
    /// YAML (metadata or QoS) that does not parse.
    #[error("YAML: {0}")]
    Yaml(String),
    /// A directory with no bag files in it.
    #[error("{0}: no .mcap files and no metadata.yaml listing any")]
    NoBag(String),
    /// A bad option or use.
    #[error("{0}")]
    Config(String),
    /// The writer was already closed.
    #[error("bag writer already closed")]
    Closed,
}

impl BagError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> BagError {
        BagError::Io {
            path: path.display().to_string(),
            error: source,
        }
    }
}
