//! The executor's parameters (`params/policy_executor.yaml` documents each one).

use node_runtime::{Invalid, NodeParams, check_positive, check_range};
use serde::{Deserialize, Serialize};

/// Parameters of `policy_executor`. Units are in the names.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Policy files written by `q_trainer train`. Tasks 1 and 3 use the first; task 2 picks
    /// the file trained for the requested goal cell.
    pub policy_files: Vec<String>,
    /// Expected task: `task1`, `task2`, `task3` (report state or options), or `""` = any.
    pub task: String,
    /// Arena size [cells] and cell size [m]; the policy's grid must match.
    pub grid_rows: i64,
    pub grid_cols: i64,
    pub cell_size_m: f64,
    /// Known map (map_server YAML or ASCII) for goal checks and task 2's map identity;
    /// `""` = an empty arena of `grid_rows × grid_cols` (task 3 then sees obstacles only
    /// through sonar).
    pub map_file: String,
    /// Seed 002 §4.8.2: an obstacle counts in a zone when nearer than this to the robot
    /// centre [m].
    pub obstacle_range_m: f64,
    /// `nearest` (the report: only the nearest obstacle sets its zone) or `all`.
    pub zone_mode: String,
    /// Sonar readings farther than this [m] are not put into the local obstacle map the
    /// options navigator senses with (cone width grows with range).
    pub mapping_range_m: f64,
    /// Most cell moves per goal before `failed: step limit`.
    pub step_limit: i64,
    /// No `/odom` for this long [s, sim time] while driving: `failed: lost odometry`.
    pub odom_timeout_s: f64,
    /// The same on the wall clock [s]: catches a stopped `/clock` (sim killed), under
    /// which sim time stands still.
    pub odom_timeout_wall_s: f64,
    /// No `/odom` for this long [s wall] while driving: `failed: lost odometry`. Before
    /// that, after the two timeouts above, the robot is stopped and the drive waits
    /// (`waiting: lost odometry …`) for `/odom` to come back (a cut link, a restarted node).
    pub odom_give_up_wall_s: f64,
    /// §3.3.1 motion controller: top speeds, gains, tolerances, deceleration.
    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
    pub heading_gain_per_s: f64,
    pub heading_tolerance_rad: f64,
    pub position_tolerance_m: f64,
    pub deceleration_mps2: f64,
    /// Slow down by clearance: below this free space ahead [m] (nearest of the four front
    /// sonars) the top speed scales down in proportion (to 40 % at least); 0 = off.
    pub slow_clearance_m: f64,
    /// Localisation by scan matching the sonar ring against the map
    /// (`localiser::Localiser`): fraction of the matched offset applied per scan
    /// (0 = odometry only), longest reading used [m], largest residual kept [m].
    pub localiser_gain: f64,
    pub localiser_max_range_m: f64,
    pub localiser_max_residual_m: f64,
    /// Recovery after a `/bumper` contact: reverse this far [m] at this speed [m/s],
    /// then stand still for `settle_s` [s] (the sonar refreshes map and pose), re-plan.
    pub backoff_distance_m: f64,
    pub backoff_speed_mps: f64,
    pub settle_s: f64,
    /// Contacts recovered from per goal before `failed: … no way found`.
    pub recovery_limit: i64,
    /// A goal cell the sensed map says is occupied is forgotten and looked at for this
    /// long [s] before it is refused.
    pub relook_s: f64,
    /// Options task: at a cell centre with a neighbour the sonar has not seen yet, stand
    /// still this long [s] before deciding.
    pub look_s: f64,
    /// Frame of `/executor/path` and of goals (`odom` coincides with it at start).
    pub map_frame_id: String,
    /// `task: arm` only: the goal the arm policy must be trained for (`any`, `gripper`;
    /// `""` = whichever it was).
    pub arm_goal: String,
    /// `task: arm` only: episodes to run, then exit 0 with the summary; 0 = until shutdown.
    pub arm_episodes: i64,
    /// `task: arm` only: the arm the sim simulates (its `arm_params_file`); `""` = built-in
    /// defaults. The policy must have been trained on it.
    pub arm_params_file: String,
    /// Lockstep on sim time (`lockstep.rs`): decide only on each `/odom`, with the sonar
    /// ranges stamped up to it (waiting for them), bumper and goals taken at decision
    /// instants, and answer each `/odom` on `/cmd_vel_stamped` with its stamp (for the
    /// velocity controller's `control_trigger: lockstep`).
    pub lockstep: bool,
    /// Lockstep: the sim's sonar firing rate [Hz] (its `sonar_rate_hz`).
    pub lockstep_sonar_rate_hz: f64,
    /// Lockstep: longest wall wait for a firing's 16 ranges [s]; then decide without them.
    pub lockstep_sonar_wait_s: f64,
    /// Lockstep: with no goal (idle, reached, failed), longest wall wait at a decision for
    /// the next goal [s], once per idle streak: sim time stands still meanwhile, so a goal
    /// sent on `reached` is taken at a fixed sim time.
    pub lockstep_goal_wait_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            policy_files: vec!["target/policies/task3_options.policy".into()],
            task: String::new(),
            grid_rows: 10,
            grid_cols: 10,
            cell_size_m: 0.5,
            map_file: String::new(),
            obstacle_range_m: 0.55,
            zone_mode: "nearest".into(),
            mapping_range_m: 1.2,
            step_limit: 200,
            odom_timeout_s: 1.0,
            odom_timeout_wall_s: 3.0,
            odom_give_up_wall_s: 15.0,
            max_linear_mps: 0.35,
            max_angular_radps: 1.5,
            heading_gain_per_s: 3.0,
            heading_tolerance_rad: 0.03,
            position_tolerance_m: 0.03,
            deceleration_mps2: 0.4,
            slow_clearance_m: 0.0,
            localiser_gain: 0.1,
            localiser_max_range_m: 1.2,
            localiser_max_residual_m: 0.08,
            backoff_distance_m: 0.12,
            backoff_speed_mps: 0.1,
            settle_s: 0.6,
            recovery_limit: 4,
            relook_s: 1.0,
            look_s: 0.3,
            map_frame_id: "map".into(),
            arm_goal: String::new(),
            arm_episodes: 100,
            arm_params_file: "params/arm.yaml".into(),
            lockstep: false,
            lockstep_sonar_rate_hz: 25.0,
            lockstep_sonar_wait_s: 1.0,
            lockstep_goal_wait_s: 5.0,
        }
    }
}

