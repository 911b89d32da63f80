//! Writes a rosbag2 (Jazzy) bag directory: `DIR_0.mcap`, `DIR_1.mcap`, … and `metadata.yaml`.
//!
//! Each MCAP file has profile `ros2`, one `ros2msg` schema per type (full dependency text from
//! `msgs`), one `cdr` channel per topic with `offered_qos_profiles` and `topic_type_hash`
//! metadata, chunks compressed with zstd or lz4, and — just before its summary — the `rosbag2`
//! metadata record holding the bag's metadata so far, as rosbag2's MCAP plugin writes it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::BagError;
use crate::metadata::{
    BagMetadata, FileInformation, Nanoseconds, SinceEpoch, TopicInformation, TopicMetadata,
};
use crate::qos::{self, QosProfile};

/// Chunk compression inside the MCAP files (the `compression` parameter and flag: `none`,
/// `zstd` or `lz4`, read alike by serde and clap).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum ChunkCompression {
    /// zstd: the smallest bags.
    Zstd,
    /// lz4: the least CPU.
    Lz4,
    /// Chunks stored as they are.
    None,
}

impl ChunkCompression {
    /// The name MCAP chunk records carry (`""` for none).
    pub fn mcap_name(self) -> &'static str {
        match self {
            ChunkCompression::None => "",
            ChunkCompression::Zstd => "zstd",
            ChunkCompression::Lz4 => "lz4",
        }
    }

    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            ChunkCompression::None => None,
            ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
            ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
        }
    }
}

/// How the bag is written.
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    pub compression: ChunkCompression,
    /// Target uncompressed chunk size; a chunk is closed (and so on disk, readable after a
    /// crash) when it reaches this size or when [`BagWriter::flush`] is called.
    pub chunk_size_bytes: u64,
    /// Start a new file once the current one reaches this size (`None`: never).
    pub max_file_size_bytes: Option<u64>,
    /// Start a new file once its messages span this long (`None`: never).
    pub max_file_duration_ns: Option<u64>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: ChunkCompression::Zstd,
            chunk_size_bytes: 1024 * 1024,
            max_file_size_bytes: None,
            max_file_duration_ns: None,
        }
    }
}

/// What a topic is, as recorded in the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSpec {
    pub name: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    pub offered_qos: Vec<QosProfile>,
    /// `RIHS01_…` if the publisher announced it, else empty.
    pub type_hash: String,
}

/// Index of a topic added to a [`BagWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct TopicId(usize);

/// Result of [`BagWriter::add_topic`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AddedTopic {
    pub id: TopicId,
    /// No `.msg` text is known for the type: its messages are stored without a schema.
    pub schema_missing: bool,
}

struct TopicState {
    spec: TopicSpec,
    schema_text: Option<String>,
    message_count: u64,
}

/// Counts the bytes that reach the file, so splitting by size needs no `stat`.
struct CountingFile {
    inner: BufWriter<File>,
    position: u64,
    /// Shared with [`OpenFile`]: `mcap::Writer` does not lend its sink back.
    end: Arc<AtomicU64>,
}

impl Write for CountingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.position += n as u64;
        self.end.fetch_max(self.position, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for CountingFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.position = self.inner.seek(pos)?;
        self.end.fetch_max(self.position, Ordering::Relaxed);
        Ok(self.position)
    }
}

struct OpenFile {
    writer: mcap::Writer<CountingFile>,
    relative_path: String,
    absolute_path: PathBuf,
    end_bytes: Arc<AtomicU64>,
    schema_ids: BTreeMap<String, u16>,
    channel_ids: Vec<Option<u16>>,
    sequences: Vec<u32>,
    first_log_ns: Option<u64>,
    last_log_ns: u64,
    message_count: u64,
    /// Payload bytes buffered in the open chunk (not yet counted by `CountingFile`).
    pending_bytes: u64,
}

/// Writes one bag directory. Call [`BagWriter::close`] to finish it; dropping an open writer
/// closes it on a best-effort basis.
pub struct BagWriter {
    dir: PathBuf,
    base_name: String,
    options: WriterOptions,
    library: String,
    topics: Vec<TopicState>,
    by_name: BTreeMap<String, TopicId>,
    file: Option<OpenFile>,
    files: Vec<FileInformation>,
    closed: bool,
}

