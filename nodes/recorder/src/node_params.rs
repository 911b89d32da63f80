//! The recorder node's ROS parameters (`params/recorder.yaml`), declared once: each row of
//! the table gives type, default, unit, range and what goes wrong outside it, and
//! `pioneer_params::declare_params!` makes the struct, `Default`, `validate` and the
//! `ros2 param describe` table from it. The `record` tunables are also flags of the same
//! name ([`RecordFlags`]): a flag given wins over the parameter, and the merged set is
//! checked by the same `validate`, so `--chunk-size 0` is refused as `-p chunk_size:=0` is.

use crate::ChunkCompression;
use pioneer_params::FlagRefusal;
use serde::{Deserialize, Serialize};

pioneer_params::declare_params! {
    /// Parameters of `recorder record` (and the node around `play`): every key of
    /// `recorder: ros__parameters:`; unknown keys are refused.
    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    pub struct RecorderParams {
        /// Chunk compression inside the .mcap files: zstd writes the smallest bags, lz4
        /// costs the least CPU.
        compression: ChunkCompression = ChunkCompression::Zstd, "zstd | lz4 | none", -;
        /// Uncompressed chunk size target; everything in the open chunk is lost to a kill -9.
        chunk_size: i64 = 1024 * 1024, "bytes", (1024 <= n <= 1e10),
            "a chunk per message, or one chunk larger than memory";
        /// Start a new file DIR_N.mcap when the current one reaches this size.
        max_bag_size: i64 = 0, "bytes", (0 <= n <= 1e15) "0 = never",
            "a negative size means nothing";
        /// Start a new file after this much recorded time.
        max_bag_duration: f64 = 0.0, "s", (0 <= x <= 1e9) "0 = never",
            "a negative duration means nothing";
        /// Close the open chunk and push it to disk this often: the most a kill -9 can lose.
        flush_period: f64 = 1.0, "s", (0 < x <= 1e6),
            "the chunk would never be flushed, or flushed in a busy loop";
        /// How often the graph is searched for new topics (-a records topics that appear
        /// later); too large misses the first messages of a new topic.
        discovery_period: f64 = 0.1, "s", (0 < x <= 1e6),
            "new topics would never be found, or searched for in a busy loop";
        /// Samples per topic DDS holds before dropping the oldest: how far recording may
        /// fall behind a burst without loss.
        cache_samples: i64 = 20_000, "samples", (1 <= n <= 2147483647),
            "DDS would hold no sample, or more than its history can count";
        /// Bytes per topic DDS holds before dropping the oldest (the sample limit is this
        /// over the largest of the topic's first 32 samples, at most cache_samples): the
        /// recorder's memory per topic.
        max_cache_size: i64 = 4 * 1024 * 1024, "bytes", (1024 <= n <= 1e12),
            "no sample of /odom would fit, or memory would not be bounded";
    }
}

/// The flags of `recorder record` that stand for its parameters: the same names
/// (`--chunk-size` is `chunk_size`), each optional; one given wins over the parameter.
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct RecordFlags {
    /// Chunk compression [default: parameter `compression`, zstd].
    #[arg(long, value_enum)]
    pub compression: Option<ChunkCompression>,
    /// Uncompressed chunk size target [bytes] [default: 1048576].
    #[arg(long)]
    pub chunk_size: Option<i64>,
    /// Split into a new file after this many bytes (0: never) [default: 0].
    #[arg(short = 'b', long = "max-bag-size")]
    pub max_bag_size: Option<i64>,
    /// Split into a new file after this many seconds of messages (0: never) [default: 0].
    #[arg(short = 'd', long = "max-bag-duration")]
    pub max_bag_duration: Option<f64>,
    /// Close the open chunk this often [s]: what a kill -9 can lose at most [default: 1].
    #[arg(long)]
    pub flush_period: Option<f64>,
    /// Search the graph for new topics this often [s] [default: 0.1].
    #[arg(long)]
    pub discovery_period: Option<f64>,
    /// Samples per topic DDS holds before dropping the oldest: how far recording may fall
    /// behind a burst without loss (memory: this × message size per topic) [default: 20000].
    #[arg(long)]
    pub cache_samples: Option<i64>,
    /// Bytes per topic DDS holds before dropping the oldest: the sample limit is this over
    /// the largest of the topic's first 32 samples (1000 until then), at most
    /// --cache-samples. Taken samples stay in the cache up to the limit, so this is also
    /// the recorder's memory per topic [default: 4194304].
    #[arg(long)]
    pub max_cache_size: Option<i64>,
}

