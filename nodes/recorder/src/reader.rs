//! Reads bag directories record by record, so that a file cut off mid-write (no summary, no
//! footer, a half chunk at the end) still yields every message of its complete chunks, and a
//! damaged or foreign file gives an error instead of a panic.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Record};

use crate::BagError;
use crate::metadata::{BagMetadata, FileInformation, METADATA_FILE, Nanoseconds, SinceEpoch};
use crate::qos::{self, QosProfile};
use crate::writer::{TopicSpec, build_metadata};

/// One recorded message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    pub topic: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// Receive time, ns since the Unix epoch.
    pub log_time_ns: u64,
    /// Send time (DDS source timestamp), ns since the Unix epoch.
    pub publish_time_ns: u64,
    /// Complete CDR payload with its encapsulation header.
    pub data: Vec<u8>,
}

/// A channel as its MCAP records describe it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    pub topic: String,
    /// From the schema name; empty for a schema-less channel until metadata names it.
    pub type_name: String,
    pub schema_encoding: String,
    pub schema_text: Vec<u8>,
    pub offered_qos: Vec<QosProfile>,
    pub type_hash: String,
    /// The `offered_qos_profiles` text exactly as stored.
    pub offered_qos_text: String,
}

/// What one pass over a file found.
#[derive(Debug, Clone, Default)]
pub struct FileScan {
    pub path: PathBuf,
    pub size_bytes: u64,
    pub profile: String,
    pub library: String,
    /// Data end, summary and footer all present and read without error.
    pub complete: bool,
    /// Why reading stopped before the end (truncation, corruption).
    pub problem: Option<String>,
    pub chunk_compressions: BTreeSet<String>,
    pub chunk_count: u64,
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub message_counts: BTreeMap<u16, u64>,
    pub first_log_ns: Option<u64>,
    pub last_log_ns: u64,
    pub message_count: u64,
    /// `serialized_metadata` of the `rosbag2` metadata record, if the file got that far.
    pub rosbag2_metadata: Option<String>,
}

/// Larger records are treated as damage (a corrupt length), not allocated.
const MAX_RECORD_BYTES: usize = 1 << 31;

/// A message as the scan delivers it, before the channel is resolved to names.
pub struct RawRecord {
    pub header: MessageHeader,
    pub data: Vec<u8>,
}

/// Reads `path` record by record, calling `on_message` for each message of each complete
/// chunk (and each message outside chunks), in file order.
pub fn scan_file(
    path: &Path,
    on_message: &mut dyn FnMut(&ChannelInfo, RawRecord),
) -> Result<FileScan, BagError> {
    let buf = std::fs::read(path).map_err(|e| BagError::io(path, e))?;
    let display = path.display().to_string();
    if buf.len() < mcap::MAGIC.len() || !buf.starts_with(mcap::MAGIC) {
        return Err(BagError::NotMcap(display));
    }
    let mut scan = FileScan {
        path: path.to_path_buf(),
        size_bytes: buf.len() as u64,
        ..FileScan::default()
    };
    // Pass 1, cheap (no decompression): the header and each whole chunk's compression.
    let mut saw_header = false;
    for record in mcap::read::LinearReader::new(&buf)? {
        match record {
            Ok(Record::Header(h)) if !saw_header => {
                if h.profile != "ros2" {
                    return Err(BagError::Foreign {
                        path: display,
                        reason: format!("MCAP profile is '{}', expected 'ros2'", h.profile),
                    });
                }
                scan.profile = h.profile;
                scan.library = h.library;
                saw_header = true;
            }
            Ok(_) if !saw_header => {
                return Err(BagError::Foreign {
                    path: display,
                    reason: "first record is not an MCAP header".into(),
                });
            }
            Ok(Record::Chunk { header, .. }) => {
                scan.chunk_compressions.insert(header.compression);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    if !saw_header {
        return Err(BagError::NotMcap(display));
    }
    // Pass 2: every record, chunks decompressed and their CRC checked before any of their
    // records is yielded, so a torn or damaged chunk contributes nothing.
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut saw_data_end = false;
    let mut saw_footer = false;
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES),
    );
    let mut rest: &[u8] = &buf;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
                continue;
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { opcode, data }) => (opcode, data),
            Err(e) => {
                scan.problem = Some(describe_stop(&e, saw_data_end));
                break;
            }
        };
        let record = match mcap::parse_record(opcode, data) {
            Ok(r) => r.into_owned(),
            Err(e) => {
                scan.problem = Some(describe_stop(&e, saw_data_end));
                break;
            }
        };
        match record {
            Record::DataEnd(_) => saw_data_end = true,
            Record::Footer(_) => saw_footer = true,
            Record::Chunk { .. } => scan.chunk_count += 1,
            r if !saw_data_end => {
                if let Err(e) = take_record(&mut scan, &mut schemas, r, on_message) {
                    scan.problem = Some(e.to_string());
                    break;
                }
            }
            // Summary records repeat what the data section said.
            _ => {}
        }
    }
    if !saw_header && scan.problem.is_some() {
        return Err(BagError::NotMcap(display));
    }
    scan.complete = saw_data_end && saw_footer && scan.problem.is_none();
    if !scan.complete && scan.problem.is_none() {
        scan.problem = Some("file ends before its summary (recording was interrupted)".into());
    }
    Ok(scan)
}

