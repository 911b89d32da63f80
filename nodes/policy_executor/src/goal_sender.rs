//! `goal_sender`'s core on the node contract ([`NodeCore`]): it waits for the executor
//! (its latched `/executor/status`) and the sim (`/ground_truth/odom`), sends each goal on
//! `/goal_pose` (again every 3 s of wall time until the executor says `driving`), follows
//! the status to `reached` or `failed: …` (or its own limits: `timeout_s` of sim time,
//! `wall_timeout_s` of wall time), lets the last ground truth in for 300 ms, and measures
//! the goal on the ground truth and `/bumper` ([`Track`]). It is
//! [`NodeCore::finished`] after the last goal; the binary prints and plots the results.
//!
//! What the loop reads when is goal_sender's own rule, kept from its first version: the
//! bumper from the first goal on, nothing in the 500 ms given to the goal's publisher to
//! match, no status while a goal settles (those inputs are taken, in the order they came,
//! once the next goal is out).

use std::time::{Duration, Instant};

use gridmap::GridMap;
use msgs::{Bool, Header, Odometry, Point, Pose, PoseStamped, Quaternion, StringMsg, Time};
use pioneer_node::{Log, NodeCore, Wake, WallClock};

use crate::report::{GoalResult, GoalStart, StatusEvent, Track};

/// Time the goal publisher is given to match the executor's subscription [wall].
pub const MATCH_WAIT: Duration = Duration::from_millis(500);
/// A goal the executor has not taken (`driving`) is sent again after this [wall]; the
/// executor ignores a repeated goal.
pub const RESEND: Duration = Duration::from_secs(3);
/// How long an ended goal's last ground truth is let in (the robot brakes) [wall].
pub const SETTLE: Duration = Duration::from_millis(300);
/// How often a goal's sim-time limit is looked at with no input [wall].
const POLL: Duration = Duration::from_millis(100);

/// goal_sender's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Longest time per goal [s sim].
    pub timeout_s: f64,
    /// Longest time per goal [s wall] (a stopped sim stops sim time).
    pub wall_timeout_s: f64,
    /// How long to wait for the executor and the sim to appear [s wall].
    pub wait_s: f64,
}

/// What comes in.
#[derive(Clone, Debug)]
pub enum GoalInput {
    /// `/executor/status`.
    Status(StringMsg),
    /// `/ground_truth/odom` (boxed: an Odometry is 700 bytes).
    Truth(Box<Odometry>),
    /// `/bumper`.
    Bumper(Bool),
}

/// What goes out.
#[derive(Clone, Debug, PartialEq)]
pub enum GoalOutput {
    /// `/goal_pose`.
    Goal(PoseStamped),
    /// A goal measured (the binary prints its line).
    Result(GoalResult),
    /// A line at debug level (the ground truth every 0.1 s of sim time).
    Debug(String),
    Log(Log),
}

pioneer_node::log_variant!(GoalOutput);

/// Why goal_sender stops before its goals.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GoalSenderError {
    /// The executor or the sim did not appear within `wait_s`.
    #[error(
        "after {wait_s} s: {}{}",
        if *no_status { "no /executor/status (is policy_executor running?) " } else { "" },
        if *no_truth { "no /ground_truth/odom (is sim running?)" } else { "" }
    )]
    NotThere {
        wait_s: f64,
        no_status: bool,
        no_truth: bool,
    },
}

/// The goal under way.
struct Goal {
    index: usize,
    msg: PoseStamped,
    start: GoalStart,
    /// Sim time [s] and wall instant of the send.
    t0_s: f64,
    w0: Instant,
    last_send: Instant,
    /// `driving` (or `recovering`) seen.
    taken: bool,
    recoveries: u32,
    /// The wall instant of the last look at the limits.
    looked: Instant,
}

/// Where goal_sender is.
enum Phase {
    /// For the executor's status and the first ground truth, until `until` [wall].
    Waiting {
        until: Instant,
        status: Option<String>,
        pose: Option<((f64, f64), f64)>,
    },
    /// Giving the goal publisher time to match, until `until` [wall].
    Matching {
        until: Instant,
    },
    Driving(Goal),
    /// A goal ended with `status`; the ground truth comes in until `until` [wall].
    Settling {
        goal: Goal,
        status: String,
        until: Instant,
    },
    Done,
}

