//! `goal_sender`: the main job's client. Sends each goal on `/goal_pose`, watches
//! `/executor/status` go `driving` → `reached` (or `failed: …`), measures the driven path
//! on `/ground_truth/odom` and collisions on `/bumper`, prints one line per goal, a JSON
//! summary as the last stdout line, and optionally writes the trajectory PNG.
//!
//! `goal_sender --goals "1.25,1.25;-0.75,1.25" [--map FILE] [--plot out.png]
//!  [--json out.json] [--timeout-s 120] --ros-args -p use_sim_time:=true`

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use gridmap::GridMap;
use msgs::{Bool, Header, Odometry, Point, Pose, PoseStamped, Quaternion, StringMsg};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{Invalid, Logger, NodeParams, NodeRuntime, qos, smol};
use policy_executor::report::{GoalResult, LEGEND, StatusEvent, Track, plot_trajectory, summarise};
use serde::{Deserialize, Serialize};

/// No ROS parameters of its own (everything is on the command line).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
#[serde(deny_unknown_fields)]
struct Params {}

impl NodeParams for Params {
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

#[derive(Parser, Debug)]
#[command(
    name = "goal_sender",
    about = "Send goals to policy_executor and measure each run"
)]
struct Args {
    /// Goals in the map frame [m]: "x,y;x,y;…".
    #[arg(long)]
    goals: String,
    /// Map the sim runs (for the plot and the grid optimum); default an empty arena.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Arena size [cells] when no map is given.
    #[arg(long, default_value_t = 10)]
    grid: usize,
    /// Trajectory PNG to write.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// JSON results file to write (the same JSON is the last stdout line).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Longest time per goal [s sim].
    #[arg(long, default_value_t = 120.0)]
    timeout_s: f64,
    /// Longest time per goal [s wall] (a stopped sim stops sim time).
    #[arg(long, default_value_t = 300.0)]
    wall_timeout_s: f64,
    /// How long to wait for the executor and the sim to appear [s wall].
    #[arg(long, default_value_t = 60.0)]
    wait_s: f64,
}

fn parse_goals(text: &str) -> Result<Vec<(f64, f64)>> {
    text.split(';')
        .filter(|s| !s.trim().is_empty())
        .map(|pair| {
            let (x, y) = pair
                .split_once(',')
                .ok_or_else(|| anyhow!("goal `{pair}` is not `x,y`"))?;
            Ok((
                x.trim().parse().with_context(|| format!("goal x `{x}`"))?,
                y.trim().parse().with_context(|| format!("goal y `{y}`"))?,
            ))
        })
        .collect()
}

/// The JSON document printed at the end.
#[derive(Serialize)]
struct Doc<'a> {
    goals: &'a [GoalResult],
    summary: policy_executor::report::Summary,
}

fn main() {
    let mut node = NodeRuntime::<Params>::from_env("goal_sender");
    let args = match Args::try_parse_from(node.own_args()) {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            std::process::exit(2);
        }
    };
    if let Err(e) = smol::block_on(run(&mut node, &args)) {
        node.logger().error(format!("{e:#}"));
        std::process::exit(1);
    }
}

/// History of the ground-truth and bumper readers [samples]: 10 s of sim time at 100 Hz.
const TRACK_DEPTH: usize = 1000;

/// Where a goal run is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// Goal sent, no status since.
    Sent,
    /// `driving` seen.
    Driving,
}

/// Takes a `/ground_truth/odom`; every 0.1 s of sim time the truth at debug level (beside
/// the executor's estimate).
fn on_truth_msg(track: &mut Track, m: &Odometry, log: &Logger) {
    let q = m.pose.pose;
    track.on_truth(m.header.stamp.to_secs_f64(), q.position.x, q.position.y);
    if m.header.stamp.to_nanos() % 100_000_000 == 0 {
        log.debug(format!(
            "truth at {:.2} s: ({:.3}, {:.3}, {:.1}°)",
            m.header.stamp.to_secs_f64(),
            q.position.x,
            q.position.y,
            q.orientation.yaw().to_degrees()
        ));
    }
}

