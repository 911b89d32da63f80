//! The `policy_executor` node without lockstep as a [`NodeCore`]: `/odom`, the 16
//! `/sonar/range_NN`, `/goal_pose` and `/bumper` → `/cmd_vel`, `/executor/status`,
//! `/executor/path` and `/executor/sensed_map`, with the executor's check every 50 ms of
//! wall time ([`Wake::Wall`]). With `lockstep: true` the node's core is
//! [`crate::lockstep_node::LockstepNode`] instead, whose executor outputs are the same
//! [`outputs_of`].

use std::time::{Duration, Instant};

use msgs::{
    Header, OccupancyGrid, Odometry, Path, Point, Pose, PoseStamped, Quaternion, Range, StringMsg,
    Time, Twist,
};
use pioneer_node::{Log, NodeCore, Wake};

use crate::executor::{Executor, Outputs, RangeUse, Status};
use crate::follow::{Follow, FollowWatch};
use crate::localiser::Localiser;
use crate::lockstep::SENSED_MAP_TICKS;
use crate::sensing::Pose2;

/// The executor's periodic check, on wall time (as the node has always run it without
/// lockstep: a stalled clock must not stop it).
pub const CHECK_PERIOD: Duration = Duration::from_millis(50);

/// Farthest `/odom` position taken [m]: beyond it (1e300, say) the localiser's sums overflow.
pub const MAX_POSE_M: f64 = 1e6;

/// What comes into the executor (without lockstep).
#[derive(Clone, Debug)]
pub enum Input {
    /// An `/odom` (boxed: its two covariances make it the largest input by far).
    Odom(Box<Odometry>),
    /// A `/sonar/range_NN` of transducer `.0`.
    Range(usize, Range),
    /// A `/goal_pose`.
    Goal(PoseStamped),
    /// A `/bumper`.
    Bumper(bool),
}

/// What goes out of the executor.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// `/cmd_vel`.
    CmdVel(Twist),
    /// `/executor/status`.
    Status(StringMsg),
    /// `/executor/path`: the cells of the drive ahead, in the map frame.
    Path(Path),
    /// `/executor/sensed_map`: the belief, when it changed.
    SensedMap(OccupancyGrid),
    /// A log line.
    Log(Log),
}

/// The messages and log lines of what the executor gave (`out`): the command, the path
/// (stamped `stamp`, in `frame`), the status (a failure logged with the sonar map).
pub fn outputs_of(out: Outputs, exec: &Executor, stamp: Time, frame: &str) -> Vec<Output> {
    let mut v = Vec::new();
    if let Some((lin, ang)) = out.cmd_vel {
        v.push(Output::CmdVel(Twist::planar(lin, ang)));
    }
    if let Some(path) = out.path {
        let header = Header::new(stamp, frame);
        let poses = path
            .into_iter()
            .map(|(x, y)| PoseStamped {
                header: header.clone(),
                pose: Pose {
                    position: Point { x, y, z: 0.0 },
                    orientation: Quaternion::from_yaw(0.0),
                },
            })
            .collect();
        v.push(Output::Path(Path { header, poses }));
    }
    if let Some(s) = out.status {
        match &s {
            Status::Failed(why) => {
                v.push(Output::Log(Log::Warn(format!("failed: {why}"))));
                if let Some(p) = exec.pose() {
                    v.push(Output::Log(Log::Info(format!(
                        "at ({:.3}, {:.3}) m, {:.1}°; sonar map (# = obstacle, R = robot):\n{}",
                        p.x_m,
                        p.y_m,
                        p.yaw_rad.to_degrees(),
                        exec.belief_ascii().join("\n")
                    ))));
                }
            }
            other => v.push(Output::Log(Log::Info(other.text()))),
        }
        v.push(Output::Status(StringMsg { data: s.text() }));
    }
    v
}

/// The names of the executor's inputs, as resolved, for its log lines.
#[derive(Clone, Debug)]
pub struct Topics {
    pub odom: String,
    /// `/sonar/range_00` … `_15`.
    pub ranges: Vec<String>,
}

/// The executor node's core (without lockstep).
pub struct ExecutorNode {
    exec: Executor,
    topics: Topics,
    /// The map frame the path and the sensed map are in.
    frame: String,
    /// When the node started (the executor's wall-clock limits count from it).
    started: Instant,
    /// The next periodic check.
    next_check: Instant,
    checks: u64,
    /// The sensed map last published.
    sensed_last: Option<Vec<i8>>,
    follow: FollowWatch,
    /// The command in force (v [m/s], ω [rad/s]): the last one published.
    last_cmd: (f64, f64),
    pressed: bool,
    /// `/odom`s dropped for an unusable pose, in the current streak.
    bad_odom: u64,
    /// Ranges left out for being older than the localiser's history, in the current streak.
    old_ranges: u64,
}

