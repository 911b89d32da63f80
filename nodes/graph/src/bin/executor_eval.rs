//! `executor_eval`: the evaluation harness of issue 5. For each of N seeded random maps it
//! starts the full DDS node set as separate processes (sim with that map, sonar, odometry,
//! velocity_controller, policy_executor) plus `goal_sender` with a seeded goal sequence,
//! collects the per-goal figures and prints the results table (success rate, collisions,
//! path length vs the 8-connected grid optimum, time).
//!
//! At `--rtf 0` (the default) every node runs in lockstep on sim time: the sim waits for
//! the controller each control period, the controller for the executor's command stamped
//! for that period, the executor for the sonar firing due and (when idle) for the next
//! goal. Every input of every decision is then a function of sim time, so the same seed
//! prints the same table on a busy or an idle machine, as fast as the loop allows.
//!
//! With `--in-process` the same node set runs in this one process on sim time
//! ([`pioneer_graph::inproc`]): each node's parameters from the command line its process
//! would get, the node cores called in the lockstep chain's order, and the same table,
//! goal for goal, many times faster. The node set and its arguments are described once,
//! in [`pioneer_graph::nav`].
//!
//! `executor_eval --policy target/policies/task3_options.policy --maps 50 [--goals 3]
//!  [--occupancy 0.15] [--seed 1] [--rtf 0] [--in-process] [--out target/eval]`

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Parser;
use gridmap::{Cell, GridMap};
use pioneer_graph::launch::Process;
use pioneer_graph::nav::{NODES, NavRun};
use policy_executor::report::{GoalResult, plot_trajectory, summarise, table_header, table_row};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[derive(Parser, Debug)]
#[command(
    name = "executor_eval",
    about = "Seeded random maps through the full DDS node set"
)]
struct Args {
    /// Policy file (task 1 or 3; task 3 runs on maps it was not trained on).
    #[arg(long)]
    policy: PathBuf,
    /// Number of random maps.
    #[arg(long, default_value_t = 50)]
    maps: usize,
    /// Index of the first map (maps `--first-map` … `--first-map + --maps − 1`; each map and
    /// its goals depend only on the seed and its index, so a run can be split or resumed).
    #[arg(long, default_value_t = 0)]
    first_map: usize,
    /// Goals per map (a sequence: each starts where the last ended).
    #[arg(long, default_value_t = 3)]
    goals: usize,
    /// Fraction of occupied cells (task 1: use 0).
    #[arg(long, default_value_t = 0.15)]
    occupancy: f64,
    /// Arena size [cells].
    #[arg(long, default_value_t = 10)]
    grid: usize,
    /// Seed of the maps and goals (same seed, same cases).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sim real-time factor; 0 (the default) runs the node set in lockstep on sim time, as
    /// fast as the loop allows, and the same seed gives the same table.
    #[arg(long, default_value_t = 0.0)]
    rtf: f64,
    /// Lockstep at an rtf above 0 too (at rtf 0 it is always on).
    #[arg(long)]
    lockstep: bool,
    /// Wheel slip std of the sim (fraction, `wheel_slip_std`); default the one of
    /// params/sim.yaml (0.01).
    #[arg(long)]
    slip: Option<f64>,
    /// Start this node (sim, sonar, odometry, velocity_controller, policy_executor,
    /// goal_sender) `--start-pause-s` after the others: the run must not depend on which
    /// node joins last (lockstep start-up).
    #[arg(long)]
    start_last: Option<String>,
    /// Pause before the node of `--start-last` [s wall].
    #[arg(long, default_value_t = 2.0)]
    start_pause_s: f64,
    /// Sim disc radius [m]; default the one of params/sim.yaml (the one value every run uses).
    #[arg(long)]
    robot_radius_m: Option<f64>,
    /// Output directory (maps, logs, results.json).
    #[arg(long, default_value = "target/eval")]
    out: PathBuf,
    /// Where the node binaries are (default: beside this one).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Workspace root (for params/); default the current directory.
    #[arg(long, default_value = ".")]
    root: PathBuf,
    /// Log level of policy_executor and goal_sender (`debug`: every 0.1 s of sim time the
    /// executor's pose estimate and the ground truth, in their logs, to see where they part).
    #[arg(long)]
    log_level: Option<String>,
    /// Longest wall time per map [s].
    #[arg(long, default_value_t = 240.0)]
    map_timeout_s: f64,
    /// Run the node set in this process on sim time instead of as DDS processes (lockstep
    /// only: `--rtf 0`); the same seed gives the same goals as through DDS.
    #[arg(long)]
    in_process: bool,
    /// Longest sim time per goal [s]: the executor's `goal_timeout_s`, so a goal times out
    /// at the same sim time on every run of a seed (goal_sender's own wall-clock check is
    /// kept 30 s behind it, as a backstop for a stopped sim).
    #[arg(long, default_value_t = 120.0)]
    goal_timeout_s: f64,
}