impl BagWriter {
    /// Creates `dir` (which must not exist yet, as with `ros2 bag record -o`) and opens
    /// `dir/<name>_0.mcap`.
    pub fn create(dir: &Path, options: WriterOptions) -> Result<BagWriter, BagError> {
        if dir.exists() {
            return Err(BagError::Config(format!(
                "output directory {} already exists",
                dir.display()
            )));
        }
        std::fs::create_dir_all(dir).map_err(|e| BagError::io(dir, e))?;
        let base_name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| "bag".to_string());
        let mut w = BagWriter {
            dir: dir.to_path_buf(),
            base_name,
            options,
            library: format!(
                "pioneer-rl recorder {}, mcap-rs {}",
                env!("CARGO_PKG_VERSION"),
                mcap::VERSION
            ),
            topics: Vec::new(),
            by_name: BTreeMap::new(),
            file: None,
            files: Vec::new(),
            closed: false,
        };
        w.open_next_file()?;
        Ok(w)
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds a topic (once; adding the same name again returns the first id).
    pub fn add_topic(&mut self, spec: TopicSpec) -> Result<AddedTopic, BagError> {
        if let Some(&id) = self.by_name.get(&spec.name) {
            let schema_missing = self.topics[id.0].schema_text.is_none();
            return Ok(AddedTopic { id, schema_missing });
        }
        let schema_text = msgs::type_info(&spec.type_name).map(|t| t.schema_text());
        let schema_missing = schema_text.is_none();
        let id = TopicId(self.topics.len());
        self.topics.push(TopicState {
            spec: spec.clone(),
            schema_text,
            message_count: 0,
        });
        self.by_name.insert(spec.name, id);
        let file = self.file.as_mut().ok_or(BagError::Closed)?;
        file.channel_ids.push(None);
        file.sequences.push(0);
        add_channel(file, &self.topics[id.0], id)?;
        Ok(AddedTopic { id, schema_missing })
    }

    /// The id of an added topic.
    pub fn topic_id(&self, name: &str) -> Option<TopicId> {
        self.by_name.get(name).copied()
    }

    /// Writes one message: `log_time_ns` is when it was received, `publish_time_ns` when it was
    /// sent (the DDS source timestamp), both nanoseconds since the Unix epoch; `payload` is the
    /// complete CDR payload including its 4-byte encapsulation header.
    pub fn write(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        publish_time_ns: u64,
        payload: &[u8],
    ) -> Result<(), BagError> {
        if topic.0 >= self.topics.len() {
            return Err(BagError::Config(format!("unknown topic id {}", topic.0)));
        }
        if self.should_split(log_time_ns) {
            self.finish_file()?;
            self.open_next_file()?;
        }
        let file = self.file.as_mut().ok_or(BagError::Closed)?;
        let channel_id = match file.channel_ids[topic.0] {
            Some(c) => c,
            None => add_channel(file, &self.topics[topic.0], topic)?,
        };
        let sequence = file.sequences[topic.0];
        file.sequences[topic.0] = sequence.wrapping_add(1);
        let before = file.writer_end();
        file.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence,
                log_time: log_time_ns,
                publish_time: publish_time_ns,
            },
            payload,
        )?;
        if file.writer_end() == before {
            file.pending_bytes += payload.len() as u64 + 31;
        } else {
            file.pending_bytes = 0;
        }
        file.first_log_ns.get_or_insert(log_time_ns);
        file.first_log_ns = file.first_log_ns.map(|f| f.min(log_time_ns));
        file.last_log_ns = file.last_log_ns.max(log_time_ns);
        file.message_count += 1;
        self.topics[topic.0].message_count += 1;
        Ok(())
    }

    /// Closes the open chunk and pushes it to the OS, so a crash after this loses nothing
    /// written before it.
    pub fn flush(&mut self) -> Result<(), BagError> {
        let file = self.file.as_mut().ok_or(BagError::Closed)?;
        file.writer.flush()?;
        file.pending_bytes = 0;
        Ok(())
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.topics.iter().map(|t| t.message_count).sum()
    }

    /// Finishes the open file and writes `metadata.yaml`; returns the final metadata.
    pub fn close(mut self) -> Result<BagMetadata, BagError> {
        self.close_inner()
    }

    fn close_inner(&mut self) -> Result<BagMetadata, BagError> {
        if self.closed {
            return Err(BagError::Closed);
        }
        self.closed = true;
        self.finish_file()?;
        let metadata = self.metadata();
        metadata.write(&self.dir)?;
        Ok(metadata)
    }

    fn should_split(&self, log_time_ns: u64) -> bool {
        let Some(file) = &self.file else {
            return false;
        };
        if file.message_count == 0 {
            return false;
        }
        let too_big = self
            .options
            .max_file_size_bytes
            .is_some_and(|max| file.writer_end() + file.pending_bytes >= max);
        let too_long = match (self.options.max_file_duration_ns, file.first_log_ns) {
            (Some(max), Some(first)) => log_time_ns.saturating_sub(first) >= max,
            _ => false,
        };
        too_big || too_long
    }

    fn open_next_file(&mut self) -> Result<(), BagError> {
        let index = self.files.len();
        let relative_path = format!("{}_{index}.mcap", self.base_name);
        let absolute_path = self.dir.join(&relative_path);
        let f = File::create(&absolute_path).map_err(|e| BagError::io(&absolute_path, e))?;
        let end_bytes = Arc::new(AtomicU64::new(0));
        let sink = CountingFile {
            inner: BufWriter::with_capacity(1 << 16, f),
            position: 0,
            end: Arc::clone(&end_bytes),
        };
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(self.library.clone())
            .compression(self.options.compression.to_mcap())
            .chunk_size(Some(self.options.chunk_size_bytes.max(1024)))
            // One compression thread: the machine is shared, and the writer is not the
            // bottleneck at robot message rates.
            .compression_threads(0)
            .create(sink)?;
        let mut file = OpenFile {
            writer,
            relative_path,
            absolute_path,
            end_bytes,
            schema_ids: BTreeMap::new(),
            channel_ids: vec![None; self.topics.len()],
            sequences: vec![0; self.topics.len()],
            first_log_ns: None,
            last_log_ns: 0,
            message_count: 0,
            pending_bytes: 0,
        };
        // Like rosbag2, every file describes every topic known so far.
        for (i, t) in self.topics.iter().enumerate() {
            add_channel(&mut file, t, TopicId(i))?;
        }
        self.file = Some(file);
        Ok(())
    }

    fn finish_file(&mut self) -> Result<(), BagError> {
        let Some(file) = self.file.take() else {
            return Ok(());
        };
        let info = file_information(&file);
        self.files.push(info);
        let mut file = file;
        let record = self.metadata().to_yaml_record()?;
        let mut entries = BTreeMap::new();
        entries.insert("serialized_metadata".to_string(), record);
        file.writer.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".to_string(),
            metadata: entries,
        })?;
        file.writer.finish()?;
        let mut sink = file.writer.into_inner();
        sink.flush()
            .map_err(|e| BagError::io(&file.absolute_path, e))?;
        Ok(())
    }

    /// The bag's metadata over the finished files.
    fn metadata(&self) -> BagMetadata {
        build_metadata(
            self.topics.iter().map(|t| (&t.spec, t.message_count)),
            self.files.clone(),
        )
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if !self.closed {
            // Best effort: an error here has nowhere to go; `recorder reindex` recovers.
            let _ = self.close_inner();
        }
    }
}

