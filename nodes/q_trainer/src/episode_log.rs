//! The episode log of `train --episode-log FILE`: one CSV row per training episode, for a
//! learning curve against wall time (`q_trainer curves`, issue 14: online beside the model).
//!
//! ```text
//! episode,wall_s,return,success_last100
//! 0,0.000013,-12.5,0
//! ```
//!
//! `episode` counts from 0; `wall_s` is wall-clock seconds since training started, at the
//! episode's end; `return` is the episode's undiscounted return; `success_last100` is the
//! share of the last (up to) 100 episodes that reached the goal, in [0, 1].

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use pioneer_plot::runs::RunPoint;
use serde::{Deserialize, Serialize};

/// One row.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeRow {
    pub episode: u64,
    /// [s] since training started.
    pub wall_s: f64,
    #[serde(rename = "return")]
    pub episode_return: f64,
    /// In [0, 1].
    pub success_last100: f64,
}

impl From<EpisodeRow> for RunPoint {
    fn from(r: EpisodeRow) -> RunPoint {
        RunPoint {
            wall_s: r.wall_s,
            episode_return: r.episode_return,
            success_rate: r.success_last100,
        }
    }
}

/// Why an episode log could not be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeLogError {
    #[error("episode log {}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("episode log {}: {error}", path.display())]
    Csv { path: PathBuf, error: csv::Error },
    #[error("episode log {}, line {line}: {what}", path.display())]
    Bad {
        path: PathBuf,
        line: u64,
        what: String,
    },
    #[error("episode log {}: no episodes (only a header, or empty)", path.display())]
    Empty { path: PathBuf },
}

/// Writes rows as training goes; the clock starts at [`EpisodeLog::create`]. A failed
/// write is kept and returned by [`EpisodeLog::finish`] (the training callback that calls
/// [`EpisodeLog::push`] cannot fail); no row is written after it. Rows reach the file at
/// least every [`FLUSH_EVERY_S`], so a run stopped by Ctrl-C (which writes no policy)
/// keeps its log up to then: every row of an online run (seconds per episode), all but
/// the last fraction of a second of a model run (microseconds per episode, where a write
/// per row would cost more than the learning).
pub struct EpisodeLog {
    path: PathBuf,
    out: csv::Writer<BufWriter<File>>,
    /// When training started: `None` until [`EpisodeLog::start_clock`] (or the first row),
    /// and until then the file keeps what it held.
    started: Option<Instant>,
    /// [s] since `started` of the last flush.
    flushed_s: f64,
    failed: Option<std::io::Error>,
}

/// The longest time rows wait in memory [s wall].
pub const FLUSH_EVERY_S: f64 = 0.2;

impl EpisodeLog {
    /// Opens `path` for writing (created if missing), so a path that cannot be written is
    /// refused before training. What the file held is kept until training starts
    /// ([`EpisodeLog::start_clock`]): a run refused in its set-up (a wrong map, no sim)
    /// leaves an earlier log as it was.
    pub fn create(path: &Path) -> Result<EpisodeLog, EpisodeLogError> {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|error| EpisodeLogError::Io {
                path: path.to_owned(),
                error,
            })?;
        Ok(EpisodeLog {
            path: path.to_owned(),
            out: csv::Writer::from_writer(BufWriter::new(file)),
            started: None,
            flushed_s: 0.0,
            failed: None,
        })
    }

    /// Training starts now: empties the file and starts the clock (the set-up before, e.g.
    /// waiting for the sim's `/map`, does not count, as in the run's own wall time).
    pub fn start_clock(&mut self) {
        self.started = Some(Instant::now());
        self.flushed_s = 0.0;
        // Nothing was written yet: the writer is at offset 0 of the file.
        if let Err(e) = self.out.get_ref().get_ref().set_len(0) {
            self.failed = Some(e);
        }
    }

    /// Appends the row of an episode that ended now.
    pub fn push(&mut self, episode: u64, episode_return: f64, success_last100: f64) {
        if self.started.is_none() {
            self.start_clock();
        }
        if self.failed.is_some() {
            return;
        }
        let wall_s = self.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let row = EpisodeRow {
            episode,
            wall_s,
            episode_return,
            success_last100,
        };
        let written = self.out.serialize(row).map_err(std::io::Error::other);
        let flushed = if wall_s - self.flushed_s >= FLUSH_EVERY_S {
            self.flushed_s = wall_s;
            self.out.flush()
        } else {
            Ok(())
        };
        if let Err(e) = written.and(flushed) {
            self.failed = Some(e);
        }
    }

    /// Flushes the file, or says the first write that failed: a log whose last rows are
    /// lost is an error, not a shorter curve.
    pub fn finish(mut self) -> Result<(), EpisodeLogError> {
        if let Some(error) = self.failed.take() {
            return Err(EpisodeLogError::Io {
                path: self.path,
                error,
            });
        }
        self.out.flush().map_err(|error| EpisodeLogError::Io {
            path: self.path.clone(),
            error,
        })
    }
}

