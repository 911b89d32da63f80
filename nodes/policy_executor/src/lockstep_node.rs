//! The executor with `lockstep: true` as a [`NodeCore`]: every input of every decision is a
//! function of sim time only, so a run at `real_time_factor 0` is the same on a busy or
//! idle machine. The DDS wiring is [`crate::lockstep_run`]'s; the goals come from a
//! [`Goals`] source: the node's `/goal_pose` ([`GoalTopic`]), or an online learner's
//! episodes (`q_trainer train --task task3 --online`).
//!
//! A decision happens at each new `/odom` stamp t (one per control period; the sim holds
//! at t until the period is answered). Before it, in this order:
//! 1. the sonar ranges stamped ≤ t, waiting (up to `lockstep_sonar_wait_s`, wall) for all
//!    16 of the latest firing at or before t ([`crate::lockstep::RangeBuffer`]); until a
//!    firing has been complete once, up to `lockstep_goal_wait_s` instead: at the start
//!    the sonar's path (sim → sonar → 16 range topics, best effort) may still be matching,
//!    and the sim sends a period again while it waits, so the first firing comes whole
//!    however late the path matched. After a wait given up on, no more waits until a
//!    firing is complete again;
//! 2. every `/bumper` received: the sim publishes a period's `/bumper` before its
//!    `/wheel_states` in lockstep, so all of them up to t, and none later, are here (the
//!    wiring takes what waits on `/bumper` before an `/odom`); the first decision waits
//!    (up to `lockstep_goal_wait_s`) for its period's `/bumper`, which the sim's start
//!    hold sends again until the period is answered: once it came, the bumper's path is
//!    matched for the rest of the run;
//! 3. the goals ([`Goals::at_decision`]); the source may wait (the sim stands still at t
//!    meanwhile), hold the period or end the run;
//! 4. the periodic check on sim time (every 50 ms, [`crate::lockstep::SimTicker`]); then
//!    `on_odom` at t.
//!
//! Every decision is answered on `/cmd_vel_stamped` stamped t with the command in force
//! ([`LockstepOutput::Answer`]), which the velocity controller (`control_trigger:
//! lockstep`) applies to the period that follows t. Wall time is only ever a limit on a
//! wait, read from the core's [`WallClock`]: the executor's own limits get sim time (a
//! stalled sim stops the run, it does not age it). Inputs that come while a decision
//! waits are kept for it (ranges, bumpers, the source's own) or for after it (an `/odom`).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use msgs::{Odometry, PoseStamped, Range, StringMsg, Time, Twist, TwistStamped};
use pioneer_node::{Log, NodeCore, Wake, WallClock};

use crate::executor::{Executor, Status};
use crate::lockstep::{Decider, Period};
use crate::node::{Output, outputs_of};

/// What comes into the lockstep executor; `G` is the goal source's own input.
#[derive(Clone, Debug)]
pub enum LockstepInput<G> {
    /// An `/odom`.
    Odom(Box<Odometry>),
    /// A `/sonar/range_NN` of transducer `.0`.
    Range(usize, Range),
    /// A `/bumper`.
    Bumper(bool),
    /// An input of the goal source (a `/goal_pose`, a service's response).
    Goals(G),
}

/// What goes out of the lockstep executor; `G` is the goal source's own output.
#[derive(Clone, Debug, PartialEq)]
pub enum LockstepOutput<G> {
    /// What the executor gives (as without lockstep): a command, status, path, sensed
    /// map, log line.
    Exec(Output),
    /// `/cmd_vel_stamped`: a period's answer.
    Answer(TwistStamped),
    /// An output of the goal source (a service request).
    Goals(G),
}

impl<G: pioneer_node::Output> pioneer_node::Output for LockstepOutput<G> {
    fn log(&self) -> Option<&Log> {
        match self {
            LockstepOutput::Exec(Output::Log(l)) => Some(l),
            LockstepOutput::Goals(g) => g.log(),
            _ => None,
        }
    }
}

/// What a [`Goals`] source says at a decision.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Decide at t as usual.
    Decide,
    /// No decision at t: the period is answered with a stop (the world was changed under
    /// the executor at t, e.g. an episode set up; its `/odom` of t is the old one).
    Hold,
    /// The run is over: the core has [`NodeCore::finished`] (the period is not answered).
    Stop,
}

/// What [`Goals::at_decision`] gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoalStep {
    /// Go on with this step.
    Go(Step),
    /// Not yet: ask again at the next input, and at this wall-clock instant at the latest.
    WaitUntil(Instant),
}