/// goal_sender's behaviour (module doc).
pub struct GoalSenderNode {
    goals: Vec<(f64, f64)>,
    map: GridMap,
    limits: Limits,
    wall: WallClock,
    phase: Phase,
    track: Track,
    /// Inputs goal_sender does not read in the current phase, taken later in order.
    deferred: Vec<GoalInput>,
    results: Vec<GoalResult>,
}

impl GoalSenderNode {
    /// `goals` [m, map frame] on `map` (for the grid optimum), within `limits`.
    pub fn new(
        goals: Vec<(f64, f64)>,
        map: GridMap,
        limits: Limits,
        wall: WallClock,
    ) -> GoalSenderNode {
        let until = wall() + Duration::from_secs_f64(limits.wait_s);
        GoalSenderNode {
            goals,
            map,
            limits,
            wall,
            phase: Phase::Waiting {
                until,
                status: None,
                pose: None,
            },
            track: Track::default(),
            deferred: Vec::new(),
            results: Vec::new(),
        }
    }

    /// Every goal's result so far, and the track they were measured on.
    pub fn results(&self) -> (&[GoalResult], &Track) {
        (&self.results, &self.track)
    }

    /// Sends goal `index` at sim time `now`, then takes the inputs deferred meanwhile.
    fn send(&mut self, index: usize, now: Time, out: &mut Vec<GoalOutput>) {
        let (gx, gy) = self.goals[index];
        let msg = PoseStamped {
            header: Header::new(now, "map"),
            pose: Pose {
                position: Point {
                    x: gx,
                    y: gy,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(0.0),
            },
        };
        let at = (self.wall)();
        out.push(GoalOutput::Goal(msg.clone()));
        self.phase = Phase::Driving(Goal {
            index,
            start: self.track.start_goal(index, (gx, gy), &self.map),
            msg,
            t0_s: now.to_secs_f64(),
            w0: at,
            last_send: at,
            taken: false,
            recoveries: 0,
            looked: at,
        });
        for input in std::mem::take(&mut self.deferred) {
            self.take(input, now, out);
        }
    }

    /// A goal's limits and its resend, looked at before each input and at each wake.
    fn look(&mut self, now: Time, out: &mut Vec<GoalOutput>) {
        let wall_now = (self.wall)();
        let Phase::Driving(g) = &mut self.phase else {
            return;
        };
        g.looked = wall_now;
        // At the wall-clock deadlines [`NodeCore::wake`] gives (not after them: a wake
        // that finds nothing to do would come again at once).
        let late = now.to_secs_f64() - g.t0_s > self.limits.timeout_s
            || wall_now >= g.w0 + Duration::from_secs_f64(self.limits.wall_timeout_s);
        if late {
            self.settle("timeout".to_owned(), wall_now);
        } else if !g.taken && wall_now >= g.last_send + RESEND {
            // Not heard yet (a late DDS match): the executor ignores a repeated goal.
            g.last_send = wall_now;
            out.push(GoalOutput::Goal(g.msg.clone()));
        }
    }

    fn settle(&mut self, status: String, wall_now: Instant) {
        if let Phase::Driving(goal) = std::mem::replace(&mut self.phase, Phase::Done) {
            self.phase = Phase::Settling {
                goal,
                status,
                until: wall_now + SETTLE,
            };
        }
    }

    /// One input in the current phase.
    fn take(&mut self, input: GoalInput, now: Time, out: &mut Vec<GoalOutput>) {
        self.look(now, out);
        let mut ended = None;
        match (&mut self.phase, input) {
            (Phase::Waiting { status, .. }, GoalInput::Status(m)) => *status = Some(m.data),
            (Phase::Waiting { pose, .. }, GoalInput::Truth(m)) => {
                let p = m.pose.pose.position;
                *pose = Some(((p.x, p.y), m.header.stamp.to_secs_f64()));
            }
            (Phase::Driving(g), GoalInput::Status(m)) => {
                let s = m.data;
                out.push(GoalOutput::Log(Log::Info(format!(
                    "goal {}: status `{s}`",
                    g.index
                ))));
                match StatusEvent::of(&s) {
                    StatusEvent::Driving => g.taken = true,
                    StatusEvent::Recovering => {
                        g.taken = true;
                        g.recoveries += 1;
                    }
                    // Every sample after the send is about this goal (the earlier ones
                    // were read before it); a goal in the robot's own cell goes straight
                    // to `reached`.
                    StatusEvent::Ended => ended = Some(s),
                    StatusEvent::Other => {}
                }
            }
            (Phase::Driving(_) | Phase::Settling { .. }, GoalInput::Truth(m)) => {
                let q = m.pose.pose;
                let t = m.header.stamp;
                self.track
                    .on_truth(t.to_secs_f64(), q.position.x, q.position.y);
                if t.to_nanos() % 100_000_000 == 0 {
                    out.push(GoalOutput::Debug(format!(
                        "truth at {:.2} s: ({:.3}, {:.3}, {:.1}°)",
                        t.to_secs_f64(),
                        q.position.x,
                        q.position.y,
                        q.orientation.yaw().to_degrees()
                    )));
                }
            }
            // A bump that ended the goal may arrive after the status.
            (Phase::Driving(_) | Phase::Settling { .. }, GoalInput::Bumper(m)) => {
                self.track.on_bumper(m.data);
            }
            (Phase::Done, _) => {}
            (_, input) => self.deferred.push(input),
        }
        if let Some(s) = ended {
            let wall_now = (self.wall)();
            self.settle(s, wall_now);
        }
        if let Phase::Waiting {
            status: Some(s),
            pose: Some((at, stamp_s)),
            ..
        } = &self.phase
        {
            out.push(GoalOutput::Log(Log::Info(format!("executor says `{s}`"))));
            self.track = Track::new(*at, *stamp_s);
            self.phase = Phase::Matching {
                until: (self.wall)() + MATCH_WAIT,
            };
        }
    }
}

impl NodeCore for GoalSenderNode {
    type Input = GoalInput;
    type Output = GoalOutput;
    type Error = GoalSenderError;

