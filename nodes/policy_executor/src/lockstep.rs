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

use msgs::{Header, OccupancyGrid, Odometry, PoseStamped, Range, Twist, TwistStamped};

use crate::executor::{Executor, Outputs};
use crate::sensing::Pose2;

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

    /// Takes every range stamped ≤ `t_ns`, oldest firing first, transducers in order:
    /// (transducer, stamp [ns], range [m]).
    pub fn take_up_to(&mut self, t_ns: i64) -> Vec<(usize, i64, f64)> {
        self.taken_up_to_ns = Some(self.taken_up_to_ns.map_or(t_ns, |t| t.max(t_ns)));
        let later = self.firings.split_off(&(t_ns + 1));
        let due = std::mem::replace(&mut self.firings, later);
        due.into_iter()
            .flat_map(|(stamp_ns, slots)| {
                slots
                    .into_iter()
                    .enumerate()
                    .filter_map(move |(i, r)| r.map(|r| (i, stamp_ns, r)))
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

/// `/executor/sensed_map` is looked at every this many checks (50 ms ticks).
pub const SENSED_MAP_TICKS: u64 = 10;

/// Period of the executor's check (`on_timer`) [s sim].
pub const CHECK_PERIOD_S: f64 = 0.05;

/// What a lockstep `/odom` stamp is to the decider.
#[derive(Debug, PartialEq)]
pub enum Period {
    /// Older than the last decision: decided already, nothing to send.
    Old,
    /// The period decided last, sent again (the sim's start hold, for a node that joined
    /// late): this answer goes out again.
    Again(TwistStamped),
    /// A new period: decide on it.
    New,
}

/// The executor's lockstep decisions without their waits: the calls in their order, for
/// the node's core ([`crate::lockstep_node::LockstepNode`], which adds the waits; the
/// in-process runner, `pioneer_graph`, runs that core too). One decision per new `/odom`
/// stamp t:
/// [`Decider::period`], then [`Decider::take_ranges`], every `/bumper` up to t
/// ([`Decider::on_bumper`]), the goals ([`Decider::on_goal`]), and [`Decider::decide`]
/// (the 50 ms check on sim time, then `on_odom`, then the answer stamped t on
/// `/cmd_vel_stamped`).
#[derive(Debug)]
pub struct Decider {
    buffer: RangeBuffer,
    check: SimTicker,
    last_t_ns: Option<i64>,
    last_answer: Option<TwistStamped>,
    /// The command in force (v [m/s], ω [rad/s]): the last one any output carried.
    last_cmd: (f64, f64),
    checks: u64,
}

/// What [`Decider::decide`] gives: the outputs in the order they happened, whether the
/// sensed map is due, and the answer for `/cmd_vel_stamped`.
#[derive(Debug)]
pub struct Decision {
    /// The check's outputs (if it was due), then `on_odom`'s.
    pub outputs: Vec<Outputs>,
    /// The sensed map, when it is time to look at it again (every [`SENSED_MAP_TICKS`]
    /// checks, taken right after the check), in `map_frame`, stamped t.
    pub sensed_map: Option<OccupancyGrid>,
    /// The command in force, stamped t, in the `/odom`'s child frame.
    pub answer: TwistStamped,
}

impl Decider {
    /// `sonar_count` transducers firing at `sonar_rate_hz` (sim time).
    pub fn new(sonar_count: usize, sonar_rate_hz: f64) -> Decider {
        Decider {
            buffer: RangeBuffer::new(sonar_count, 1.0 / sonar_rate_hz),
            check: SimTicker::new(CHECK_PERIOD_S),
            last_t_ns: None,
            last_answer: None,
            last_cmd: (0.0, 0.0),
            checks: 0,
        }
    }

    /// Sorts an `/odom` stamped `t_ns` [ns sim]; a new period is taken as decided on.
    pub fn period(&mut self, t_ns: i64) -> Period {
        match self.last_t_ns {
            Some(l) if t_ns < l => Period::Old,
            Some(l) if t_ns == l => self.last_answer.clone().map_or(Period::Old, Period::Again),
            _ => {
                self.last_t_ns = Some(t_ns);
                Period::New
            }
        }
    }

    /// A `/sonar/range_NN` (index `i`), kept until a decision takes it.
    pub fn on_range(&mut self, i: usize, m: &Range) {
        self.buffer
            .insert(i, m.header.stamp.to_nanos(), f64::from(m.range));
    }

    /// The ranges waiting.
    pub fn ranges(&self) -> &RangeBuffer {
        &self.buffer
    }

    /// Gives the executor every range stamped ≤ `t_ns`.
    pub fn take_ranges(&mut self, exec: &mut Executor, t_ns: i64) {
        for (i, stamp_ns, r) in self.buffer.take_up_to(t_ns) {
            exec.on_range_at(i, r, stamp_ns as f64 * 1e-9);
        }
    }

    fn note(&mut self, out: Outputs) -> Outputs {
        if let Some(c) = out.cmd_vel {
            self.last_cmd = c;
        }
        out
    }

    /// A `/bumper` reading.
    pub fn on_bumper(&mut self, exec: &mut Executor, pressed: bool) -> Outputs {
        let out = exec.on_bumper(pressed);
        self.note(out)
    }

    /// A `/goal_pose`, taken at the decision of sim time `t_s`.
    pub fn on_goal(&mut self, exec: &mut Executor, g: &PoseStamped, t_s: f64) -> Outputs {
        let p = g.pose.position;
        let out = exec.on_goal(p.x, p.y, &g.header.frame_id, t_s, t_s);
        self.note(out)
    }

    /// No decision at the `/odom` `o` (its period taken by [`Decider::period`]): the answer
    /// is a stop, stamped t, and it is the command in force from here.
    pub fn hold(&mut self, o: &Odometry) -> TwistStamped {
        self.last_cmd = (0.0, 0.0);
        let answer = TwistStamped {
            header: Header::new(o.header.stamp, o.child_frame_id.clone()),
            twist: Twist::planar(0.0, 0.0),
        };
        self.last_answer = Some(answer.clone());
        answer
    }

    /// The decision at the `/odom` `o` (its period taken by [`Decider::period`]); a sensed
    /// map it gives is in `map_frame`.
    pub fn decide(&mut self, exec: &mut Executor, o: &Odometry, map_frame: &str) -> Decision {
        let stamp = o.header.stamp;
        let (t_ns, t) = (stamp.to_nanos(), stamp.to_secs_f64());
        let mut outputs = Vec::new();
        let mut sensed_map = None;
        if self.check.due(t_ns) {
            let out = exec.on_timer(t, t);
            outputs.push(self.note(out));
            self.checks += 1;
            if self.checks % SENSED_MAP_TICKS == 1 {
                sensed_map = Some(exec.sensed_map(stamp, map_frame));
            }
        }
        let q = o.pose.pose;
        let pose = Pose2 {
            x_m: q.position.x,
            y_m: q.position.y,
            yaw_rad: q.orientation.yaw(),
        };
        let out = exec.on_odom_at(pose, t, t, t);
        outputs.push(self.note(out));
        let (v, w) = self.last_cmd;
        let answer = TwistStamped {
            header: Header::new(stamp, o.child_frame_id.clone()),
            twist: Twist::planar(v, w),
        };
        self.last_answer = Some(answer.clone());
        Decision {
            outputs,
            sensed_map,
            answer,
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
        assert_eq!(
            b.take_up_to(50 * MS),
            vec![(0, 40 * MS, 1.0), (1, 40 * MS, 2.0), (2, 40 * MS, 3.0)]
        );
        assert!(b.complete_for(60 * MS), "firing 40 ms was taken at 50 ms");
        b.insert(1, 40 * MS, 5.0); // late: after a decision that used its firing
        assert!(!b.complete_for(80 * MS));
        assert_eq!(b.take_up_to(80 * MS), vec![(0, 80 * MS, 9.0)]);
    }

    /// An `/odom` stamped `t_ns` at (x, y) facing +x, in `odom` → `base_link`.
    fn odom(t_ns: i64, x_m: f64, y_m: f64) -> Odometry {
        let mut o = Odometry {
            header: Header::new(msgs::Time::from_nanos(t_ns), "odom"),
            child_frame_id: "base_link".into(),
            ..Odometry::default()
        };
        o.pose.pose.position.x = x_m;
        o.pose.pose.position.y = y_m;
        o.pose.pose.orientation = msgs::Quaternion::from_yaw(0.0);
        o
    }

    fn goal(x_m: f64, y_m: f64) -> PoseStamped {
        let mut g = PoseStamped {
            header: Header::new(msgs::Time::from_nanos(0), "map"),
            ..PoseStamped::default()
        };
        g.pose.position.x = x_m;
        g.pose.position.y = y_m;
        g
    }

    #[test]
    fn a_period_is_decided_once_its_repeat_gets_the_same_answer_and_an_old_one_none() {
        use crate::testing::{loaded, task1_policy};
        let mut exec = Executor::new(
            crate::Params::default(),
            loaded(task1_policy(10, 10), gridmap::GridMap::empty(10, 10, 0.5)),
        );
        let mut d = Decider::new(16, 25.0);
        assert_eq!(d.period(10 * MS), Period::New);
        let first = d.decide(&mut exec, &odom(10 * MS, 0.0, 0.0), "map");
        assert_eq!(first.answer.header.stamp.to_nanos(), 10 * MS);
        assert_eq!(first.answer.header.frame_id, "base_link");
        assert_eq!(
            (first.answer.twist.linear.x, first.answer.twist.angular.z),
            (0.0, 0.0),
            "idle: standing"
        );
        assert!(
            first.sensed_map.is_some(),
            "the first check looks at the map"
        );
        assert_eq!(d.period(10 * MS), Period::Again(first.answer.clone()));
        assert_eq!(d.period(5 * MS), Period::Old);
        // A goal: the answer of the next period carries the last command any output gave.
        assert_eq!(d.period(20 * MS), Period::New);
        let out = d.on_goal(&mut exec, &goal(1.25, 1.25), 0.02);
        assert_eq!(out.status, Some(crate::Status::Driving));
        let next = d.decide(&mut exec, &odom(20 * MS, 0.0, 0.0), "map");
        let last = std::iter::once(&out)
            .chain(&next.outputs)
            .filter_map(|o| o.cmd_vel)
            .next_back()
            .unwrap_or((0.0, 0.0));
        assert_eq!(
            (next.answer.twist.linear.x, next.answer.twist.angular.z),
            last
        );
        assert!(next.sensed_map.is_none(), "the check of 20 ms is not due");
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
