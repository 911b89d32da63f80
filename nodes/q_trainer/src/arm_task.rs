//! `q_trainer train --task arm` and `evaluate` of arm policies: the draft's arm problem
//! (seed 001) is learned by the `arm` crate's tile-coded Q-learning; this module is the
//! trainer node's glue (arm parameters file, progress, learning curve).

use std::path::Path;

use arm::{ArmParams, ArmPolicy, Goal, TrainConfig};

/// What `train_arm` did.
#[derive(Debug)]
pub struct ArmTrainSummary {
    /// Episodes trained.
    pub episodes: u32,
    /// Agent steps taken.
    pub steps: u64,
    /// Wins over the last 100 training episodes.
    pub final_success_rate: f64,
    /// Wall time [s].
    pub wall_time_s: f64,
}

/// Why `train_arm` failed: the arm's learning or policy file, or its learning-curve PNG.
#[derive(Debug, thiserror::Error)]
pub enum ArmTaskError {
    /// Training, or writing the policy.
    #[error(transparent)]
    Arm(#[from] arm::ArmError),
    /// Drawing or writing the learning curve.
    #[error(transparent)]
    Plot(#[from] pioneer_plot::PlotError),
}

/// The arm's training settings for `goal`: the tuned defaults (30 000 episodes, ε falling
/// over the first 20 000), or `episodes` with ε falling over the first two thirds of them.
pub fn arm_train_config(goal: Goal, episodes: Option<u32>) -> TrainConfig {
    let mut config = TrainConfig::new(goal);
    if let Some(e) = episodes {
        config.episodes = e;
        config.epsilon_decay_episodes = u32::try_from(u64::from(e) * 2 / 3)
            .unwrap_or(u32::MAX)
            .max(1);
    }
    config
}

/// Trains the arm for `goal` and writes the policy to `out` (and the learning curve, as
/// accuracy per 10 episodes, to `plot`). `progress(episode, return, success_rate, ε)`.
pub fn train_arm(
    params: &ArmParams,
    goal: Goal,
    episodes: Option<u32>,
    seed: u64,
    out: &Path,
    plot: Option<&Path>,
    progress: &mut dyn FnMut(u64, f64, f64, f64),
) -> Result<ArmTrainSummary, ArmTaskError> {
    let config = arm_train_config(goal, episodes);
    let start = std::time::Instant::now();
    let mut last_rate = 0.0;
    let result = arm::train(params, &config, seed, |p| {
        last_rate = p.success_rate;
        progress(
            u64::from(p.episode),
            p.episode_return,
            p.success_rate,
            p.epsilon,
        );
    })?;
    let wall_time_s = start.elapsed().as_secs_f64();
    result.policy.save(out)?;
    if let Some(path) = plot {
        write_arm_curve(path, &result.wins, goal, "")?;
    }
    Ok(ArmTrainSummary {
        episodes: config.episodes,
        steps: result.steps,
        final_success_rate: last_rate,
        wall_time_s,
    })
}

/// The arm's learning curve (training accuracy per 10 episodes) of `wins` to `path`;
/// `how` goes into the title after the goal (e.g. ", online").
pub fn write_arm_curve(
    path: &Path,
    wins: &[bool],
    goal: Goal,
    how: &str,
) -> Result<(), pioneer_plot::PlotError> {
    let curve = pioneer_plot::curves::Curve {
        wins,
        color: plotters::style::RGBColor(30, 90, 200),
    };
    let title = format!(
        "Arm learning curve, goal \"{}\"{how}: training accuracy",
        goal.as_str()
    );
    let text = pioneer_plot::curves::CurveText {
        title: &title,
        labels: &[],
    };
    pioneer_plot::curves::write_labelled_learning_curves(path, &[curve], &text, 10, 1000, 500)
}

/// Whether `path` holds an arm policy (by its format field), without loading it all.
pub fn is_arm_policy(path: &Path) -> bool {
    let mut head = [0u8; 256];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    String::from_utf8_lossy(&head[..n]).contains(arm::policy::POLICY_FORMAT)
}

/// Evaluates an arm policy over `episodes` seeded episodes: DESIGN.md's evaluate JSON.
pub fn evaluate_arm(
    path: &Path,
    episodes: u32,
    seed: u64,
) -> Result<serde_json::Value, arm::ArmError> {
    let policy = ArmPolicy::load(path)?;
    let report = arm::evaluate(&policy, episodes, seed)?;
    Ok(report.design_json())
}
