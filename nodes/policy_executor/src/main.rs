//! `policy_executor` node: `/goal_pose` + `/odom` + `/sonar/range_NN` + `/bumper` →
//! `/cmd_vel`, `/executor/status`, `/executor/path`, `/executor/sensed_map`. All decisions are in the crate's
//! core ([`policy_executor::Executor`]); this file wires topics to it.

use std::time::{Duration, Instant};

use msgs::{Bool, Odometry, Path, PoseStamped, StringMsg, Twist, TwistStamped};
use node_runtime::futures::{FutureExt, StreamExt, select, stream};
use node_runtime::{Logger, NodeRuntime, qos, smol};
use policy_executor::follow::{Follow, FollowWatch};
use policy_executor::localiser::Localiser;
use policy_executor::lockstep::SENSED_MAP_TICKS;
use policy_executor::lockstep_run::{self, GoalTopic, Io, Wires};
use policy_executor::{Executor, Params, Pose2, RangeUse, Status, load};

fn main() {
    let mut node = NodeRuntime::<Params>::from_env("policy_executor");
    if node.params().task == policy_executor::ExpectedTask::Arm {
        std::process::exit(policy_executor::arm_mode::main(&mut node));
    }
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<Params>) -> Result<(), String> {
    let params = node.params();
    let loaded = load(&params);
    match &loaded {
        Ok(l) => node.logger().info(format!(
            "policy {} ({}, {} states × {} actions) on a {}×{} grid of {} m",
            params.policy_files.join(", "),
            l.task.name(),
            l.policies[0].n_states(),
            l.policies[0].n_actions(),
            params.grid_rows,
            params.grid_cols,
            params.cell_size_m
        )),
        Err(e) => node
            .logger()
            .error(format!("policy refused: {e}; every goal will fail")),
    }
    let mut exec = Executor::new(params.clone(), loaded).with_frame_prefix(node.frame_prefix());

    let odom = node.subscription::<Odometry>("odom", qos::reliable(10))?;
    let goal = node.subscription::<PoseStamped>("goal_pose", qos::reliable(10))?;
    let bumper = node.subscription::<Bool>("bumper", qos::reliable(10))?;
    let ranges = policy_executor::lockstep_run::ring_subscriptions(node)?;
    let wires = Wires {
        cmd_vel: node.publisher::<Twist>("cmd_vel", qos::reliable(10))?,
        cmd_vel_stamped: if params.lockstep {
            Some(node.publisher::<TwistStamped>("cmd_vel_stamped", qos::reliable(10))?)
        } else {
            None
        },
        last_cmd: std::cell::Cell::new((0.0, 0.0)),
        status: node.publisher::<StringMsg>("executor/status", qos::transient_local(1))?,
        path: node.publisher::<Path>("executor/path", qos::reliable(1))?,
        frame: params.map_frame_id.clone(),
    };
    let sensed_map =
        node.publisher::<msgs::OccupancyGrid>("executor/sensed_map", qos::transient_local(1))?;
    let mut sensed_last: Option<Vec<i8>> = None;
    let mut ticks: u64 = 0;
    wires.status.publish(StringMsg {
        data: exec.status().text(),
    })?;
    if params.lockstep {
        let io = Io {
            odom: &odom,
            bumper: &bumper,
            ranges: &ranges,
            sensed_map: &sensed_map,
        };
        let mut goals = GoalTopic::new(
            &goal,
            Duration::from_secs_f64(params.lockstep_goal_wait_s),
            node.shutdown().clone(),
            node.logger().clone(),
        );
        lockstep_run::run(node, &params, &mut exec, &wires, io, &mut goals).await?;
        wires.cmd_vel.publish(Twist::planar(0.0, 0.0))?;
        node.logger().info("shutting down");
        return Ok(());
    }
    let (clock, shutdown) = (node.clock().clone(), node.shutdown().clone());
    let started = Instant::now();
    let now_s = || clock.now().to_secs_f64();
    let wall_s = || started.elapsed().as_secs_f64();
    let mut range_stream = stream::select_all(
        ranges
            .iter()
            .enumerate()
            .map(|(i, s)| Box::pin(s.stream().map(move |m| (i, m)))),
    );
    let mut tick = smol::Timer::interval(Duration::from_millis(50));
    let mut follow = FollowWatch::new();
    let mut pressed = false;
    let mut bad_odom: u64 = 0;
    // Ranges left out for being older than the localiser's history, in the current streak.
    let mut old_ranges: u64 = 0;
    node.logger().info(format!(
        "waiting for goals on {} (use_sim_time {})",
        goal.topic(),
        node.use_sim_time()
    ));
    loop {
        select! {
            m = odom.recv().fuse() => {
                let o = m?;
                let Some(pose) = usable_pose(&o) else {
                    if bad_odom == 0 {
                        node.logger().warn(format!(
                            "{}: a pose that is not finite or beyond {MAX_POSE_M} m ({:?}); dropped, going on (once per streak)",
                            odom.topic(), o.pose.pose.position
                        ));
                    }
                    bad_odom += 1;
                    continue;
                };
                if bad_odom > 0 {
                    node.logger().info(format!("{}: good again after {bad_odom}", odom.topic()));
                    bad_odom = 0;
                }
                let stamp_s = o.header.stamp.to_secs_f64();
                let out = exec.on_odom_at(pose, stamp_s, now_s(), wall_s());
                wires.publish(out, &exec, node)?;
                let twist = (o.twist.twist.linear.x, o.twist.twist.angular.z);
                watch_following(&mut follow, &exec, &wires, node, now_s(), twist, pressed)?;
            }
            r = range_stream.select_next_some() => {
                // An error of the DDS stack ends the node, as on every other topic (samples
                // that do not decode are dropped and counted by the runtime).
                let (i, m) = r;
                let m = m?;
                if let Some(r) = usable_range(m.range) {
                    let taken = exec.on_range_at(i, r, m.header.stamp.to_secs_f64());
                    note_range_age(&mut old_ranges, taken, ranges[i].topic(), node.logger());
                }
            }
            m = goal.recv().fuse() => {
                let g = m?;
                node.logger().info(format!(
                    "goal ({:.3}, {:.3}) m in `{}`", g.pose.position.x, g.pose.position.y, g.header.frame_id
                ));
                let out = exec.on_goal(g.pose.position.x, g.pose.position.y, &g.header.frame_id, now_s(), wall_s());
                wires.publish(out, &exec, node)?;
            }
            m = bumper.recv().fuse() => {
                pressed = m?.data;
                let out = exec.on_bumper(pressed);
                wires.publish(out, &exec, node)?;
            }
            _ = tick.next().fuse() => {
                let out = exec.on_timer(now_s(), wall_s());
                wires.publish(out, &exec, node)?;
                // The belief, twice a second when it changed (and once at the start).
                ticks += 1;
                if ticks % SENSED_MAP_TICKS == 1 {
                    let grid = exec.sensed_map(node.clock().now(), &wires.frame);
                    if sensed_last.as_ref() != Some(&grid.data) {
                        sensed_last = Some(grid.data.clone());
                        sensed_map.publish(grid)?;
                    }
                }
            }
            () = shutdown.wait().fuse() => break,
        }
    }
    // Leave the robot standing.
    wires.cmd_vel.publish(Twist::planar(0.0, 0.0))?;
    node.logger().info("shutting down");
    Ok(())
}