fn describe_stop(e: &mcap::McapError, after_data_end: bool) -> String {
    if after_data_end {
        format!("summary section unreadable: {e}")
    } else {
        match e {
            mcap::McapError::UnexpectedEof => "file cut off mid-record (recording was \
                 interrupted); read up to the last complete chunk"
                .to_string(),
            other => format!(
                "stopped at an incomplete or damaged record ({other}); recording interrupted or \
                 file corrupt; read up to the last complete chunk"
            ),
        }
    }
}

/// A record of the data section that refers to what the bag does not have or cannot play;
/// the scan stops there and keeps what it read before.
#[derive(Debug, thiserror::Error)]
enum RecordError {
    /// A channel whose messages are not CDR (rosbag2 writes only CDR).
    #[error("channel {topic} has message encoding '{encoding}', expected 'cdr'")]
    NotCdr { topic: String, encoding: String },
    /// A channel naming a schema id no earlier schema record had.
    #[error("channel {topic} references unknown schema {id}")]
    UnknownSchema { topic: String, id: u16 },
    /// A message on a channel id no earlier channel record had.
    #[error("message on unknown channel {0}")]
    UnknownChannel(u16),
}

fn take_record(
    scan: &mut FileScan,
    schemas: &mut BTreeMap<u16, (String, String, Vec<u8>)>,
    record: Record<'_>,
    on_message: &mut dyn FnMut(&ChannelInfo, RawRecord),
) -> Result<(), RecordError> {
    match record {
        Record::Schema { header, data } => {
            schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
        }
        Record::Channel(c) => {
            if c.message_encoding != "cdr" {
                return Err(RecordError::NotCdr {
                    topic: c.topic,
                    encoding: c.message_encoding,
                });
            }
            let (type_name, schema_encoding, schema_text) = match c.schema_id {
                0 => (String::new(), String::new(), Vec::new()),
                id => schemas
                    .get(&id)
                    .cloned()
                    .ok_or_else(|| RecordError::UnknownSchema {
                        topic: c.topic.clone(),
                        id,
                    })?,
            };
            let offered_qos_text = c
                .metadata
                .get("offered_qos_profiles")
                .cloned()
                .unwrap_or_default();
            let info = ChannelInfo {
                topic: c.topic,
                type_name,
                schema_encoding,
                schema_text,
                offered_qos: qos::profiles_from_yaml(&offered_qos_text).unwrap_or_default(),
                type_hash: c
                    .metadata
                    .get("topic_type_hash")
                    .cloned()
                    .unwrap_or_default(),
                offered_qos_text,
            };
            scan.channels.insert(c.id, info);
        }
        Record::Message { header, data } => {
            let channel = scan
                .channels
                .get(&header.channel_id)
                .ok_or(RecordError::UnknownChannel(header.channel_id))?;
            *scan.message_counts.entry(header.channel_id).or_insert(0) += 1;
            scan.message_count += 1;
            let t = header.log_time;
            scan.first_log_ns = Some(scan.first_log_ns.map_or(t, |f| f.min(t)));
            scan.last_log_ns = scan.last_log_ns.max(t);
            on_message(
                channel,
                RawRecord {
                    header,
                    data: data.into_owned(),
                },
            );
        }
        Record::Metadata(m) if m.name == "rosbag2" => {
            scan.rosbag2_metadata = m.metadata.get("serialized_metadata").cloned();
        }
        _ => {}
    }
    Ok(())
}

/// An opened bag: its metadata (if readable) and its storage files in order.
#[derive(Debug, Clone)]
pub struct BagReader {
    pub dir: PathBuf,
    pub metadata: Option<BagMetadata>,
    /// Why `metadata.yaml` could not be used, if it could not.
    pub metadata_problem: Option<String>,
    pub files: Vec<PathBuf>,
}