impl ExecutorNode {
    /// The node around `exec`, its path and map in `frame`, started now.
    pub fn new(exec: Executor, frame: &str, topics: Topics) -> ExecutorNode {
        let started = Instant::now();
        ExecutorNode {
            exec,
            topics,
            frame: frame.to_owned(),
            started,
            next_check: started + CHECK_PERIOD,
            checks: 0,
            sensed_last: None,
            follow: FollowWatch::new(),
            last_cmd: (0.0, 0.0),
            pressed: false,
            bad_odom: 0,
            old_ranges: 0,
        }
    }

    /// The executor.
    pub fn executor(&self) -> &Executor {
        &self.exec
    }

    fn wall_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The messages of `out`, noting the command in force.
    fn outputs(&mut self, out: Outputs, now: Time) -> Vec<Output> {
        if let Some(cmd) = out.cmd_vel {
            self.last_cmd = cmd;
        }
        outputs_of(out, &self.exec, now, &self.frame)
    }

    fn on_odom(&mut self, o: &Odometry, now: Time) -> Vec<Output> {
        let Some(pose) = usable_pose(o) else {
            self.bad_odom += 1;
            return if self.bad_odom == 1 {
                vec![Output::Log(Log::Warn(format!(
                    "{}: a pose that is not finite or beyond {MAX_POSE_M} m ({:?}); dropped, going on (once per streak)",
                    self.topics.odom, o.pose.pose.position
                )))]
            } else {
                Vec::new()
            };
        };
        let mut v = Vec::new();
        if self.bad_odom > 0 {
            v.push(Output::Log(Log::Info(format!(
                "{}: good again after {}",
                self.topics.odom, self.bad_odom
            ))));
            self.bad_odom = 0;
        }
        let (now_s, wall_s) = (now.to_secs_f64(), self.wall_s());
        let out = self
            .exec
            .on_odom_at(pose, o.header.stamp.to_secs_f64(), now_s, wall_s);
        v.extend(self.outputs(out, now));
        let twist = (o.twist.twist.linear.x, o.twist.twist.angular.z);
        v.extend(self.watch_following(now_s, twist));
        v
    }

    /// After each `/odom` of a drive: does the robot follow `/cmd_vel` ([`FollowWatch`])? A
    /// dead velocity_controller is `waiting: the robot does not follow /cmd_vel …` on
    /// `/executor/status`; when the robot moves again the executor's own status is said
    /// again.
    fn watch_following(&mut self, now_s: f64, odom_vw: (f64, f64)) -> Vec<Output> {
        if !matches!(self.exec.status(), Status::Driving | Status::Recovering(_)) {
            self.follow.reset();
            return Vec::new();
        }
        let (line, text) = match self
            .follow
            .on_odom(now_s, self.last_cmd, odom_vw, self.pressed)
        {
            Follow::Same => return Vec::new(),
            Follow::Stalled(why) => {
                let s = Status::Waiting(why).text();
                (Log::Warn(s.clone()), s)
            }
            Follow::Follows => {
                let s = self.exec.status().text();
                (
                    Log::Info(format!("the robot follows /cmd_vel again: {s}")),
                    s,
                )
            }
        };
        vec![Output::Log(line), Output::Status(StringMsg { data: text })]
    }

    /// A range too old to place (stamped far behind `/odom`: a driver that does not stamp,
    /// or stamps on another clock) is said once per streak, and the streak's end.
    fn note_range_age(&mut self, i: usize, taken: RangeUse) -> Option<Output> {
        let line = match taken {
            RangeUse::TooOld { age_s } => {
                self.old_ranges += 1;
                (self.old_ranges == 1).then(|| {
                    Log::Warn(format!(
                        "{}: a range stamped {age_s:.3} s before the newest /odom, older than the localiser's {} s: left out of localisation and the sensed map (once per streak; does the sonar driver stamp on the odometry's clock?)",
                        self.topics.ranges.get(i).map_or("/sonar/range", |s| s.as_str()),
                        Localiser::HISTORY_S
                    ))
                })
            }
            _ if self.old_ranges > 0 => {
                let n = std::mem::take(&mut self.old_ranges);
                Some(Log::Info(format!(
                    "ranges in time again after {n} left out"
                )))
            }
            _ => None,
        };
        line.map(Output::Log)
    }
}

pioneer_node::log_variant!(Output);

