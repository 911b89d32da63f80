//! `q_trainer` command line: `solve` (the MDP lab), `train`, `evaluate`, `curves`.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use grid_policy::{Policy, Task};
use gridmap::{Cell, GridMap};
use msgs::Float64MultiArray;
use node_runtime::args::RosArgs;
use node_runtime::{NodeRuntime, Pub, qos};
use q_trainer::cli::{self, Method, SolveArgs};
use q_trainer::episode_log::{EpisodeLog, read_episode_log};
use q_trainer::evaluate::{EvalConfig, EvalResult, evaluate, results_table};
use q_trainer::node_params::{TrainFlags, TrainState, TrainTask, TrainerParams};
use q_trainer::tabular::EpsilonSchedule;
use q_trainer::train::TrainConfig;

#[derive(Parser)]
#[command(
    name = "q_trainer",
    about = "Q-learning and MDP solvers for the Pioneer 3-DX tasks (seed 002) and any MDP spec"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
    /// Train a task's policy and write a policy file. Every flag may instead come from the
    /// node's parameters (`--ros-args --params-file params/q_trainer.yaml`); a flag wins.
    /// Publishes `/trainer/progress` while training.
    Train {
        #[command(flatten)]
        flags: TrainFlags,
        /// Learn by driving the running sim through DDS (tasks 1 and 2, and the arm through
        /// its /arm topics; learn.sh starts the node set). Without --episodes: tasks 1-2
        /// until the greedy policy converges, the arm its 30 000 episodes.
        #[arg(long)]
        online: bool,
        /// With --online: start from this (model-trained) policy's Q-table (tasks 1-2) or
        /// tiles and weights (the arm), and fine-tune it.
        #[arg(long, requires = "online")]
        init: Option<PathBuf>,
        /// With --online: Dyna-Q planning updates after each move, on a model of the arena
        /// learnt from the moves (0: none, the report's learning; README "Online learning").
        /// The planned values are expectations set outright: --alpha has no part in them.
        #[arg(long, requires = "online", conflicts_with = "alpha", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1_000_000))]
        planning: u32,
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
    /// Draw training runs (episode logs of `train --episode-log`) against wall time as one
    /// PNG: every episode's return and the success of the last 100, a colour per run.
    Curves {
        /// A run as LABEL=FILE: its legend name and episode log. One or more.
        #[arg(long = "run", required = true, value_parser = cli::parse_run)]
        runs: Vec<(String, PathBuf)>,
        /// The plot's title.
        #[arg(long, default_value = "Learning runs against wall time")]
        title: String,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
    },
}

/// The colours of the runs of `curves`, in order (matplotlib's first four).
const RUN_COLOURS: [plotters::style::RGBColor; 4] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(44, 160, 44),
    plotters::style::RGBColor(214, 39, 40),
];

/// A `/trainer/progress` publisher callback, `[episode, return, success_rate, epsilon]`,
/// sending at most `rate_hz` messages per second of wall time.
fn throttled_progress<'a>(
    node: &'a NodeRuntime<TrainerParams>,
    publisher: &'a Pub<Float64MultiArray>,
    rate_hz: f64,
) -> impl FnMut(u64, f64, f64, f64) + 'a {
    let min_gap = std::time::Duration::from_secs_f64(1.0 / rate_hz);
    let mut last = None::<std::time::Instant>;
    move |episode, ret, success, eps| {
        if last.is_none_or(|t| t.elapsed() >= min_gap) {
            last = Some(std::time::Instant::now());
            let msg = Float64MultiArray::vector(
                "episode,return,success_rate,epsilon",
                vec![episode as f64, ret, success, eps],
            );
            if let Err(e) = publisher.publish(msg) {
                node.logger().warn(e);
            }
        }
    }
}