impl BagReader {
    /// Opens a bag directory, or a single `.mcap` file.
    pub fn open(path: &Path) -> Result<BagReader, BagError> {
        if path.is_file() {
            return Ok(BagReader {
                dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
                metadata: None,
                metadata_problem: Some("single file given, no metadata.yaml".into()),
                files: vec![path.to_path_buf()],
            });
        }
        if !path.is_dir() {
            return Err(BagError::io(
                path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such bag directory"),
            ));
        }
        let (metadata, metadata_problem) = match BagMetadata::read(path) {
            Ok(m) => (Some(m), None),
            Err(BagError::Io { error, .. }) if error.kind() == std::io::ErrorKind::NotFound => {
                (None, Some(format!("{METADATA_FILE} missing")))
            }
            Err(e) => (None, Some(e.to_string())),
        };
        let discovered = discover_files(path)?;
        let mut metadata_problem = metadata_problem;
        let files = match &metadata {
            None => discovered,
            Some(m) => {
                let mut listed: Vec<PathBuf> = m
                    .relative_file_paths
                    .iter()
                    .map(|p| path.join(p))
                    .filter(|p| p.is_file())
                    .collect();
                // A file written after metadata.yaml was (an interrupted later run) is read too.
                for f in discovered {
                    if !listed.contains(&f) {
                        metadata_problem =
                            Some(format!("{} is not listed in {METADATA_FILE}", f.display()));
                        listed.push(f);
                    }
                }
                listed
            }
        };
        if files.is_empty() {
            return Err(BagError::NoBag(path.display().to_string()));
        }
        Ok(BagReader {
            dir: path.to_path_buf(),
            metadata,
            metadata_problem,
            files,
        })
    }

    /// Topic → type as metadata.yaml names them (for channels stored without a schema).
    fn metadata_types(&self) -> BTreeMap<String, String> {
        let mut out = BTreeMap::new();
        if let Some(m) = &self.metadata {
            for t in &m.topics_with_message_count {
                out.insert(
                    t.topic_metadata.name.clone(),
                    t.topic_metadata.type_name.clone(),
                );
            }
        }
        out
    }

    /// Every message, file by file, in file order (receive order for our bags). Each file is
    /// read whole before its messages are yielded.
    pub fn messages(&self) -> Messages<'_> {
        Messages {
            reader: self,
            next_file: 0,
            current: Vec::new().into_iter(),
            types: self.metadata_types(),
            done: false,
        }
    }

    /// Scans every file (no messages kept).
    pub fn scan(&self) -> Result<Vec<FileScan>, BagError> {
        self.files
            .iter()
            .map(|f| scan_file(f, &mut |_, _| {}))
            .collect()
    }
}

/// Iterator over a bag's messages; see [`BagReader::messages`].
pub struct Messages<'a> {
    reader: &'a BagReader,
    next_file: usize,
    current: std::vec::IntoIter<BagMessage>,
    types: BTreeMap<String, String>,
    done: bool,
}

impl Iterator for Messages<'_> {
    type Item = Result<BagMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(m) = self.current.next() {
                return Some(Ok(m));
            }
            if self.done || self.next_file >= self.reader.files.len() {
                return None;
            }
            let path = &self.reader.files[self.next_file];
            self.next_file += 1;
            let mut batch = Vec::new();
            let types = &self.types;
            let result = scan_file(path, &mut |channel, raw| {
                let type_name = if channel.type_name.is_empty() {
                    types.get(&channel.topic).cloned().unwrap_or_default()
                } else {
                    channel.type_name.clone()
                };
                batch.push(BagMessage {
                    topic: channel.topic.clone(),
                    type_name,
                    log_time_ns: raw.header.log_time,
                    publish_time_ns: raw.header.publish_time,
                    data: raw.data,
                });
            });
            if let Err(e) = result {
                self.done = true;
                return Some(Err(e));
            }
            self.current = batch.into_iter();
        }
    }
}

/// `*.mcap` files of `dir`, ordered by the `_N` index before the extension (then by name).
pub fn discover_files(dir: &Path) -> Result<Vec<PathBuf>, BagError> {
    let mut files: Vec<(u64, String, PathBuf)> = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| BagError::io(dir, e))? {
        let entry = entry.map_err(|e| BagError::io(dir, e))?;
        let path = entry.path();
        if path.extension().and_then(|e| e.to_str()) != Some("mcap") || !path.is_file() {
            continue;
        }
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let index = stem
            .rsplit_once('_')
            .and_then(|(_, n)| n.parse::<u64>().ok())
            .unwrap_or(u64::MAX);
        files.push((index, stem, path));
    }
    files.sort();
    Ok(files.into_iter().map(|(_, _, p)| p).collect())
}

/// What [`reindex`] did.
#[derive(Debug, Clone)]
pub struct ReindexReport {
    pub metadata: BagMetadata,
    /// Files that were incomplete and were rewritten whole (original kept as `*.truncated`).
    pub recovered: Vec<(PathBuf, String)>,
}

