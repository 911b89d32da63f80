//! The executor's parameters (`params/policy_executor.yaml` documents each one). Each
//! parameter is one row of the table below (type, default, unit, range, what goes wrong
//! outside it, what it does); `pioneer_params::declare_params!` makes the struct,
//! `Default`, `validate` and the `ros2 param describe` table from it. Every choice is an
//! enum.

use grid_policy::Task;
use serde::{Deserialize, Serialize};

/// A parameter that is out of its range (key, value, expectation, consequence): the shared
/// refusal type.
pub use pioneer_params::Refusal as ParamError;

/// The task the executor expects (`task`): a grid task, any of them, or arm mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExpectedTask {
    /// `""`: whichever navigation task the first policy file is for.
    #[default]
    #[serde(rename = "")]
    Any,
    /// `task1`: the empty arena (seed 002 §4.6).
    #[serde(rename = "task1")]
    Task1,
    /// `task2`: the fixed obstacles of a known map (§4.7).
    #[serde(rename = "task2")]
    Task2,
    /// `task3`: unknown obstacles seen by the sonar (§4.8), report state or options.
    #[serde(rename = "task3")]
    Task3,
    /// `arm`: arm mode (seed 001), the node runs the arm's episodes instead.
    #[serde(rename = "arm")]
    Arm,
}

impl ExpectedTask {
    /// The parameter's value as written (`""` for any).
    pub fn as_str(self) -> &'static str {
        match self {
            ExpectedTask::Any => "",
            ExpectedTask::Task1 => "task1",
            ExpectedTask::Task2 => "task2",
            ExpectedTask::Task3 => "task3",
            ExpectedTask::Arm => "arm",
        }
    }

    /// Whether a policy trained for `task` may be driven.
    pub fn accepts(self, task: Task) -> bool {
        match self {
            ExpectedTask::Task1 => task == Task::Task1,
            ExpectedTask::Task2 => task == Task::Task2,
            ExpectedTask::Task3 => matches!(task, Task::Task3 | Task::Task3Options),
            ExpectedTask::Any => matches!(
                task,
                Task::Task1 | Task::Task2 | Task::Task3 | Task::Task3Options
            ),
            ExpectedTask::Arm => false,
        }
    }
}

/// Which obstacles set the sonar zones (`zone_mode`, seed 002 §4.8.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZoneMode {
    /// The report's rule: only the nearest obstacle sets its zone.
    #[default]
    Nearest,
    /// Every obstacle nearer than `obstacle_range_m` sets its zone.
    All,
}

/// The arm goal the arm policy must have been trained for (`arm_goal`, arm mode only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ArmGoal {
    /// `""`: whichever the policy was trained for.
    #[default]
    #[serde(rename = "")]
    AsTrained,
    /// `any`: any part of the arm touching the object wins.
    #[serde(rename = "any")]
    Any,
    /// `gripper`: only the gripper touching it wins.
    #[serde(rename = "gripper")]
    Gripper,
}

impl ArmGoal {
    /// The goal required of the policy; `None` = as trained.
    pub fn required(self) -> Option<arm::Goal> {
        match self {
            ArmGoal::AsTrained => None,
            ArmGoal::Any => Some(arm::Goal::Any),
            ArmGoal::Gripper => Some(arm::Goal::Gripper),
        }
    }
}

