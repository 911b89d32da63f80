use std::path::PathBuf;

/// Everything that can be wrong with a map; each message names the file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{path}: cannot read: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a map_server YAML: {reason}")]
    Yaml { path: PathBuf, reason: String },
    #[error("{path}: missing key `{key}` (map_server map.yaml needs image, resolution, origin)")]
    MissingKey { path: PathBuf, key: &'static str },
    #[error("{path}: image `{image}` not found (resolved to {resolved})")]
    MissingImage {
        path: PathBuf,
        image: String,
        resolved: PathBuf,
    },
    #[error("{path}: bad threshold: {reason}")]
    BadThreshold { path: PathBuf, reason: String },
    #[error("{path}: unsupported: {reason}")]
    Unsupported { path: PathBuf, reason: String },
    #[error("{path}: bad PGM header: {reason}")]
    BadPgmHeader { path: PathBuf, reason: String },
    #[error("{path}: truncated pixel data: expected {expected} pixels, found {found}")]
    TruncatedPixels {
        path: PathBuf,
        expected: usize,
        found: usize,
    },
    #[error("{source_name}: ragged rows: row {row} has {found} cells, row 0 has {expected}")]
    RaggedRows {
        source_name: String,
        row: usize,
        expected: usize,
        found: usize,
    },
    #[error(
        "{source_name}: unknown character {ch:?} at row {row}, column {col} (use '#' occupied, '.' free)"
    )]
    UnknownChar {
        source_name: String,
        ch: char,
        row: usize,
        col: usize,
    },
    #[error("{source_name}: {reason}")]
    Invalid { source_name: String, reason: String },
}
