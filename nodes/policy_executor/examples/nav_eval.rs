//! `nav_eval`: the in-process evaluation (no DDS): the same seeded random maps and goal
//! sequences as `executor_eval`, driven through the closed loop of
//! `policy_executor::closed_loop` (sim + sonar + odometry + controller + executor cores in
//! one process, deterministic). Prints success, goals without contact, path / grid optimum,
//! recoveries and the largest localisation error, and every goal that was missed.
//!
//! `cargo run --release -p policy_executor --features closed-loop --example nav_eval --
//!  --policy target/policies/task3_options.policy --maps 70 --occupancy 0.15 --slip 0.01`

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Parser;
use policy_executor::closed_loop::{Loop, make_case};
use policy_executor::{Executor, Params, Status, load};

#[derive(Parser, Debug)]
#[command(
    name = "nav_eval",
    about = "Seeded random maps through the in-process loop"
)]
struct Args {
    #[arg(long)]
    policy: PathBuf,
    #[arg(long, default_value_t = 70)]
    maps: usize,
    /// Index of the first map (as `executor_eval --first-map`).
    #[arg(long, default_value_t = 0)]
    first_map: usize,
    #[arg(long, default_value_t = 3)]
    goals: usize,
    #[arg(long, default_value_t = 0.15)]
    occupancy: f64,
    #[arg(long, default_value_t = 10)]
    grid: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Wheel slip std of the sim (its default is 0.01).
    #[arg(long, default_value_t = 0.01)]
    slip: f64,
    /// Longest sim time per goal [s].
    #[arg(long, default_value_t = 300.0)]
    goal_timeout_s: f64,
    /// The sim's noise seed for every map (as the DDS run, whose sim reads params/sim.yaml's
    /// `seed`, 42); default `--seed` + map index.
    #[arg(long)]
    sim_seed: Option<u64>,
    /// Print every 0.25 s of sim time the ground truth beside the executor's pose (to see
    /// where they part), for each goal of the maps run.
    #[arg(long)]
    trace: bool,
}

fn main() -> Result<()> {
    let args = Args::parse();
    if !(0.0..1.0).contains(&args.occupancy) || args.maps == 0 || args.goals == 0 {
        bail!("--occupancy must be in [0, 1), --maps and --goals at least 1");
    }
    let params = Params {
        policy_files: vec![args.policy.display().to_string()],
        task: policy_executor::ExpectedTask::Any,
        grid_rows: args.grid as i64,
        grid_cols: args.grid as i64,
        ..Params::default()
    };
    let loaded = load(&params).map_err(anyhow::Error::msg)?;
    let (mut goals, mut reached, mut clean, mut recovered) = (0, 0, 0, 0);
    let (mut ratios, mut max_err) = (Vec::new(), 0.0f64);
    let mut misses = Vec::new();
    for i in args.first_map..args.first_map + args.maps {
        let case = make_case(args.seed, i, args.grid, args.occupancy, args.goals);
        let exec = Executor::new(params.clone(), Ok(loaded.clone()));
        let mut l = Loop::new(
            case.map.clone(),
            exec,
            args.slip,
            args.sim_seed.unwrap_or(args.seed + i as u64),
        );
        if args.trace {
            l.pose_log = Some(Vec::new());
        }
        let mut at = case.map.cell_at(0.1, 0.1);
        for (k, &(gx, gy)) in case.goals.iter().enumerate() {
            let (from, bumps) = (l.trace.len(), l.bumps);
            let s = l.run_goal(gx, gy, args.goal_timeout_s);
            if let Some(log) = &mut l.pose_log {
                println!(
                    "map {i} goal {k} ({gx:.2}, {gy:.2}): t, truth (x, y, yaw°), estimate, error [m], bumper"
                );
                let mut next = f64::NEG_INFINITY;
                for (t, tr, es, bump) in log.drain(..) {
                    if t >= next || bump {
                        next = t + 0.25;
                        println!(
                            "  {t:7.2}  ({:6.3}, {:6.3}, {:7.1})  ({:6.3}, {:6.3}, {:7.1})  {:.3}{}",
                            tr.x_m,
                            tr.y_m,
                            tr.yaw_rad.to_degrees(),
                            es.x_m,
                            es.y_m,
                            es.yaw_rad.to_degrees(),
                            (tr.x_m - es.x_m).hypot(tr.y_m - es.y_m),
                            if bump { "  BUMP" } else { "" }
                        );
                    }
                }
                println!("  -> {}", s.text());
            }
            let err = l.truth_error_m(gx, gy);
            let ok = s == Status::Reached && err < 0.25;
            let contacts = l.bumps - bumps;
            goals += 1;
            max_err = max_err.max(l.max_pose_error_m);
            if l.recoveries() > 0 {
                recovered += 1;
            }
            if contacts == 0 {
                clean += 1;
            }
            let goal_cell = case.map.cell_at(gx, gy);
            if ok {
                reached += 1;
                if let (Some(a), Some(g)) = (at, goal_cell)
                    && let Some((_, opt)) = case.map.shortest_path_8(a, g)
                    && opt > 0.0
                {
                    ratios.push(l.driven_m(from) / opt);
                }
            }
            if !ok || contacts > 0 {
                misses.push(format!(
                    "map {i} goal {k} ({gx:.2}, {gy:.2}): {} error {err:.3} m, {contacts} contacts, {} recoveries, pose error ≤ {:.3} m",
                    s.text(),
                    l.recoveries(),
                    l.max_pose_error_m
                ));
            }
            at = l
                .world
                .map()
                .cell_at(l.world.pose().x_m, l.world.pose().y_m)
                .or(goal_cell);
        }
    }
    let pct = |n: usize| 100.0 * n as f64 / goals as f64;
    let mean = if ratios.is_empty() {
        f64::NAN
    } else {
        ratios.iter().sum::<f64>() / ratios.len() as f64
    };
    for m in &misses {
        println!("{m}");
    }
    println!(
        "occupancy {:.2}, slip {:.3}, seed {}: {goals} goals, reached {:.1} %, no contact {:.1} %, with a recovery {recovered}, path / optimum {mean:.3}, largest pose error {max_err:.3} m",
        args.occupancy,
        args.slip,
        args.seed,
        pct(reached),
        pct(clean)
    );
    Ok(())
}