pioneer_params::declare_params! {
    /// Parameters of `policy_executor`: every key of `policy_executor: ros__parameters:`;
    /// unknown keys are refused. Units are in the names.
    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    pub struct Params {
        /// Policy files written by `q_trainer train`. Tasks 1 and 3 use the first; task 2
        /// picks the file trained for the requested goal cell. At least one, none empty.
        policy_files: Vec<String> = vec!["target/policies/task3_options.policy".into()],
            "paths", -;
        /// Expected task: `task1`, `task2`, `task3` (report state or options), `""` = any
        /// navigation task, or `arm` (arm mode).
        task: ExpectedTask = ExpectedTask::Any, "\"\" | task1 | task2 | task3 | arm", -;
        /// Arena rows; the policy's grid must match.
        grid_rows: i64 = 10, "cells", (2 <= n <= 1000),
            "the policy's grid could not match the arena";
        /// Arena columns; the policy's grid must match.
        grid_cols: i64 = 10, "cells", (2 <= n <= 1000),
            "the policy's grid could not match the arena";
        /// Cell size (seed 002: 0.5 m); the policy's must match.
        cell_size_m: f64 = 0.5, "m", (x > 0), "no cell could hold the robot";
        /// Known map (map_server YAML or ASCII) for goal checks and task 2's map identity;
        /// `""` = an empty arena of `grid_rows × grid_cols` (task 3 then sees obstacles only
        /// through sonar).
        map_file: String = String::new(), "path", -;
        /// Seed 002 §4.8.2: an obstacle counts in a zone when nearer than this to the robot
        /// centre.
        obstacle_range_m: f64 = 0.55, "m", (0 <= x <= 5),
            "the sonar zones would see no obstacle or every wall";
        /// `nearest` (the report: only the nearest obstacle sets its zone) or `all`.
        zone_mode: ZoneMode = ZoneMode::Nearest, "nearest | all", -;
        /// Sonar readings farther than this are not put into the local obstacle map the
        /// options navigator senses with (cone width grows with range).
        mapping_range_m: f64 = 1.2, "m", (0 <= x <= 5),
            "the sensed map would miss near obstacles or fill with wide far cones";
        /// Most cell moves per goal before `failed: step limit`.
        step_limit: i64 = 200, "moves", (n >= 1), "every goal would fail at once";
        /// Longest time a goal may take, in sim time, before `failed: timeout: …`; checked
        /// on every `/odom`, so in lockstep a goal times out at the same sim time on a busy
        /// or an idle machine (a client's own wall-clock timer cannot promise that).
        goal_timeout_s: f64 = 0.0, "s sim", (0 <= x <= 1e9) "0 = none",
            "a negative limit would fail every goal at once";
        /// No `/odom` for this long (sim time) while driving: the robot is stopped and the
        /// drive waits for `/odom`.
        odom_timeout_s: f64 = 1.0, "s sim", (x > 0), "the drive would stop at once";
        /// The same on the wall clock: catches a stopped `/clock` (sim killed), under which
        /// sim time stands still.
        odom_timeout_wall_s: f64 = 3.0, "s wall", (x > 0), "the drive would stop at once";
        /// No `/odom` for this long (wall) while driving: the goal fails (`failed: lost
        /// odometry`); before that, after the two timeouts above, the robot is stopped and
        /// the drive waits (`waiting: lost odometry …`) for `/odom` to come back (a cut
        /// link, a restarted node). At least `odom_timeout_wall_s`.
        odom_give_up_wall_s: f64 = 15.0, "s wall", (x > 0), "the drive would fail at once";
        /// §3.3.1 motion controller: top forward speed.
        max_linear_mps: f64 = 0.35, "m/s", (0.01 <= x <= 1.2),
            "the robot would crawl or outrun its sonar and controller";
        /// Top turn rate.
        max_angular_radps: f64 = 1.5, "rad/s", (0.05 <= x <= 5.0),
            "the robot would turn too slowly or spin past its heading";
        /// Heading P gain of the motion controller.
        heading_gain_per_s: f64 = 3.0, "1/s", (x > 0), "the robot would never turn";
        /// A turn is done within this heading error.
        heading_tolerance_rad: f64 = 0.03, "rad", (0.001 <= x <= 0.5),
            "turns would never end or leave the robot off its line";
        /// A move to the next cell is done within this distance.
        position_tolerance_m: f64 = 0.03, "m", (0.001 <= x <= 0.2),
            "moves would never end or stop short of the cell centre";
        /// Braking before a cell centre where the robot turns.
        deceleration_mps2: f64 = 0.4, "m/s^2", (x > 0), "the robot could never stop";
        /// Slow down by clearance: below this free space ahead (nearest of the four front
        /// sonars) the top speed scales down in proportion (to 40 % at least); 0 = off.
        slow_clearance_m: f64 = 0.0, "m", (0 <= x <= 5),
            "the robot would crawl everywhere";
        /// Localisation by scan matching the sonar ring against the map
        /// (`localiser::Localiser`): fraction of the matched offset applied per scan
        /// (0 = odometry only).
        localiser_gain: f64 = 0.1, "-", (0 <= x <= 1),
            "the pose would overshoot every correction";
        /// Longest sonar reading the localiser uses. 3 m reaches a wall from most of a
        /// 5 m arena: at 1.2 m a drive across open floor had nothing to match, and at 3 %
        /// wheel slip the pose drifted 4–32 cm there (12 sim seeds of the localisation
        /// test; 2.0 m: ≤ 2.8 cm, 3.0 m: ≤ 1.7 cm).
        localiser_max_range_m: f64 = 3.0, "m", (0.1 <= x <= 5.0),
            "the localiser would use no reading or wide far cones";
        /// How much older a `/sonar/range_NN` value is than its stamp: the sonar's median
        /// of `median_window` readings lags its newest by (window − 1) / 2 firings (3 at
        /// 25 Hz: 0.04 s). Each reading is matched, and marks the sensed map, from the pose
        /// of its stamp less this.
        localiser_range_delay_s: f64 = 0.04, "s", (0 <= x <= 1),
            "readings would be placed where the robot was not";
        /// Readings farther than this from the map's prediction are outliers.
        localiser_max_residual_m: f64 = 0.08, "m", (0 <= x <= 0.25),
            "one stray echo could pull the pose a cell off";
        /// Recovery after a `/bumper` contact: reverse this far before re-planning.
        backoff_distance_m: f64 = 0.12, "m", (0 <= x <= 0.5),
            "the robot would back into what is behind it";
        /// After a contact: reversing speed.
        backoff_speed_mps: f64 = 0.1, "m/s", (0.01 <= x <= 0.5),
            "backing off would never end or be too fast to be safe";
        /// After backing off: stand still this long (the sonar refreshes map and pose),
        /// then re-plan.
        settle_s: f64 = 0.6, "s", (0 <= x <= 10), "a recovery would stall the drive";
        /// Contacts recovered from per goal before `failed: … no way found` (0 = a contact
        /// fails the goal).
        recovery_limit: i64 = 4, "contacts", (0 <= n <= 100),
            "a robot stuck against an obstacle would push on for ever";
        /// A goal cell the sensed map says is occupied is forgotten and looked at for this
        /// long before it is refused.
        relook_s: f64 = 1.0, "s", (0 <= x <= 10), "a goal refusal would stall the drive";
        /// Options task: at a cell centre with a neighbour the sonar has not seen yet, stand
        /// still this long before deciding.
        look_s: f64 = 0.3, "s", (0 <= x <= 10), "every unseen neighbour would stall the drive";
        /// Frame of `/executor/path` and of goals (`odom` coincides with it at start).
        map_frame_id: String = "map".into(), "frame", frame_id,
            "goals and the path could not be placed by tf2";
        /// `task: arm` only: the goal the arm policy must be trained for (`any`, `gripper`;
        /// `""` = whichever it was).
        arm_goal: ArmGoal = ArmGoal::AsTrained, "\"\" | any | gripper", -;
        /// `task: arm` only: episodes to run, then exit 0 with the summary; 0 = until
        /// shutdown.
        arm_episodes: i64 = 100, "episodes", (0 <= n <= 1000000),
            "the arm run would never end or end at once";
        /// `task: arm` only: the arm the sim simulates (its `arm_params_file`); `""` =
        /// built-in defaults. The policy must have been trained on it.
        arm_params_file: String = "params/arm.yaml".into(), "path", -;
        /// Lockstep on sim time (`lockstep.rs`): decide only on each `/odom`, with the sonar
        /// ranges stamped up to it (waiting for them), bumper and goals taken at decision
        /// instants, and answer each `/odom` on `/cmd_vel_stamped` with its stamp (for the
        /// velocity controller's `control_trigger: lockstep`).
        lockstep: bool = false, "bool", -;
        /// Lockstep: the sim's sonar firing rate (its `sonar_rate_hz`).
        lockstep_sonar_rate_hz: f64 = 25.0, "Hz", (0.1 <= x <= 1000.0),
            "the executor would wait for firings that never come";
        /// Lockstep: longest wall wait for a firing's 16 ranges; then decide without them.
        lockstep_sonar_wait_s: f64 = 1.0, "s wall", (x > 0),
            "every decision would go without the sonar";
        /// Lockstep: with no goal (idle, reached, failed), longest wall wait at a decision
        /// for the next goal, once per idle streak: sim time stands still meanwhile, so a
        /// goal sent on `reached` is taken at a fixed sim time.
        lockstep_goal_wait_s: f64 = 5.0, "s wall", (x > 0),
            "a goal sent on reached would be taken at a time that depends on load";
    }
    cross_checks: Self::policy_files_given, Self::give_up_after_waiting;
}