/// The progress of a run: each episode's row appended to the episode log, if there is one
/// (its clock started now), then `/trainer/progress` at most `rate_hz` times a second.
fn logged<'a>(
    log: &'a mut Option<EpisodeLog>,
    node: &'a NodeRuntime<TrainerParams>,
    publisher: &'a Pub<Float64MultiArray>,
    rate_hz: f64,
) -> impl FnMut(u64, f64, f64, f64) + 'a {
    if let Some(l) = log.as_mut() {
        l.start_clock();
    }
    let mut progress = throttled_progress(node, publisher, rate_hz);
    move |episode, ret, success, eps| {
        if let Some(l) = log.as_mut() {
            l.push(episode, ret, success);
        }
        progress(episode, ret, success, eps);
    }
}

/// `evaluate`'s own flags: at least one episode, a grid the policy format allows and an
/// obstacle share that leaves room for a start and a goal (a full arena never yields one).
fn check_evaluate_flags(episodes: u64, grid: Option<usize>, occupied_fraction: f64) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes 0: expected at least 1 episode");
    }
    if let Some(g) = grid.filter(|g| !(2..=grid_policy::MAX_GRID_CELLS).contains(g)) {
        bail!(
            "--grid {g}: expected 2 to {} cells per side",
            grid_policy::MAX_GRID_CELLS
        );
    }
    if !(0.0..=MAX_OCCUPIED_FRACTION).contains(&occupied_fraction) {
        bail!(
            "--occupied-fraction {occupied_fraction}: expected a number in [0, {MAX_OCCUPIED_FRACTION}]"
        );
    }
    Ok(())
}

/// The largest share of obstacle cells `evaluate` draws maps with.
const MAX_OCCUPIED_FRACTION: f64 = 0.9;

/// Ctrl-C (SIGINT, SIGTERM) ends a long run at once with status 130 and one line saying
/// what was given up: a half-trained table is not a policy worth writing, and the loops of
/// training, evaluation and the solvers do not look up. Only while the returned guard
/// lives: the node runtime also asks `stop` for a stop when a node is dropped at the end of
/// a run, which is not an interruption.
fn exit_on_stop(stop: node_runtime::Shutdown, what: &'static str) -> StillRunning {
    let active = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let flag = std::sync::Arc::clone(&active);
    let watcher = std::thread::Builder::new()
        .name("ctrl-c".into())
        .spawn(move || {
            node_runtime::smol::block_on(stop.wait());
            if flag.load(std::sync::atomic::Ordering::SeqCst) {
                eprintln!("q_trainer: interrupted: {what}");
                std::process::exit(130);
            }
        });
    if let Err(e) = watcher {
        eprintln!("q_trainer: warning: no Ctrl-C watcher ({e}): the run stops only at its end");
    }
    StillRunning(active, None)
}

/// [`exit_on_stop`] for the commands that are no node (`solve`, `evaluate`): their own
/// SIGINT/SIGTERM handlers, which also replace an ignored SIGINT (a non-interactive shell
/// starts `cmd &` with SIGINT ignored: issue 15, finding 6).
fn exit_on_signal(what: &'static str) -> Result<StillRunning> {
    let stop = node_runtime::Shutdown::new();
    let hooks = stop
        .install_signal_handlers()
        .context("installing the SIGINT/SIGTERM handlers")?;
    let mut running = exit_on_stop(stop, what);
    running.1 = Some(hooks);
    Ok(running)
}

/// While it lives, a stop request ends the process (see [`exit_on_stop`]).
struct StillRunning(
    std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// The command's own signal handlers, if it installed them (unhooked with it).
    Option<node_runtime::SignalHooks>,
);

impl Drop for StillRunning {
    fn drop(&mut self) {
        self.0.store(false, std::sync::atomic::Ordering::SeqCst);
    }
}

/// A parameter's text as one of clap's value enums (already validated by the params).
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

/// `/trainer/progress` (`[episode, return, success_rate, epsilon]`, reliable, depth 10).
fn progress_publisher(node: &mut NodeRuntime<TrainerParams>) -> Result<Pub<Float64MultiArray>> {
    node.publisher::<Float64MultiArray>("trainer/progress", qos::reliable(10))
        .map_err(anyhow::Error::msg)
}