impl NodeParams for Params {
    fn validate(&self) -> Result<(), Invalid> {
        if self.policy_files.is_empty() || self.policy_files.iter().any(String::is_empty) {
            return Err(Invalid::new(
                "policy_files",
                "one or more policy file paths",
            ));
        }
        if !["", "task1", "task2", "task3", "arm"].contains(&self.task.as_str()) {
            return Err(Invalid::new(
                "task",
                "task1, task2, task3, \"\" (any grid task) or arm (arm mode)",
            ));
        }
        if !["", "any", "gripper"].contains(&self.arm_goal.as_str()) {
            return Err(Invalid::new(
                "arm_goal",
                "any, gripper or \"\" (as trained)",
            ));
        }
        if !(0..=1_000_000).contains(&self.arm_episodes) {
            return Err(Invalid::new(
                "arm_episodes",
                "an integer in [0, 1000000] (0 = until shutdown)",
            ));
        }
        if !(2..=1000).contains(&self.grid_rows) {
            return Err(Invalid::new("grid_rows", "an integer in [2, 1000]"));
        }
        if !(2..=1000).contains(&self.grid_cols) {
            return Err(Invalid::new("grid_cols", "an integer in [2, 1000]"));
        }
        check_positive("cell_size_m", self.cell_size_m)?;
        check_range("obstacle_range_m", self.obstacle_range_m, 0.0, 5.0)?;
        if !["nearest", "all"].contains(&self.zone_mode.as_str()) {
            return Err(Invalid::new("zone_mode", "nearest or all"));
        }
        check_range("mapping_range_m", self.mapping_range_m, 0.0, 5.0)?;
        if self.step_limit < 1 {
            return Err(Invalid::new("step_limit", "an integer >= 1"));
        }
        check_positive("odom_timeout_s", self.odom_timeout_s)?;
        check_positive("odom_timeout_wall_s", self.odom_timeout_wall_s)?;
        check_positive("odom_give_up_wall_s", self.odom_give_up_wall_s)?;
        if self.odom_give_up_wall_s < self.odom_timeout_wall_s {
            return Err(Invalid::new(
                "odom_give_up_wall_s",
                "a number of seconds >= odom_timeout_wall_s (the drive waits before it gives up)",
            ));
        }
        check_range("max_linear_mps", self.max_linear_mps, 0.01, 1.2)?;
        check_range("max_angular_radps", self.max_angular_radps, 0.05, 5.0)?;
        check_positive("heading_gain_per_s", self.heading_gain_per_s)?;
        check_range(
            "heading_tolerance_rad",
            self.heading_tolerance_rad,
            0.001,
            0.5,
        )?;
        check_range(
            "position_tolerance_m",
            self.position_tolerance_m,
            0.001,
            0.2,
        )?;
        check_positive("deceleration_mps2", self.deceleration_mps2)?;
        check_range("slow_clearance_m", self.slow_clearance_m, 0.0, 5.0)?;
        check_range("localiser_gain", self.localiser_gain, 0.0, 1.0)?;
        check_range(
            "localiser_max_range_m",
            self.localiser_max_range_m,
            0.1,
            5.0,
        )?;
        check_range(
            "localiser_max_residual_m",
            self.localiser_max_residual_m,
            0.0,
            0.25,
        )?;
        check_range("backoff_distance_m", self.backoff_distance_m, 0.0, 0.5)?;
        check_range("backoff_speed_mps", self.backoff_speed_mps, 0.01, 0.5)?;
        check_range("settle_s", self.settle_s, 0.0, 10.0)?;
        if !(0..=100).contains(&self.recovery_limit) {
            return Err(Invalid::new(
                "recovery_limit",
                "an integer in [0, 100] (0 = a contact fails the goal)",
            ));
        }
        check_range("relook_s", self.relook_s, 0.0, 10.0)?;
        check_range("look_s", self.look_s, 0.0, 10.0)?;
        check_range(
            "lockstep_sonar_rate_hz",
            self.lockstep_sonar_rate_hz,
            0.1,
            1000.0,
        )?;
        check_positive("lockstep_sonar_wait_s", self.lockstep_sonar_wait_s)?;
        check_positive("lockstep_goal_wait_s", self.lockstep_goal_wait_s)?;
        if self.map_frame_id.is_empty() || self.map_frame_id.starts_with('/') {
            return Err(Invalid::new(
                "map_frame_id",
                "a frame id without a leading '/'",
            ));
        }
        Ok(())
    }

