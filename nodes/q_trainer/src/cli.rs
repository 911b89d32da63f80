//! The glue the `q_trainer` binary calls: method dispatch for `solve`, training with a
//! terminal progress bar, DESIGN.md's evaluate JSON.

use crate::evaluate::EvalResult;
use crate::model::FiniteMdp;
use crate::solvers::{self, PlannerConfig, SamplingConfig, Solution};
use crate::tabular::{Alpha, EpsilonSchedule};
use crate::train::{TrainConfig, TrainError, TrainOutcome, train};

/// `solve --method`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    ValueIteration,
    PolicyIteration,
    PolicyEvaluation,
    QLearning,
    Sarsa,
    Rollout,
    Mcts,
}

/// Options of `solve`; `None` = the spec's or the method's default.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveArgs {
    pub method: Method,
    pub gamma: Option<f64>,
    pub alpha: Option<f64>,
    pub epsilon: Option<EpsilonSchedule>,
    pub episodes: u64,
    pub max_steps: u64,
    pub seed: u64,
    pub tolerance: f64,
    pub simulations: u64,
    pub horizon: u64,
    pub exploration: Option<f64>,
}

impl SolveArgs {
    /// Defaults of the command line for a method.
    pub fn new(method: Method) -> SolveArgs {
        SolveArgs {
            method,
            gamma: None,
            alpha: None,
            epsilon: None,
            episodes: 5000,
            max_steps: 200,
            seed: 1,
            tolerance: 1e-9,
            simulations: 500,
            horizon: 30,
            exploration: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error("gamma {0} is outside [0, 1]")]
    Gamma(f64),
    #[error("alpha {0} is outside (0, 1]")]
    Alpha(f64),
    #[error("the spec has no terminal state, so gamma must be < 1 (got {0})")]
    Continuing(f64),
    #[error("--exploration {0}: expected a finite number >= 0")]
    Exploration(f64),
    #[error("--episodes 0: {0:?} learns from episodes; give at least 1")]
    NoEpisodes(Method),
    #[error(
        "{method:?} did not converge in {sweeps} sweeps (tolerance {tolerance}): with gamma = 1 a cycle of positive reward has no finite value"
    )]
    NotConverged {
        method: Method,
        sweeps: u64,
        tolerance: f64,
    },
}

fn deterministic(mdp: &FiniteMdp) -> bool {
    mdp.outcomes.iter().all(|o| o.len() <= 1)
}

/// Runs the chosen method on the spec.
pub fn solve(mdp: &FiniteMdp, args: &SolveArgs) -> Result<Solution, SolveError> {
    let gamma = args.gamma.unwrap_or(mdp.gamma);
    if !(0.0..=1.0).contains(&gamma) {
        return Err(SolveError::Gamma(gamma));
    }
    if gamma >= 1.0 && !mdp.terminal.iter().any(|&t| t) {
        return Err(SolveError::Continuing(gamma));
    }
    if let Some(e) = args.exploration.filter(|e| !(e.is_finite() && *e >= 0.0)) {
        return Err(SolveError::Exploration(e));
    }
    if args.episodes == 0 && matches!(args.method, Method::QLearning | Method::Sarsa) {
        return Err(SolveError::NoEpisodes(args.method));
    }
    let alpha = match args.alpha {
        Some(a) if !(a > 0.0 && a <= 1.0) => return Err(SolveError::Alpha(a)),
        Some(a) => Alpha::Constant(a),
        None if deterministic(mdp) => Alpha::Constant(1.0),
        None => Alpha::Visits { power: 0.8 },
    };
    let sampling = SamplingConfig {
        gamma,
        alpha,
        epsilon: args.epsilon.unwrap_or(EpsilonSchedule::Linear {
            start: 1.0,
            end: 0.0,
            episodes: args.episodes,
        }),
        episodes: args.episodes,
        max_steps: args.max_steps,
        seed: args.seed,
    };
    let max_reward = mdp
        .outcomes
        .iter()
        .flatten()
        .map(|o| o.reward.abs())
        .fold(0.0, f64::max);
    let effective_horizon = if gamma < 1.0 {
        (1.0 / (1.0 - gamma)).min(args.horizon as f64)
    } else {
        args.horizon as f64
    };
    let planner = PlannerConfig {
        gamma,
        simulations: args.simulations,
        horizon: args.horizon,
        exploration: args
            .exploration
            .unwrap_or((max_reward * effective_horizon).max(1.0)),
        seed: args.seed,
    };
    let sweeps = 1_000_000;
    let solution = match args.method {
        Method::ValueIteration => solvers::value_iteration(mdp, gamma, args.tolerance, sweeps),
        Method::PolicyIteration => solvers::policy_iteration(mdp, gamma, args.tolerance, sweeps),
        Method::PolicyEvaluation => {
            solvers::policy_evaluation_random(mdp, gamma, args.tolerance, sweeps)
        }
        Method::QLearning => solvers::q_learning(mdp, &sampling, &mut |_| {}),
        Method::Sarsa => solvers::sarsa(mdp, &sampling, &mut |_| {}),
        Method::Rollout => solvers::policy_rollout(mdp, &planner),
        Method::Mcts => solvers::mcts(mdp, &planner),
    };
    let planning = matches!(
        args.method,
        Method::ValueIteration | Method::PolicyIteration | Method::PolicyEvaluation
    );
    if planning && solution.iterations >= sweeps {
        return Err(SolveError::NotConverged {
            method: args.method,
            sweeps,
            tolerance: args.tolerance,
        });
    }
    Ok(solution)
}

