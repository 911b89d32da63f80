//! The `q_trainer` node's ROS parameters (`params/q_trainer.yaml`): the same names as the
//! `train` flags. A flag given on the command line wins over the parameter, which wins over
//! the default here (ROS 2 precedence extended to the node's own flags).

use node_runtime::{Invalid, NodeParams, check_positive, check_range};
use serde::{Deserialize, Serialize};

/// Parameters of `q_trainer train`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrainerParams {
    /// `task1`, `task2`, `task3` or `arm`.
    pub task: String,
    /// Task 3 state: `options` or `report`.
    pub state: String,
    /// Arm goal: `any` or `gripper`.
    pub goal: String,
    /// Arm parameters file (ROS 2 params, section `arm`).
    pub arm_params: String,
    /// `seed-faithful` or `epsilon-greedy`.
    pub mode: String,
    /// Arena size in cells (square).
    pub grid: i64,
    /// Cell size [m].
    pub cell_size_m: f64,
    /// Task 2 map file; empty = the built-in fixed map.
    pub map: String,
    /// Task 2 goal cell `M,N`; empty = the task's default.
    pub goal_cell: String,
    /// Training episodes; 0 = the task's default.
    pub episodes: i64,
    /// Steps per episode; 0 = 4 × grid.
    pub step_max: i64,
    /// Discount γ.
    pub gamma: f64,
    /// Step size α (ε-greedy mode).
    pub alpha: f64,
    /// ε schedule text; empty = linear 1 → 0.05 over half the episodes.
    pub epsilon: String,
    /// Seed of every random draw.
    pub seed: i64,
    /// Worker threads (task 3).
    pub threads: i64,
    /// Stop at the first convergence check that passes.
    pub until_converged: bool,
    /// Task 3, ε-greedy: back up the expectation over obstacle draws.
    pub expected_obstacles: bool,
    /// Output policy file.
    pub out: String,
    /// Learning-curve PNG; empty = none.
    pub plot: String,
    /// Highest rate at which `/trainer/progress` is published [Hz].
    pub progress_rate_hz: f64,
}

impl Default for TrainerParams {
    fn default() -> Self {
        TrainerParams {
            task: "task3".into(),
            state: "options".into(),
            goal: "any".into(),
            arm_params: "params/arm.yaml".into(),
            mode: "seed-faithful".into(),
            grid: 10,
            cell_size_m: 0.5,
            map: String::new(),
            goal_cell: String::new(),
            episodes: 0,
            step_max: 0,
            gamma: 0.95,
            alpha: 0.5,
            epsilon: String::new(),
            seed: 1,
            threads: 2,
            until_converged: false,
            expected_obstacles: false,
            out: String::new(),
            plot: String::new(),
            progress_rate_hz: 10.0,
        }
    }
}

fn one_of(key: &str, value: &str, allowed: &[&str]) -> Result<(), Invalid> {
    if allowed.contains(&value) {
        Ok(())
    } else {
        Err(Invalid::new(key, format!("one of {}", allowed.join(", "))))
    }
}

impl NodeParams for TrainerParams {
    fn validate(&self) -> Result<(), Invalid> {
        one_of("task", &self.task, &["task1", "task2", "task3", "arm"])?;
        one_of("state", &self.state, &["options", "report"])?;
        one_of("goal", &self.goal, &["any", "gripper"])?;
        one_of("mode", &self.mode, &["seed-faithful", "epsilon-greedy"])?;
        check_range("grid", self.grid as f64, 2.0, 1000.0)?;
        check_positive("cell_size_m", self.cell_size_m)?;
        check_range("episodes", self.episodes as f64, 0.0, 1e12)?;
        check_range("step_max", self.step_max as f64, 0.0, 1e9)?;
        check_range("gamma", self.gamma, 0.0, 1.0)?;
        check_range("alpha", self.alpha, 0.0, 1.0)?;
        check_range("seed", self.seed as f64, 0.0, 9.2e18)?;
        check_range("threads", self.threads as f64, 1.0, 256.0)?;
        check_positive("progress_rate_hz", self.progress_rate_hz)
    }

    fn describe(key: &str) -> Option<&'static str> {
        Some(match key {
            "task" => "Which problem: task1 | task2 | task3 | arm",
            "state" => "Task 3 state: options (seed 002 §5.2.2) or report (the four sonar bits)",
            "mode" => "seed-faithful (greedy, α = 1, −∞) or epsilon-greedy",
            "grid" => "Arena size in cells (square); must match the executor's grid",
            "cell_size_m" => "Cell size [m]; must match the executor's",
            "episodes" => "Training episodes (0 = the task's default)",
            "progress_rate_hz" => "Highest /trainer/progress publishing rate [Hz]",
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_the_key() {
        assert!(TrainerParams::default().validate().is_ok());
        let bad = TrainerParams {
            task: "task9".into(),
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "task");
        let bad = TrainerParams {
            gamma: 1.5,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "gamma");
    }
}