impl NodeCore for ExecutorNode {
    type Input = Input;
    type Output = Output;
    type Error = std::convert::Infallible;

    /// The executor's status at start (`idle`, or why every goal will fail).
    fn start(&mut self, _now: Time) -> Result<Vec<Output>, Self::Error> {
        Ok(vec![Output::Status(StringMsg {
            data: self.exec.status().text(),
        })])
    }

    fn on(&mut self, input: Input, now: Time) -> Result<Vec<Output>, Self::Error> {
        Ok(match input {
            Input::Odom(o) => self.on_odom(&o, now),
            Input::Range(i, m) => match usable_range(m.range) {
                Some(r) => {
                    let taken = self.exec.on_range_at(i, r, m.header.stamp.to_secs_f64());
                    self.note_range_age(i, taken).into_iter().collect()
                }
                None => Vec::new(),
            },
            Input::Goal(g) => {
                let (x, y) = (g.pose.position.x, g.pose.position.y);
                let line = Output::Log(Log::Info(format!(
                    "goal ({x:.3}, {y:.3}) m in `{}`",
                    g.header.frame_id
                )));
                let (now_s, wall_s) = (now.to_secs_f64(), self.wall_s());
                let out = self.exec.on_goal(x, y, &g.header.frame_id, now_s, wall_s);
                std::iter::once(line)
                    .chain(self.outputs(out, now))
                    .collect()
            }
            Input::Bumper(pressed) => {
                self.pressed = pressed;
                let out = self.exec.on_bumper(pressed);
                self.outputs(out, now)
            }
        })
    }

    fn wake(&self) -> Option<Wake> {
        Some(Wake::Wall(self.next_check))
    }

    /// The periodic check; the belief twice a second when it changed (and once at the
    /// start).
    fn on_wake(&mut self, now: Time) -> Result<Vec<Output>, Self::Error> {
        let at = Instant::now();
        self.next_check += CHECK_PERIOD;
        if self.next_check <= at {
            // Far behind (a suspended process): one period from now, not a burst.
            self.next_check = at + CHECK_PERIOD;
        }
        let out = self.exec.on_timer(now.to_secs_f64(), self.wall_s());
        let mut v = self.outputs(out, now);
        self.checks += 1;
        if self.checks % SENSED_MAP_TICKS == 1 {
            let grid = self.exec.sensed_map(now, &self.frame);
            if self.sensed_last.as_ref() != Some(&grid.data) {
                self.sensed_last = Some(grid.data.clone());
                v.push(Output::SensedMap(grid));
            }
        }
        Ok(v)
    }

    /// The robot is left standing.
    fn stop(&mut self, _now: Time) -> Vec<Output> {
        vec![Output::CmdVel(Twist::planar(0.0, 0.0))]
    }
}

/// The pose of an `/odom`, if it is finite and within [`MAX_POSE_M`] (issue 15: a NaN or
/// 1e300 from a hostile publisher made the executor's pose NaN for good).
pub fn usable_pose(o: &Odometry) -> Option<Pose2> {
    let p = o.pose.pose;
    let pose = Pose2 {
        x_m: p.position.x,
        y_m: p.position.y,
        yaw_rad: p.orientation.yaw(),
    };
    let near = |v: f64| v.is_finite() && v.abs() <= MAX_POSE_M;
    (near(pose.x_m) && near(pose.y_m) && pose.yaw_rad.is_finite()).then_some(pose)
}

