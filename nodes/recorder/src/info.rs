//! `recorder info DIR`: what `ros2 bag info` prints, computed from the storage files
//! themselves (so an interrupted bag is described, with a note, instead of refused).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::BagError;
use crate::reader::{BagReader, FileScan};
use crate::timefmt::{format_duration_ns, format_instant_ns, format_size};

/// One topic's line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    pub name: String,
    pub type_name: String,
    pub message_count: u64,
}

/// The facts `info` prints.
#[derive(Debug, Clone)]
pub struct BagInfo {
    pub files: Vec<FileScan>,
    pub size_bytes: u64,
    pub ros_distro: String,
    pub start_ns: u64,
    pub end_ns: u64,
    pub message_count: u64,
    pub topics: Vec<TopicSummary>,
    /// Chunk compression(s) found in the files (`none` for uncompressed chunks).
    pub compression: Vec<String>,
    /// Everything a user should know: interrupted files, missing or stale metadata.yaml.
    pub notes: Vec<String>,
}

impl BagInfo {
    /// Scans the bag at `path`.
    pub fn of(path: &Path) -> Result<BagInfo, BagError> {
        let bag = BagReader::open(path)?;
        let files = bag.scan()?;
        let mut notes = Vec::new();
        if let Some(p) = &bag.metadata_problem {
            notes.push(format!("{p} — run `recorder reindex` to rebuild it"));
        }
        let meta_types: BTreeMap<String, String> = bag
            .metadata
            .iter()
            .flat_map(|m| m.topics_with_message_count.iter())
            .map(|t| {
                (
                    t.topic_metadata.name.clone(),
                    t.topic_metadata.type_name.clone(),
                )
            })
            .collect();
        let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
        let mut compression = Vec::new();
        for f in &files {
            if let Some(p) = &f.problem {
                notes.push(format!("{}: {p}", f.path.display()));
            }
            for c in &f.chunk_compressions {
                let name = if c.is_empty() { "none" } else { c.as_str() };
                if !compression.iter().any(|x| x == name) {
                    compression.push(name.to_string());
                }
            }
            for (id, ch) in &f.channels {
                let type_name = if ch.type_name.is_empty() {
                    meta_types.get(&ch.topic).cloned().unwrap_or_default()
                } else {
                    ch.type_name.clone()
                };
                let t = topics.entry(ch.topic.clone()).or_insert(TopicSummary {
                    name: ch.topic.clone(),
                    type_name,
                    message_count: 0,
                });
                t.message_count += f.message_counts.get(id).copied().unwrap_or(0);
            }
        }
        let message_count: u64 = files.iter().map(|f| f.message_count).sum();
        if let Some(m) = &bag.metadata
            && m.message_count != message_count
        {
            notes.push(format!(
                "metadata.yaml says {} messages, the files hold {message_count} — run `recorder reindex`",
                m.message_count
            ));
        }
        let start_ns = files
            .iter()
            .filter_map(|f| f.first_log_ns)
            .min()
            .unwrap_or(0);
        let end_ns = files
            .iter()
            .filter(|f| f.message_count > 0)
            .map(|f| f.last_log_ns)
            .max()
            .unwrap_or(0);
        Ok(BagInfo {
            size_bytes: files.iter().map(|f| f.size_bytes).sum(),
            ros_distro: bag
                .metadata
                .as_ref()
                .map(|m| m.ros_distro.clone())
                .unwrap_or_default(),
            files,
            start_ns,
            end_ns,
            message_count,
            topics: topics.into_values().collect(),
            compression,
            notes,
        })
    }

    /// True if every file was complete and metadata.yaml matched.
    pub fn is_clean(&self) -> bool {
        self.notes.is_empty()
    }

    /// The text `recorder info` prints, laid out like `ros2 bag info`.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let names: Vec<String> = self
            .files
            .iter()
            .map(|f| {
                f.path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect();
        let pad = " ".repeat(19);
        let _ = writeln!(s, "Files:             {}", names.join(&format!("\n{pad}")));
        let _ = writeln!(s, "Bag size:          {}", format_size(self.size_bytes));
        let _ = writeln!(s, "Storage id:        mcap");
        let _ = writeln!(s, "ROS Distro:        {}", self.ros_distro);
        let _ = writeln!(
            s,
            "Duration:          {}",
            format_duration_ns(self.end_ns.saturating_sub(self.start_ns))
        );
        let _ = writeln!(s, "Start:             {}", format_instant_ns(self.start_ns));
        let _ = writeln!(s, "End:               {}", format_instant_ns(self.end_ns));
        let _ = writeln!(s, "Messages:          {}", self.message_count);
        let _ = writeln!(
            s,
            "Compression:       {} (MCAP chunks)",
            if self.compression.is_empty() {
                "none".to_string()
            } else {
                self.compression.join(", ")
            }
        );
        let width = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        for (i, t) in self.topics.iter().enumerate() {
            let label = if i == 0 { "Topic information: " } else { &pad };
            let _ = writeln!(
                s,
                "{label}Topic: {:width$} | Type: {} | Count: {} | Serialization Format: cdr",
                t.name, t.type_name, t.message_count
            );
        }
        if self.topics.is_empty() {
            let _ = writeln!(s, "Topic information: ");
        }
        let _ = writeln!(s, "Service:           0");
        let _ = writeln!(s, "Service information: ");
        for n in &self.notes {
            let _ = writeln!(s, "Note:              {n}");
        }
        s
    }
}
