//! Trains both goals of seed 001 (any part, gripper only) with fixed named seeds, evaluates
//! each greedy policy over 100 fresh episodes (object randomised along the reach), prints the
//! figures and writes the learning curves (accuracy per 10 training episodes).
//!
//! `cargo run --release -p arm --example train_eval [-- --out-dir DIR] [--episodes N]
//! [--goal any|gripper] [--train-seed S] [--eval-episodes N]
//! [--with-lecture-reward] [--params FILE]` (the last adds rows trained on seed 000's reaching reward).

use std::path::PathBuf;
use std::time::Instant;

use arm::{ArmParams, Goal, RewardConfig, TrainConfig, evaluate, train};
use pioneer_plot::curves::{Curve, CurveText, write_labelled_learning_curves};
use plotters::style::{BLUE, RED};

/// Training seed of both goals (fixed, so the figures in README can be reproduced).
const TRAIN_SEED: u64 = 2019;
/// Evaluation seed: object placements never seen in training.
const EVAL_SEED: u64 = 141;
/// Evaluation episodes, counted from the first (the course project's accuracy).
const EVAL_EPISODES: u32 = 100;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut out_dir = PathBuf::from("target/arm");
    let mut episodes: Option<u32> = None;
    let mut goals = vec![Goal::Any, Goal::Gripper];
    let mut train_seed = TRAIN_SEED;
    let mut eval_episodes = EVAL_EPISODES;
    let mut rewards = vec![("draft", RewardConfig::draft())];
    let mut params = ArmParams::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out-dir" => out_dir = PathBuf::from(args.next().ok_or("--out-dir needs a path")?),
            "--episodes" => episodes = Some(args.next().ok_or("--episodes needs N")?.parse()?),
            "--train-seed" => train_seed = args.next().ok_or("--train-seed needs S")?.parse()?,
            "--eval-episodes" => {
                eval_episodes = args.next().ok_or("--eval-episodes needs N")?.parse()?;
            }
            "--params" => {
                params = ArmParams::from_file(std::path::Path::new(
                    &args
                        .next()
                        .ok_or("--params needs a params/arm.yaml-style file")?,
                ))?;
            }
            "--with-lecture-reward" => rewards.push(("lecture", RewardConfig::lecture())),
            "--goal" => goals = vec![args.next().ok_or("--goal needs any|gripper")?.parse()?],
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    std::fs::create_dir_all(&out_dir)?;
    println!(
        "arm: reach {:.2} m, object r {:.2} m h {:.2} m at distance U[{:.2}, {:.2}] m, bearing U[{:.2}, {:.2}] rad",
        params.reach_m(),
        params.object_radius_m,
        params.object_height_m,
        params.object_distance_min_m,
        params.object_distance_max_m,
        params.object_bearing_min_rad,
        params.object_bearing_max_rad
    );
    println!(
        "| goal | reward | train seed | train episodes | train steps | train s | eval seed | eval episodes | wins | accuracy | ground | link | timeout |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let mut curves = Vec::new();
    for (reward_name, reward) in rewards {
        for goal in goals.iter().copied() {
            let mut config = TrainConfig::new(goal);
            config.env.reward = reward;
            if let Some(n) = episodes {
                config.episodes = n;
                config.epsilon_decay_episodes = config.epsilon_decay_episodes.min(n);
            }
            let start = Instant::now();
            let result = train(&params, &config, train_seed, |_| {})?;
            let seconds = start.elapsed().as_secs_f64();
            let report = evaluate(&result.policy, eval_episodes, EVAL_SEED)?;
            println!(
                "| {} | {reward_name} | {train_seed} | {} | {} | {seconds:.1} | {EVAL_SEED} | {} | {} | {:.0} % | {} | {} | {} |",
                goal.as_str(),
                config.episodes,
                result.steps,
                report.episodes,
                report.wins,
                report.accuracy * 100.0,
                report.ground,
                report.link_touch,
                report.timeout
            );
            if reward_name == "draft" {
                let path = out_dir.join(format!("arm_policy_{}.json", goal.as_str()));
                result.policy.save(&path)?;
                let start = Instant::now();
                let reloaded = arm::ArmPolicy::load(&path)?;
                let load_s = start.elapsed().as_secs_f64();
                let again = evaluate(&reloaded, eval_episodes, EVAL_SEED)?;
                for latency_ticks in [1, 2, 5] {
                    let runs = arm::nodeloop::run_node_loop(
                        &reloaded,
                        eval_episodes,
                        EVAL_SEED,
                        latency_ticks,
                    )?;
                    let wins = runs.iter().filter(|(o, _)| *o == arm::Outcome::Win).count();
                    let tick_ms = config.env.action_period_s / f64::from(config.env.substeps) * 1e3;
                    println!(
                        "  node loop, command {latency_ticks} sim tick(s) late ({:.0} ms): {wins}/{} wins",
                        f64::from(latency_ticks) * tick_ms,
                        runs.len()
                    );
                }
                println!(
                    "  policy file {} ({:.1} MB), reloaded in {load_s:.2} s, same evaluation: {}",
                    path.display(),
                    std::fs::metadata(&path)?.len() as f64 / 1e6,
                    again == report
                );
                curves.push((goal, result.wins));
            }
        }
    }
    let png = out_dir.join("arm_learning_curves.png");
    let drawn: Vec<Curve<'_>> = curves
        .iter()
        .map(|(goal, wins)| Curve {
            wins,
            color: if *goal == Goal::Any { BLUE } else { RED },
        })
        .collect();
    let labels: Vec<&str> = curves
        .iter()
        .map(|(goal, _)| {
            if *goal == Goal::Any {
                "touch with any part"
            } else {
                "touch with the gripper"
            }
        })
        .collect();
    let text = CurveText {
        title: "Arm learning curves: training accuracy",
        labels: &labels,
    };
    write_labelled_learning_curves(&png, &drawn, &text, 10, 900, 400)?;
    println!(
        "learning curves (accuracy per 10 training episodes; blue any part, red gripper): {}",
        png.display()
    );
    Ok(())
}