/// One random case: the map (start cells free) and the goal sequence (cell centres).
struct Case {
    map: GridMap,
    goals: Vec<(f64, f64)>,
}

/// The four cells around the start (0, 0) must be free or the sim refuses to start.
fn start_cells(map: &GridMap) -> Vec<Cell> {
    let mut v = Vec::new();
    for (dx, dy) in [(-0.1, -0.1), (-0.1, 0.1), (0.1, -0.1), (0.1, 0.1)] {
        if let Some(c) = map.cell_at(dx, dy) {
            v.push(c);
        }
    }
    v
}

/// `None` once a stop is asked for (a dense map can take many draws).
fn make_case(args: &Args, index: usize, stop: &node_runtime::Shutdown) -> Option<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed.wrapping_mul(1_000_003) + index as u64);
    loop {
        if stop.is_requested() {
            return None;
        }
        let mut map = GridMap::random(args.grid, args.grid, 0.5, args.occupancy, rng.random());
        let starts = start_cells(&map);
        for &c in &starts {
            map.set_occupied(c, false);
        }
        let free = map.free_cells();
        let Some(&first) = starts.first() else {
            continue;
        };
        let mut at = first;
        let mut goals = Vec::new();
        for _ in 0..50 * args.goals {
            if goals.len() == args.goals {
                break;
            }
            let g = free[rng.random_range(0..free.len())];
            // A real trip: reachable and at least two cells away.
            let far = (g.m - at.m).abs().max((g.n - at.n).abs()) >= 2;
            if far && map.shortest_path_8(at, g).is_some() {
                goals.push(map.centre_of(g));
                at = g;
            }
        }
        if goals.len() == args.goals {
            return Some(Case { map, goals });
        }
    }
}

impl Args {
    /// What reaches the nodes of a run.
    fn nav_run(&self) -> NavRun {
        NavRun {
            policy: Some(self.policy.clone()),
            grid: Some(self.grid),
            lockstep: self.lockstep,
            slip: self.slip,
            robot_radius_m: self.robot_radius_m,
            goal_timeout_s: Some(self.goal_timeout_s),
            log_level: self.log_level.clone(),
            ..NavRun::new(&self.root, self.rtf)
        }
    }
}

/// Writes case `index`'s map where the sim's `map_file` reads it; returns its directory
/// and the file.
fn write_map(args: &Args, index: usize, case: &Case) -> Result<(PathBuf, PathBuf)> {
    let dir = args.out.join(format!("map_{index:03}"));
    std::fs::create_dir_all(&dir)?;
    let map_file = dir.join("map.txt");
    let mut text = format!("cell_size_m: {}\n", case.map.cell_size_m());
    for row in case.map.to_ascii() {
        text.push_str(&row);
        text.push('\n');
    }
    std::fs::write(&map_file, text)?;
    Ok((dir, map_file))
}

/// Case `index` in this process ([`pioneer_graph::inproc`]), with goal_sender's outputs
/// (results.json, trajectory.png) in its directory as through DDS.
fn run_case_in_process(
    args: &Args,
    index: usize,
    case: &Case,
    stop: &node_runtime::Shutdown,
) -> Result<Vec<GoalResult>> {
    let (dir, map_file) = write_map(args, index, case)?;
    let run = args.nav_run();
    let nodes = run.loop_nodes(Some(&map_file));
    let limit_s = run
        .client_timeout_s()
        .context("executor_eval always sets the executor's goal_timeout_s")?;
    let out =
        pioneer_graph::inproc::run_case(&nodes, &case.map, &case.goals, limit_s, &mut |_| {
            !stop.is_requested()
        })?;
    plot_trajectory(
        &dir.join("trajectory.png"),
        &case.map,
        &out.track.trajectory,
        &out.results,
        &out.track.collisions_m,
    )?;
    std::fs::write(
        dir.join("results.json"),
        serde_json::to_string(&serde_json::json!({
            "goals": out.results,
            "summary": summarise(&out.results),
            "sim_time_s": out.sim_time_s,
            "control_periods": out.periods,
        }))?,
    )?;
    Ok(out.results)
}