/// What a goal source may touch at a decision.
pub struct At<'a, O> {
    pub exec: &'a mut Executor,
    decider: &'a mut Decider,
    out: &'a mut Vec<LockstepOutput<O>>,
    frame: &'a str,
    /// The node clock (the stamp of a path).
    now: Time,
    /// The decision's sim time [s].
    pub t_s: f64,
    /// The wall clock's reading.
    pub wall: Instant,
}

impl<O> At<'_, O> {
    /// Gives the executor a goal at the decision's sim time; what it says goes out.
    pub fn goal(&mut self, g: &PoseStamped) {
        let out = self.decider.on_goal(self.exec, g, self.t_s);
        let outs = outputs_of(out, self.exec, self.now, self.frame);
        self.out.extend(outs.into_iter().map(LockstepOutput::Exec));
    }

    /// Sends an output of the source's own.
    pub fn send(&mut self, o: O) {
        self.out.push(LockstepOutput::Goals(o));
    }

    /// A line for the node's log.
    pub fn log(&mut self, line: Log) {
        self.out.push(LockstepOutput::Exec(Output::Log(line)));
    }
}

/// Where the goals come from: step 3 of every decision.
pub trait Goals {
    /// The source's own inputs (goals, responses).
    type Input;
    /// The source's own outputs (requests).
    type Output;
    /// Why the run cannot go on.
    type Error: std::error::Error + Send + Sync + 'static;

    /// One of the source's inputs, at any time (kept for [`Goals::at_decision`]).
    fn on_input(&mut self, input: Self::Input);

    /// Called at each decision before the executor decides, and again after each input
    /// and at the instant asked for while it says [`GoalStep::WaitUntil`]; may give goals,
    /// replace the executor, send its own outputs. An `Err` ends the run with its line.
    fn at_decision(&mut self, at: At<'_, Self::Output>) -> Result<GoalStep, Self::Error>;
}

/// True when the executor has no goal to drive to.
pub fn idle(s: &Status) -> bool {
    matches!(s, Status::Idle | Status::Reached | Status::Failed(_))
}

/// Waits of the lockstep loop [wall].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waits {
    /// `lockstep_sonar_wait_s`: for the ranges of a firing, once the sonar path matched.
    pub sonar: Duration,
    /// `lockstep_goal_wait_s`: for the first firing, the first `/bumper`, a goal.
    pub goal: Duration,
}

impl Waits {
    /// The waits of `p`.
    pub fn of(p: &crate::Params) -> Waits {
        Waits {
            sonar: Duration::from_secs_f64(p.lockstep_sonar_wait_s),
            goal: Duration::from_secs_f64(p.lockstep_goal_wait_s),
        }
    }
}

/// The names of the core's inputs, as resolved, for its log lines.
#[derive(Clone, Debug)]
pub struct LockstepTopics {
    pub odom: String,
    pub bumper: String,
}

/// Where the decision under way is (module doc: steps 1–3), and until when it waits.
#[derive(Clone, Copy, Debug)]
enum Stage {
    Sonar(Option<Instant>),
    Bumper(Option<Instant>),
    Goals(Option<Instant>),
}

/// Period of the pose's debug log [ns sim].
const POSE_LOG_PERIOD_NS: i64 = 100_000_000;

/// The lockstep executor's core (module doc).
pub struct LockstepNode<G> {
    exec: Executor,
    decider: Decider,
    goals: G,
    /// The map frame the path and the sensed map are in.
    frame: String,
    topics: LockstepTopics,
    waits: Waits,
    /// The sonar's firing rate [Hz sim].
    sonar_rate_hz: f64,
    wall: WallClock,
    /// `/odom`s not yet looked at (those that came while a decision waited).
    odoms: VecDeque<Odometry>,
    /// `/bumper`s not yet given to the executor.
    bumpers: Vec<bool>,
    /// The decision under way: its `/odom` and step.
    pending: Option<(Odometry, Stage)>,
    /// After a sonar wait given up on: no more waits until a firing is complete again.
    sonar_passing: bool,
    /// A firing was complete once (the sonar path is matched).
    sonar_matched: bool,
    /// A `/bumper` came (or the first decision's wait for one was given up on).
    bumper_seen: bool,
    sensed_last: Option<Vec<i8>>,
    /// The source said [`Step::Stop`].
    stopped: bool,
}

