//! `goal_sender`: the main job's client. Sends each goal on `/goal_pose`, watches
//! `/executor/status` go `driving` → `reached` (or `failed: …`), measures the driven path
//! on `/ground_truth/odom` and collisions on `/bumper`, prints one line per goal, a JSON
//! summary as the last stdout line, and optionally writes the trajectory PNG. Its
//! behaviour is the node core `policy_executor::goal_sender::GoalSenderNode`.
//!
//! `goal_sender --goals "1.25,1.25;-0.75,1.25" [--map FILE] [--plot out.png]
//!  [--json out.json] [--timeout-s 120] --ros-args -p use_sim_time:=true`

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use gridmap::GridMap;
use msgs::{Bool, Odometry, PoseStamped, StringMsg};
use node_runtime::{CoreLoop, Invalid, NodeParams, NodeRuntime, qos, smol};
use pioneer_node::{NodeCore, system_wall_clock};
use policy_executor::goal_sender::{GoalInput, GoalOutput, GoalSenderNode, Limits};
use policy_executor::report::{GoalResult, LEGEND, plot_trajectory, summarise};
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
    let limits = Limits {
        timeout_s: args.timeout_s,
        wall_timeout_s: args.wall_timeout_s,
        wait_s: args.wait_s,
    };
    let mut core = GoalSenderNode::new(goals, map.clone(), limits, system_wall_clock());
    let log = node.logger().clone();
    let mut wiring = CoreLoop::new(node);
    wiring
        .input(&status, GoalInput::Status)
        .input(&truth, |m| GoalInput::Truth(Box::new(m)))
        .input(&bumper, GoalInput::Bumper);
    wiring
        .run(&mut core, |o| match o {
            GoalOutput::Goal(m) => goal_pub.publish(m),
            GoalOutput::Result(r) => {
                println!("{}", r.line());
                Ok(())
            }
            GoalOutput::Debug(line) => {
                log.debug(line);
                Ok(())
            }
            GoalOutput::Log(_) => Ok(()),
        })
        .await
        .map_err(e)?;
    if !core.finished() {
        bail!("interrupted");
    }
    let (results, track) = core.results();
    let summary = summarise(results);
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
        plot_trajectory(p, &map, &track.trajectory, results, &track.collisions_m)?;
        println!("trajectory plot: {} ({LEGEND})", p.display());
    }
    let doc = serde_json::to_string(&Doc {
        goals: results,
        summary,
    })?;
    if let Some(p) = &args.json {
        std::fs::write(p, &doc).with_context(|| format!("write {}", p.display()))?;
    }
    println!("{doc}");
    Ok(())
}
