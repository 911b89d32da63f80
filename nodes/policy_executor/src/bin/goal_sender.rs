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
use policy_executor::report::{GoalResult, LEGEND, plot_trajectory, summarise};
use serde::{Deserialize, Serialize};

/// A goal counts as reached when the executor says `reached` and the ground truth is
/// within this of the goal [m] (half a 0.5 m cell: issue 12).
const REACHED_WITHIN_M: f64 = 0.25;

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

/// What `/ground_truth/odom` and `/bumper` told over all goals: where the robot is, how far
/// it drove, its path for the plot (points 1 cm apart) and its collisions.
#[derive(Default)]
struct Track {
    /// Position [m] in `map`.
    cur: (f64, f64),
    /// Sim time of the newest ground truth [s]: goal times are differences of these, so in
    /// lockstep (the sim stands still while a goal is handed over) they are exact.
    stamp_s: f64,
    /// Driven length [m].
    length_m: f64,
    trajectory: Vec<(f64, f64)>,
    bumper_on: bool,
    /// Bumper rising edges, and where they happened [m].
    collisions: u32,
    collisions_m: Vec<(f64, f64)>,
}

impl Track {
    fn on_truth_msg(&mut self, m: &Odometry, log: &Logger) {
        self.stamp_s = self.stamp_s.max(m.header.stamp.to_secs_f64());
        self.on_truth(m.pose.pose.position);
        // Every 0.1 s of sim time, at debug level (beside the executor's estimate).
        if m.header.stamp.to_nanos() % 100_000_000 == 0 {
            let q = m.pose.pose;
            log.debug(format!(
                "truth at {:.2} s: ({:.3}, {:.3}, {:.1}°)",
                m.header.stamp.to_secs_f64(),
                q.position.x,
                q.position.y,
                q.orientation.yaw().to_degrees()
            ));
        }
    }

    fn on_truth(&mut self, p: Point) {
        self.length_m += (p.x - self.cur.0).hypot(p.y - self.cur.1);
        self.cur = (p.x, p.y);
        if self
            .trajectory
            .last()
            .is_none_or(|l| (l.0 - p.x).hypot(l.1 - p.y) > 0.01)
        {
            self.trajectory.push(self.cur);
        }
    }

    fn on_bumper(&mut self, on: bool) {
        if on && !self.bumper_on {
            self.collisions += 1;
            self.collisions_m.push(self.cur);
        }
        self.bumper_on = on;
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
    let mut track = Track {
        cur: pose.unwrap_or_default(),
        stamp_s,
        trajectory: pose.into_iter().collect(),
        ..Track::default()
    };
    for (index, &(gx, gy)) in goals.iter().enumerate() {
        let start_cell = map.cell_at(track.cur.0, track.cur.1);
        let optimal_m = match (start_cell, map.cell_at(gx, gy)) {
            (Some(a), Some(b)) => map.shortest_path_8(a, b).map(|(_, m)| m),
            _ => None,
        };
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
        let (t0, w0, truth_t0) = (now_s(), Instant::now(), track.stamp_s);
        let mut last_send = Instant::now();
        let mut phase = Phase::Sent;
        let (length_before_m, collisions_before) = (track.length_m, track.collisions);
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
                    if s == "driving" {
                        phase = Phase::Driving;
                    } else if s.starts_with("recovering") {
                        phase = Phase::Driving;
                        recoveries += 1;
                    } else if s.starts_with("failed") || s == "reached" {
                        // Every sample after the send is about this goal (the earlier
                        // ones were read before it); a goal in the robot's own cell
                        // goes straight to `reached`.
                        done = Some(s);
                    }
                }
                m = truth.recv().fuse() => track.on_truth_msg(&m.map_err(e)?, &log),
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
                m = truth.recv().fuse() => track.on_truth_msg(&m.map_err(e)?, &log),
                // A bump that ended the goal may arrive after the status.
                m = bumper.recv().fuse() => track.on_bumper(m.map_err(e)?.data),
                _ = timer => {}
            }
        }
        let final_error_m = (track.cur.0 - gx).hypot(track.cur.1 - gy);
        let r = GoalResult {
            index,
            goal_x_m: gx,
            goal_y_m: gy,
            // Reached is what the ground truth says (issue 12: within half a cell), not
            // only what the executor believes: `status` keeps what it said.
            reached: final_status == "reached" && final_error_m <= REACHED_WITHIN_M,
            status: final_status,
            time_s: track.stamp_s - truth_t0,
            path_length_m: track.length_m - length_before_m,
            optimal_m,
            collisions: track.collisions - collisions_before,
            final_error_m,
            recoveries,
        };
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
