//! Tile-coded Q-learning vs the draft's DQN (experience replay + fixed Q-targets) on the same
//! arm, goals, seeds and evaluation placements.
//!
//! `cargo run --release -p arm --example compare_dqn [-- --dqn-episodes N] [--goal any|gripper]`

use std::time::Instant;

use arm::dqn::{DqnConfig, evaluate_dqn, train_dqn};
use arm::{ArmParams, Goal, TrainConfig, evaluate, train};

/// Training seed (as train_eval).
const TRAIN_SEED: u64 = 2019;
/// Evaluation placements (as train_eval).
const EVAL_SEED: u64 = 141;
/// Evaluation episodes from the first.
const EVAL_EPISODES: u32 = 100;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut dqn_episodes: Option<u32> = None;
    let mut goals = vec![Goal::Any, Goal::Gripper];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--dqn-episodes" => dqn_episodes = Some(args.next().ok_or("needs N")?.parse()?),
            "--goal" => goals = vec![args.next().ok_or("needs any|gripper")?.parse()?],
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let params = ArmParams::default();
    println!(
        "| method | goal | train seed | train episodes | train steps | train s | eval episodes | accuracy | ground | link | timeout |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for goal in goals {
        let config = TrainConfig::new(goal);
        let start = Instant::now();
        let tc = train(&params, &config, TRAIN_SEED, |_| {})?;
        let secs = start.elapsed().as_secs_f64();
        let report = evaluate(&tc.policy, EVAL_EPISODES, EVAL_SEED)?;
        println!(
            "| tile-coded Q-learning | {} | {TRAIN_SEED} | {} | {} | {secs:.1} | {EVAL_EPISODES} | {:.0} % | {} | {} | {} |",
            goal.as_str(),
            config.episodes,
            tc.steps,
            report.accuracy * 100.0,
            report.ground,
            report.link_touch,
            report.timeout
        );
        for double in [false, true] {
            let mut dqn = DqnConfig::new(goal);
            dqn.double = double;
            if let Some(n) = dqn_episodes {
                dqn.episodes = n;
                dqn.epsilon_decay_episodes = n * 2 / 3;
            }
            let start = Instant::now();
            let d = train_dqn(&params, &dqn, TRAIN_SEED)?;
            let secs = start.elapsed().as_secs_f64();
            let dr = evaluate_dqn(&d.network, &params, dqn.env, EVAL_EPISODES, EVAL_SEED)?;
            println!(
                "| {} (MLP {h}-{h}, replay {}, target every {} steps) | {} | {TRAIN_SEED} | {} | {} | {secs:.1} | {EVAL_EPISODES} | {:.0} % | {} | {} | {} |",
                if double { "double DQN" } else { "DQN" },
                dqn.replay_capacity,
                dqn.target_update_steps,
                goal.as_str(),
                dqn.episodes,
                d.steps,
                dr.accuracy * 100.0,
                dr.ground,
                dr.link_touch,
                dr.timeout,
                h = dqn.hidden
            );
        }
    }
    Ok(())
}
