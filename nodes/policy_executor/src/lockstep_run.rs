//! The executor's loop with `lockstep: true`: every input of every decision is a function
//! of sim time only, so a run at `real_time_factor 0` is the same on a busy or idle machine.
//!
//! A decision happens at each new `/odom` stamp t (one per control period; the sim holds
//! at t until the period is answered). Before it, in this order:
//! 1. the sonar ranges stamped ≤ t, waiting (up to `lockstep_sonar_wait_s`, wall) for all
//!    16 of the latest firing at or before t ([`RangeBuffer`]); until a firing has been
//!    complete once, up to `lockstep_goal_wait_s` instead: at the start the sonar's path
//!    (sim → sonar → 16 range topics, best effort) may still be matching, and the sim sends
//!    a period again while it waits, so the first firing comes whole however late the path
//!    matched;
//! 2. every `/bumper` received: the sim publishes a period's `/bumper` before its
//!    `/wheel_states` in lockstep, so all of them up to t, and none later, are here; the
//!    first decision waits (up to `lockstep_goal_wait_s`) for its period's `/bumper`, which
//!    the sim's start hold sends again until the loop answers: once it came, the bumper's
//!    path is matched for the rest of the run;
//! 3. the goals, from a [`Goals`] source: the node's is [`GoalTopic`] (the goals received
//!    on `/goal_pose`; with no goal to drive to (idle, reached, failed) it waits up to
//!    `lockstep_goal_wait_s` (wall) for the next one, once per idle streak: the sim stands
//!    still at t meanwhile, so a goal sent on `reached` starts at a fixed sim time); an
//!    online learner's sets its episodes up here (`q_trainer train --task task3 --online`);
//! 4. the periodic check on sim time (every 50 ms, [`SimTicker`]); then `on_odom` at t.
//!
//! Every decision is answered on `/cmd_vel_stamped` stamped t with the command in force,
//! which the velocity controller (`control_trigger: lockstep`) applies to the period that
//! follows t. Wall time is never an input: the executor's own wall-clock limits get sim
//! time (a stalled sim stops the loop, it does not age it).

use std::future::Future;
use std::time::Duration;

use msgs::{Bool, Odometry, Path, PoseStamped, Range, StringMsg};
use msgs::{Twist, TwistStamped};
use node_runtime::futures::{FutureExt, StreamExt, select, stream};
use node_runtime::{
    Logger, LoopError, NodeRuntimeCore, Pub, Shutdown, Sub, WireError, emit_log, smol,
};

use crate::executor::{Executor, Outputs, Status};
use crate::lockstep::{Decider, Period};
use crate::node::{Output, outputs_of};
use crate::params::Params;

/// The executor's publishers.
pub struct Wires {
    pub cmd_vel: Pub<Twist>,
    /// Lockstep: `/cmd_vel_stamped`, one per `/odom` decided on.
    pub cmd_vel_stamped: Option<Pub<TwistStamped>>,
    /// The command in force (v [m/s], ω [rad/s]): the last one published.
    pub last_cmd: std::cell::Cell<(f64, f64)>,
    pub status: Pub<StringMsg>,
    pub path: Pub<Path>,
    /// The map frame the path is in.
    pub frame: String,
}

impl Wires {
    /// Publishes what the executor gave (a command, a path, a status; a failure is logged
    /// with the sonar map): the node's [`outputs_of`].
    pub fn publish(
        &self,
        out: Outputs,
        exec: &Executor,
        node: &NodeRuntimeCore,
    ) -> Result<(), WireError> {
        for o in outputs_of(out, exec, node.clock().now(), &self.frame) {
            match o {
                Output::CmdVel(t) => {
                    self.last_cmd.set((t.linear.x, t.angular.z));
                    self.cmd_vel.publish(t)?;
                }
                Output::Path(p) => self.path.publish(p)?,
                Output::Status(s) => self.status.publish(s)?,
                Output::Log(l) => emit_log(node.logger(), l),
                // `outputs_of` gives none: the sensed map is the loops' own.
                Output::SensedMap(_) => {}
            }
        }
        Ok(())
    }
}

/// The ring's 16 `/sonar/range_NN` subscriptions (sensor-data QoS, as the sonar node
/// publishes them), transducer by transducer.
pub fn ring_subscriptions(node: &mut NodeRuntimeCore) -> Result<Vec<Sub<Range>>, WireError> {
    (0..sonar::SONAR_COUNT)
        .map(|i| {
            node.subscription::<Range>(
                sonar::range_topic(i).trim_start_matches('/'),
                node_runtime::qos::sensor_data(),
            )
        })
        .collect()
}

/// The subscriptions and the sensed-map publisher `run` uses.
pub struct Io<'a> {
    pub odom: &'a Sub<Odometry>,
    pub bumper: &'a Sub<Bool>,
    pub ranges: &'a [Sub<Range>],
    pub sensed_map: &'a Pub<msgs::OccupancyGrid>,
}