impl<G: Goals> LockstepNode<G> {
    /// The core around `exec`, its goals from `goals`, sonar firing at `sonar_rate_hz`
    /// (sim time), its path and map in `frame`.
    pub fn new(
        exec: Executor,
        goals: G,
        sonar_rate_hz: f64,
        waits: Waits,
        frame: &str,
        topics: LockstepTopics,
        wall: WallClock,
    ) -> LockstepNode<G> {
        LockstepNode {
            exec,
            decider: Decider::new(sonar::SONAR_COUNT, sonar_rate_hz),
            goals,
            frame: frame.to_owned(),
            topics,
            waits,
            sonar_rate_hz,
            wall,
            odoms: VecDeque::new(),
            bumpers: Vec::new(),
            pending: None,
            sonar_passing: false,
            sonar_matched: false,
            bumper_seen: false,
            sensed_last: None,
            stopped: false,
        }
    }

    /// The goal source.
    pub fn goals(&self) -> &G {
        &self.goals
    }

    /// The goal source, to change.
    pub fn goals_mut(&mut self) -> &mut G {
        &mut self.goals
    }

    /// The executor.
    pub fn exec(&self) -> &Executor {
        &self.exec
    }

    /// A decision waits for its goal source (step 3: [`GoalStep::WaitUntil`]).
    pub fn waits_for_goals(&self) -> bool {
        matches!(self.pending, Some((_, Stage::Goals(Some(_)))))
    }

    /// The executor and the goal source, as the run left them.
    pub fn into_parts(self) -> (Executor, G) {
        (self.exec, self.goals)
    }

    /// The wait for a firing's ranges: short once the sonar path matched.
    fn sonar_wait(&self) -> Duration {
        if self.sonar_matched {
            self.waits.sonar
        } else {
            self.waits.goal
        }
    }

    /// Keeps an `/odom` for when the decision under way is done. A copy of the period
    /// waited on, or of the one queued last (the sim sends its period again every 0.2 s
    /// while it waits, and odometry re-sends its `/odom`), is dropped: the period's
    /// answer goes out when it is decided, and a 30 s goal wait would otherwise keep 150.
    fn queue(&mut self, o: Odometry) {
        let stamp = o.header.stamp;
        let waited_on = self.pending.as_ref().map(|(p, _)| p.header.stamp);
        let last = self.odoms.back().map(|q| q.header.stamp);
        if waited_on != Some(stamp) && last != Some(stamp) {
            self.odoms.push_back(o);
        }
    }

    /// Goes on with the decisions as far as the inputs so far allow.
    fn advance(
        &mut self,
        now: Time,
        out: &mut Vec<LockstepOutput<G::Output>>,
    ) -> Result<(), G::Error> {
        while !self.stopped {
            let Some((o, stage)) = self.pending.take() else {
                let Some(o) = self.odoms.pop_front() else {
                    return Ok(());
                };
                match self.decider.period(o.header.stamp.to_nanos()) {
                    Period::Old => {} // decided already
                    // The same period again (the sim's start hold, for a node that joined
                    // late): decided already; the answer goes out again.
                    Period::Again(a) => out.push(LockstepOutput::Answer(a)),
                    Period::New => self.pending = Some((o, Stage::Sonar(None))),
                }
                continue;
            };
            // `None`: decided (or held, or stopped).
            if let Some(waiting) = self.step(&o, stage, now, out)? {
                self.pending = Some((o, waiting));
                return Ok(());
            }
        }
        Ok(())
    }

