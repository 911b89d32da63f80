//! The `q_trainer` node's ROS parameters (`params/q_trainer.yaml`), declared once: each row
//! of the table below gives type, default, unit, range and what goes wrong outside it, and
//! `pioneer_params::declare_params!` makes the struct, `Default`, `validate` and the
//! `ros2 param describe` table from it. The `train` flags are the same names
//! ([`TrainFlags`]): a flag given on the command line wins over the parameter, which wins
//! over the default (ROS 2 precedence extended to the node's own flags), and the merged
//! set is checked by the same `validate`, so `--grid 100000` is refused as `-p
//! grid:=100000` is. Every choice is an enum, read by serde and by clap alike.

use std::path::PathBuf;

use clap::ValueEnum;
use pioneer_params::FlagRefusal;
use serde::{Deserialize, Serialize};

/// Which problem `train` learns (`task`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum TrainTask {
    /// Seed 002 §4.6: the empty arena.
    Task1,
    /// §4.7: the fixed map and goal.
    Task2,
    /// §4.8: unknown obstacles seen by the sonar (`state` says which state).
    #[default]
    Task3,
    /// Seed 001: the 3-DOF arm (tile-coded Q-learning of the `arm` crate).
    Arm,
}

/// Task 3's state (`state`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum TrainState {
    /// Options (go to goal / follow the wall) chosen from a local sonar state (§5.2.2).
    #[default]
    Options,
    /// The report's (m_rel, n_rel, O_N, O_W, O_E, O_S).
    Report,
}

/// The arm's goal (`goal`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ArmGoalChoice {
    /// Any part of the arm touching the object wins.
    #[default]
    Any,
    /// Only the gripper touching it wins.
    Gripper,
}

impl From<ArmGoalChoice> for arm::Goal {
    fn from(g: ArmGoalChoice) -> arm::Goal {
        match g {
            ArmGoalChoice::Any => arm::Goal::Any,
            ArmGoalChoice::Gripper => arm::Goal::Gripper,
        }
    }
}

/// How the grid tasks learn (`mode`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LearnModeChoice {
    /// The report's greedy learner, α = 1, −∞ for a forbidden move.
    #[default]
    SeedFaithful,
    /// ε-greedy with step size `alpha`.
    EpsilonGreedy,
}

impl From<LearnModeChoice> for crate::train::LearnMode {
    fn from(m: LearnModeChoice) -> crate::train::LearnMode {
        match m {
            LearnModeChoice::SeedFaithful => crate::train::LearnMode::SeedFaithful,
            LearnModeChoice::EpsilonGreedy => crate::train::LearnMode::EpsilonGreedy,
        }
    }
}