    fn on(&mut self, input: GoalInput, now: Time) -> Result<Vec<GoalOutput>, GoalSenderError> {
        let mut out = Vec::new();
        self.take(input, now, &mut out);
        Ok(out)
    }

    fn wake(&self) -> Option<Wake> {
        let at = match &self.phase {
            Phase::Waiting { until, .. } | Phase::Matching { until } => *until,
            Phase::Driving(g) => {
                let mut at = (g.looked + POLL)
                    .min(g.w0 + Duration::from_secs_f64(self.limits.wall_timeout_s));
                if !g.taken {
                    at = at.min(g.last_send + RESEND);
                }
                at
            }
            Phase::Settling { until, .. } => *until,
            Phase::Done => return None,
        };
        Some(Wake::Wall(at))
    }

    fn on_wake(&mut self, now: Time) -> Result<Vec<GoalOutput>, GoalSenderError> {
        let wall_now = (self.wall)();
        let mut out = Vec::new();
        match std::mem::replace(&mut self.phase, Phase::Done) {
            Phase::Waiting {
                until,
                status,
                pose,
            } if wall_now >= until => {
                return Err(GoalSenderError::NotThere {
                    wait_s: self.limits.wait_s,
                    no_status: status.is_none(),
                    no_truth: pose.is_none(),
                });
            }
            Phase::Matching { until } if wall_now >= until => self.send(0, now, &mut out),
            Phase::Settling {
                goal,
                status,
                until,
            } if wall_now >= until => {
                let r = self.track.result(&goal.start, status, goal.recoveries);
                self.results.push(r.clone());
                out.push(GoalOutput::Result(r));
                if goal.index + 1 < self.goals.len() {
                    self.send(goal.index + 1, now, &mut out);
                }
            }
            phase => {
                self.phase = phase;
                self.look(now, &mut out);
            }
        }
        Ok(out)
    }

    fn finished(&self) -> bool {
        matches!(self.phase, Phase::Done) && self.results.len() == self.goals.len()
    }
}

#[cfg(test)]
mod tests {
    // Unit tests: a failed unwrap is a failed test.
    #![allow(clippy::unwrap_used)]

    use pioneer_node::TestWall;

    use super::*;

    const LIMITS: Limits = Limits {
        timeout_s: 120.0,
        wall_timeout_s: 300.0,
        wait_s: 60.0,
    };