    fn describe(key: &str) -> Option<&'static str> {
        Some(match key {
            "policy_files" => "Policy files from q_trainer; task 2 picks the one for the goal",
            "task" => "Expected task: task1, task2, task3 or empty (any)",
            "grid_rows" => "Arena rows [cells]; the policy's grid must match",
            "grid_cols" => "Arena columns [cells]; the policy's grid must match",
            "cell_size_m" => "Cell size [m] (seed 002: 0.5)",
            "map_file" => "Known map for goal checks (task 2: must be the policy's map)",
            "obstacle_range_m" => {
                "Sonar zone threshold [m] from the robot centre (seed 002 §4.8.2)"
            }
            "zone_mode" => "nearest (the report: one zone) or all",
            "mapping_range_m" => "Longest sonar range [m] put into the local obstacle map",
            "step_limit" => "Most cell moves per goal",
            "odom_timeout_s" => {
                "No /odom for this long [s sim] while driving: the robot is stopped and the drive waits for /odom"
            }
            "odom_timeout_wall_s" => {
                "No /odom for this long [s wall] while driving: the robot is stopped and the drive waits for /odom"
            }
            "odom_give_up_wall_s" => {
                "No /odom for this long [s wall] while driving: the goal fails (lost odometry); >= odom_timeout_wall_s"
            }
            "max_linear_mps" => "Top forward speed [m/s]",
            "max_angular_radps" => "Top turn rate [rad/s]",
            "heading_gain_per_s" => "Heading P gain [1/s] of the motion controller",
            "heading_tolerance_rad" => "turn_to is done within this heading error [rad]",
            "position_tolerance_m" => "move_to_next is done within this distance [m]",
            "deceleration_mps2" => "Braking before a cell centre where the robot turns [m/s^2]",
            "slow_clearance_m" => {
                "Below this free space ahead [m] the top speed scales down (to 40 % at least); 0 = off"
            }
            "localiser_gain" => {
                "Fraction of the sonar scan-match offset applied per scan [-], 0 = odometry only"
            }
            "localiser_max_range_m" => "Longest sonar reading used by the localiser [m]",
            "localiser_max_residual_m" => {
                "Readings farther than this from the map's prediction are outliers [m]"
            }
            "backoff_distance_m" => "After a contact: reverse this far [m] before re-planning",
            "backoff_speed_mps" => "After a contact: reversing speed [m/s]",
            "settle_s" => "After backing off: stand still this long [s] (sonar refresh)",
            "recovery_limit" => "Contacts recovered from per goal before it fails",
            "relook_s" => "A goal cell sensed occupied is looked at again this long [s]",
            "look_s" => "At a centre with an unseen neighbour: stand still this long [s]",
            "map_frame_id" => "Frame of goals and /executor/path",
            "lockstep" => {
                "Decide on each /odom on sim time only; answer it on /cmd_vel_stamped (velocity_controller control_trigger lockstep)"
            }
            "lockstep_sonar_rate_hz" => "Lockstep: the sim's sonar_rate_hz [Hz]",
            "lockstep_sonar_wait_s" => "Lockstep: longest wait for a firing's 16 ranges [s wall]",
            "lockstep_goal_wait_s" => "Lockstep: longest wait for the next goal when idle [s wall]",
            _ => return None,
        })
    }
}