/// Key and description of every parameter, for the runtime to declare (ros2 param describe).
pub const DESCRIPTIONS: &[(&str, &str)] = Params::DESCRIPTIONS;

impl Params {
    /// One or more policy files, none of them an empty path.
    fn policy_files_given(&self) -> Result<(), ParamError> {
        if !self.policy_files.is_empty() && !self.policy_files.iter().any(String::is_empty) {
            return Ok(());
        }
        Err(ParamError {
            key: "policy_files",
            value: format!("{:?}", self.policy_files),
            expected: "one or more policy file paths, none empty",
            consequence: "there would be no policy to drive with",
        })
    }

    /// The drive waits for `/odom` before it gives up on it.
    fn give_up_after_waiting(&self) -> Result<(), ParamError> {
        if self.odom_give_up_wall_s >= self.odom_timeout_wall_s {
            return Ok(());
        }
        Err(ParamError {
            key: "odom_give_up_wall_s",
            value: self.odom_give_up_wall_s.to_string(),
            expected: "a number of seconds >= odom_timeout_wall_s",
            consequence: "the drive would give up on /odom before it waits for it",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_file_parses_validates_and_documents_every_key() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../params/policy_executor.yaml"
        );
        let section = pioneer_params::node_section_of_params_file(path, "policy_executor");
        let p: Params = serde_yaml_ng::from_value(section.clone()).expect("keys match Params");
        assert_eq!(p.validate(), Ok(()));
        for (k, _) in DESCRIPTIONS {
            assert!(
                section.get(k).is_some(),
                "{k} missing from params/policy_executor.yaml"
            );
        }
    }

    #[test]
    fn every_choice_reads_as_written_in_the_params_file() {
        let read = |yaml: &str| -> Params { serde_yaml_ng::from_str(yaml).expect(yaml) };
        assert_eq!(read("task: \"\"").task, ExpectedTask::Any);
        assert_eq!(read("task: task3").task, ExpectedTask::Task3);
        assert_eq!(read("task: arm").task, ExpectedTask::Arm);
        assert_eq!(read("zone_mode: all").zone_mode, ZoneMode::All);
        assert_eq!(
            read("arm_goal: gripper").arm_goal.required(),
            Some(arm::Goal::Gripper)
        );
        assert_eq!(read("arm_goal: \"\"").arm_goal.required(), None);
        assert!(serde_yaml_ng::from_str::<Params>("task: task4").is_err());
        // A task-3 expectation takes both task-3 policies and nothing else.
        assert!(ExpectedTask::Task3.accepts(Task::Task3Options));
        assert!(ExpectedTask::Task3.accepts(Task::Task3));
        assert!(!ExpectedTask::Task3.accepts(Task::Task1));
        assert!(ExpectedTask::Any.accepts(Task::Task2));
    }

    #[test]
    fn the_drive_must_wait_before_it_gives_up_and_needs_a_policy_file() {
        let bad = Params {
            odom_give_up_wall_s: 1.0,
            ..Params::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "odom_give_up_wall_s");
        let none = Params {
            policy_files: vec![],
            ..Params::default()
        };
        assert_eq!(none.validate().unwrap_err().key, "policy_files");
        let empty = Params {
            policy_files: vec![String::new()],
            ..Params::default()
        };
        assert_eq!(empty.validate().unwrap_err().key, "policy_files");
    }
}