    /// Takes the decision at `o` on from `stage`: the stage it waits in, or `None` once
    /// the period is answered (or the run stopped).
    fn step(
        &mut self,
        o: &Odometry,
        mut stage: Stage,
        now: Time,
        out: &mut Vec<LockstepOutput<G::Output>>,
    ) -> Result<Option<Stage>, G::Error> {
        let wall = (self.wall)();
        let t_ns = o.header.stamp.to_nanos();
        let t_s = o.header.stamp.to_secs_f64();
        loop {
            match stage {
                // 1. Sonar: every range stamped <= t; wait for the latest firing.
                Stage::Sonar(until) => {
                    let complete = self.decider.ranges().complete_for(t_ns);
                    match until {
                        None if !complete && !self.sonar_passing => {
                            return Ok(Some(Stage::Sonar(Some(wall + self.sonar_wait()))));
                        }
                        None if self.sonar_passing && complete => self.sonar_passing = false,
                        Some(u) if !complete && wall < u => return Ok(Some(stage)),
                        Some(_) if !complete => {
                            out.push(LockstepOutput::Exec(Output::Log(Log::Warn(format!(
                                "lockstep: the sonar ranges of the firing at {:.3} s did not all come within {:.1} s (wall): deciding without them until a firing is complete",
                                self.decider.ranges().firing_at_or_before(t_ns).unwrap_or(0)
                                    as f64
                                    * 1e-9,
                                self.sonar_wait().as_secs_f64()
                            )))));
                            self.sonar_passing = true;
                        }
                        _ => {}
                    }
                    let ranges = self.decider.ranges();
                    if ranges.firing_at_or_before(t_ns).is_some() && ranges.complete_for(t_ns) {
                        self.sonar_matched = true;
                    }
                    self.decider.take_ranges(&mut self.exec, t_ns);
                    stage = Stage::Bumper(None);
                }
                // 2. Bumper: every reading up to this period (at the first decision, at
                // least one).
                Stage::Bumper(until) => {
                    if !self.bumper_seen {
                        if !self.bumpers.is_empty() {
                            self.bumper_seen = true;
                        } else {
                            match until {
                                None => {
                                    return Ok(Some(Stage::Bumper(Some(wall + self.waits.goal))));
                                }
                                Some(u) if wall < u => return Ok(Some(stage)),
                                Some(_) => {
                                    out.push(LockstepOutput::Exec(Output::Log(Log::Warn(
                                        format!(
                                            "lockstep: no {} within {:.1} s (wall) of the first period: deciding without it",
                                            self.topics.bumper,
                                            self.waits.goal.as_secs_f64()
                                        ),
                                    ))));
                                    self.bumper_seen = true;
                                }
                            }
                        }
                    }
                    for pressed in std::mem::take(&mut self.bumpers) {
                        let o = self.decider.on_bumper(&mut self.exec, pressed);
                        self.exec_out(o, now, out);
                    }
                    stage = Stage::Goals(None);
                }
                // 3. Goals.
                Stage::Goals(_) => {
                    let at = At {
                        exec: &mut self.exec,
                        decider: &mut self.decider,
                        out: &mut *out,
                        frame: &self.frame,
                        now,
                        t_s,
                        wall,
                    };
                    return match self.goals.at_decision(at)? {
                        GoalStep::WaitUntil(u) => Ok(Some(Stage::Goals(Some(u)))),
                        GoalStep::Go(Step::Decide) => {
                            self.decide(o, now, out);
                            Ok(None)
                        }
                        GoalStep::Go(Step::Hold) => {
                            out.push(LockstepOutput::Answer(self.decider.hold(o)));
                            Ok(None)
                        }
                        GoalStep::Go(Step::Stop) => {
                            self.stopped = true;
                            Ok(None)
                        }
                    };
                }
            }
        }
    }

    /// The executor's outputs `o`, as messages and log lines.
    fn exec_out(
        &self,
        o: crate::executor::Outputs,
        now: Time,
        out: &mut Vec<LockstepOutput<G::Output>>,
    ) {
        let outs = outputs_of(o, &self.exec, now, &self.frame);
        out.extend(outs.into_iter().map(LockstepOutput::Exec));
    }

    /// 4. The periodic check on sim time, then the decision at `o`, answered.
    fn decide(&mut self, o: &Odometry, now: Time, out: &mut Vec<LockstepOutput<G::Output>>) {
        let d = self.decider.decide(&mut self.exec, o, &self.frame);
        for x in d.outputs {
            self.exec_out(x, now, out);
        }
        if let Some(grid) = d.sensed_map
            && self.sensed_last.as_ref() != Some(&grid.data)
        {
            self.sensed_last = Some(grid.data.clone());
            out.push(LockstepOutput::Exec(Output::SensedMap(grid)));
        }
        let t_ns = o.header.stamp.to_nanos();
        // Every 0.1 s of sim time, at debug level: the estimate beside odometry (compare
        // with goal_sender's ground truth at the same stamps: `executor_eval --log-level
        // debug`).
        if t_ns % POSE_LOG_PERIOD_NS == 0
            && let Some(e) = self.exec.pose()
        {
            let q = o.pose.pose;
            out.push(LockstepOutput::Exec(Output::Log(Log::Debug(format!(
                "pose at {:.2} s: estimate ({:.3}, {:.3}, {:.1}°), odometry ({:.3}, {:.3}, {:.1}°)",
                o.header.stamp.to_secs_f64(),
                e.x_m,
                e.y_m,
                e.yaw_rad.to_degrees(),
                q.position.x,
                q.position.y,
                q.orientation.yaw().to_degrees()
            )))));
        }
        out.push(LockstepOutput::Answer(d.answer));
    }
}

