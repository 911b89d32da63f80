//! The policy file: the contract between `q_trainer` (writer) and `policy_executor`
//! (reader). The executor needs only this crate (and `gridmap`), never the trainer.
//!
//! Layout: one line of JSON ([`PolicyHeader`], self-describing: format, version, task,
//! state encoding, grid, actions, goal / map identity, γ, training stats, table shape),
//! a `\n`, then the Q-table as `n_states × n_actions` little-endian f64 (row = state),
//! exactly `table.byte_len` bytes with an FNV-1a-64 checksum. Binary because Q-values
//! include −∞ (JSON cannot hold it) and a 100 × 100 task-3 table has millions of entries.

pub mod encoding;
pub mod navigator;

use std::path::Path;

use gridmap::{Cell, Fnv1a};
use serde::{Deserialize, Serialize};

pub use encoding::{Action, SonarZones, StateEncoding, Task};

/// First field of every policy file.
pub const FORMAT_NAME: &str = "pioneer-rl-policy";
/// Bumped on any incompatible change of header or table. Version 2: the checksum covers
/// the header too (version 1's covered the table only, so an edited `grid` was read).
pub const FORMAT_VERSION: u32 = 2;
/// The largest arena a policy may be for [cells per side] (the trainer's `grid` range).
pub const MAX_GRID_CELLS: usize = 1000;
/// The largest Q-table read [bytes]: a header that claims more is refused before anything
/// is allocated for it.
pub const MAX_TABLE_BYTES: usize = 1 << 30;
/// The longest header line read [bytes].
pub const MAX_HEADER_BYTES: usize = 1 << 20;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridInfo {
    pub rows: usize,
    pub cols: usize,
    pub cell_size_m: f64,
}

/// How the table was learnt (for humans and the README; the executor ignores it).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingStats {
    pub method: String,
    pub mode: String,
    pub episodes: u64,
    pub q_updates: u64,
    pub seed: u64,
    pub wall_time_s: f64,
    pub converged: bool,
    /// Greedy success rate measured at the end of training (0…1).
    pub success_rate: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableInfo {
    pub dtype: String,
    pub n_states: usize,
    pub n_actions: usize,
    pub byte_len: usize,
    pub checksum_fnv1a64: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyHeader {
    pub format: String,
    pub version: u32,
    pub task: Task,
    pub state_encoding: StateEncoding,
    pub grid: GridInfo,
    pub actions: Vec<Action>,
    /// Task 2's fixed goal.
    pub goal: Option<Cell>,
    /// `GridMap::identity()` of task 2's map.
    pub map_identity: Option<String>,
    pub gamma: f64,
    pub training: TrainingStats,
    pub table: TableInfo,
}

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The file cannot be read or written (the OS error is the message's tail, kept out of
    /// `source()` so a `{:#}` chain prints it once).
    #[error("{path}: cannot read or write: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path}: not a policy file: {reason}")]
    NotAPolicy { path: String, reason: String },
    #[error(
        "{path}: format version {found}, this build reads version {expected}: train the policy again with this q_trainer"
    )]
    WrongVersion {
        path: String,
        found: u32,
        expected: u32,
    },
    #[error("{path}: truncated: Q-table has {found} of {expected} bytes")]
    Truncated {
        path: String,
        expected: usize,
        found: usize,
    },
    #[error("{path}: {found} bytes after the Q-table's {expected}")]
    TrailingBytes {
        path: String,
        expected: usize,
        found: usize,
    },
    #[error("{path}: checksum mismatch (header {expected}, table {found}): the file is corrupt")]
    Checksum {
        path: String,
        expected: String,
        found: String,
    },
    #[error("{path}: inconsistent header: {reason}")]
    Inconsistent { path: String, reason: String },
    #[error("{path}: policy is for {what} {found}, expected {expected}")]
    Mismatch {
        path: String,
        what: &'static str,
        found: String,
        expected: String,
    },
    #[error("policy table: {reason}")]
    BadTable { reason: String },
}

/// A Q-table with its header.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    pub header: PolicyHeader,
    q: Vec<f64>,
}