/// What a [`Goals`] source says at a decision.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Decide at t as usual.
    Decide,
    /// No decision at t: the period is answered with a stop (the world was changed under
    /// the executor at t, e.g. an episode set up; its `/odom` of t is the old one).
    Hold,
    /// The run is over: the loop returns.
    Stop,
}

/// What a goal source may touch at a decision.
pub struct At<'a> {
    pub exec: &'a mut Executor,
    pub decider: &'a mut Decider,
    pub wires: &'a Wires,
    pub node: &'a NodeRuntimeCore,
    /// The decision's sim time [s].
    pub t_s: f64,
}

impl At<'_> {
    /// Gives the executor a goal at the decision's sim time and publishes what it says.
    pub fn goal(&mut self, g: &PoseStamped) -> Result<(), WireError> {
        let out = self.decider.on_goal(self.exec, g, self.t_s);
        self.wires.publish(out, self.exec, self.node)
    }
}

/// Where the goals come from: step 3 of every decision.
pub trait Goals {
    /// Called at each decision before the executor decides; may give goals, replace the
    /// executor, wait (the sim holds sim time until the period is answered).
    /// An `Err` ends the loop (and the node, or the run) with its line.
    fn at_decision(&mut self, at: At<'_>) -> impl Future<Output = Result<Step, LoopError>>;
}

/// True when the executor has no goal to drive to.
pub fn idle(s: &Status) -> bool {
    matches!(s, Status::Idle | Status::Reached | Status::Failed(_))
}

/// The node's goals: `/goal_pose`, and the wait for one when there is nothing to drive to.
pub struct GoalTopic<'a> {
    pub goal: &'a Sub<PoseStamped>,
    /// `lockstep_goal_wait_s` [wall].
    pub wait: Duration,
    pub shutdown: Shutdown,
    pub log: Logger,
    /// The goal wait of this idle streak is used up.
    spent: bool,
}

impl<'a> GoalTopic<'a> {
    pub fn new(
        goal: &'a Sub<PoseStamped>,
        wait: Duration,
        shutdown: Shutdown,
        log: Logger,
    ) -> Self {
        GoalTopic {
            goal,
            wait,
            shutdown,
            log,
            spent: false,
        }
    }

    fn take(&self, g: &PoseStamped, at: &mut At<'_>) -> Result<(), WireError> {
        self.log.info(format!(
            "goal ({:.3}, {:.3}) m in `{}` at sim time {:.3} s",
            g.pose.position.x, g.pose.position.y, g.header.frame_id, at.t_s
        ));
        at.goal(g)
    }
}

impl Goals for GoalTopic<'_> {
    async fn at_decision(&mut self, mut at: At<'_>) -> Result<Step, LoopError> {
        while let Some(g) = self.goal.try_recv()? {
            self.spent = false;
            self.take(&g, &mut at)?;
        }
        while idle(at.exec.status()) && !self.spent {
            let mut timer = FutureExt::fuse(smol::Timer::after(self.wait));
            select! {
                m = self.goal.recv().fuse() => self.take(&m?, &mut at)?,
                _ = timer => {
                    self.log.info(format!(
                        "lockstep: no goal within {:.1} s (wall) at sim time {:.3} s: running on; a goal is taken at the next decision",
                        self.wait.as_secs_f64(), at.t_s
                    ));
                    self.spent = true;
                }
                () = self.shutdown.wait().fuse() => return Ok(Step::Stop),
            }
        }
        if !idle(at.exec.status()) {
            self.spent = false;
        }
        Ok(Step::Decide)
    }
}

/// Period of the pose's debug log [ns sim].
const POSE_LOG_PERIOD_NS: i64 = 100_000_000;