/// Case `index` through DDS: the node set as processes ([`Process`]), goal_sender the last.
fn run_case(
    args: &Args,
    bin_dir: &Path,
    index: usize,
    case: &Case,
    stop: &node_runtime::Shutdown,
) -> Result<Vec<GoalResult>> {
    let (dir, map_file) = write_map(args, index, case)?;
    let domain = std::env::var("ROS_DOMAIN_ID").unwrap_or_else(|_| "0".into());
    let run = args.nav_run();
    let json = dir.join("results.json");
    let mut starts = run.loop_nodes(Some(&map_file));
    starts.push(run.client(&case.goals, &map_file, &json, &dir.join("trajectory.png")));
    // In lockstep every start order gives the same run (the sim holds its first period
    // until the chain has answered it, sent again until then): `--start-last` checks it.
    if let Some(last) = &args.start_last
        && let Some(i) = starts.iter().position(|n| n.node == last)
    {
        let s = starts.remove(i);
        starts.push(s);
    }
    let mut nodes = Vec::new();
    let mut client = None;
    let count = starts.len();
    for (k, n) in starts.iter().enumerate() {
        if k + 1 == count && args.start_last.is_some() {
            std::thread::sleep(Duration::from_secs_f64(args.start_pause_s));
        }
        let log = dir.join(format!("{}.log", n.node));
        let node = Process::spawn(bin_dir, n, &log, &domain)?;
        if n.node == "goal_sender" {
            client = Some(node);
        } else {
            nodes.push(node);
        }
    }
    let mut client = client.context("no goal_sender started")?;
    let end = Instant::now() + Duration::from_secs_f64(args.map_timeout_s);
    let status = loop {
        if let Some(s) = client.try_wait()? {
            break Some(s);
        }
        if Instant::now() > end || stop.is_requested() {
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    // All at once, then wait for each: a Ctrl-C is over in a fraction of a second.
    for n in std::iter::once(&client).chain(&nodes) {
        n.interrupt();
    }
    drop(client);
    drop(nodes);
    if !status.is_some_and(|s| s.success()) {
        bail!(
            "goal_sender did not finish ({status:?}); see {}",
            dir.display()
        );
    }
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json)?)?;
    let results: Vec<GoalResult> = serde_json::from_value(doc["goals"].clone())?;
    Ok(results)
}