impl<G: Goals> NodeCore for LockstepNode<G>
where
    G::Output: pioneer_node::Output,
{
    type Input = LockstepInput<G::Input>;
    type Output = LockstepOutput<G::Output>;
    type Error = G::Error;

    fn start(&mut self, _now: Time) -> Result<Vec<Self::Output>, G::Error> {
        Ok(vec![
            LockstepOutput::Exec(Output::Log(Log::Info(format!(
                "lockstep: deciding on each {} stamp, sonar at {} Hz, answers on /cmd_vel_stamped",
                self.topics.odom, self.sonar_rate_hz
            )))),
            LockstepOutput::Exec(Output::Status(StringMsg {
                data: self.exec.status().text(),
            })),
        ])
    }

    fn on(&mut self, input: Self::Input, now: Time) -> Result<Vec<Self::Output>, G::Error> {
        match input {
            LockstepInput::Odom(o) => self.queue(*o),
            LockstepInput::Range(i, m) => self.decider.on_range(i, &m),
            LockstepInput::Bumper(b) => self.bumpers.push(b),
            LockstepInput::Goals(g) => self.goals.on_input(g),
        }
        let mut out = Vec::new();
        self.advance(now, &mut out)?;
        Ok(out)
    }

    fn wake(&self) -> Option<Wake> {
        match self.pending {
            Some((_, Stage::Sonar(Some(u)) | Stage::Bumper(Some(u)) | Stage::Goals(Some(u)))) => {
                Some(Wake::Wall(u))
            }
            _ => None,
        }
    }

    fn on_wake(&mut self, now: Time) -> Result<Vec<Self::Output>, G::Error> {
        let mut out = Vec::new();
        self.advance(now, &mut out)?;
        Ok(out)
    }

    /// The robot is left standing: a zero `/cmd_vel`.
    fn stop(&mut self, _now: Time) -> Vec<Self::Output> {
        vec![LockstepOutput::Exec(Output::CmdVel(Twist::planar(
            0.0, 0.0,
        )))]
    }

    fn finished(&self) -> bool {
        self.stopped
    }
}

/// The output of a goal source that sends none.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum NoOutput {}

impl pioneer_node::Output for NoOutput {
    fn log(&self) -> Option<&Log> {
        match *self {}
    }
}

/// The node's goals: `/goal_pose`, and the wait for one when there is nothing to drive to:
/// with no goal (idle, reached, failed) a decision waits up to `lockstep_goal_wait_s`
/// (wall) for the next one, once per idle streak. The sim stands still at t meanwhile, so
/// a goal sent on `reached` starts at a fixed sim time.
#[derive(Debug)]
pub struct GoalTopic {
    /// `lockstep_goal_wait_s` [wall].
    wait: Duration,
    /// Goals received, not yet given to the executor.
    queued: VecDeque<PoseStamped>,
    /// The goal wait of this idle streak is used up.
    spent: bool,
    /// The end of the wait under way.
    until: Option<Instant>,
}

impl GoalTopic {
    /// Goals waited for up to `wait` [wall] when there is nothing to drive to.
    pub fn new(wait: Duration) -> GoalTopic {
        GoalTopic {
            wait,
            queued: VecDeque::new(),
            spent: false,
            until: None,
        }
    }
}

impl Goals for GoalTopic {
    type Input = PoseStamped;
    type Output = NoOutput;
    type Error = std::convert::Infallible;

    fn on_input(&mut self, g: PoseStamped) {
        self.queued.push_back(g);
    }