async fn run(node: &mut NodeRuntime<Params>, args: &Args) -> Result<()> {
    let goals = parse_goals(&args.goals)?;
    if goals.is_empty() {
        bail!("no goals given");
    }
    let map = match &args.map {
        Some(p) => GridMap::load(p)?,
        None => GridMap::empty(args.grid, args.grid, 0.5),
    };
    fn e(err: impl std::fmt::Display) -> anyhow::Error {
        anyhow!("{err}")
    }
    let status = node
        .subscription::<StringMsg>("executor/status", qos::transient_local(1))
        .map_err(e)?;
    // Every sample counts (the path length is summed over them, the collisions are their
    // rising edges): a keep-last-10 reader that falls 10 samples behind on a busy machine
    // loses some, and two lockstep runs of the same seed then differ in the 7th digit.
    let truth = node
        .subscription::<Odometry>("ground_truth/odom", qos::reliable(TRACK_DEPTH))
        .map_err(e)?;
    let bumper = node
        .subscription::<Bool>("bumper", qos::reliable(TRACK_DEPTH))
        .map_err(e)?;
    let goal_pub = node
        .publisher::<PoseStamped>("goal_pose", qos::reliable(10))
        .map_err(e)?;
    let (clock, shutdown, log) = (
        node.clock().clone(),
        node.shutdown().clone(),
        node.logger().clone(),
    );
    let now_s = || clock.now().to_secs_f64();

    // Wait for the executor (its latched status) and the sim (ground truth).
    let mut last_status: Option<String> = None;
    let mut pose: Option<(f64, f64)> = None;
    let mut stamp_s = 0.0;
    let t_wait = Instant::now();
    while last_status.is_none() || pose.is_none() {
        if t_wait.elapsed().as_secs_f64() > args.wait_s {
            bail!(
                "after {} s: {}{}",
                args.wait_s,
                if last_status.is_none() {
                    "no /executor/status (is policy_executor running?) "
                } else {
                    ""
                },
                if pose.is_none() {
                    "no /ground_truth/odom (is sim running?)"
                } else {
                    ""
                }
            );
        }
        let mut timer = FutureExt::fuse(smol::Timer::after(Duration::from_millis(200)));
        select! {
            m = status.recv().fuse() => last_status = Some(m.map_err(e)?.data),
            m = truth.recv().fuse() => { let m = m.map_err(e)?; let p = m.pose.pose.position; pose = Some((p.x, p.y)); stamp_s = m.header.stamp.to_secs_f64(); }
            _ = timer => {}
            () = shutdown.wait().fuse() => bail!("interrupted"),
        }
    }
    log.info(format!(
        "executor says `{}`",
        last_status.unwrap_or_default()
    ));
    // Give the goal publisher time to match the executor's subscription.
    smol::Timer::after(Duration::from_millis(500)).await;

    let mut results = Vec::new();
    let mut track = Track::new(pose.unwrap_or_default(), stamp_s);
    for (index, &(gx, gy)) in goals.iter().enumerate() {
        let start = track.start_goal(index, (gx, gy), &map);
        let msg = PoseStamped {
            header: Header::new(clock.now(), "map"),
            pose: Pose {
                position: Point {
                    x: gx,
                    y: gy,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(0.0),
            },
        };
        goal_pub.publish(msg.clone()).map_err(e)?;
        let (t0, w0) = (now_s(), Instant::now());
        let mut last_send = Instant::now();
        let mut phase = Phase::Sent;
        let mut recoveries = 0;
        let final_status;
        loop {
            if now_s() - t0 > args.timeout_s || w0.elapsed().as_secs_f64() > args.wall_timeout_s {
                final_status = "timeout".to_string();
                break;
            }
            if phase == Phase::Sent && last_send.elapsed() > Duration::from_secs(3) {
                // Not heard yet (a late DDS match): the executor ignores a repeated goal.
                goal_pub.publish(msg.clone()).map_err(e)?;
                last_send = Instant::now();
            }
            let mut timer = FutureExt::fuse(smol::Timer::after(Duration::from_millis(100)));
            let mut done = None;
            select! {
                m = status.recv().fuse() => {
                    let s = m.map_err(e)?.data;
                    log.info(format!("goal {index}: status `{s}`"));
                    match StatusEvent::of(&s) {
                        StatusEvent::Driving => phase = Phase::Driving,
                        StatusEvent::Recovering => {
                            phase = Phase::Driving;
                            recoveries += 1;
                        }
                        // Every sample after the send is about this goal (the earlier
                        // ones were read before it); a goal in the robot's own cell
                        // goes straight to `reached`.
                        StatusEvent::Ended => done = Some(s),
                        StatusEvent::Other => {}
                    }
                }
                m = truth.recv().fuse() => on_truth_msg(&mut track, &m.map_err(e)?, &log),
                m = bumper.recv().fuse() => track.on_bumper(m.map_err(e)?.data),
                _ = timer => {}
                () = shutdown.wait().fuse() => bail!("interrupted"),
            }
            if let Some(s) = done {
                final_status = s;
                break;
            }
        }
        // Let the last ground-truth samples in (the robot brakes to a stop).
        let settle = Instant::now();
        while settle.elapsed() < Duration::from_millis(300) {
            let mut timer = FutureExt::fuse(smol::Timer::after(Duration::from_millis(50)));
            select! {
                m = truth.recv().fuse() => on_truth_msg(&mut track, &m.map_err(e)?, &log),
                // A bump that ended the goal may arrive after the status.
                m = bumper.recv().fuse() => track.on_bumper(m.map_err(e)?.data),
                _ = timer => {}
            }
        }
        let r = track.result(&start, final_status, recoveries);
        println!("{}", r.line());
        results.push(r);
    }
    let summary = summarise(&results);
    println!(
        "summary: {}/{} reached, {} collisions, {} recoveries, path / grid optimum {:.3}, mean time {:.1} s sim",
        summary.reached,
        summary.goals,
        summary.collisions,
        summary.recoveries,
        summary.path_length_ratio,
        summary.mean_time_s
    );
    if let Some(p) = &args.plot {
        plot_trajectory(p, &map, &track.trajectory, &results, &track.collisions_m)?;
        println!("trajectory plot: {} ({LEGEND})", p.display());
    }
    let doc = serde_json::to_string(&Doc {
        goals: &results,
        summary,
    })?;
    if let Some(p) = &args.json {
        std::fs::write(p, &doc).with_context(|| format!("write {}", p.display()))?;
    }
    println!("{doc}");
    Ok(())
}