/// What a reader expects (from its own params); `None` fields are not checked.
#[derive(Clone, Debug, Default)]
pub struct Expectation {
    pub task: Option<Task>,
    pub rows: Option<usize>,
    pub cols: Option<usize>,
    pub cell_size_m: Option<f64>,
    pub map_identity: Option<String>,
}

impl Policy {
    /// Builds a policy; `q` is row-major `n_states × actions.len()`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        task: Task,
        state_encoding: StateEncoding,
        grid: GridInfo,
        actions: Vec<Action>,
        goal: Option<Cell>,
        map_identity: Option<String>,
        gamma: f64,
        training: TrainingStats,
        q: Vec<f64>,
    ) -> Result<Policy, PolicyError> {
        let n_states = state_encoding.n_states();
        let n_actions = actions.len();
        if n_actions == 0 || q.len() != n_states * n_actions {
            return Err(PolicyError::BadTable {
                reason: format!(
                    "{} values for {n_states} states × {n_actions} actions",
                    q.len()
                ),
            });
        }
        let table = TableInfo {
            dtype: "f64le".into(),
            n_states,
            n_actions,
            byte_len: q.len() * 8,
            checksum_fnv1a64: String::new(),
        };
        let header = PolicyHeader {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            task,
            state_encoding,
            grid,
            actions,
            goal,
            map_identity,
            gamma,
            training,
            table,
        };
        Ok(Policy { header, q })
    }

    pub fn n_states(&self) -> usize {
        self.header.table.n_states
    }

    pub fn n_actions(&self) -> usize {
        self.header.table.n_actions
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Q-values of one state, `None` if the state is out of range.
    pub fn q_row(&self, state: usize) -> Option<&[f64]> {
        let a = self.n_actions();
        self.q.get(state * a..(state + 1) * a)
    }

    /// π(s) = argmax_a Q(s, a) (seed 002, Algorithm 1 / §4.6.1). Ties go to the lowest
    /// action index (MATLAB's `max`, as in the report's code); NaN entries are skipped;
    /// `None` for an unknown state or one whose every action is −∞ or NaN.
    pub fn greedy_action(&self, state: usize) -> Option<usize> {
        greedy(self.q_row(state)?)
    }

    /// The robot's cell displacement (Δm, Δn) of the greedy primitive action in `state`;
    /// `None` for an unknown state, no admissible action, or an options policy (drive those
    /// with `navigator::Navigator`).
    pub fn greedy_move(&self, state: usize) -> Option<(i32, i32)> {
        let a = self.greedy_action(state)?;
        let act = self.header.actions.get(a)?;
        (!act.option).then_some((act.dm, act.dn))
    }

    /// Serialises header + table.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut body = Vec::with_capacity(self.q.len() * 8);
        for v in &self.q {
            body.extend_from_slice(&v.to_le_bytes());
        }
        let mut header = self.header.clone();
        header.table.byte_len = body.len();
        header.table.checksum_fnv1a64 = file_checksum(&header, &body);
        // Serialising plain structs of numbers and strings cannot fail; NaN γ would be
        // written as null and refused on reading.
        let mut out = serde_json::to_vec(&header).unwrap_or_default();
        out.push(b'\n');
        out.extend_from_slice(&body);
        out
    }

    pub fn save(&self, path: &Path) -> Result<(), PolicyError> {
        std::fs::write(path, self.to_bytes()).map_err(|error| PolicyError::Io {
            path: path.display().to_string(),
            error,
        })
    }

    /// Reads and checks a policy file: at most [`MAX_HEADER_BYTES`] + [`MAX_TABLE_BYTES`]
    /// are read (a directory, `/dev/zero` or a file of gigabytes is refused with one line).
    pub fn load(path: &Path) -> Result<Policy, PolicyError> {
        use std::io::Read;
        let io = |error| PolicyError::Io {
            path: path.display().to_string(),
            error,
        };
        if path.is_dir() {
            return Err(PolicyError::NotAPolicy {
                path: path.display().to_string(),
                reason: "a directory".into(),
            });
        }
        let cap = (MAX_HEADER_BYTES + MAX_TABLE_BYTES) as u64;
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(cap + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > cap {
            return Err(PolicyError::NotAPolicy {
                path: path.display().to_string(),
                reason: format!("larger than {cap} bytes"),
            });
        }
        Policy::from_bytes(&path.display().to_string(), &bytes)
    }

    /// Parses and checks a policy file; `name` is used in error messages.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<Policy, PolicyError> {
        let path = || name.to_string();
        let Some(nl) = bytes
            .iter()
            .take(MAX_HEADER_BYTES)
            .position(|&b| b == b'\n')
        else {
            return Err(PolicyError::NotAPolicy {
                path: path(),
                reason: format!("no header line (a newline in the first {MAX_HEADER_BYTES} bytes)"),
            });
        };
        let raw: serde_json::Value =
            serde_json::from_slice(&bytes[..nl]).map_err(|e| PolicyError::NotAPolicy {
                path: path(),
                reason: format!("header is not JSON: {e}"),
            })?;
        if raw.get("format").and_then(|f| f.as_str()) != Some(FORMAT_NAME) {
            return Err(PolicyError::NotAPolicy {
                path: path(),
                reason: format!("format is not `{FORMAT_NAME}`"),
            });
        }
        let version = raw
            .get("version")
            .and_then(serde_json::Value::as_u64)
            .unwrap_or(0) as u32;
        if version != FORMAT_VERSION {
            return Err(PolicyError::WrongVersion {
                path: path(),
                found: version,
                expected: FORMAT_VERSION,
            });
        }
        let header: PolicyHeader =
            serde_json::from_value(raw).map_err(|e| PolicyError::NotAPolicy {
                path: path(),
                reason: format!("bad header: {e}"),
            })?;
        let t = &header.table;
        let inconsistent = |reason: String| PolicyError::Inconsistent {
            path: path(),
            reason,
        };
        // Sizes before anything that multiplies them: a header may claim any grid.
        check_sizes(&header).map_err(|e| inconsistent(e.to_string()))?;
        if t.dtype != "f64le" {
            return Err(inconsistent(format!(
                "table dtype `{}` (expected f64le)",
                t.dtype
            )));
        }
        if t.n_states != header.state_encoding.n_states() || t.n_actions != header.actions.len() {
            return Err(inconsistent(format!(
                "table {}×{} but the state encoding has {} states and {} actions are listed",
                t.n_states,
                t.n_actions,
                header.state_encoding.n_states(),
                header.actions.len()
            )));
        }
        if Some(t.byte_len) != t.n_states.checked_mul(t.n_actions * 8) {
            return Err(inconsistent(format!(
                "byte_len {} ≠ {}×{}×8",
                t.byte_len, t.n_states, t.n_actions
            )));
        }
        let body = &bytes[nl + 1..];
        if body.len() < t.byte_len {
            return Err(PolicyError::Truncated {
                path: path(),
                expected: t.byte_len,
                found: body.len(),
            });
        }
        if body.len() > t.byte_len {
            return Err(PolicyError::TrailingBytes {
                path: path(),
                expected: t.byte_len,
                found: body.len() - t.byte_len,
            });
        }
        let found = file_checksum(&header, body);
        if found != t.checksum_fnv1a64 {
            return Err(PolicyError::Checksum {
                path: path(),
                expected: t.checksum_fnv1a64.clone(),
                found,
            });
        }
        let q = body
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        Ok(Policy { header, q })
    }

    /// Refuses a policy that does not fit the reader's task, grid or map, saying which.
    pub fn check(&self, name: &str, expect: &Expectation) -> Result<(), PolicyError> {
        let h = &self.header;
        let mismatch =
            |what: &'static str, found: String, expected: String| PolicyError::Mismatch {
                path: name.to_string(),
                what,
                found,
                expected,
            };
        if let Some(task) = expect.task.filter(|t| *t != h.task) {
            return Err(mismatch("task", h.task.name().into(), task.name().into()));
        }
        let grid_found = format!("{}×{}", h.grid.rows, h.grid.cols);
        let rows = expect.rows.unwrap_or(h.grid.rows);
        let cols = expect.cols.unwrap_or(h.grid.cols);
        if (rows, cols) != (h.grid.rows, h.grid.cols) {
            return Err(mismatch("grid", grid_found, format!("{rows}×{cols}")));
        }
        if let Some(cs) = expect
            .cell_size_m
            .filter(|cs| (cs - h.grid.cell_size_m).abs() > 1e-9)
        {
            return Err(mismatch(
                "cell size [m]",
                h.grid.cell_size_m.to_string(),
                cs.to_string(),
            ));
        }
        if let Some(id) = &expect.map_identity
            && h.map_identity.as_ref() != Some(id)
        {
            return Err(mismatch(
                "map",
                h.map_identity.clone().unwrap_or_else(|| "none".into()),
                id.clone(),
            ));
        }
        Ok(())
    }
}