/// The arm parameters `--arm-params` names (the built-in defaults if it is the default
/// file and missing).
fn arm_params(p: &TrainerParams) -> Result<arm::ArmParams> {
    Ok(arm::ArmParams::from_file_or_defaults(&p.arm_params)?)
}

/// The terminal's progress bar of an online run (none when stderr is not a terminal).
struct Bar(Option<indicatif::ProgressBar>);

impl Bar {
    /// Episode `ep` (from 0) ended with `ret`, last-100 success `ok`.
    fn show(&self, ep: u64, ret: f64, ok: f64) {
        if let Some(b) = &self.0 {
            b.set_position(ep + 1);
            b.set_message(format!("success {:.0}% return {ret:.1}", 100.0 * ok));
        }
    }

    fn finish(self) {
        if let Some(b) = self.0 {
            b.finish_and_clear();
        }
    }
}

/// A bar of `budget` episodes (a spinner without one).
fn progress_bar(budget: Option<u64>) -> Bar {
    Bar(std::io::stderr().is_terminal().then(|| {
        let b = match budget {
            Some(n) => indicatif::ProgressBar::new(n),
            None => indicatif::ProgressBar::new_spinner(),
        };
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} episodes {msg} [{elapsed_precise}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    }))
}

/// `train --task arm --online`: learns through the sim's `/arm/*` topics, writes the
/// policy, logs the figures.
fn online_arm_train(
    node: &mut NodeRuntime<TrainerParams>,
    (run, learner): (OnlineArm, arm::Learner),
    out: &std::path::Path,
    plot: Option<&std::path::Path>,
    mut episode_log: Option<EpisodeLog>,
) -> Result<()> {
    let config = learner.config().clone();
    node.logger().info(format!(
        "learning the arm ({}) online: {} episodes through the sim's /arm topics, seed {}{}",
        run.goal.as_str(),
        config.episodes,
        run.seed,
        run.init_file
            .as_ref()
            .map(|f| format!(", from {}", f.display()))
            .unwrap_or_default()
    ));
    let link = q_trainer::online_arm::connect(node)?;
    let progress = progress_publisher(node)?;
    let mut publish = logged(&mut episode_log, node, &progress, run.progress_rate_hz);
    let bar = progress_bar(Some(u64::from(config.episodes)));
    let (result, s) = q_trainer::online_arm::train_online(node, &link, learner, &mut |p| {
        let ep = u64::from(p.episode);
        publish(ep, p.episode_return, p.success_rate, p.epsilon);
        bar.show(ep, p.episode_return, p.success_rate);
    })?;
    bar.finish();
    result.policy.save(out)?;
    drop(publish);
    if let Some(log) = episode_log {
        log.finish()?;
    }
    if let Some(path) = plot {
        q_trainer::arm_task::write_arm_curve(path, &result.wins, run.goal, ", online")?;
    }
    if s.late_contacts > 0 {
        node.logger().warn(format!(
            "{} decisions were taken with the arm already touching (its /arm/contact came after the joint states): this run differs from the model's",
            s.late_contacts
        ));
    }
    node.logger().info(format!(
        "trained arm ({}) online in {:.1} s: {} episodes, {} decisions ({:.0} decisions/s), last-100 success {:.0} %; wrote {}",
        run.goal.as_str(),
        s.wall_time_s,
        s.episodes,
        s.decisions,
        s.decisions as f64 / s.wall_time_s.max(1e-9),
        100.0 * s.success_rate,
        out.display()
    ));
    Ok(())
}

/// What `train --task arm --online` learns.
struct OnlineArm {
    goal: arm::Goal,
    seed: u64,
    init_file: Option<PathBuf>,
    progress_rate_hz: f64,
}