pioneer_params::declare_params! {
    /// Parameters of `q_trainer train`: every key of `q_trainer: ros__parameters:`;
    /// unknown keys are refused.
    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    pub struct TrainerParams {
        /// Which problem.
        task: TrainTask = TrainTask::Task3, "task1 | task2 | task3 | arm", -;
        /// Task 3 state: options (seed 002 §5.2.2) or report (the four sonar bits).
        state: TrainState = TrainState::Options, "options | report", -;
        /// Arm goal: any part touches, or the gripper only.
        goal: ArmGoalChoice = ArmGoalChoice::Any, "any | gripper", -;
        /// Arm parameters file (ROS 2 params, section `arm`).
        arm_params: String = "params/arm.yaml".into(), "path", non_empty,
            "the arm would have no parameters";
        /// seed-faithful (greedy, α = 1, −∞) or epsilon-greedy.
        mode: LearnModeChoice = LearnModeChoice::SeedFaithful,
            "seed-faithful | epsilon-greedy", -;
        /// Arena size in cells (square); must match the executor's grid.
        grid: i64 = 10, "cells", (2 <= n <= 1000),
            "no task fits, or the Q-table could not be allocated";
        /// Cell size; must match the executor's.
        cell_size_m: f64 = 0.5, "m", (x > 0), "no cell could hold the robot";
        /// Task 2 map file (map_server .yaml or ASCII .txt); `""` = the built-in fixed map.
        map: String = String::new(), "path", -;
        /// Task 2 goal cell `M,N` (0-based, row 0 = top); `""` = the task's default.
        goal_cell: String = String::new(), "M,N", -;
        /// Training episodes.
        episodes: i64 = 0, "episodes", (0 <= n <= 1e12) "0 = the task's default",
            "a negative count means nothing";
        /// Steps per episode (the report's step_max).
        step_max: i64 = 0, "steps", (0 <= n <= 1e9) "0 = 4 × grid",
            "a negative count means nothing";
        /// Discount γ (the report's 0.95).
        gamma: f64 = 0.95, "-", (0 <= x <= 1), "returns would not be discounted sums";
        /// Step size α (epsilon-greedy; seed-faithful uses 1).
        alpha: f64 = 0.5, "-", (0 <= x <= 1), "updates would overshoot their targets";
        /// ε schedule: E, linear:START:END:EPISODES or exp:START:END:DECAY; `""` = linear
        /// 1 → 0.05 over half the episodes.
        epsilon: String = String::new(), "schedule", -;
        /// Seed of every random draw (same seed → same policy table).
        seed: i64 = 1, "-", (0 <= n <= 9.2e18), "a negative seed is not a seed";
        /// Worker threads (task 3; rounds merged deterministically).
        threads: i64 = 2, "threads", (1 <= n <= 256), "no thread would train";
        /// Stop at the first convergence check that passes.
        until_converged: bool = false, "bool", -;
        /// Task 3, epsilon-greedy: back up the expectation over obstacle draws.
        expected_obstacles: bool = false, "bool", -;
        /// Output policy file; required (here or as `--out`).
        out: String = String::new(), "path", -;
        /// Learning-curve PNG; `""` = none.
        plot: String = String::new(), "path", -;
        /// CSV of every training episode (episode, wall_s, return, success_last100), for
        /// `q_trainer curves`; `""` = none.
        episode_log: String = String::new(), "path", -;
        /// Highest rate at which `/trainer/progress` is published.
        progress_rate_hz: f64 = 10.0, "Hz", (x > 0), "no progress would ever be sent";
    }
}

/// The flags of `q_trainer train` that stand for its parameters: the same names (`--grid`
/// is `grid`), each optional; one given wins over the parameter.
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct TrainFlags {
    #[arg(long, value_enum)]
    pub task: Option<TrainTask>,
    /// Arm goal [default: any].
    #[arg(long, value_enum)]
    pub goal: Option<ArmGoalChoice>,
    /// Arm parameters file (ROS 2 params, section `arm`) [default: params/arm.yaml].
    #[arg(long)]
    pub arm_params: Option<PathBuf>,
    /// Task 2 map (map_server .yaml or ASCII .txt); default params' fixed 10×10 map.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Task 2 goal cell `M,N` (0-based, row 0 = top).
    #[arg(long)]
    pub goal_cell: Option<String>,
    /// Arena size in cells (square) [default: 10].
    #[arg(long)]
    pub grid: Option<i64>,
    /// Cell size [m] [default: 0.5].
    #[arg(long)]
    pub cell_size_m: Option<f64>,
    #[arg(long)]
    pub episodes: Option<i64>,
    /// [default: 1]
    #[arg(long)]
    pub seed: Option<i64>,
    /// [default: seed-faithful]
    #[arg(long, value_enum)]
    pub mode: Option<LearnModeChoice>,
    /// Task 3 state: the report's four bits, or options [default: options].
    #[arg(long, value_enum)]
    pub state: Option<TrainState>,
    /// [default: 0.95]
    #[arg(long)]
    pub gamma: Option<f64>,
    /// [default: 0.5]
    #[arg(long)]
    pub alpha: Option<f64>,
    #[arg(long)]
    pub epsilon: Option<String>,
    /// Steps per episode (the report's step_max); default 4 × grid.
    #[arg(long)]
    pub step_max: Option<i64>,
    /// [default: 2]
    #[arg(long)]
    pub threads: Option<i64>,
    /// Stop as soon as the greedy policy succeeds from every start.
    #[arg(long)]
    pub until_converged: bool,
    /// Task 3, epsilon-greedy: back up the expectation over obstacle configurations.
    #[arg(long)]
    pub expected_obstacles: bool,
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Learning curve PNG; the policy map goes beside it as `<name>_policy.png`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// CSV of every training episode: episode, wall_s (since training started), return,
    /// success_last100 (for `q_trainer curves`).
    #[arg(long)]
    pub episode_log: Option<PathBuf>,
}