/// Logs the first of a streak of ranges too old to place (their stamps far behind
/// `/odom`'s: a driver that does not stamp, or stamps on another clock) and its end.
fn note_range_age(streak: &mut u64, taken: RangeUse, topic: &str, log: &Logger) {
    match taken {
        RangeUse::TooOld { age_s } => {
            if *streak == 0 {
                log.warn(format!(
                    "{topic}: a range stamped {age_s:.3} s before the newest /odom, older than the localiser's {} s: left out of localisation and the sensed map (once per streak; does the sonar driver stamp on the odometry's clock?)",
                    Localiser::HISTORY_S
                ));
            }
            *streak += 1;
        }
        _ if *streak > 0 => {
            log.info(format!("ranges in time again after {streak} left out"));
            *streak = 0;
        }
        _ => {}
    }
}

/// Farthest `/odom` position taken [m]: beyond it (1e300, say) the localiser's sums overflow.
const MAX_POSE_M: f64 = 1e6;

/// The pose of an `/odom`, if it is finite and within [`MAX_POSE_M`] (issue 15: a NaN or
/// 1e300 from a hostile publisher made the executor's pose NaN for good).
fn usable_pose(o: &Odometry) -> Option<Pose2> {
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
pub(crate) fn usable_range(r: f32) -> Option<f64> {
    (r >= 0.0).then_some(f64::from(r))
}

/// After each `/odom` of a drive: does the robot follow `/cmd_vel` ([`FollowWatch`])? A
/// dead velocity_controller is `waiting: the robot does not follow /cmd_vel …` on
/// `/executor/status`; when the robot moves again the executor's own status is said again.
fn watch_following(
    follow: &mut FollowWatch,
    exec: &Executor,
    wires: &Wires,
    node: &NodeRuntime<Params>,
    now_s: f64,
    odom_vw: (f64, f64),
    bumper: bool,
) -> Result<(), String> {
    if !matches!(exec.status(), Status::Driving | Status::Recovering(_)) {
        follow.reset();
        return Ok(());
    }
    let text = match follow.on_odom(now_s, wires.last_cmd.get(), odom_vw, bumper) {
        Follow::Same => return Ok(()),
        Follow::Stalled(why) => {
            let s = Status::Waiting(why).text();
            node.logger().warn(&s);
            s
        }
        Follow::Follows => {
            let s = exec.status().text();
            node.logger()
                .info(format!("the robot follows /cmd_vel again: {s}"));
            s
        }
    };
    Ok(wires.status.publish(StringMsg { data: text })?)
}