/// Trains with an indicatif bar on stderr when `show_bar` (a terminal), silently otherwise.
pub fn train_with_progress(
    cfg: &TrainConfig,
    show_bar: bool,
    progress: &mut dyn FnMut(u64, f64, f64, f64),
) -> Result<TrainOutcome, TrainError> {
    if !show_bar {
        return train(cfg, progress);
    }
    let bar = indicatif::ProgressBar::new(cfg.episodes);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes {msg} [{elapsed_precise}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let every = (cfg.episodes / 200).max(1);
    let out = train(cfg, &mut |episode, ret, success, eps| {
        progress(episode, ret, success, eps);
        if episode % every == 0 {
            bar.set_position(episode);
            bar.set_message(format!("success {:.0}% ε {eps:.2}", 100.0 * success));
        }
    });
    bar.finish_and_clear();
    out
}

/// DESIGN.md's evaluate JSON, in its field order, plus the policy name, task and grid.
#[derive(Debug, serde::Serialize)]
pub struct EvalDoc {
    pub episodes: u64,
    pub success_rate: Option<f64>,
    pub collision_rate: Option<f64>,
    pub path_length_ratio: Option<f64>,
    pub policy: String,
    pub task: String,
    pub grid: usize,
}

pub fn eval_json(r: &EvalResult) -> EvalDoc {
    let num = |v: f64| v.is_finite().then_some(v);
    EvalDoc {
        episodes: r.episodes,
        success_rate: num(r.success_rate),
        collision_rate: num(r.collision_rate),
        path_length_ratio: num(r.path_length_ratio),
        policy: r.policy.clone(),
        task: r.task.clone(),
        grid: r.grid,
    }
}

/// A `curves --run` that is not `LABEL=FILE` with both sides non-empty.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("expected LABEL=FILE (a legend name and an episode log), got '{given}'")]
pub struct RunArgError {
    /// The argument as given.
    pub given: String,
}

/// `curves --run LABEL=FILE`: a legend name and an episode log.
pub fn parse_run(s: &str) -> Result<(String, std::path::PathBuf), RunArgError> {
    match s.split_once('=') {
        Some((label, file)) if !label.is_empty() && !file.is_empty() => {
            Ok((label.to_owned(), std::path::PathBuf::from(file)))
        }
        _ => Err(RunArgError {
            given: s.to_owned(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_is_a_label_and_a_file() {
        assert_eq!(
            parse_run("online, DDS=a=b.csv"),
            Ok(("online, DDS".to_owned(), "a=b.csv".into()))
        );
        for bad in ["x.csv", "=x.csv", "label="] {
            assert_eq!(
                parse_run(bad).unwrap_err().to_string(),
                format!("expected LABEL=FILE (a legend name and an episode log), got '{bad}'")
            );
        }
    }
}