impl TrainFlags {
    /// The parameters with every flag given put over them, checked as the parameters are:
    /// a refusal names the flag (`--grid: expected an integer in [2, 1000] (as the
    /// parameter `grid`)`). `params` passed their own check when the node started, so a
    /// refusal here is a flag's.
    pub fn over(&self, params: &TrainerParams) -> Result<TrainerParams, FlagRefusal> {
        let mut p = params.clone();
        let path = |f: &PathBuf| f.display().to_string();
        pioneer_params::put_flags!(
            self => p;
            task,
            goal,
            mode,
            state,
            grid,
            cell_size_m,
            episodes,
            seed,
            gamma,
            alpha,
            step_max,
            threads,
            goal_cell,
            epsilon,
            arm_params = path,
            map = path,
            out = path,
            plot = path,
            episode_log = path,
        );
        p.until_converged |= self.until_converged;
        p.expected_obstacles |= self.expected_obstacles;
        p.validate().map_err(|bad| bad.as_flag())?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_the_key() {
        assert!(TrainerParams::default().validate().is_ok());
        let bad = TrainerParams {
            gamma: 1.5,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "gamma");
        assert!(serde_yaml_ng::from_str::<TrainerParams>("task: task9").is_err());
    }

    #[test]
    fn params_file_parses_validates_and_documents_every_key() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/q_trainer.yaml");
        let section = pioneer_params::node_section_of_params_file(path, "q_trainer");
        let p: TrainerParams =
            serde_yaml_ng::from_value(section.clone()).expect("keys match TrainerParams");
        assert_eq!(p.validate(), Ok(()));
        for (k, _) in TrainerParams::DESCRIPTIONS {
            assert!(
                section.get(k).is_some(),
                "{k} missing from params/q_trainer.yaml"
            );
        }
    }

    #[test]
    fn every_choice_reads_the_same_from_the_params_file_and_the_command_line() {
        let read = |yaml: &str| -> TrainerParams { serde_yaml_ng::from_str(yaml).expect(yaml) };
        assert_eq!(read("task: task1").task, TrainTask::Task1);
        assert_eq!(read("task: arm").task, TrainTask::Arm);
        assert_eq!(read("state: report").state, TrainState::Report);
        assert_eq!(read("goal: gripper").goal, ArmGoalChoice::Gripper);
        assert_eq!(
            read("mode: epsilon-greedy").mode,
            LearnModeChoice::EpsilonGreedy
        );
        assert_eq!(
            TrainTask::from_str("task2", false),
            Ok(TrainTask::Task2),
            "clap's name"
        );
        assert_eq!(
            LearnModeChoice::from_str("seed-faithful", false),
            Ok(LearnModeChoice::SeedFaithful)
        );
        assert_eq!(
            ArmGoalChoice::from_str("gripper", false),
            Ok(ArmGoalChoice::Gripper)
        );
    }

    #[test]
    fn a_flag_wins_over_its_parameter_and_is_checked_as_the_parameter_is() {
        let params = TrainerParams {
            grid: 6,
            seed: 9,
            ..Default::default()
        };
        let flags = TrainFlags {
            grid: Some(4),
            task: Some(TrainTask::Task1),
            out: Some(PathBuf::from("t.policy")),
            until_converged: true,
            ..Default::default()
        };
        let p = flags.over(&params).expect("valid");
        assert_eq!((p.grid, p.seed, p.task), (4, 9, TrainTask::Task1));
        assert_eq!(p.out, "t.policy");
        assert!(p.until_converged);
        // No flag: the parameters as they are.
        assert_eq!(TrainFlags::default().over(&params), Ok(params.clone()));
        let e = TrainFlags {
            grid: Some(100_000),
            ..Default::default()
        }
        .over(&params)
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("--grid: expected an integer in [2, 1000] (as the parameter `grid`)"),
            "{e}"
        );
        let e = TrainFlags {
            cell_size_m: Some(-1.0),
            ..Default::default()
        }
        .over(&params)
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("--cell-size-m: "), "{e}");
    }
}