impl OpenFile {
    /// Bytes handed to the file so far.
    fn writer_end(&self) -> u64 {
        self.end_bytes.load(Ordering::Relaxed)
    }
}

fn add_channel(file: &mut OpenFile, topic: &TopicState, id: TopicId) -> Result<u16, BagError> {
    let schema_id = match &topic.schema_text {
        Some(text) => match file.schema_ids.get(&topic.spec.type_name) {
            Some(&s) => s,
            None => {
                let s =
                    file.writer
                        .add_schema(&topic.spec.type_name, "ros2msg", text.as_bytes())?;
                file.schema_ids.insert(topic.spec.type_name.clone(), s);
                s
            }
        },
        // No definition known: schema id 0 (no schema), which MCAP readers accept; the type
        // name still travels in metadata.yaml.
        None => 0,
    };
    let mut meta = BTreeMap::new();
    meta.insert(
        "offered_qos_profiles".to_string(),
        qos::profiles_to_yaml(&topic.spec.offered_qos)?,
    );
    meta.insert("topic_type_hash".to_string(), topic.spec.type_hash.clone());
    let channel = file
        .writer
        .add_channel(schema_id, &topic.spec.name, "cdr", &meta)?;
    file.channel_ids[id.0] = Some(channel);
    Ok(channel)
}

fn file_information(f: &OpenFile) -> FileInformation {
    let first = f.first_log_ns.unwrap_or(0);
    FileInformation {
        path: f.relative_path.clone(),
        starting_time: SinceEpoch {
            nanoseconds_since_epoch: first,
        },
        duration: Nanoseconds {
            nanoseconds: f.last_log_ns.saturating_sub(first),
        },
        message_count: f.message_count,
    }
}

/// Bag metadata from topics with their counts and the per-file information.
pub fn build_metadata<'a>(
    topics: impl Iterator<Item = (&'a TopicSpec, u64)>,
    files: Vec<FileInformation>,
) -> BagMetadata {
    let mut m = BagMetadata::new_mcap();
    m.topics_with_message_count = topics
        .map(|(spec, count)| TopicInformation {
            topic_metadata: TopicMetadata {
                name: spec.name.clone(),
                type_name: spec.type_name.clone(),
                serialization_format: "cdr".to_string(),
                offered_qos_profiles: spec.offered_qos.clone(),
                type_description_hash: spec.type_hash.clone(),
            },
            message_count: count,
        })
        .collect();
    let with_messages: Vec<&FileInformation> =
        files.iter().filter(|f| f.message_count > 0).collect();
    let start = with_messages
        .iter()
        .map(|f| f.starting_time.nanoseconds_since_epoch)
        .min()
        .unwrap_or(0);
    let end = with_messages
        .iter()
        .map(|f| f.starting_time.nanoseconds_since_epoch + f.duration.nanoseconds)
        .max()
        .unwrap_or(0);
    m.starting_time.nanoseconds_since_epoch = start;
    m.duration.nanoseconds = end.saturating_sub(start);
    m.message_count = files.iter().map(|f| f.message_count).sum();
    m.relative_file_paths = files.iter().map(|f| f.path.clone()).collect();
    m.files = files;
    m
}