/// Rebuilds `metadata.yaml` from the storage files themselves (like `ros2 bag reindex`), and
/// rewrites any file cut off before its summary into a complete MCAP file holding everything
/// readable, so tools that need the summary (rosbags, `ros2 bag`) open it.
pub fn reindex(dir: &Path) -> Result<ReindexReport, BagError> {
    let files = discover_files(dir)?;
    if files.is_empty() {
        return Err(BagError::NoBag(dir.display().to_string()));
    }
    let old_types: BTreeMap<String, String> = BagMetadata::read(dir)
        .map(|m| {
            m.topics_with_message_count
                .into_iter()
                .map(|t| (t.topic_metadata.name, t.topic_metadata.type_name))
                .collect()
        })
        .unwrap_or_default();
    let mut topics: BTreeMap<String, (TopicSpec, u64)> = BTreeMap::new();
    let mut infos = Vec::new();
    let mut recovered = Vec::new();
    for path in &files {
        let mut kept: Vec<RawRecord> = Vec::new();
        let scan = scan_file(path, &mut |_, raw| kept.push(raw))?;
        let mut record_types = old_types.clone();
        if let Some(text) = &scan.rosbag2_metadata
            && let Ok(m) = serde_yaml_ng::from_str::<BagMetadata>(text)
        {
            for t in m.topics_with_message_count {
                record_types.insert(t.topic_metadata.name, t.topic_metadata.type_name);
            }
        }
        for (id, ch) in &scan.channels {
            let type_name = if ch.type_name.is_empty() {
                record_types.get(&ch.topic).cloned().unwrap_or_default()
            } else {
                ch.type_name.clone()
            };
            let entry = topics.entry(ch.topic.clone()).or_insert_with(|| {
                (
                    TopicSpec {
                        name: ch.topic.clone(),
                        type_name,
                        offered_qos: ch.offered_qos.clone(),
                        type_hash: ch.type_hash.clone(),
                    },
                    0,
                )
            });
            entry.1 += scan.message_counts.get(id).copied().unwrap_or(0);
        }
        let first = scan.first_log_ns.unwrap_or(0);
        let relative = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        infos.push(FileInformation {
            path: relative,
            starting_time: SinceEpoch {
                nanoseconds_since_epoch: first,
            },
            duration: Nanoseconds {
                nanoseconds: scan.last_log_ns.saturating_sub(first),
            },
            message_count: scan.message_count,
        });
        if !scan.complete {
            let why = scan.problem.clone().unwrap_or_default();
            rewrite_complete(path, &scan, &kept)?;
            recovered.push((path.clone(), why));
        }
    }
    let metadata = build_metadata(topics.values().map(|(s, n)| (s, *n)), infos);
    metadata.write(dir)?;
    Ok(ReindexReport {
        metadata,
        recovered,
    })
}

/// Writes the readable part of an interrupted file as a complete MCAP file in its place.
fn rewrite_complete(path: &Path, scan: &FileScan, messages: &[RawRecord]) -> Result<(), BagError> {
    let tmp = path.with_extension("mcap.recovering");
    let compression = match scan.chunk_compressions.iter().next().map(String::as_str) {
        Some("lz4") => Some(mcap::Compression::Lz4),
        Some("") => None,
        _ => Some(mcap::Compression::Zstd),
    };
    {
        let f = std::fs::File::create(&tmp).map_err(|e| BagError::io(&tmp, e))?;
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(if scan.library.is_empty() {
                "pioneer-rl recorder (reindexed)".to_string()
            } else {
                scan.library.clone()
            })
            .compression(compression)
            .compression_threads(0)
            .create(std::io::BufWriter::new(f))?;
        let mut schema_ids: BTreeMap<String, u16> = BTreeMap::new();
        let mut channel_ids: BTreeMap<u16, u16> = BTreeMap::new();
        for (old_id, ch) in &scan.channels {
            let schema_id = if ch.schema_encoding.is_empty() {
                0
            } else if let Some(&s) = schema_ids.get(&ch.type_name) {
                s
            } else {
                let s = w.add_schema(&ch.type_name, &ch.schema_encoding, &ch.schema_text)?;
                schema_ids.insert(ch.type_name.clone(), s);
                s
            };
            let mut meta = BTreeMap::new();
            meta.insert(
                "offered_qos_profiles".to_string(),
                ch.offered_qos_text.clone(),
            );
            meta.insert("topic_type_hash".to_string(), ch.type_hash.clone());
            channel_ids.insert(*old_id, w.add_channel(schema_id, &ch.topic, "cdr", &meta)?);
        }
        for m in messages {
            let Some(&channel_id) = channel_ids.get(&m.header.channel_id) else {
                continue;
            };
            w.write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    ..m.header
                },
                &m.data,
            )?;
        }
        w.finish()?;
        let mut inner = w.into_inner();
        std::io::Write::flush(&mut inner).map_err(|e| BagError::io(&tmp, e))?;
    }
    let backup = path.with_extension("mcap.truncated");
    std::fs::rename(path, &backup).map_err(|e| BagError::io(path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| BagError::io(path, e))
}