    fn at_decision(&mut self, mut at: At<'_, NoOutput>) -> Result<GoalStep, Self::Error> {
        loop {
            while let Some(g) = self.queued.pop_front() {
                // A goal ends the idle streak; a new one (a goal refused, say) waits again.
                self.spent = false;
                self.until = None;
                at.log(Log::Info(format!(
                    "goal ({:.3}, {:.3}) m in `{}` at sim time {:.3} s",
                    g.pose.position.x, g.pose.position.y, g.header.frame_id, at.t_s
                )));
                at.goal(&g);
            }
            if !idle(at.exec.status()) || self.spent {
                break;
            }
            match self.until {
                Some(u) if at.wall >= u => {
                    at.log(Log::Info(format!(
                        "lockstep: no goal within {:.1} s (wall) at sim time {:.3} s: running on; a goal is taken at the next decision",
                        self.wait.as_secs_f64(),
                        at.t_s
                    )));
                    self.spent = true;
                    self.until = None;
                }
                Some(u) => return Ok(GoalStep::WaitUntil(u)),
                None => {
                    let u = at.wall + self.wait;
                    self.until = Some(u);
                    return Ok(GoalStep::WaitUntil(u));
                }
            }
        }
        if !idle(at.exec.status()) {
            self.spent = false;
        }
        Ok(GoalStep::Go(Step::Decide))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{loaded, task1_policy};
    use msgs::Header;
    use pioneer_node::TestWall;

    const MS: i64 = 1_000_000;
    /// The sonar's period at 25 Hz [ns].
    const FIRING_NS: i64 = 40 * MS;
    const WAITS: Waits = Waits {
        sonar: Duration::from_millis(500),
        goal: Duration::from_secs(30),
    };

    type Core = LockstepNode<GoalTopic>;
    type Out = LockstepOutput<NoOutput>;

    fn core(wall: &TestWall) -> Core {
        core_with(wall, GoalTopic::new(WAITS.goal))
    }

    /// The core on a task-1 policy for the empty 10 × 10 arena, its goals from `goals`.
    fn core_with<G: Goals>(wall: &TestWall, goals: G) -> LockstepNode<G> {
        let exec = Executor::new(
            crate::Params::default(),
            loaded(task1_policy(10, 10), gridmap::GridMap::empty(10, 10, 0.5)),
        );
        LockstepNode::new(
            exec,
            goals,
            25.0,
            WAITS,
            "map",
            LockstepTopics {
                odom: "/odom".into(),
                bumper: "/bumper".into(),
            },
            wall.clock(),
        )
    }

    fn at(ns: i64) -> Time {
        Time::from_nanos(ns)
    }

    /// An `/odom` stamped `t_ns` at (0.75, 0.75) facing +x, in `odom` → `base_link`.
    fn odom(t_ns: i64) -> Input {
        let mut o = Odometry {
            header: Header::new(at(t_ns), "odom"),
            child_frame_id: "base_link".into(),
            ..Odometry::default()
        };
        o.pose.pose.position.x = 0.75;
        o.pose.pose.position.y = 0.75;
        o.pose.pose.orientation = msgs::Quaternion::from_yaw(0.0);
        LockstepInput::Odom(Box::new(o))
    }

    type Input = LockstepInput<PoseStamped>;

    fn range(i: usize, stamp_ns: i64) -> Input {
        LockstepInput::Range(
            i,
            Range {
                header: Header::new(at(stamp_ns), format!("sonar_{i:02}")),
                range: 3.0,
                max_range: 5.0,
                ..Range::default()
            },
        )
    }

    fn goal(x_m: f64, y_m: f64) -> Input {
        let mut g = PoseStamped {
            header: Header::new(at(0), "map"),
            ..PoseStamped::default()
        };
        g.pose.position.x = x_m;
        g.pose.position.y = y_m;
        LockstepInput::Goals(g)
    }

    fn answers(out: &[Out]) -> Vec<(i64, f64, f64)> {
        out.iter()
            .filter_map(|o| match o {
                LockstepOutput::Answer(a) => Some((
                    a.header.stamp.to_nanos(),
                    a.twist.linear.x,
                    a.twist.angular.z,
                )),
                _ => None,
            })
            .collect()
    }

    fn warnings(out: &[Out]) -> Vec<String> {
        out.iter()
            .filter_map(|o| match o {
                LockstepOutput::Exec(Output::Log(Log::Warn(w))) => Some(w.clone()),
                _ => None,
            })
            .collect()
    }

    fn on(c: &mut Core, i: Input, t_ns: i64) -> Vec<Out> {
        c.on(i, at(t_ns)).expect("a GoalTopic core cannot fail")
    }

    /// Brings `c` past its first decision at 10 ms (a bumper, a goal to drive to), so
    /// later periods wait only for the sonar.
    fn driving(c: &mut Core) {
        on(c, LockstepInput::Bumper(false), 10 * MS);
        on(c, goal(2.25, 0.75), 10 * MS);
        let out = on(c, odom(10 * MS), 10 * MS);
        assert_eq!(answers(&out).len(), 1, "10 ms is before the first firing");
    }

    #[test]
    fn a_decision_waits_for_all_sixteen_ranges_of_the_latest_firing_and_answers_stamped_t() {
        let wall = TestWall::new();
        let mut c = core(&wall);
        driving(&mut c);
        // 50 ms: the firing at 40 ms is due; 15 of its ranges are in.
        for i in 0..15 {
            assert!(answers(&on(&mut c, range(i, FIRING_NS), 50 * MS)).is_empty());
        }
        assert!(answers(&on(&mut c, odom(50 * MS), 50 * MS)).is_empty());
        let Some(Wake::Wall(u)) = c.wake() else {
            panic!("a sonar wait wakes on the wall clock, got {:?}", c.wake());
        };
        assert_eq!(
            u,
            wall.now() + WAITS.goal,
            "the path not yet matched: the long wait"
        );
        wall.pass(Duration::from_secs(10));
        assert!(
            c.on_wake(at(50 * MS)).expect("wake").is_empty(),
            "still waiting"
        );
        let out = on(&mut c, range(15, FIRING_NS), 50 * MS);
        let a = answers(&out);
        assert_eq!(a.len(), 1, "the last range completes the firing: {out:?}");
        assert_eq!(a[0].0, 50 * MS, "stamped with the period's t");
        assert!(a[0].1 > 0.0, "driving to the goal ahead: {a:?}");
        assert!(warnings(&out).is_empty());
        assert_eq!(c.wake(), None);
    }

    #[test]
    fn a_firing_given_up_on_is_warned_of_once_and_later_periods_do_not_wait_until_one_is_whole() {
        let wall = TestWall::new();
        let mut c = core(&wall);
        driving(&mut c);
        // The firing at 40 ms complete: the sonar path is matched (short waits from here).
        for i in 0..16 {
            on(&mut c, range(i, FIRING_NS), 40 * MS);
        }
        assert_eq!(answers(&on(&mut c, odom(40 * MS), 40 * MS)).len(), 1);
        // The firing at 80 ms lacks transducer 7.
        for i in (0..16).filter(|&i| i != 7) {
            on(&mut c, range(i, 2 * FIRING_NS), 80 * MS);
        }
        assert!(answers(&on(&mut c, odom(80 * MS), 80 * MS)).is_empty());
        assert_eq!(c.wake(), Some(Wake::Wall(wall.now() + WAITS.sonar)));
        wall.pass(WAITS.sonar);
        let out = c.on_wake(at(80 * MS)).expect("wake");
        assert_eq!(answers(&out).len(), 1, "decided without it at the limit");
        let w = warnings(&out);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].contains("firing at 0.080 s did not all come within 0.5 s"),
            "{w:?}"
        );
        // 90 ms: the firing at 80 ms is still incomplete, the period is not held.
        let out = on(&mut c, odom(90 * MS), 90 * MS);
        assert_eq!(answers(&out).len(), 1, "no wait while passing");
        assert!(warnings(&out).is_empty(), "warned once");
        // 120 ms: a whole firing again; then 160 ms waits again.
        for i in 0..16 {
            on(&mut c, range(i, 3 * FIRING_NS), 120 * MS);
        }
        assert_eq!(answers(&on(&mut c, odom(120 * MS), 120 * MS)).len(), 1);
        assert!(answers(&on(&mut c, odom(160 * MS), 160 * MS)).is_empty());
        assert_eq!(c.wake(), Some(Wake::Wall(wall.now() + WAITS.sonar)));
    }

    #[test]
    fn the_first_decision_waits_for_a_bumper_and_an_idle_executor_for_a_goal_once_per_streak() {
        let wall = TestWall::new();
        let mut c = core(&wall);
        let started = c.start(at(0)).expect("start");
        assert!(
            started.contains(&LockstepOutput::Exec(Output::Status(StringMsg {
                data: "idle".into()
            }))),
            "{started:?}"
        );
        assert!(answers(&on(&mut c, odom(10 * MS), 10 * MS)).is_empty());
        assert_eq!(c.wake(), Some(Wake::Wall(wall.now() + WAITS.goal)));
        wall.pass(WAITS.goal);
        let out = c.on_wake(at(10 * MS)).expect("wake");
        assert_eq!(
            warnings(&out),
            vec![
                "lockstep: no /bumper within 30.0 s (wall) of the first period: deciding without it"
                    .to_owned()
            ]
        );
        assert!(answers(&out).is_empty(), "now idle: waiting for a goal");
        assert_eq!(c.wake(), Some(Wake::Wall(wall.now() + WAITS.goal)));
        wall.pass(WAITS.goal);
        let out = c.on_wake(at(10 * MS)).expect("wake");
        assert_eq!(answers(&out), vec![(10 * MS, 0.0, 0.0)], "ran on, standing");
        // The rest of the idle streak does not wait.
        assert_eq!(answers(&on(&mut c, odom(20 * MS), 20 * MS)).len(), 1);
        // A goal that comes while the period at 30 ms is waited on is taken at 30 ms.
        assert_eq!(answers(&on(&mut c, goal(2.25, 0.75), 25 * MS)).len(), 0);
        let out = on(&mut c, odom(30 * MS), 30 * MS);
        let a = answers(&out);
        assert_eq!(a.len(), 1);
        assert!(a[0].1 > 0.0, "driving from 30 ms: {out:?}");
    }

    #[test]
    fn a_goal_that_comes_during_the_wait_is_taken_there_and_a_later_repeat_is_answered_alike() {
        let wall = TestWall::new();
        let mut c = core(&wall);
        on(&mut c, LockstepInput::Bumper(false), 10 * MS);
        assert!(answers(&on(&mut c, odom(10 * MS), 10 * MS)).is_empty());
        // The sim holds: its start hold sends the period again meanwhile.
        assert!(answers(&on(&mut c, odom(10 * MS), 10 * MS)).is_empty());
        wall.pass(Duration::from_secs(3));
        let out = on(&mut c, goal(2.25, 0.75), 10 * MS);
        let a = answers(&out);
        assert_eq!(
            a.len(),
            1,
            "the period's answer (its copy not kept): {out:?}"
        );
        assert_eq!(a[0].0, 10 * MS);
        assert!(a[0].1 > 0.0);
        assert!(out.contains(&LockstepOutput::Exec(Output::Log(Log::Info(
            "goal (2.250, 0.750) m in `map` at sim time 0.010 s".into()
        )))));
        // A repeat after the decision gets the same answer; an older period none.
        let again = on(&mut c, odom(10 * MS), 10 * MS);
        assert_eq!(answers(&again), a);
        assert!(answers(&on(&mut c, odom(5 * MS), 10 * MS)).is_empty());
    }

    #[test]
    fn copies_of_the_period_waited_on_are_not_kept_and_the_next_period_is_decided_after_it() {
        let wall = TestWall::new();
        let mut c = core(&wall);
        on(&mut c, LockstepInput::Bumper(false), 10 * MS);
        assert!(answers(&on(&mut c, odom(10 * MS), 10 * MS)).is_empty());
        // The sim's resends of 10 ms over a long goal wait: none kept.
        for _ in 0..150 {
            assert!(answers(&on(&mut c, odom(10 * MS), 10 * MS)).is_empty());
        }
        let out = on(&mut c, goal(2.25, 0.75), 10 * MS);
        assert_eq!(answers(&out).len(), 1, "the period's answer only: {out:?}");
        // The next period waits for its firing; its copies and an old period meanwhile
        // change nothing: it is decided once, when the firing is whole.
        assert!(answers(&on(&mut c, odom(40 * MS), 40 * MS)).is_empty());
        for _ in 0..5 {
            assert!(answers(&on(&mut c, odom(40 * MS), 40 * MS)).is_empty());
        }
        assert!(answers(&on(&mut c, odom(10 * MS), 40 * MS)).is_empty());
        for i in 0..15 {
            assert!(answers(&on(&mut c, range(i, FIRING_NS), 40 * MS)).is_empty());
        }
        let out = on(&mut c, range(15, FIRING_NS), 40 * MS);
        let a = answers(&out);
        assert_eq!(a.len(), 1, "{out:?}");
        assert_eq!(a[0].0, 40 * MS);
    }

    /// A source that holds the period at 10 ms and stops the run at 20 ms.
    struct HoldThenStop;

    impl Goals for HoldThenStop {
        type Input = ();
        type Output = NoOutput;
        type Error = std::convert::Infallible;

        fn on_input(&mut self, (): ()) {}

        fn at_decision(&mut self, at: At<'_, NoOutput>) -> Result<GoalStep, Self::Error> {
            Ok(GoalStep::Go(if at.t_s < 0.015 {
                Step::Hold
            } else {
                Step::Stop
            }))
        }
    }

    #[test]
    fn a_held_period_is_answered_with_a_stop_a_stopped_run_finishes_and_leaves_the_robot_standing()
    {
        let wall = TestWall::new();
        let mut c = core_with(&wall, HoldThenStop);
        let odom = |ns| match odom(ns) {
            LockstepInput::Odom(o) => LockstepInput::<()>::Odom(o),
            _ => unreachable!(),
        };
        c.on(LockstepInput::Bumper(false), at(10 * MS))
            .expect("bumper");
        let out = c.on(odom(10 * MS), at(10 * MS)).expect("held");
        assert_eq!(answers(&out), vec![(10 * MS, 0.0, 0.0)]);
        assert!(!c.finished());
        let out = c.on(odom(20 * MS), at(20 * MS)).expect("stopped");
        assert!(answers(&out).is_empty(), "a stopped run answers no more");
        assert!(c.finished());
        assert_eq!(
            c.stop(at(20 * MS)),
            vec![LockstepOutput::Exec(Output::CmdVel(Twist::planar(
                0.0, 0.0
            )))]
        );
    }
}
