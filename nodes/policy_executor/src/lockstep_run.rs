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
//! 3. the goals received; with no goal to drive to (idle, reached, failed) the executor
//!    waits up to `lockstep_goal_wait_s` (wall) for the next one, once per idle streak:
//!    the sim stands still at t meanwhile, so a goal sent on `reached` starts at a fixed
//!    sim time;
//! 4. the periodic check on sim time (every 50 ms, [`SimTicker`]); then `on_odom` at t.
//!
//! Every decision is answered on `/cmd_vel_stamped` stamped t with the command in force,
//! which the velocity controller (`control_trigger: lockstep`) applies to the period that
//! follows t. Wall time is never an input: the executor's own wall-clock limits get sim
//! time (a stalled sim stops the loop, it does not age it).

use std::time::Duration;

use msgs::{Bool, Odometry, PoseStamped, Range};
use node_runtime::futures::{FutureExt, StreamExt, select, stream};
use node_runtime::{NodeRuntime, Pub, Sub, smol};
use policy_executor::lockstep::{Decider, Period};
use policy_executor::{Executor, Params, Status};

use crate::Wires;

/// The subscriptions and the sensed-map publisher `run` uses.
pub struct Io<'a> {
    pub odom: &'a Sub<Odometry>,
    pub goal: &'a Sub<PoseStamped>,
    pub bumper: &'a Sub<Bool>,
    pub ranges: &'a [Sub<Range>],
    pub sensed_map: &'a Pub<msgs::OccupancyGrid>,
}

/// Period of the pose's debug log [ns sim].
const POSE_LOG_PERIOD_NS: i64 = 100_000_000;

/// True when the executor has no goal to drive to.
fn idle(s: &Status) -> bool {
    matches!(s, Status::Idle | Status::Reached | Status::Failed(_))
}

pub async fn run(
    node: &NodeRuntime<Params>,
    exec: &mut Executor,
    wires: &Wires,
    io: Io<'_>,
) -> Result<(), String> {
    let p = node.params();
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
        .ok_or("lockstep without a /cmd_vel_stamped publisher")?;
    // After a sonar wait given up on: no more waits until a firing is complete again.
    let mut sonar_passing = false;
    // A firing was complete once (the sonar path is matched), and a `/bumper` came.
    let mut sonar_matched = false;
    let mut bumper_seen = false;
    // The goal wait of this idle streak is used up.
    let mut goal_wait_spent = false;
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

        // 3. Goals, and the wait for one when there is nothing to drive to.
        let take_goal =
            |g: PoseStamped, exec: &mut Executor, decider: &mut Decider| -> Result<(), String> {
                log.info(format!(
                    "goal ({:.3}, {:.3}) m in `{}` at sim time {t:.3} s",
                    g.pose.position.x, g.pose.position.y, g.header.frame_id
                ));
                let out = decider.on_goal(exec, &g, t);
                wires.publish(out, exec, node)
            };
        while let Some(g) = io.goal.try_recv()? {
            goal_wait_spent = false;
            take_goal(g, exec, &mut decider)?;
        }
        while idle(exec.status()) && !goal_wait_spent {
            let mut timer = FutureExt::fuse(smol::Timer::after(goal_wait));
            select! {
                m = io.goal.recv().fuse() => take_goal(m?, exec, &mut decider)?,
                _ = timer => {
                    log.info(format!(
                        "lockstep: no goal within {:.1} s (wall) at sim time {t:.3} s: running on; a goal is taken at the next decision",
                        goal_wait.as_secs_f64()
                    ));
                    goal_wait_spent = true;
                }
                () = shutdown.wait().fuse() => return Ok(()),
            }
        }
        if !idle(exec.status()) {
            goal_wait_spent = false;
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
