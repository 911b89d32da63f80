//! `q_trainer` command line: `solve` (the MDP lab), `train`, `evaluate`.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use grid_policy::{Policy, Task};
use gridmap::{Cell, GridMap};
use q_trainer::cli::{self, Method, SolveArgs};
use q_trainer::evaluate::{EvalConfig, EvalResult, evaluate, results_table};
use q_trainer::tabular::EpsilonSchedule;
use q_trainer::train::{LearnMode, TrainConfig};

#[derive(Parser)]
#[command(
    name = "q_trainer",
    about = "Q-learning and MDP solvers for the Pioneer 3-DX tasks (seed 002) and any MDP spec"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TaskArg {
    Task1,
    Task2,
    Task3,
    Arm,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ModeArg {
    SeedFaithful,
    EpsilonGreedy,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum StateArg {
    /// The report's (m_rel, n_rel, O_N, O_W, O_E, O_S).
    Report,
    /// Options (go to goal / follow wall) chosen from a local sonar state (seed 002 §5.2.2).
    Options,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum Format {
    Table,
    Json,
}

#[derive(Subcommand)]
enum Command {
    /// Solve an MDP spec file (DESIGN.md) and print Q, V and the policy.
    Solve {
        spec: PathBuf,
        #[arg(long, value_enum)]
        method: Method,
        #[arg(long)]
        gamma: Option<f64>,
        /// Step size; default 1 for deterministic specs, 1/n(s,a)^0.8 otherwise.
        #[arg(long)]
        alpha: Option<f64>,
        /// E, linear:START:END:EPISODES or exp:START:END:DECAY (default linear 1 → 0).
        #[arg(long)]
        epsilon: Option<String>,
        #[arg(long, default_value_t = 5000)]
        episodes: u64,
        #[arg(long, default_value_t = 200)]
        max_steps: u64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 1e-9)]
        tolerance: f64,
        /// Simulations per action (rollout) or per root state (mcts).
        #[arg(long, default_value_t = 500)]
        simulations: u64,
        /// Planning horizon h (rollout, mcts).
        #[arg(long, default_value_t = 30)]
        horizon: u64,
        /// UCT exploration constant (default: the largest |reward| × min(h, 1/(1−γ))).
        #[arg(long)]
        exploration: Option<f64>,
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
    /// Train a task's policy and write a policy file.
    Train {
        #[arg(long, value_enum)]
        task: TaskArg,
        /// Arm goal (any|gripper): handled by the `arm` trainer.
        #[arg(long)]
        goal: Option<String>,
        /// Task 2 map (map_server .yaml or ASCII .txt); default params' fixed 10×10 map.
        #[arg(long)]
        map: Option<PathBuf>,
        /// Task 2 goal cell `M,N` (0-based, row 0 = top).
        #[arg(long)]
        goal_cell: Option<String>,
        /// Arena size in cells (square).
        #[arg(long, default_value_t = 10)]
        grid: usize,
        #[arg(long, default_value_t = 0.5)]
        cell_size_m: f64,
        #[arg(long)]
        episodes: Option<u64>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, value_enum, default_value_t = ModeArg::SeedFaithful)]
        mode: ModeArg,
        /// Task 3 state: the report's four bits, or options.
        #[arg(long, value_enum, default_value_t = StateArg::Options)]
        state: StateArg,
        #[arg(long, default_value_t = 0.95)]
        gamma: f64,
        #[arg(long, default_value_t = 0.5)]
        alpha: f64,
        #[arg(long)]
        epsilon: Option<String>,
        /// Steps per episode (the report's step_max); default 4 × grid.
        #[arg(long)]
        step_max: Option<u64>,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Stop as soon as the greedy policy succeeds from every start.
        #[arg(long)]
        until_converged: bool,
        /// Task 3, epsilon-greedy: back up the expectation over obstacle configurations.
        #[arg(long)]
        expected_obstacles: bool,
        #[arg(long)]
        out: PathBuf,
        /// Learning curve PNG; the policy map goes beside it as `<name>_policy.png`.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Roll a policy out greedily on fresh seeded cases and print the figures.
    Evaluate {
        /// One or more policy files (one result row each).
        #[arg(long, required = true)]
        policy: Vec<PathBuf>,
        #[arg(long, default_value_t = 1000)]
        episodes: u64,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Task 3 map size (default: the policy's grid).
        #[arg(long)]
        grid: Option<usize>,
        /// Task 2 map (default: params/maps/task2_fixed.txt's built-in copy).
        #[arg(long)]
        map: Option<PathBuf>,
        #[arg(long, default_value_t = 0.2)]
        occupied_fraction: f64,
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
}

fn parse_cell(s: &str) -> Result<Cell> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [m, n] = parts.as_slice() else {
        bail!("cell `{s}`: expected M,N")
    };
    Ok(Cell::new(
        m.parse().context("cell row")?,
        n.parse().context("cell column")?,
    ))
}

fn load_map(map: Option<&PathBuf>, cell_size_m: f64) -> Result<GridMap> {
    match map {
        Some(p) => GridMap::load(p).with_context(|| format!("loading map {}", p.display())),
        None => Ok(GridMap::from_ascii(
            &q_trainer::tasks::TASK2_MAP,
            cell_size_m,
        )?),
    }
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Solve {
            spec,
            method,
            gamma,
            alpha,
            epsilon,
            episodes,
            max_steps,
            seed,
            tolerance,
            simulations,
            horizon,
            exploration,
            format,
        } => {
            let args = SolveArgs {
                method,
                gamma,
                alpha,
                epsilon: epsilon
                    .map(|e| EpsilonSchedule::parse(&e))
                    .transpose()
                    .map_err(anyhow::Error::msg)?,
                episodes,
                max_steps,
                seed,
                tolerance,
                simulations,
                horizon,
                exploration,
            };
            let mdp = q_trainer::spec::load_spec(&spec)?;
            let sol = cli::solve(&mdp, &args)?;
            if format == Format::Json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&q_trainer::report::solution_json(&mdp, &sol))?
                );
            } else {
                print!("{}", q_trainer::report::solution_table(&mdp, &sol));
            }
        }
        Command::Train {
            task,
            goal,
            map,
            goal_cell,
            grid,
            cell_size_m,
            episodes,
            seed,
            mode,
            state,
            gamma,
            alpha,
            epsilon,
            step_max,
            threads,
            until_converged,
            expected_obstacles,
            out,
            plot,
        } => {
            let task = match (task, state) {
                (TaskArg::Task1, _) => Task::Task1,
                (TaskArg::Task2, _) => Task::Task2,
                (TaskArg::Task3, StateArg::Report) => Task::Task3,
                (TaskArg::Task3, StateArg::Options) => Task::Task3Options,
                (TaskArg::Arm, _) => bail!(
                    "--task arm{} is trained by the `arm` crate's trainer, not by this grid trainer yet",
                    goal.map(|g| format!(" --goal {g}")).unwrap_or_default()
                ),
            };
            let mut cfg = TrainConfig::report_defaults(task);
            cfg.rows = grid;
            cfg.cols = grid;
            cfg.cell_size_m = cell_size_m;
            cfg.seed = seed;
            cfg.gamma = gamma;
            cfg.alpha = alpha;
            cfg.threads = threads;
            cfg.stop_when_converged = until_converged;
            cfg.expected_obstacles = expected_obstacles;
            cfg.step_max = step_max.unwrap_or(4 * grid as u64);
            cfg.mode = match mode {
                ModeArg::SeedFaithful => LearnMode::SeedFaithful,
                ModeArg::EpsilonGreedy => LearnMode::EpsilonGreedy,
            };
            if let Some(e) = episodes {
                cfg.episodes = e;
            }
            cfg.epsilon = match epsilon {
                Some(e) => EpsilonSchedule::parse(&e).map_err(anyhow::Error::msg)?,
                None => EpsilonSchedule::Linear {
                    start: 1.0,
                    end: 0.05,
                    episodes: cfg.episodes / 2,
                },
            };
            if task == Task::Task2 {
                let m = load_map(map.as_ref(), cell_size_m)?;
                cfg.rows = m.rows();
                cfg.cols = m.cols();
                cfg.cell_size_m = m.cell_size_m();
                cfg.map = Some(m);
                cfg.goal = goal_cell.as_deref().map(parse_cell).transpose()?;
            }
            let outcome = cli::train_with_progress(&cfg, std::io::stderr().is_terminal())?;
            outcome.policy.save(&out)?;
            eprintln!(
                "trained {} ({}) in {:.2} s: {} episodes, {} Q-updates, converged {}; wrote {}",
                task.name(),
                outcome.policy.header.training.mode,
                outcome.wall_time_s,
                outcome.policy.header.training.episodes,
                outcome.q_updates,
                outcome
                    .converged_at
                    .map_or("no".to_string(), |e| format!("after {e} episodes")),
                out.display()
            );
            if let Some(p) = plot {
                let map = cfg
                    .map
                    .clone()
                    .unwrap_or_else(|| GridMap::empty(cfg.rows, cfg.cols, cfg.cell_size_m));
                let written = q_trainer::plot::plot_training(&p, &outcome, &map)?;
                for w in written {
                    eprintln!("wrote {}", w.display());
                }
            }
        }
        Command::Evaluate {
            policy,
            episodes,
            seed,
            grid,
            map,
            occupied_fraction,
            format,
        } => {
            let mut rows: Vec<EvalResult> = Vec::new();
            for p in &policy {
                let pol = Policy::load(p)?;
                let m = if pol.header.task == Task::Task2 {
                    Some(load_map(map.as_ref(), pol.header.grid.cell_size_m)?)
                } else {
                    None
                };
                let cfg = EvalConfig {
                    episodes,
                    seed,
                    grid,
                    map: m,
                    occupied_fraction,
                };
                let name = p.file_name().map_or_else(
                    || p.display().to_string(),
                    |f| f.to_string_lossy().into_owned(),
                );
                rows.push(
                    evaluate(&name, &pol, &cfg)
                        .with_context(|| format!("evaluating {}", p.display()))?,
                );
            }
            if format == Format::Json {
                let docs: Vec<cli::EvalDoc> = rows.iter().map(cli::eval_json).collect();
                let text = match docs.as_slice() {
                    [one] => serde_json::to_string_pretty(one)?,
                    many => serde_json::to_string_pretty(many)?,
                };
                println!("{text}");
            } else {
                print!("{}", results_table(&rows));
            }
        }
    }
    Ok(())
}