/// The checksum of a version-2 file: FNV-1a 64 over the header as written with an empty
/// checksum field, then the table, so an edit of either is found.
fn file_checksum(header: &PolicyHeader, body: &[u8]) -> String {
    let mut blank = header.clone();
    blank.table.checksum_fnv1a64 = String::new();
    let mut h = Fnv1a::new();
    h.write(&serde_json::to_vec(&blank).unwrap_or_default());
    h.write(body);
    format!("{:016x}", h.finish())
}

/// A header whose grid or table is outside what this build reads.
#[derive(Debug, thiserror::Error)]
enum PolicySizeError {
    #[error("grid {rows}×{cols} (each side must be 1 to {max} cells)", max = MAX_GRID_CELLS)]
    Grid { rows: usize, cols: usize },
    #[error(
        "state encoding for {rows}×{cols} cells (each side must be 1 to {max})",
        max = MAX_GRID_CELLS
    )]
    Encoding { rows: usize, cols: usize },
    #[error(
        "a Q-table of {states} states × {actions} actions is larger than {max} bytes",
        max = MAX_TABLE_BYTES
    )]
    Table { states: usize, actions: usize },
}

/// Refuses a header whose grid or table is outside what this build reads, before any size
/// is multiplied out or allocated.
fn check_sizes(h: &PolicyHeader) -> Result<(), PolicySizeError> {
    let dims_ok = |rows: usize, cols: usize| {
        (1..=MAX_GRID_CELLS).contains(&rows) && (1..=MAX_GRID_CELLS).contains(&cols)
    };
    if !dims_ok(h.grid.rows, h.grid.cols) {
        return Err(PolicySizeError::Grid {
            rows: h.grid.rows,
            cols: h.grid.cols,
        });
    }
    match &h.state_encoding {
        StateEncoding::RelativeCell { rows, cols }
        | StateEncoding::AbsoluteCell { rows, cols }
        | StateEncoding::RelativeCellSonar4 { rows, cols }
            if !dims_ok(*rows, *cols) =>
        {
            return Err(PolicySizeError::Encoding {
                rows: *rows,
                cols: *cols,
            });
        }
        _ => {}
    }
    let bytes = h
        .state_encoding
        .n_states()
        .checked_mul(h.actions.len())
        .and_then(|n| n.checked_mul(8));
    match bytes {
        Some(b) if b <= MAX_TABLE_BYTES => Ok(()),
        _ => Err(PolicySizeError::Table {
            states: h.state_encoding.n_states(),
            actions: h.actions.len(),
        }),
    }
}

/// The executed greedy choice over a row: [`greedy_among`] with −∞ (a move learnt to be
/// forbidden) not available; `None` if nothing is left.
pub fn greedy(row: &[f64]) -> Option<usize> {
    greedy_among(row, |a| row[a] != f64::NEG_INFINITY)
}

/// The one greedy rule of the trainer and the executor: among the actions `available`,
/// the highest value by `total_cmp`, NaN skipped, ties to the lowest index (the report's
/// MATLAB `max`). −∞ is returned if nothing better is available, so that a learner in the
/// seed-faithful mode can try such a move (and learn −∞); executing, [`greedy`] leaves
/// it out.
pub fn greedy_among(row: &[f64], available: impl Fn(usize) -> bool) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (a, &v) in row.iter().enumerate() {
        if v.is_nan() || !available(a) {
            continue;
        }
        if best.is_none_or(|(_, b)| v.total_cmp(&b).is_gt()) {
            best = Some((a, v));
        }
    }
    best.map(|(a, _)| a)
}

#[cfg(test)]
mod tests;