/// Reads a whole log: the header as written, every row complete and in order (episode
/// numbers 0, 1, 2, … and wall time not going back), values finite, the success share in
/// [0, 1]. A truncated last row is an error naming its line.
pub fn read_episode_log(path: &Path) -> Result<Vec<EpisodeRow>, EpisodeLogError> {
    let csv_err = |error| EpisodeLogError::Csv {
        path: path.to_owned(),
        error,
    };
    let text = std::fs::read_to_string(path).map_err(|error| EpisodeLogError::Io {
        path: path.to_owned(),
        error,
    })?;
    // The writer writes no blank line, and the csv reader skips them without counting them
    // in its line numbers: refused here, so that every line named below is the file's.
    if let Some(k) = text.lines().position(str::is_empty) {
        return Err(EpisodeLogError::Bad {
            path: path.to_owned(),
            line: k as u64 + 1,
            what: "a blank line".into(),
        });
    }
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let want = ["episode", "wall_s", "return", "success_last100"];
    let header = reader.headers().map_err(csv_err)?.clone();
    if header.is_empty() {
        return Err(EpisodeLogError::Empty {
            path: path.to_owned(),
        });
    }
    if header.iter().ne(want) {
        return Err(EpisodeLogError::Bad {
            path: path.to_owned(),
            line: 1,
            what: format!(
                "the header is \"{}\", not \"{}\"",
                header.iter().collect::<Vec<_>>().join(","),
                want.join(",")
            ),
        });
    }
    let mut rows: Vec<EpisodeRow> = Vec::new();
    for record in reader.deserialize::<EpisodeRow>() {
        let row = record.map_err(csv_err)?;
        let line = rows.len() as u64 + 2;
        let bad = |what: String| EpisodeLogError::Bad {
            path: path.to_owned(),
            line,
            what,
        };
        if row.episode != rows.len() as u64 {
            return Err(bad(format!(
                "episode {} where episode {} was due",
                row.episode,
                rows.len()
            )));
        }
        if !(row.wall_s.is_finite() && row.wall_s >= 0.0) {
            return Err(bad(format!("wall_s {} is not a time", row.wall_s)));
        }
        if let Some(prev) = rows.last()
            && row.wall_s < prev.wall_s
        {
            return Err(bad(format!(
                "wall_s {} is before the row before's {}",
                row.wall_s, prev.wall_s
            )));
        }
        if !row.episode_return.is_finite() {
            return Err(bad(format!("return {} is not finite", row.episode_return)));
        }
        if !(0.0..=1.0).contains(&row.success_last100) {
            return Err(bad(format!(
                "success_last100 {} is not in [0, 1]",
                row.success_last100
            )));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(EpisodeLogError::Empty {
            path: path.to_owned(),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.csv");
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    #[test]
    fn a_written_log_reads_back_row_for_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.csv");
        let mut log = EpisodeLog::create(&path).unwrap();
        log.push(0, -12.5, 0.0);
        log.push(1, -3.0, 0.5);
        log.finish().unwrap();
        let rows = read_episode_log(&path).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].episode, rows[0].episode_return), (0, -12.5));
        assert_eq!((rows[1].episode, rows[1].success_last100), (1, 0.5));
        assert!(rows[1].wall_s >= rows[0].wall_s);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("episode,wall_s,return,success_last100\n0,"));
    }

    #[test]
    fn an_earlier_log_is_kept_until_training_starts_and_then_replaced() {
        let head = "episode,wall_s,return,success_last100\n";
        let (_d, p) = write(&format!("{head}0,0.1,-1,0\n1,0.2,-1,0\n2,0.3,-1,0\n"));
        let log = EpisodeLog::create(&p).unwrap();
        // Refused in its set-up: dropped before training.
        drop(log);
        assert_eq!(read_episode_log(&p).unwrap().len(), 3);
        let mut log = EpisodeLog::create(&p).unwrap();
        log.start_clock();
        log.push(0, -2.0, 0.0);
        log.finish().unwrap();
        let rows = read_episode_log(&p).unwrap();
        assert_eq!((rows.len(), rows[0].episode_return), (1, -2.0));
    }

    #[test]
    fn rows_of_a_slow_run_are_in_the_file_before_it_ends() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.csv");
        let mut log = EpisodeLog::create(&path).unwrap();
        log.start_clock();
        std::thread::sleep(std::time::Duration::from_secs_f64(FLUSH_EVERY_S));
        log.push(0, -1.0, 0.0);
        // Not finished (as a run stopped by Ctrl-C): the row is there all the same.
        assert_eq!(read_episode_log(&path).unwrap().len(), 1);
        drop(log);
    }

    #[test]
    fn a_truncated_or_wrong_log_is_refused_naming_the_line() {
        let head = "episode,wall_s,return,success_last100\n";
        let (_d, p) = write(&format!("{head}0,0.1,-1,0\n1,0.2"));
        let e = read_episode_log(&p).unwrap_err().to_string();
        assert!(e.contains("log.csv") && e.contains("line: 3"), "{e}");
        let (_d, p) = write(&format!("{head}0,0.1,-1,0\n2,0.2,-1,0\n"));
        let e = read_episode_log(&p).unwrap_err().to_string();
        assert!(
            e.ends_with("line 3: episode 2 where episode 1 was due"),
            "{e}"
        );
        let (_d, p) = write(&format!("{head}0,0.3,-1,0\n1,0.2,-1,0\n"));
        assert!(
            read_episode_log(&p)
                .unwrap_err()
                .to_string()
                .contains("before the row before's 0.3")
        );
        let (_d, p) = write(&format!("{head}0,0.1,NaN,0\n"));
        assert!(
            read_episode_log(&p)
                .unwrap_err()
                .to_string()
                .ends_with("line 2: return NaN is not finite")
        );
        let (_d, p) = write(&format!("{head}0,0.1,-1,1.5\n"));
        assert!(
            read_episode_log(&p)
                .unwrap_err()
                .to_string()
                .contains("success_last100 1.5")
        );
        for empty in [head, ""] {
            let (_d, p) = write(empty);
            assert!(
                read_episode_log(&p)
                    .unwrap_err()
                    .to_string()
                    .ends_with("no episodes (only a header, or empty)"),
                "{empty:?}"
            );
        }
        // A blank line is named, not skipped (skipped, it would shift the lines named).
        let (_d, p) = write(&format!("{head}0,0.1,-1,0\n\n1,0.2,-1,0\n"));
        let e = read_episode_log(&p).unwrap_err().to_string();
        assert!(e.ends_with("line 3: a blank line"), "{e}");
        let (_d, p) = write("a,b\n1,2\n");
        assert!(
            read_episode_log(&p)
                .unwrap_err()
                .to_string()
                .contains("line 1: the header is \"a,b\"")
        );
        let e = read_episode_log(Path::new("/nonexistent/x.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("episode log /nonexistent/x.csv: "), "{e}");
        let e = EpisodeLog::create(Path::new("/nonexistent/x.csv"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.starts_with("episode log /nonexistent/x.csv: "), "{e}");
    }

    #[test]
    fn a_log_that_could_not_be_written_is_an_error_at_the_end_not_a_shorter_curve() {
        // /dev/full opens, and every write to it fails (ENOSPC).
        let mut log = EpisodeLog::create(Path::new("/dev/full")).unwrap();
        for ep in 0..10_000 {
            log.push(ep, -1.0, 0.0);
        }
        let e = log.finish().unwrap_err().to_string();
        assert!(e.starts_with("episode log /dev/full: "), "{e}");
    }
}
