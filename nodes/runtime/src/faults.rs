//! Faults of the graph that a node lives through, each handled once, here: a publication
//! whose reliable send window is full (a reader that vanished without leaving, e.g. after
//! `kill -9`, never acknowledges again) and a sample that does not decode (wrong CDR under
//! our type name, cut short, a sequence length of 2^31). Each is counted and logged once
//! per streak (the first of a streak, and a line when the streak ends), at most once per
//! [`QUIET`] (bad samples interleaved with good ones are many short streaks), and the node
//! goes on: one dead or hostile peer must not end the nodes that talk to it.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::log::Logger;

/// A counter of one kind of fault on one topic, logging once per streak (also for a node's
/// own refusals of bad inputs: a flood of them is a few lines, not one per sample).
#[derive(Debug)]
pub struct Streak {
    /// What is counted, for the log line (`publish on /odom: send window full`).
    what: String,
    /// Faults since the last success (0: no streak).
    current: AtomicU64,
    /// Faults since the start.
    total: AtomicU64,
    /// Whether the current streak was logged (so its end is too).
    logged: AtomicBool,
    /// When a streak was last logged.
    last_log: Mutex<Option<Instant>>,
}

/// The shortest time between two logged streaks of one kind on one topic [s].
pub(crate) const QUIET: Duration = Duration::from_secs(10);

impl Streak {
    /// A counter of `what` (the log lines start with it, e.g. `/cmd_vel`).
    pub fn new(what: String) -> Streak {
        Streak {
            what,
            current: AtomicU64::new(0),
            total: AtomicU64::new(0),
            logged: AtomicBool::new(false),
            last_log: Mutex::new(None),
        }
    }

    /// Counts one fault; logs `detail` (and that the node goes on) on the first of a
    /// streak only, and not within [`QUIET`] of the last one logged. Returns whether this
    /// was the first of a streak.
    pub fn fault(&self, log: Option<&Logger>, detail: impl FnOnce() -> String) -> bool {
        self.total.fetch_add(1, Ordering::Relaxed);
        let first = self.current.fetch_add(1, Ordering::Relaxed) == 0;
        if first && let Some(log) = log {
            let now = Instant::now();
            let due = self.last_log.lock().is_ok_and(|mut last| {
                let due = last.is_none_or(|t| now.duration_since(t) >= QUIET);
                if due {
                    *last = Some(now);
                }
                due
            });
            if due {
                self.logged.store(true, Ordering::Relaxed);
                log.warn(format!(
                    "{}: {}; dropped, going on (logged once per streak)",
                    self.what,
                    detail()
                ));
            }
        }
        first
    }

    /// A success: ends a streak, logging how long it was.
    pub fn ok(&self, log: Option<&Logger>) {
        // Cheap when there is no streak (the normal case): one load.
        if self.current.load(Ordering::Relaxed) == 0 {
            return;
        }
        let n = self.current.swap(0, Ordering::Relaxed);
        let logged = self.logged.swap(false, Ordering::Relaxed);
        if n > 0
            && logged
            && let Some(log) = log
        {
            log.info(format!(
                "{}: good again after {n} (total {})",
                self.what,
                self.total.load(Ordering::Relaxed)
            ));
        }
    }

    /// Whether the last attempt failed.
    pub fn in_streak(&self) -> bool {
        self.current.load(Ordering::Relaxed) > 0
    }

    /// Faults since the start.
    pub fn total(&self) -> u64 {
        self.total.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_streak_is_reported_once_and_counted_in_full() {
        let s = Streak::new("x".into());
        assert!(!s.in_streak());
        assert!(s.fault(None, String::new));
        assert!(!s.fault(None, String::new));
        assert!(!s.fault(None, String::new));
        assert!(s.in_streak());
        s.ok(None);
        assert!(!s.in_streak());
        // A new streak is reported again.
        assert!(s.fault(None, String::new));
        assert_eq!(s.total(), 4);
    }
}
