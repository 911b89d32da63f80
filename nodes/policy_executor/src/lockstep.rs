//! Lockstep inputs of the executor (`lockstep: true`): which sonar ranges a decision at sim
//! time t may use, and when the 50 ms check runs, as functions of sim time only.
//!
//! The sim fires all 16 transducers together every 1 / `sonar_rate_hz` of sim time (at
//! k · period, k ≥ 1; `nodes/sim`'s `Ticker`) and the sonar driver stamps every Range with
//! that firing time. A decision at t uses exactly the ranges stamped ≤ t, and waits (the
//! wrapper, up to a wall-clock timeout) until all 16 of the latest firing at or before t,
//! [`RangeBuffer::firing_at_or_before`], have come. Since the sim publishes a firing's echo
//! before it waits for the answer to that period, the wait cannot deadlock.

use std::collections::BTreeMap;

/// Ranges by firing stamp [ns], until a decision takes them.
#[derive(Debug)]
pub struct RangeBuffer {
    period_ns: i64,
    count: usize,
    firings: BTreeMap<i64, Vec<Option<f64>>>,
    /// Every range stamped at or before this was taken by a decision.
    taken_up_to_ns: Option<i64>,
}

impl RangeBuffer {
    /// `count` transducers fired every `period_s` of sim time.
    pub fn new(count: usize, period_s: f64) -> RangeBuffer {
        RangeBuffer {
            period_ns: ((period_s * 1e9).round() as i64).max(1),
            count,
            firings: BTreeMap::new(),
            taken_up_to_ns: None,
        }
    }

    /// A Range of transducer `index` stamped `stamp_ns`.
    pub fn insert(&mut self, index: usize, stamp_ns: i64, range_m: f64) {
        // A range older than a decision already made is late: dropped (it would make the
        // next decision depend on when it came).
        if index >= self.count || self.taken_up_to_ns.is_some_and(|t| stamp_ns <= t) {
            return;
        }
        let slots = self
            .firings
            .entry(stamp_ns)
            .or_insert_with(|| vec![None; self.count]);
        slots[index] = Some(range_m);
    }

    /// The stamp of the latest firing at or before `t_ns` (`None` before the first firing).
    pub fn firing_at_or_before(&self, t_ns: i64) -> Option<i64> {
        let k = t_ns.div_euclid(self.period_ns);
        (k >= 1).then_some(k * self.period_ns)
    }

    /// True if a decision at `t_ns` has all it needs: every range of the latest firing at
    /// or before it (or that firing was taken by an earlier decision).
    pub fn complete_for(&self, t_ns: i64) -> bool {
        match self.firing_at_or_before(t_ns) {
            None => true,
            Some(f) if self.taken_up_to_ns.is_some_and(|t| f <= t) => true,
            Some(f) => self
                .firings
                .get(&f)
                .is_some_and(|s| s.iter().all(Option::is_some)),
        }
    }

    /// Takes every range stamped ≤ `t_ns`, oldest firing first, transducers in order.
    pub fn take_up_to(&mut self, t_ns: i64) -> Vec<(usize, f64)> {
        self.taken_up_to_ns = Some(self.taken_up_to_ns.map_or(t_ns, |t| t.max(t_ns)));
        let later = self.firings.split_off(&(t_ns + 1));
        let due = std::mem::replace(&mut self.firings, later);
        due.into_values()
            .flat_map(|slots| {
                slots
                    .into_iter()
                    .enumerate()
                    .filter_map(|(i, r)| r.map(|r| (i, r)))
            })
            .collect()
    }
}

/// The executor's periodic check on sim time: due at every multiple of `period_s`.
#[derive(Debug)]
pub struct SimTicker {
    period_ns: i64,
    next_ns: Option<i64>,
}

impl SimTicker {
    /// Every `period_s` of sim time.
    pub fn new(period_s: f64) -> SimTicker {
        SimTicker {
            period_ns: ((period_s * 1e9).round() as i64).max(1),
            next_ns: None,
        }
    }

    /// True (once) if a tick is due at sim time `t_ns`: at the first call, then at the
    /// first instant at or after each next multiple of the period.
    pub fn due(&mut self, t_ns: i64) -> bool {
        match self.next_ns {
            Some(n) if t_ns < n => false,
            _ => {
                self.next_ns = Some((t_ns.div_euclid(self.period_ns) + 1) * self.period_ns);
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn a_decision_waits_for_all_ranges_of_the_latest_firing_and_takes_only_those_up_to_it() {
        let mut b = RangeBuffer::new(3, 0.04);
        assert!(b.complete_for(10 * MS), "nothing fired before 40 ms");
        assert_eq!(b.firing_at_or_before(79 * MS), Some(40 * MS));
        assert!(!b.complete_for(40 * MS));
        b.insert(0, 40 * MS, 1.0);
        b.insert(2, 40 * MS, 3.0);
        assert!(!b.complete_for(50 * MS), "transducer 1 still missing");
        b.insert(1, 40 * MS, 2.0);
        b.insert(0, 80 * MS, 9.0); // a later firing, early
        assert!(b.complete_for(50 * MS));
        assert_eq!(b.take_up_to(50 * MS), vec![(0, 1.0), (1, 2.0), (2, 3.0)]);
        assert!(b.complete_for(60 * MS), "firing 40 ms was taken at 50 ms");
        b.insert(1, 40 * MS, 5.0); // late: after a decision that used its firing
        assert!(!b.complete_for(80 * MS));
        assert_eq!(b.take_up_to(80 * MS), vec![(0, 9.0)]);
    }

    #[test]
    fn the_sim_time_check_runs_once_per_period_whatever_the_decision_instants() {
        let mut t = SimTicker::new(0.05);
        let due: Vec<i64> = (1..=12)
            .map(|k| k * 10 * MS)
            .filter(|&ns| t.due(ns))
            .collect();
        assert_eq!(due, vec![10 * MS, 50 * MS, 100 * MS]);
    }
}