impl RecordFlags {
    /// The parameters with every flag given put over them, checked as the parameters are
    /// (a refusal names the flag). `params` passed their own check when the node started,
    /// so a refusal here is a flag's.
    pub fn over(&self, params: &RecorderParams) -> Result<RecorderParams, FlagRefusal> {
        let mut p = params.clone();
        pioneer_params::put_flags!(
            self => p;
            compression,
            chunk_size,
            max_bag_size,
            max_bag_duration,
            flush_period,
            discovery_period,
            cache_samples,
            max_cache_size
        );
        p.validate().map_err(|bad| bad.as_flag())?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn defaults_validate_and_bad_values_name_the_key() {
        assert!(RecorderParams::default().validate().is_ok());
        assert!(serde_yaml_ng::from_str::<RecorderParams>("compression: gzip").is_err());
        let bad = RecorderParams {
            cache_samples: 0,
            ..Default::default()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "parameter `cache_samples` = 0: expected an integer in [1, 2147483647]; \
             DDS would hold no sample, or more than its history can count"
        );
    }

    #[test]
    fn params_file_parses_validates_and_documents_every_key() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/recorder.yaml");
        let section = pioneer_params::node_section_of_params_file(path, "recorder");
        let p: RecorderParams =
            serde_yaml_ng::from_value(section.clone()).expect("keys match RecorderParams");
        assert_eq!(p, RecorderParams::default(), "the file states the defaults");
        for (k, _) in RecorderParams::DESCRIPTIONS {
            assert!(
                section.get(k).is_some(),
                "{k} missing from params/recorder.yaml"
            );
        }
    }

    #[test]
    fn compression_reads_the_same_from_the_params_file_and_the_command_line() {
        for (name, c) in [
            ("zstd", ChunkCompression::Zstd),
            ("lz4", ChunkCompression::Lz4),
            ("none", ChunkCompression::None),
        ] {
            let p: RecorderParams =
                serde_yaml_ng::from_str(&format!("compression: {name}")).expect(name);
            assert_eq!(p.compression, c);
            assert_eq!(
                ChunkCompression::from_str(name, false),
                Ok(c),
                "clap's name"
            );
        }
    }

    #[test]
    fn a_flag_wins_over_its_parameter_and_is_checked_as_the_parameter_is() {
        let params = RecorderParams {
            flush_period: 0.5,
            chunk_size: 4096,
            ..Default::default()
        };
        let flags = RecordFlags {
            chunk_size: Some(8192),
            compression: Some(ChunkCompression::Lz4),
            ..Default::default()
        };
        let p = flags.over(&params).expect("valid");
        assert_eq!(
            (p.chunk_size, p.flush_period, p.compression),
            (8192, 0.5, ChunkCompression::Lz4)
        );
        assert_eq!(RecordFlags::default().over(&params), Ok(params.clone()));
        for (flags, starts) in [
            (
                RecordFlags {
                    chunk_size: Some(0),
                    ..Default::default()
                },
                "--chunk-size: expected an integer in [1024, 1e10] (as the parameter `chunk_size`)",
            ),
            (
                RecordFlags {
                    flush_period: Some(f64::NAN),
                    ..Default::default()
                },
                "--flush-period: expected a value in (0, 1e6]",
            ),
            (
                RecordFlags {
                    max_bag_size: Some(-1),
                    ..Default::default()
                },
                "--max-bag-size: expected an integer in [0, 1e15] (0 = never)",
            ),
        ] {
            let e = flags.over(&params).unwrap_err().to_string();
            assert!(e.starts_with(starts), "{e}");
        }
    }
}
