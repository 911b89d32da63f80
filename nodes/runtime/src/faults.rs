//! Faults of the graph that a node lives through, each handled once, here: a publication
//! whose reliable send window is full (a reader that vanished without leaving, e.g. after
//! `kill -9`, never acknowledges again) and a sample that does not decode (wrong CDR under
//! our type name, cut short, a sequence length of 2^31). Each is counted and logged once
//! per streak (the first of a streak, and a line when the streak ends), and the node goes
//! on: one dead or hostile peer must not end the nodes that talk to it.

use std::sync::atomic::{AtomicU64, Ordering};

use crate::log::Logger;

/// A counter of one kind of fault on one topic, logging once per streak.
#[derive(Debug)]
pub(crate) struct Streak {
    /// What is counted, for the log line (`publish on /odom: send window full`).
    what: String,
    /// Faults since the last success (0: no streak).
    current: AtomicU64,
    /// Faults since the start.
    total: AtomicU64,
}

impl Streak {
    pub(crate) fn new(what: String) -> Streak {
        Streak {
            what,
            current: AtomicU64::new(0),
            total: AtomicU64::new(0),
        }
    }

    /// Counts one fault; logs `detail` (and that the node goes on) on the first of a
    /// streak only. Returns whether this was the first.
    pub(crate) fn fault(&self, log: Option<&Logger>, detail: impl FnOnce() -> String) -> bool {
        self.total.fetch_add(1, Ordering::Relaxed);
        let first = self.current.fetch_add(1, Ordering::Relaxed) == 0;
        if first && let Some(log) = log {
            log.warn(format!(
                "{}: {}; going on (logged once until it recovers)",
                self.what,
                detail()
            ));
        }
        first
    }

    /// A success: ends a streak, logging how long it was.
    pub(crate) fn ok(&self, log: Option<&Logger>) {
        // Cheap when there is no streak (the normal case): one load.
        if self.current.load(Ordering::Relaxed) == 0 {
            return;
        }
        let n = self.current.swap(0, Ordering::Relaxed);
        if n > 0
            && let Some(log) = log
        {
            log.info(format!(
                "{}: recovered after {n} (total {})",
                self.what,
                self.total.load(Ordering::Relaxed)
            ));
        }
    }

    /// Whether the last attempt failed.
    pub(crate) fn in_streak(&self) -> bool {
        self.current.load(Ordering::Relaxed) > 0
    }

    /// Faults since the start.
    pub(crate) fn total(&self) -> u64 {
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