/// `train --task arm --online`'s run and learner from the merged parameters `p`, the
/// `--episodes` flag (only the flag counts online; 0 = the default), `--planning` and
/// `--init`: everything that can refuse the run, so that it is refused before the DDS
/// participant starts.
fn prepare_online_arm(
    p: &TrainerParams,
    episodes_flag: Option<u64>,
    planning: u32,
    init: Option<&std::path::Path>,
) -> Result<(OnlineArm, arm::Learner)> {
    if planning > 0 {
        bail!(
            "--planning is for tasks 1 and 2 (a model of the grid's moves); the arm's state is continuous"
        );
    }
    let goal = arm::Goal::from(p.goal);
    let params = arm_params(p)?;
    let episodes = episodes_flag
        .filter(|e| *e > 0)
        .map(|e| u32::try_from(e).unwrap_or(u32::MAX));
    let config = q_trainer::arm_task::arm_train_config(goal, episodes);
    let seed = p.seed as u64;
    let learner = match init {
        None => arm::Learner::new(&params, &config, seed)?,
        Some(f) => {
            let policy =
                arm::ArmPolicy::load(f).with_context(|| format!("--init {}", f.display()))?;
            arm::Learner::from_policy(&policy, &params, &config, seed)
                .with_context(|| format!("--init {} refused", f.display()))?
        }
    };
    let run = OnlineArm {
        goal,
        seed,
        init_file: init.map(std::path::Path::to_path_buf),
        progress_rate_hz: p.progress_rate_hz,
    };
    Ok((run, learner))
}

/// What `train --task task3 --online` learns with.
struct OnlineTask3 {
    learner: q_trainer::online_task3::Task3Learner,
    executor: policy_executor::Params,
    init_file: Option<PathBuf>,
}

/// Episodes of `train --task task3 --online` without `--episodes`.
const TASK3_ONLINE_EPISODES: u64 = 100;
/// The executor's file the online task-3 run drives with (learn.sh runs from the root).
const EXECUTOR_PARAMS_FILE: &str = "params/policy_executor.yaml";
/// A goal not reached in this much sim time ends its episode as a failure [s] (as
/// `executor_eval`'s default `--goal-timeout-s`).
const TASK3_GOAL_TIMEOUT_S: f64 = 120.0;
/// Occupied share of the training maps: the model's (`train --task task3`).
const TASK3_OCCUPIED_FRACTION: f64 = 0.2;

/// `train --task task3 --online`'s learner and executor parameters from the merged
/// parameters `p`, `--episodes` (default [`TASK3_ONLINE_EPISODES`]), `--epsilon`,
/// `--planning` and `--init`: everything that can refuse the run, before the DDS
/// participant starts. ε is the `--epsilon` schedule if given (only the flag: the params
/// file's is the model's); otherwise, from `--init`, the model's last ε (0.05: fine-tuning
/// goes on where its schedule ended), from zero 1 → 0.05 over half the episodes.
fn prepare_online_task3(
    p: &TrainerParams,
    episodes_flag: Option<u64>,
    epsilon_flag: Option<&str>,
    planning: u32,
    init: Option<&std::path::Path>,
) -> Result<OnlineTask3> {
    if planning > 0 {
        bail!(
            "--planning is for tasks 1 and 2 (a model of the grid's moves), not task 3's options"
        );
    }
    let episodes = episodes_flag
        .filter(|e| *e > 0)
        .unwrap_or(TASK3_ONLINE_EPISODES);
    let init_policy = init
        .map(|f| Policy::load(f).with_context(|| format!("--init {}", f.display())))
        .transpose()?;
    // Online, only the flag counts (the params file's schedule is the model's).
    let epsilon = if let Some(e) = epsilon_flag {
        e.parse::<EpsilonSchedule>()?
    } else if init_policy.is_some() {
        EpsilonSchedule::Constant(0.05)
    } else {
        EpsilonSchedule::Linear {
            start: 1.0,
            end: 0.05,
            episodes: episodes / 2,
        }
    };
    let size = p.grid as usize;
    let cfg = q_trainer::online_task3::Task3Config {
        episodes,
        size,
        cell_size_m: p.cell_size_m,
        occupied_fraction: TASK3_OCCUPIED_FRACTION,
        epsilon,
        seed: p.seed as u64,
    };
    let learner = q_trainer::online_task3::Task3Learner::new(cfg, init_policy.as_ref())
        .with_context(|| match init {
            Some(f) => format!("--init {} refused", f.display()),
            None => "task 3 online".to_string(),
        })?;
    let executor = q_trainer::online_task3::executor_params(
        std::path::Path::new(EXECUTOR_PARAMS_FILE),
        size,
        TASK3_GOAL_TIMEOUT_S,
    )?;
    if (executor.cell_size_m - p.cell_size_m).abs() > 1e-9 {
        bail!(
            "{EXECUTOR_PARAMS_FILE} has cell_size_m {} m, the run {} m: give --cell-size-m {}",
            executor.cell_size_m,
            p.cell_size_m,
            executor.cell_size_m
        );
    }
    Ok(OnlineTask3 {
        learner,
        executor,
        init_file: init.map(std::path::Path::to_path_buf),
    })
}

