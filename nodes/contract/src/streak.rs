//! Faults counted and reported once per streak: the first of a streak gives a line (the
//! caller logs it), and so does the end of a streak that gave one, with its count; at
//! most one line per [`QUIET`] (bad samples interleaved with good ones are many short
//! streaks). The runtime counts faults of the graph with it (a full send window, a sample
//! that does not decode); a core counts its refusals of bad inputs with it, so a flood of
//! them is a few lines, not one per sample.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The shortest time between two reported streaks of one kind on one topic [s, wall].
pub const QUIET: Duration = Duration::from_secs(10);

/// A counter of one kind of fault on one topic (`&self` throughout: a publisher shared
/// between threads counts with it).
#[derive(Debug)]
pub struct Streak {
    /// What is counted, for the lines (`publish on /odom`, `/cmd_vel`).
    what: String,
    /// Faults since the last success (0: no streak).
    current: AtomicU64,
    /// Faults since the start.
    total: AtomicU64,
    /// Whether the current streak was reported (so its end is too).
    reported: AtomicBool,
    /// When a streak was last reported.
    last_report: Mutex<Option<Instant>>,
}

impl Streak {
    /// A counter of `what` (its lines start with it, e.g. `/cmd_vel`).
    pub fn new(what: String) -> Streak {
        Streak {
            what,
            current: AtomicU64::new(0),
            total: AtomicU64::new(0),
            reported: AtomicBool::new(false),
            last_report: Mutex::new(None),
        }
    }

    /// Counts one fault. The first of a streak, if none was reported within [`QUIET`],
    /// gives the warning to log: `what: detail; dropped, going on (…)`.
    pub fn fault(&self, detail: impl FnOnce() -> String) -> Option<String> {
        self.total.fetch_add(1, Ordering::Relaxed);
        if self.current.fetch_add(1, Ordering::Relaxed) != 0 {
            return None;
        }
        let now = Instant::now();
        let due = self.last_report.lock().is_ok_and(|mut last| {
            let due = last.is_none_or(|t| now.duration_since(t) >= QUIET);
            if due {
                *last = Some(now);
            }
            due
        });
        due.then(|| {
            self.reported.store(true, Ordering::Relaxed);
            format!(
                "{}: {}; dropped, going on (logged once per streak)",
                self.what,
                detail()
            )
        })
    }

    /// A success: ends a streak; one that was reported gives the line saying how long
    /// it was.
    pub fn ok(&self) -> Option<String> {
        // Cheap when there is no streak (the normal case): one load.
        if self.current.load(Ordering::Relaxed) == 0 {
            return None;
        }
        let n = self.current.swap(0, Ordering::Relaxed);
        let reported = self.reported.swap(false, Ordering::Relaxed);
        (n > 0 && reported).then(|| {
            format!(
                "{}: good again after {n} (total {})",
                self.what,
                self.total.load(Ordering::Relaxed)
            )
        })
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
        let first = s.fault(|| "bad".into());
        assert_eq!(
            first.as_deref(),
            Some("x: bad; dropped, going on (logged once per streak)")
        );
        assert_eq!(s.fault(String::new), None);
        assert_eq!(s.fault(String::new), None);
        assert!(s.in_streak());
        assert_eq!(s.ok().as_deref(), Some("x: good again after 3 (total 3)"));
        assert!(!s.in_streak());
        assert_eq!(s.ok(), None);
        // A new streak within QUIET of the last report is counted, not reported.
        assert_eq!(s.fault(String::new), None);
        assert!(s.in_streak());
        assert_eq!(s.ok(), None);
        assert_eq!(s.total(), 4);
    }
}