fn main() -> Result<()> {
    let args = Args::parse();
    let refuse = |what: String| -> ! {
        eprintln!("executor_eval: error: {what}");
        std::process::exit(2);
    };
    if !(args.rtf.is_finite() && args.rtf >= 0.0) {
        refuse(format!(
            "--rtf {}: expected a finite value >= 0 (0 = lockstep, as fast as possible)",
            args.rtf
        ));
    }
    if !(0.0..1.0).contains(&args.occupancy) {
        refuse(format!(
            "--occupancy {}: expected a fraction in [0, 1)",
            args.occupancy
        ));
    }
    if let Some(slip) = args.slip
        && !(0.0..=0.5).contains(&slip)
    {
        refuse(format!("--slip {slip}: expected a fraction in [0, 0.5]"));
    }
    if let Some(n) = &args.start_last
        && !NODES.contains(&n.as_str())
    {
        refuse(format!(
            "--start-last {n}: expected one of {}",
            NODES.join(", ")
        ));
    }
    if args.in_process && !(args.rtf == 0.0) {
        refuse(format!(
            "--in-process with --rtf {}: the in-process runner runs on sim time only (--rtf 0)",
            args.rtf
        ));
    }
    if args.in_process && args.start_last.is_some() {
        refuse("--in-process with --start-last: there are no processes to start".into());
    }
    if !(args.start_pause_s.is_finite() && args.start_pause_s >= 0.0) {
        refuse(format!(
            "--start-pause-s {}: expected a value >= 0",
            args.start_pause_s
        ));
    }
    if !(args.goal_timeout_s.is_finite() && args.goal_timeout_s > 0.0) {
        refuse(format!(
            "--goal-timeout-s {}: expected a value > 0 (sim seconds per goal)",
            args.goal_timeout_s
        ));
    }
    if let Some(r) = args.robot_radius_m
        && !(r.is_finite() && r > 0.0)
    {
        refuse(format!("--robot-radius-m {r}: expected a value > 0"));
    }
    const LEVELS: [&str; 5] = ["debug", "info", "warn", "error", "fatal"];
    if let Some(l) = &args.log_level
        && !LEVELS.contains(&l.as_str())
    {
        refuse(format!(
            "--log-level {l}: expected one of {}",
            LEVELS.join(", ")
        ));
    }
    let bin_dir = match &args.bin_dir {
        Some(b) => b.clone(),
        None => std::env::current_exe()?
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default(),
    };
    if !args.policy.exists() {
        bail!(
            "{}: no such policy file (q_trainer train … --out it first)",
            args.policy.display()
        );
    }
    // The executor's own checks, before any map (issue 15: a corrupt policy ran every map,
    // each executor refusing it, and exited 0): one line and status 2.
    if let Err(e) = policy_executor::load(&policy_executor::Params {
        policy_files: vec![args.policy.display().to_string()],
        grid_rows: i64::try_from(args.grid).unwrap_or(i64::MAX),
        grid_cols: i64::try_from(args.grid).unwrap_or(i64::MAX),
        ..policy_executor::Params::default()
    }) {
        refuse(format!("--policy {}: {e}", args.policy.display()));
    }
    std::fs::create_dir_all(&args.out)?;
    // Ctrl-C: the running map's nodes are stopped (their `Drop`) and the table printed.
    let stop = node_runtime::Shutdown::new();
    let _signals = stop.install_signal_handlers()?;
    let mut all = Vec::new();
    let mut errors = 0;
    let t0 = Instant::now();
    for i in args.first_map..args.first_map + args.maps {
        let Some(case) = make_case(&args, i, &stop) else {
            break;
        };
        let run = if args.in_process {
            run_case_in_process(&args, i, &case, &stop)
        } else {
            run_case(&args, &bin_dir, i, &case, &stop)
        };
        match run {
            Ok(r) => {
                let s = summarise(&r);
                println!(
                    "map {i:>3}: {}/{} reached, {} collisions, path/optimum {:.2}   [{:.0} s wall so far]",
                    s.reached,
                    s.goals,
                    s.collisions,
                    s.path_length_ratio,
                    t0.elapsed().as_secs_f64()
                );
                for g in r.iter().filter(|g| !g.reached) {
                    println!("         {}", g.line());
                }
                all.extend(r);
            }
            Err(_) if stop.is_requested() => break,
            // A node set that cannot be made in process (a parameter, a policy) is the
            // same on every map: one line and status 2, before any figure.
            Err(e)
                if e.downcast_ref::<pioneer_graph::inproc::InProcError>()
                    .is_some_and(pioneer_graph::inproc::InProcError::is_setup) =>
            {
                refuse(format!("--in-process: {e}"));
            }
            Err(e) => {
                errors += 1;
                println!("map {i:>3}: run failed: {e:#}");
            }
        }
    }
    let s = summarise(&all);
    let from = if args.first_map > 0 {
        format!(
            " (maps {}–{})",
            args.first_map,
            args.first_map + args.maps - 1
        )
    } else {
        String::new()
    };
    let label = format!(
        "{} on {} random {}×{} maps{from} ({:.0} % occupied), {} goals each, seed {}",
        args.policy.display(),
        args.maps,
        args.grid,
        args.grid,
        100.0 * args.occupancy,
        args.goals,
        args.seed
    );
    let wall_s = t0.elapsed().as_secs_f64();
    let per_minute = s.goals as f64 * 60.0 / wall_s.max(1e-9);
    println!("\n{}\n{}", table_header(), table_row(&label, &s));
    println!(
        "{} goals in {wall_s:.1} s wall: {per_minute:.1} goals per wall minute ({})",
        s.goals,
        if args.in_process {
            "in process, on sim time".to_string()
        } else if args.lockstep || args.rtf == 0.0 {
            "lockstep, real_time_factor 0".to_string()
        } else {
            format!("real_time_factor {}", args.rtf)
        }
    );
    if errors > 0 {
        println!("({errors} map runs did not complete; their goals are not counted)");
    }
    let interrupted = stop.is_requested();
    if interrupted {
        println!("interrupted (Ctrl-C): the figures are of the maps finished before it");
    }
    std::fs::write(
        args.out.join("results.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "label": label,
            "summary": s,
            "goals": all,
            "incomplete_runs": errors,
            "wall_s": wall_s,
            "goals_per_wall_minute": per_minute,
            "lockstep": args.lockstep || args.rtf == 0.0,
            "in_process": args.in_process,
            "interrupted": interrupted,
        }))?,
    )?;
    if interrupted {
        std::process::exit(130);
    }
    Ok(())
}