/// `train --task task3 --online`: learns by driving the executor's loop on random maps put
/// into the sim, writes the policy, logs the figures.
fn online_task3_train(
    node: &mut NodeRuntime<TrainerParams>,
    run: OnlineTask3,
    out: &std::path::Path,
    progress_rate_hz: f64,
    mut episode_log: Option<EpisodeLog>,
) -> Result<()> {
    let c = run.learner.config().clone();
    node.logger().info(format!(
        "learning task 3 (options) online: {} episodes on random {}×{} maps ({:.0} % occupied) put into the sim, seed {}{}; the executor with {EXECUTOR_PARAMS_FILE}",
        c.episodes,
        c.size,
        c.size,
        100.0 * c.occupied_fraction,
        c.seed,
        run.init_file
            .as_ref()
            .map(|f| format!(", from {}", f.display()))
            .unwrap_or_default()
    ));
    let wires = q_trainer::online_task3::Task3Wires::new(node)?;
    let progress = progress_publisher(node)?;
    let mut publish = logged(&mut episode_log, node, &progress, progress_rate_hz);
    let bar = progress_bar(Some(c.episodes));
    let (policy, s) = q_trainer::online_task3::train_online(
        node,
        &wires,
        run.learner,
        run.executor,
        &mut |p, learner| {
            let ok = learner.success_rate();
            publish(p.episode, p.episode_return, ok, p.epsilon);
            bar.show(p.episode, p.episode_return, ok);
        },
    )?;
    bar.finish();
    policy.save(out)?;
    drop(publish);
    if let Some(log) = episode_log {
        log.finish()?;
    }
    let reached = s.outcomes.iter().filter(|(r, _)| *r).count();
    node.logger().info(format!(
        "trained task 3 (options) online in {:.1} s ({:.1} s of sim time): {} episodes, {} reached, {} option decisions, last-100 success {:.0} %; wrote {}",
        s.wall_time_s,
        s.sim_time_s,
        s.episodes,
        reached,
        s.decisions,
        100.0 * s.success_rate,
        out.display()
    ));
    Ok(())
}

/// `train --online`: learns through DDS, writes the policy, logs the figures.
fn online_train(
    node: &mut NodeRuntime<TrainerParams>,
    run: q_trainer::online_dds::OnlineRun,
    out: &std::path::Path,
    progress_rate_hz: f64,
    mut episode_log: Option<EpisodeLog>,
) -> Result<()> {
    let task = run.task;
    let budget = run.episodes;
    let session = q_trainer::online_dds::prepare(node, run)?;
    let progress = progress_publisher(node)?;
    let mut publish = logged(&mut episode_log, node, &progress, progress_rate_hz);
    let bar = progress_bar(budget);
    let (policy, s) = session.run(node, &mut |ep, ret, ok, eps| {
        publish(ep, ret, ok, eps);
        bar.show(ep, ret, ok);
    })?;
    bar.finish();
    policy.save(out)?;
    drop(publish);
    if let Some(log) = episode_log {
        log.finish()?;
    }
    node.logger().info(format!(
        "trained {} online in {:.1} s: {} episodes, {} moves ({} ended in a contact, {} of them grazes of a legal move; {:.1} moves/s), last-100 success {:.0} %, converged {}; wrote {}",
        task.name(),
        s.wall_time_s,
        s.episodes,
        s.counts.moves,
        s.counts.bumps,
        s.counts.grazes,
        s.counts.moves as f64 / s.wall_time_s.max(1e-9),
        100.0 * s.success_rate,
        match (&s.not_converged, s.converged_at) {
            (None, Some((e, m, t))) => format!("after {e} episodes, {m} moves, {t:.1} s"),
            (Some(why), _) => format!("no ({why})"),
            (None, None) => "no".to_string(),
        },
        out.display()
    ));
    Ok(())
}

