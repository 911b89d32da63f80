//! `cargo bench -p q_trainer`: Q-updates per second of the seed-faithful loop on task 2
//! (10 × 10, one thread) and wall time to a converged policy (greedy success from every
//! start) for task 2 at 10 × 10 and task 3 at 10 × 10 and 100 × 100 (two threads).

use std::time::Instant;

use grid_policy::Task;
use gridmap::GridMap;
use q_trainer::detmodel::faithful_episode;
use q_trainer::tasks::{self, TASK2_GOAL, TASK2_MAP};
use q_trainer::train::{LearnMode, TrainConfig, train};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn updates_per_second() -> anyhow::Result<()> {
    let map = GridMap::from_ascii(&TASK2_MAP, 0.5)?;
    let t = tasks::task2(&map, TASK2_GOAL)?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut q = vec![[0.0f64; 8]; t.n_states()];
    // Warm up, then time whole trainings from a zero table (learning and exploiting
    // phases both counted), 20 000 episodes each, for at least 2 s.
    let mut updates = 0u64;
    let started = Instant::now();
    let mut runs = 0;
    while started.elapsed().as_secs_f64() < 2.0 {
        q.iter_mut().for_each(|r| *r = [0.0; 8]);
        for _ in 0..20_000 {
            let s = t.draw_start(&mut rng);
            updates += faithful_episode(&mut q, &t, s, 0.95, 40).updates;
        }
        runs += 1;
    }
    let secs = started.elapsed().as_secs_f64();
    println!(
        "task2 10x10 seed-faithful, 1 thread: {:.1} M Q-updates/s ({updates} updates in {secs:.2} s, {runs} trainings of 20000 episodes)",
        updates as f64 / secs / 1e6
    );
    Ok(())
}

fn time_to_converge(label: &str, mut cfg: TrainConfig) -> anyhow::Result<()> {
    cfg.stop_when_converged = true;
    let started = Instant::now();
    let out = train(&cfg, &mut |_, _, _, _| {})?;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    match out.converged_at {
        Some(e) => println!(
            "{label}: converged after {e} episodes, {} Q-updates, {ms:.2} ms",
            out.q_updates
        ),
        None => println!(
            "{label}: NOT converged within {} episodes ({ms:.2} ms)",
            cfg.episodes
        ),
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    updates_per_second()?;
    let mut t2 = TrainConfig::report_defaults(Task::Task2);
    t2.map = Some(GridMap::from_ascii(&TASK2_MAP, 0.5)?);
    t2.step_max = 40;
    time_to_converge("task2 10x10 seed-faithful", t2)?;
    let mut t3 = TrainConfig::report_defaults(Task::Task3);
    t3.step_max = 40;
    t3.episodes = 2_000_000;
    time_to_converge("task3 10x10 seed-faithful, 2 threads", t3.clone())?;
    t3.rows = 100;
    t3.cols = 100;
    t3.step_max = 400;
    t3.episodes = 12_000_000;
    // The seed-faithful loop's sampled targets leave a few thousand of the 39 601 offsets
    // looping at this size (noise, see README); the expected backup over the obstacle
    // draw removes the noise.
    t3.mode = LearnMode::EpsilonGreedy;
    t3.alpha = 1.0;
    t3.epsilon = q_trainer::tabular::EpsilonSchedule::Constant(0.05);
    t3.expected_obstacles = true;
    time_to_converge(
        "task3 100x100 epsilon-greedy + expected obstacle backup (alpha 1, eps 0.05), 2 threads",
        t3,
    )?;
    let mut o = TrainConfig::report_defaults(Task::Task3Options);
    o.episodes = 20_000;
    let started = Instant::now();
    train(&o, &mut |_, _, _, _| {})?;
    println!(
        "task3 options, 20000 episodes on random 10x10/20x20 maps, 2 threads: {:.2} s",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
