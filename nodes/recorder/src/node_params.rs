//! The recorder node's ROS parameters (`params/recorder.yaml`): the `record` tunables, each
//! also a flag of the same name; a flag given on the command line wins.

use node_runtime::{Invalid, NodeParams, check_positive, check_range};
use serde::{Deserialize, Serialize};

/// Parameters of `recorder record` (and the node around `play`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecorderParams {
    /// Chunk compression: `zstd`, `lz4` or `none`.
    pub compression: String,
    /// Uncompressed chunk size target [bytes].
    pub chunk_size: i64,
    /// Split size [bytes]; 0 = never.
    pub max_bag_size: i64,
    /// Split duration [s]; 0 = never.
    pub max_bag_duration: f64,
    /// Chunk flush period [s].
    pub flush_period: f64,
    /// Graph search period [s].
    pub discovery_period: f64,
    /// DDS samples held per topic, at most.
    pub cache_samples: i64,
    /// DDS bytes held per topic, at most (after its first samples have been sized).
    pub max_cache_size: i64,
}

impl Default for RecorderParams {
    fn default() -> Self {
        RecorderParams {
            compression: "zstd".into(),
            chunk_size: 1024 * 1024,
            max_bag_size: 0,
            max_bag_duration: 0.0,
            flush_period: 1.0,
            discovery_period: 0.1,
            cache_samples: 20_000,
            max_cache_size: 4 * 1024 * 1024,
        }
    }
}

impl NodeParams for RecorderParams {
    fn validate(&self) -> Result<(), Invalid> {
        if !["zstd", "lz4", "none"].contains(&self.compression.as_str()) {
            return Err(Invalid::new("compression", "one of zstd, lz4, none"));
        }
        check_range("chunk_size", self.chunk_size as f64, 1024.0, 1e10)?;
        check_range("max_bag_size", self.max_bag_size as f64, 0.0, 1e15)?;
        check_range("max_bag_duration", self.max_bag_duration, 0.0, 1e9)?;
        check_positive("flush_period", self.flush_period)?;
        check_positive("discovery_period", self.discovery_period)?;
        check_range(
            "cache_samples",
            self.cache_samples as f64,
            1.0,
            f64::from(i32::MAX),
        )?;
        check_range("max_cache_size", self.max_cache_size as f64, 1024.0, 1e12)
    }

    fn describe(key: &str) -> Option<&'static str> {
        Some(match key {
            "compression" => "Chunk compression: zstd, lz4 or none",
            "chunk_size" => "Uncompressed chunk size target [bytes]",
            "max_bag_size" => "Start a new .mcap file after this many bytes; 0 = never",
            "max_bag_duration" => {
                "Start a new .mcap file after this much recorded time [s]; 0 = never"
            }
            "flush_period" => "Close the open chunk this often [s]: the most a kill -9 can lose",
            "discovery_period" => "How often the graph is searched for new topics [s]",
            "cache_samples" => "Samples per topic DDS holds before dropping the oldest, at most",
            "max_cache_size" => {
                "Bytes per topic DDS holds before dropping the oldest (sized on its first 32 samples)"
            }
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_compression_is_named() {
        assert!(RecorderParams::default().validate().is_ok());
        let bad = RecorderParams {
            compression: "gzip".into(),
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "compression");
    }
}