/// A `/sonar/range_NN` reading the executor takes: finite and >= 0, or +inf (nothing in
/// range, REP 117); NaN, -inf and negative ranges are dropped.
pub fn usable_range(r: f32) -> Option<f64> {
    (r >= 0.0).then_some(f64::from(r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Params;
    use crate::testing::{loaded, task1_policy};
    use gridmap::GridMap;

    fn node() -> ExecutorNode {
        let exec = Executor::new(
            Params::default(),
            loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
        );
        let topics = Topics {
            odom: "/odom".into(),
            ranges: (0..16).map(|i| format!("/sonar/range_{i:02}")).collect(),
        };
        ExecutorNode::new(exec, "map", topics)
    }

    fn odom_at(x: f64, y: f64) -> Input {
        let mut o = Odometry::default();
        o.pose.pose.position = Point { x, y, z: 0.0 };
        o.pose.pose.orientation = Quaternion::from_yaw(0.0);
        Input::Odom(Box::new(o))
    }

    fn goal(x: f64, y: f64) -> Input {
        Input::Goal(PoseStamped {
            header: Header::new(Time::from_nanos(0), "map"),
            pose: Pose {
                position: Point { x, y, z: 0.0 },
                orientation: Quaternion::from_yaw(0.0),
            },
        })
    }

    fn lines(out: &[Output]) -> Vec<&str> {
        out.iter()
            .filter_map(|o| match o {
                Output::Log(l) => Some(l.text()),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn it_starts_idle_and_a_goal_gives_a_path_a_command_and_driving() {
        let mut n = node();
        let t = Time::from_nanos(0);
        let start = n.start(t).unwrap();
        assert!(
            matches!(&start[..], [Output::Status(s)] if s.data == "idle"),
            "{start:?}"
        );
        n.on(odom_at(0.25, 0.25), t).unwrap();
        let out = n.on(goal(1.25, 1.25), t).unwrap();
        assert!(
            lines(&out)[0].starts_with("goal (1.250, 1.250) m in `map`"),
            "{out:?}"
        );
        assert!(out.iter().any(
            |o| matches!(o, Output::Path(p) if !p.poses.is_empty() && p.header.frame_id == "map")
        ));
        assert!(
            out.iter()
                .any(|o| matches!(o, Output::Status(s) if s.data == "driving"))
        );
        let cmd = n.on(odom_at(0.25, 0.25), t).unwrap();
        assert!(
            cmd.iter().any(|o| matches!(o, Output::CmdVel(_))),
            "{cmd:?}"
        );
        // Stopping leaves the robot standing.
        assert_eq!(n.stop(t), vec![Output::CmdVel(Twist::planar(0.0, 0.0))]);
    }

    #[test]
    fn unusable_odometry_is_said_once_per_streak_and_its_end_too() {
        let mut n = node();
        let t = Time::from_nanos(0);
        let bad: Vec<Output> = (0..50)
            .flat_map(|_| n.on(odom_at(f64::NAN, 1e300), t).unwrap())
            .collect();
        assert_eq!(lines(&bad).len(), 1, "{bad:?}");
        assert!(lines(&bad)[0].starts_with("/odom: a pose that is not finite"));
        assert_eq!(n.executor().pose(), None);
        let good = n.on(odom_at(0.25, 0.25), t).unwrap();
        assert_eq!(lines(&good), vec!["/odom: good again after 50"]);
    }

    #[test]
    fn a_nan_range_is_dropped_and_an_old_one_is_said_once_per_streak() {
        let mut n = node();
        let t = Time::from_nanos(0);
        let range = |r: f32, stamp_s: f64| {
            let m = Range {
                range: r,
                header: Header::new(Time::from_secs_f64(stamp_s), "sonar_03"),
                ..Default::default()
            };
            Input::Range(3, m)
        };
        assert!(n.on(range(f32::NAN, 0.0), t).unwrap().is_empty());
        // /odom at 10 s: a range stamped 0 s is older than the localiser's history.
        let mut o = Odometry::default();
        o.header.stamp = Time::from_secs_f64(10.0);
        o.pose.pose.orientation = Quaternion::from_yaw(0.0);
        n.on(Input::Odom(Box::new(o)), t).unwrap();
        let old: Vec<Output> = (0..5)
            .flat_map(|_| n.on(range(1.0, 0.0), t).unwrap())
            .collect();
        assert_eq!(lines(&old).len(), 1, "{old:?}");
        assert!(lines(&old)[0].starts_with("/sonar/range_03: a range stamped 10.000 s before"));
        let fresh = n.on(range(1.0, 10.0), t).unwrap();
        assert_eq!(lines(&fresh), vec!["ranges in time again after 5 left out"]);
    }

    #[test]
    fn the_check_runs_every_50_ms_of_wall_time_and_sends_the_sensed_map_when_it_changed() {
        let mut n = node();
        let t = Time::from_nanos(0);
        let Some(Wake::Wall(first)) = n.wake() else {
            panic!("a wall-clock check")
        };
        let out = n.on_wake(t).unwrap();
        assert!(
            out.iter().any(|o| matches!(o, Output::SensedMap(_))),
            "{out:?}"
        );
        let Some(Wake::Wall(next)) = n.wake() else {
            panic!("a wall-clock check")
        };
        assert!(
            next >= first + CHECK_PERIOD || next > Instant::now(),
            "{next:?}"
        );
        // The belief did not change: ten checks on, no second map.
        let later: Vec<Output> = (0..SENSED_MAP_TICKS)
            .flat_map(|_| n.on_wake(t).unwrap())
            .collect();
        assert!(
            !later.iter().any(|o| matches!(o, Output::SensedMap(_))),
            "{later:?}"
        );
    }
}