    fn sender(goals: &[(f64, f64)], wall: &TestWall) -> GoalSenderNode {
        GoalSenderNode::new(
            goals.to_vec(),
            GridMap::empty(10, 10, 0.5),
            LIMITS,
            wall.clock(),
        )
    }

    fn at(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    fn status(text: &str) -> GoalInput {
        GoalInput::Status(StringMsg { data: text.into() })
    }

    fn truth(t_s: f64, x: f64, y: f64) -> GoalInput {
        let mut m = Odometry::default();
        m.header.stamp = at(t_s);
        m.pose.pose.position.x = x;
        m.pose.pose.position.y = y;
        GoalInput::Truth(Box::new(m))
    }

    fn bumper(on: bool) -> GoalInput {
        GoalInput::Bumper(Bool { data: on })
    }

    fn goals_in(out: &[GoalOutput]) -> Vec<(f64, f64)> {
        out.iter()
            .filter_map(|o| match o {
                GoalOutput::Goal(g) => Some((g.pose.position.x, g.pose.position.y)),
                _ => None,
            })
            .collect()
    }

    /// Runs `s` until its wake, moving the wall clock to it.
    fn wake_up(s: &mut GoalSenderNode, wall: &TestWall, now: Time) -> Vec<GoalOutput> {
        let Some(Wake::Wall(when)) = s.wake() else {
            panic!("no wall wake")
        };
        if when > wall.now() {
            wall.pass(when - wall.now());
        }
        s.on_wake(now).unwrap()
    }

    /// A sender that has seen the executor and the sim (at (0.25, 0.25) m, 1 s) and sent
    /// its first goal at sim time 1 s.
    fn sent(goals: &[(f64, f64)], wall: &TestWall) -> GoalSenderNode {
        let mut s = sender(goals, wall);
        s.on(status("idle"), at(1.0)).unwrap();
        s.on(truth(1.0, 0.25, 0.25), at(1.0)).unwrap();
        let out = wake_up(&mut s, wall, at(1.0));
        assert_eq!(goals_in(&out), vec![goals[0]]);
        s
    }

    #[test]
    fn it_waits_for_the_executor_and_the_sim_then_sends_after_half_a_second() {
        let wall = TestWall::new();
        let mut s = sender(&[(1.25, 1.25)], &wall);
        // The bumper is not read before the first goal: taken after it, in order.
        assert!(s.on(bumper(true), at(1.0)).unwrap().is_empty());
        assert!(s.on(status("idle"), at(1.0)).unwrap().is_empty());
        let seen = s.on(truth(1.0, 0.25, 0.25), at(1.0)).unwrap();
        assert_eq!(
            seen,
            vec![GoalOutput::Log(Log::Info("executor says `idle`".into()))]
        );
        let t0 = wall.now();
        assert_eq!(s.wake(), Some(Wake::Wall(t0 + MATCH_WAIT)));
        // Nothing is read while the publisher matches: this status is the goal's.
        assert!(s.on(status("driving"), at(1.0)).unwrap().is_empty());
        let out = wake_up(&mut s, &wall, at(1.0));
        let GoalOutput::Goal(g) = &out[0] else {
            panic!("{out:?}")
        };
        assert_eq!((g.pose.position.x, g.pose.position.y), (1.25, 1.25));
        assert_eq!(
            (g.header.stamp, g.header.frame_id.as_str()),
            (at(1.0), "map")
        );
        assert_eq!(
            out[1..],
            [GoalOutput::Log(Log::Info(
                "goal 0: status `driving`".into()
            ))]
        );
        // The bumper deferred from before the goal counted as its collision.
        assert_eq!(s.results().1.collisions, 1);
    }

    #[test]
    fn no_executor_or_no_sim_within_wait_s_stops_it_saying_which() {
        let wall = TestWall::new();
        let mut s = sender(&[(1.25, 1.25)], &wall);
        s.on(truth(1.0, 0.25, 0.25), at(1.0)).unwrap();
        wall.pass(Duration::from_secs(59));
        assert!(s.on_wake(at(1.0)).unwrap().is_empty(), "not yet");
        wall.pass(Duration::from_secs(1));
        assert_eq!(
            s.on_wake(at(1.0)).unwrap_err().to_string(),
            "after 60 s: no /executor/status (is policy_executor running?) "
        );
        let mut s = sender(&[(1.25, 1.25)], &wall);
        wall.pass(Duration::from_secs(60));
        assert_eq!(
            s.on_wake(at(1.0)).unwrap_err().to_string(),
            "after 60 s: no /executor/status (is policy_executor running?) no /ground_truth/odom (is sim running?)"
        );
    }

    #[test]
    fn a_goal_not_taken_is_sent_again_every_three_seconds_until_driving() {
        let wall = TestWall::new();
        let mut s = sent(&[(1.25, 1.25)], &wall);
        let sent_at = wall.now();
        let mut resent = 0;
        for _ in 0..65 {
            resent += goals_in(&wake_up(&mut s, &wall, at(1.0))).len();
        }
        // Each wake moves the clock on (none comes again at once); 6.5 s of them: two
        // resends, at 3 s and 6 s.
        assert!(
            wall.now() >= sent_at + Duration::from_millis(6500),
            "{:?}",
            wall.now() - sent_at
        );
        assert_eq!(resent, 2);
        s.on(status("driving"), at(1.0)).unwrap();
        for _ in 0..100 {
            assert!(goals_in(&wake_up(&mut s, &wall, at(1.0))).is_empty());
        }
    }

    #[test]
    fn an_ended_goal_settles_is_measured_and_the_next_goes_out_finished_after_the_last() {
        let wall = TestWall::new();
        let goals = [(1.25, 0.25), (1.25, 1.25)];
        let mut s = sent(&goals, &wall);
        s.on(status("driving"), at(1.0)).unwrap();
        s.on(truth(2.0, 0.75, 0.25), at(2.0)).unwrap();
        s.on(status("reached"), at(2.0)).unwrap();
        // The last ground truth comes in while it settles; a status waits for the next.
        s.on(truth(2.5, 1.25, 0.25), at(2.5)).unwrap();
        s.on(status("idle"), at(2.5)).unwrap();
        let out = wake_up(&mut s, &wall, at(2.5));
        let GoalOutput::Result(r) = &out[0] else {
            panic!("{out:?}")
        };
        assert!(r.reached, "{r:?}");
        assert_eq!((r.index, r.status.as_str()), (0, "reached"));
        assert!((r.path_length_m - 1.0).abs() < 1e-12, "{r:?}");
        assert!((r.time_s - 1.5).abs() < 1e-12, "{r:?}");
        assert_eq!(goals_in(&out), vec![goals[1]]);
        assert_eq!(
            out.last(),
            Some(&GoalOutput::Log(Log::Info("goal 1: status `idle`".into())))
        );
        assert!(!s.finished());
        s.on(status("failed: no path"), at(3.0)).unwrap();
        let out = wake_up(&mut s, &wall, at(3.0));
        assert!(
            matches!(&out[..], [GoalOutput::Result(r)] if r.index == 1 && !r.reached && r.status == "failed: no path"),
            "{out:?}"
        );
        assert!(s.finished());
        assert_eq!(s.wake(), None);
        assert_eq!(s.results().0.len(), 2);
    }

    #[test]
    fn a_goal_past_its_sim_or_wall_limit_is_a_timeout() {
        let wall = TestWall::new();
        let mut s = sent(&[(1.25, 1.25), (0.25, 1.25)], &wall);
        s.on(status("driving"), at(1.0)).unwrap();
        // Sim time past timeout_s from the send (1 s): the look before the input ends it,
        // the input is the settling's.
        s.on(truth(121.5, 0.5, 0.5), at(121.5)).unwrap();
        assert_eq!(s.results().1.cur, (0.5, 0.5));
        let out = wake_up(&mut s, &wall, at(121.5));
        assert!(
            matches!(&out[0], GoalOutput::Result(r) if r.status == "timeout"),
            "{out:?}"
        );
        // The second goal, with sim time standing still: its wall-time limit.
        s.on(status("driving"), at(121.5)).unwrap();
        wall.pass(Duration::from_secs_f64(LIMITS.wall_timeout_s));
        wake_up(&mut s, &wall, at(121.5));
        let out = wake_up(&mut s, &wall, at(121.5));
        assert!(
            matches!(&out[..], [GoalOutput::Result(r)] if r.index == 1 && r.status == "timeout"),
            "{out:?}"
        );
        assert!(s.finished());
    }
}
