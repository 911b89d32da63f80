//! `policy_agreement`: how often a (for example online-learnt) task-1 or task-2 policy and
//! a reference (the model-trained one) choose the same greedy move in the states the first
//! visits on the way to a sequence of goals — the cells `policy_executor` drives through
//! when goal_sender reports each goal reached without a recovery. Also says whether the
//! policy passes the arena check (every start × goal pair, `q_trainer::convergence`).
//! Prints one JSON object; exit 1 below `--min` (default 0.95), 2 for bad arguments.
//!
//! `policy_agreement --policy target/policies/task1_online.policy --reference
//!  target/policies/task1.policy --goals "1.25,1.25;-0.75,1.25" [--start 0,0] [--map FILE]`

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use grid_policy::Policy;
use gridmap::GridMap;
use q_trainer::convergence::{agreement, check_on_arena};

#[derive(Parser, Debug)]
#[command(
    name = "policy_agreement",
    about = "Greedy-move agreement of two task-1/2 policies along the first one's path"
)]
struct Args {
    /// The policy driven (its greedy path gives the states compared).
    #[arg(long)]
    policy: PathBuf,
    /// The policy compared with (same task, encoding and actions).
    #[arg(long)]
    reference: PathBuf,
    /// Goals in the map frame [m], driven in turn: "x,y;x,y;…".
    #[arg(long)]
    goals: String,
    /// Start position [m] ("x,y"; default the sim's start, 0,0).
    #[arg(long, default_value = "0,0")]
    start: String,
    /// The arena (ROS map YAML or ASCII); default an empty one of the policy's grid.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Exit 1 if the fraction that agrees is below this.
    #[arg(long, default_value_t = 0.95)]
    min: f64,
}

fn point(s: &str) -> Result<(f64, f64)> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    let [x, y] = v.as_slice() else {
        bail!("`{s}`: expected x,y in metres")
    };
    let (x, y): (f64, f64) = (
        x.parse().with_context(|| format!("`{s}`: x"))?,
        y.parse().with_context(|| format!("`{s}`: y"))?,
    );
    if !(x.is_finite() && y.is_finite()) {
        bail!("`{s}`: not finite");
    }
    Ok((x, y))
}

fn run(args: &Args) -> Result<bool> {
    let policy = Policy::load(&args.policy)
        .with_context(|| format!("--policy {}", args.policy.display()))?;
    let reference = Policy::load(&args.reference)
        .with_context(|| format!("--reference {}", args.reference.display()))?;
    let g = &policy.header.grid;
    let arena = match &args.map {
        Some(p) => GridMap::load(p).with_context(|| format!("--map {}", p.display()))?,
        None => GridMap::empty(g.rows, g.cols, g.cell_size_m),
    };
    let cell = |what: &str, s: &str| -> Result<gridmap::Cell> {
        let (x, y) = point(s).with_context(|| what.to_string())?;
        arena.cell_at(x, y).with_context(|| {
            format!(
                "{what} ({x}, {y}) m is off the {}×{} arena",
                arena.rows(),
                arena.cols()
            )
        })
    };
    let start = cell("--start", &args.start)?;
    let goals = args
        .goals
        .split(';')
        .filter(|s| !s.trim().is_empty())
        .map(|s| cell("--goals", s))
        .collect::<Result<Vec<_>>>()?;
    if goals.is_empty() {
        bail!("--goals: no goal given");
    }
    let a = agreement(&policy, &reference, &arena, start, &goals)?;
    let check = check_on_arena(&policy, &arena)?;
    let out = serde_json::json!({
        "states": a.states,
        "agree": a.agree,
        "fraction": a.fraction(),
        "differ": a.differ,
        "legs": a.legs,
        "arena_check": {
            "pairs": check.pairs,
            "converged": check.converged(),
            "failure": check.failure.map(|f| f.to_string()),
        },
    });
    println!("{out}");
    Ok(a.fraction() >= args.min)
}

fn main() {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) if e.use_stderr() => {
            eprintln!("policy_agreement: {e}");
            std::process::exit(2);
        }
        Err(e) => {
            print!("{e}");
            return;
        }
    };
    match run(&args) {
        Ok(true) => {}
        Ok(false) => std::process::exit(1),
        Err(e) => {
            eprintln!("policy_agreement: error: {e:#}");
            std::process::exit(2);
        }
    }
}