fn main() {
    // One line naming what failed, and a non-zero exit (no backtrace for a user's mistake).
    if let Err(e) = run() {
        eprintln!("q_trainer: error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    // ROS arguments (`--ros-args …`) are the node runtime's; clap sees the rest.
    let own = match RosArgs::parse(std::env::args()) {
        Ok(a) => a.own,
        Err(e) => {
            eprintln!("q_trainer: error: {e}");
            std::process::exit(2);
        }
    };
    match Cli::parse_from(own).command {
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
                epsilon: epsilon.map(|e| e.parse::<EpsilonSchedule>()).transpose()?,
                episodes,
                max_steps,
                seed,
                tolerance,
                simulations,
                horizon,
                exploration,
            };
            let _solving = exit_on_signal("solve stopped, nothing printed")?;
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
            flags,
            online,
            init,
            planning,
        } => {
            // The trainer is a ROS node while it trains: params from --ros-args, progress
            // on /trainer/progress.
            // A flag is checked before the DDS participant exists (as the recorder does): a
            // refusal is the one line of the run, with no discovery warning beside it.
            let mut online_arm = None;
            let mut online_task3 = None;
            if let Ok((.., params)) =
                node_runtime::configure::<TrainerParams>("q_trainer", std::env::args().collect())
            {
                let p = flags.over(&params)?;
                if online && p.task == TrainTask::Arm {
                    online_arm = Some(prepare_online_arm(
                        &p,
                        flags.episodes.map(|e| e as u64),
                        planning,
                        init.as_deref(),
                    )?);
                }
                if online && p.task == TrainTask::Task3 && p.state == TrainState::Options {
                    online_task3 = Some(prepare_online_task3(
                        &p,
                        flags.episodes.map(|e| e as u64),
                        flags.epsilon.as_deref(),
                        planning,
                        init.as_deref(),
                    )?);
                }
            }
            let mut node = NodeRuntime::<TrainerParams>::from_env("q_trainer");
            // Declared after the node, so dropped before it.
            let _training = exit_on_stop(
                node.shutdown().clone(),
                "training stopped, no policy written",
            );
            let p = flags.over(&node.params())?;
            let grid = p.grid as usize;
            let nonempty = |s: &str| (!s.is_empty()).then(|| s.to_owned());
            let map = nonempty(&p.map).map(PathBuf::from);
            let goal_cell = nonempty(&p.goal_cell);
            // Online, only the flag counts: the params file's budget is the model's (200 000
            // episodes); without the flag an online task-1/2 run stops when it has converged
            // (the arm runs its default 30 000 episodes).
            let online_episodes = flags.episodes.map(|e| e as u64);
            let episodes = (p.episodes > 0).then_some(p.episodes as u64);
            let step_max = (p.step_max > 0).then_some(p.step_max as u64);
            let epsilon = nonempty(&p.epsilon);
            let Some(out) = nonempty(&p.out).map(PathBuf::from) else {
                bail!("no output file: give --out FILE (or the `out` parameter)");
            };
            let plot = nonempty(&p.plot).map(PathBuf::from);
            // Opened before training, so a path that cannot be written stops it first.
            let mut episode_log = nonempty(&p.episode_log)
                .map(|f| EpisodeLog::create(std::path::Path::new(&f)))
                .transpose()?;
            let task = match (p.task, p.state) {
                (TrainTask::Task1, _) => Task::Task1,
                (TrainTask::Task2, _) => Task::Task2,
                (TrainTask::Task3, TrainState::Report) => Task::Task3,
                (TrainTask::Task3, TrainState::Options) => Task::Task3Options,
                (TrainTask::Arm, _) => {
                    // The arm (seed 001): tile-coded Q-learning from the `arm` crate.
                    let goal_text = format!("{:?}", p.goal).to_lowercase();
                    let goal = arm::Goal::from(p.goal);
                    if online {
                        let prepared = match online_arm.take() {
                            Some(prepared) => prepared,
                            None => {
                                prepare_online_arm(&p, online_episodes, planning, init.as_deref())?
                            }
                        };
                        return online_arm_train(
                            &mut node,
                            prepared,
                            &out,
                            plot.as_deref(),
                            episode_log,
                        );
                    }
                    let params = arm_params(&p)?;
                    let progress = progress_publisher(&mut node)?;
                    let mut publish =
                        logged(&mut episode_log, &node, &progress, p.progress_rate_hz);
                    let episodes = episodes.map(|e| u32::try_from(e).unwrap_or(u32::MAX));
                    let summary = q_trainer::arm_task::train_arm(
                        &params,
                        goal,
                        episodes,
                        p.seed as u64,
                        &out,
                        plot.as_deref(),
                        &mut publish,
                    )?;
                    drop(publish);
                    if let Some(log) = episode_log {
                        log.finish()?;
                    }
                    node.logger().info(format!(
                        "trained arm ({goal_text}) in {:.2} s: {} episodes, {} steps, last-100 success {:.0} %; wrote {}",
                        summary.wall_time_s,
                        summary.episodes,
                        summary.steps,
                        100.0 * summary.final_success_rate,
                        out.display()
                    ));
                    return Ok(());
                }
            };
            let mut cfg = TrainConfig::report_defaults(task);
            cfg.rows = grid;
            cfg.cols = grid;
            cfg.cell_size_m = p.cell_size_m;
            cfg.seed = p.seed as u64;
            cfg.gamma = p.gamma;
            cfg.alpha = p.alpha;
            cfg.threads = p.threads as usize;
            cfg.stop_when_converged = p.until_converged;
            cfg.expected_obstacles = p.expected_obstacles;
            cfg.step_max = step_max.unwrap_or(4 * grid as u64);
            cfg.mode = p.mode.into();
            if let Some(e) = episodes {
                cfg.episodes = e;
            }
            cfg.epsilon = match epsilon {
                Some(e) => e.parse::<EpsilonSchedule>()?,
                None => EpsilonSchedule::Linear {
                    start: 1.0,
                    end: 0.05,
                    episodes: cfg.episodes / 2,
                },
            };
            if task == Task::Task2 {
                let m = load_map(map.as_ref(), p.cell_size_m)?;
                cfg.rows = m.rows();
                cfg.cols = m.cols();
                cfg.cell_size_m = m.cell_size_m();
                cfg.map = Some(m);
                cfg.goal = goal_cell.as_deref().map(parse_cell).transpose()?;
            }
            if online && task == Task::Task3Options {
                let prepared = match online_task3.take() {
                    Some(prepared) => prepared,
                    None => prepare_online_task3(
                        &p,
                        online_episodes,
                        flags.epsilon.as_deref(),
                        planning,
                        init.as_deref(),
                    )?,
                };
                return online_task3_train(
                    &mut node,
                    prepared,
                    &out,
                    p.progress_rate_hz,
                    episode_log,
                );
            }
            if online {
                let run = q_trainer::online_dds::OnlineRun {
                    task,
                    goal: (task == Task::Task2)
                        .then(|| cfg.goal.unwrap_or(q_trainer::tasks::TASK2_GOAL)),
                    expected_map: cfg.map.clone(),
                    episodes: online_episodes,
                    until_converged: cfg.stop_when_converged,
                    gamma: cfg.gamma,
                    step_max,
                    seed: cfg.seed,
                    // Online, only the flag counts (the params file's α is the model's).
                    step_size: flags.alpha.map_or(
                        q_trainer::online::StepSize::SampleAverage,
                        q_trainer::online::StepSize::Constant,
                    ),
                    planning,
                    init: init
                        .map(|f| {
                            Policy::load(&f).with_context(|| format!("--init {}", f.display()))
                        })
                        .transpose()?,
                };
                return online_train(&mut node, run, &out, p.progress_rate_hz, episode_log);
            }
            let progress = progress_publisher(&mut node)?;
            let mut publish = logged(&mut episode_log, &node, &progress, p.progress_rate_hz);
            let outcome =
                cli::train_with_progress(&cfg, std::io::stderr().is_terminal(), &mut publish)?;
            outcome.policy.save(&out)?;
            drop(publish);
            if let Some(log) = episode_log {
                log.finish()?;
            }
            node.logger().info(format!(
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
            ));
            if let Some(p) = plot {
                let map = cfg
                    .map
                    .clone()
                    .unwrap_or_else(|| GridMap::empty(cfg.rows, cfg.cols, cfg.cell_size_m));
                let written = q_trainer::plot::plot_training(&p, &outcome, &map)?;
                for w in written {
                    node.logger().info(format!("wrote {}", w.display()));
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
            check_evaluate_flags(episodes, grid, occupied_fraction)?;
            let _evaluating = exit_on_signal("evaluation stopped, no figures printed")?;
            let mut rows: Vec<EvalResult> = Vec::new();
            let mut arm_docs = Vec::new();
            for p in &policy {
                if q_trainer::arm_task::is_arm_policy(p) {
                    let episodes = u32::try_from(episodes).unwrap_or(u32::MAX);
                    let doc = q_trainer::arm_task::evaluate_arm(p, episodes, seed)
                        .with_context(|| format!("evaluating {}", p.display()))?;
                    arm_docs.push((p.display().to_string(), doc));
                    continue;
                }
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
                let mut docs: Vec<serde_json::Value> = rows
                    .iter()
                    .map(|r| serde_json::to_value(cli::eval_json(r)))
                    .collect::<Result<_, _>>()?;
                docs.extend(arm_docs.into_iter().map(|(_, d)| d));
                let text = match docs.as_slice() {
                    [one] => serde_json::to_string_pretty(one)?,
                    many => serde_json::to_string_pretty(many)?,
                };
                println!("{text}");
            } else {
                if !rows.is_empty() {
                    print!("{}", results_table(&rows));
                }
                for (name, d) in &arm_docs {
                    println!(
                        "{name}: arm, {} episodes, success rate {:.3}, collision rate {:.3}",
                        d["episodes"], d["success_rate"], d["collision_rate"]
                    );
                }
            }
        }
        Command::Curves { runs, title, out } => {
            if runs.len() > RUN_COLOURS.len() {
                bail!(
                    "{} runs: at most {} fit one plot",
                    runs.len(),
                    RUN_COLOURS.len()
                );
            }
            let logs = runs
                .iter()
                .map(|(_, f)| read_episode_log(f))
                .collect::<Result<Vec<_>, _>>()?;
            let points: Vec<Vec<pioneer_plot::runs::RunPoint>> = logs
                .into_iter()
                .map(|rows| rows.into_iter().map(Into::into).collect())
                .collect();
            let drawn: Vec<pioneer_plot::runs::Run<'_>> = runs
                .iter()
                .zip(&points)
                .zip(RUN_COLOURS)
                .map(|(((label, _), points), color)| pioneer_plot::runs::Run {
                    label,
                    color,
                    points,
                })
                .collect();
            pioneer_plot::runs::write_runs(&out, &drawn, &title, 1000, 800)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            for ((label, f), p) in runs.iter().zip(&points) {
                let last = p.last().map_or(0.0, |p| p.wall_s);
                println!(
                    "{label}: {} episodes in {last:.3} s ({})",
                    p.len(),
                    f.display()
                );
            }
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}