/// The executor's lockstep loop (module doc) with `p`'s waits, on `exec`, until shutdown
/// or until `goals` says [`Step::Stop`].
pub async fn run(
    node: &NodeRuntimeCore,
    p: &Params,
    exec: &mut Executor,
    wires: &Wires,
    io: Io<'_>,
    goals: &mut impl Goals,
) -> Result<(), LoopError> {
    let log = node.logger().clone();
    let shutdown = node.shutdown().clone();
    let sonar_wait = Duration::from_secs_f64(p.lockstep_sonar_wait_s);
    let goal_wait = Duration::from_secs_f64(p.lockstep_goal_wait_s);
    let mut decider = Decider::new(io.ranges.len(), p.lockstep_sonar_rate_hz);
    let mut range_stream = stream::select_all(
        io.ranges
            .iter()
            .enumerate()
            .map(|(i, s)| Box::pin(s.stream().map(move |m| (i, m)))),
    );
    let answer = wires
        .cmd_vel_stamped
        .as_ref()
        .ok_or_else(|| LoopError::core("lockstep without a /cmd_vel_stamped publisher"))?;
    // After a sonar wait given up on: no more waits until a firing is complete again.
    let mut sonar_passing = false;
    // A firing was complete once (the sonar path is matched), and a `/bumper` came.
    let mut sonar_matched = false;
    let mut bumper_seen = false;
    let mut sensed_last: Option<Vec<i8>> = None;
    log.info(format!(
        "lockstep: deciding on each {} stamp, sonar at {} Hz, answers on /cmd_vel_stamped",
        io.odom.topic(),
        p.lockstep_sonar_rate_hz
    ));
    loop {
        let o = select! {
            m = io.odom.recv().fuse() => m?,
            r = range_stream.select_next_some() => {
                // As on `/odom`: an error of the DDS stack ends the node.
                let (i, m) = r;
                decider.on_range(i, &m?);
                continue;
            }
            () = shutdown.wait().fuse() => return Ok(()),
        };
        let stamp = o.header.stamp;
        let t_ns = stamp.to_nanos();
        match decider.period(t_ns) {
            Period::Old => continue, // an old period: decided already
            Period::Again(a) => {
                // The same period again (the sim's start hold, for a node that joined
                // late): decided already; the answer goes out again.
                answer.publish(a)?;
                continue;
            }
            Period::New => {}
        }
        let t = stamp.to_secs_f64();

        // 1. Sonar: every range stamped <= t; wait for the latest firing.
        if !decider.ranges().complete_for(t_ns) && !sonar_passing {
            let wait = if sonar_matched { sonar_wait } else { goal_wait };
            let mut timer = FutureExt::fuse(smol::Timer::after(wait));
            while !decider.ranges().complete_for(t_ns) {
                select! {
                    r = range_stream.select_next_some() => {
                        let (i, m) = r;
                        decider.on_range(i, &m?);
                    }
                    _ = timer => {
                        log.warn(format!(
                            "lockstep: the sonar ranges of the firing at {:.3} s did not all come within {:.1} s (wall): deciding without them until a firing is complete",
                            decider.ranges().firing_at_or_before(t_ns).unwrap_or(0) as f64 * 1e-9,
                            wait.as_secs_f64()
                        ));
                        sonar_passing = true;
                        break;
                    }
                    () = shutdown.wait().fuse() => return Ok(()),
                }
            }
        } else if sonar_passing && decider.ranges().complete_for(t_ns) {
            sonar_passing = false;
        }
        let ranges = decider.ranges();
        if ranges.firing_at_or_before(t_ns).is_some() && ranges.complete_for(t_ns) {
            sonar_matched = true;
        }
        decider.take_ranges(exec, t_ns);

        // 2. Bumper: every reading up to this period (at the first decision, at least one).
        if !bumper_seen {
            let mut timer = FutureExt::fuse(smol::Timer::after(goal_wait));
            select! {
                b = io.bumper.recv().fuse() => {
                    let out = decider.on_bumper(exec, b?.data);
                    wires.publish(out, exec, node)?;
                }
                _ = timer => log.warn(format!(
                    "lockstep: no {} within {:.1} s (wall) of the first period: deciding without it",
                    io.bumper.topic(),
                    goal_wait.as_secs_f64()
                )),
                () = shutdown.wait().fuse() => return Ok(()),
            }
            bumper_seen = true;
        }
        while let Some(b) = io.bumper.try_recv()? {
            let out = decider.on_bumper(exec, b.data);
            wires.publish(out, exec, node)?;
        }

        // 3. Goals.
        let at = At {
            exec: &mut *exec,
            decider: &mut decider,
            wires,
            node,
            t_s: t,
        };
        match goals.at_decision(at).await? {
            Step::Decide => {}
            Step::Hold => {
                answer.publish(decider.hold(&o))?;
                continue;
            }
            Step::Stop => return Ok(()),
        }

        // 4. The periodic check on sim time, then the decision at t.
        let d = decider.decide(exec, &o, &wires.frame);
        for out in d.outputs {
            wires.publish(out, exec, node)?;
        }
        if let Some(grid) = d.sensed_map
            && sensed_last.as_ref() != Some(&grid.data)
        {
            sensed_last = Some(grid.data.clone());
            io.sensed_map.publish(grid)?;
        }
        let q = o.pose.pose;
        // Every 0.1 s of sim time, at debug level: the estimate beside odometry (compare
        // with goal_sender's ground truth at the same stamps: `executor_eval --log-level
        // debug`).
        if t_ns % POSE_LOG_PERIOD_NS == 0
            && let Some(e) = exec.pose()
        {
            log.debug(format!(
                "pose at {t:.2} s: estimate ({:.3}, {:.3}, {:.1}°), odometry ({:.3}, {:.3}, {:.1}°)",
                e.x_m,
                e.y_m,
                e.yaw_rad.to_degrees(),
                q.position.x,
                q.position.y,
                q.orientation.yaw().to_degrees()
            ));
        }
        answer.publish(d.answer)?;
    }
}
