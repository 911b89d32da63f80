//! Parameters of the `sim` node (`params/sim.yaml`), validated once at start.
//!
//! The P3-DX constants and where each comes from:
//! - mass 9 kg, wheel diameter 195 mm, top speed 1.2 m/s, rotation 300 °/s, width 381 mm,
//!   length 455 mm: Pioneer 3-DX datasheet (Adept MobileRobots). The seed (002, ch. 3)
//!   quotes 1.6 m/s for the base platform; we keep the datasheet's 1.2 m/s.
//! - 12 V battery: Pioneer 3 operations manual (three 12 V sealed lead-acid batteries in
//!   parallel; the seed: "three hot-swappable 9Ah sealed batteries").
//! - robot radius 250 mm: ARIA `p3dx.p`, `RobotRadius 250`.
//! - wheel separation 330 mm: the datasheet's 381 mm body width less one 47 mm tyre
//!   (contact-point to contact-point).
//! - encoders: 500-tick motor encoders behind a 38.3 : 1 gearbox (Pioneer 3 operations
//!   manual), so 500 × 38.3 = 19 150 ticks per wheel revolution.
//! - motor constants of eq. 3.17–3.18: chosen so the model matches the above. Each wheel
//!   motor gives F_i = k e_i − b v_i; summing (eq. 3.13–3.16) gives K_m = 2k, K_v = 2b,
//!   K_d = K_m L / 4, K_ω = K_v L² / 4 for e_am = (e_r + e_l)/2, e_ad = e_r − e_l.
//!   Top speed V = K_m · 12 V / K_v = 1.2 m/s → K_m / K_v = 0.1 (m/s)/V; a mechanical time
//!   constant M / K_v = 0.2 s → K_v = 45 N·s/m, K_m = 4.5 N/V, K_d = 0.371 25 N·m/V,
//!   K_ω = 1.225 125 N·m·s/rad. Then both wheels at ±12 V turn at
//!   2 · 1.2 / 0.33 = 7.27 rad/s (the datasheet's 300 °/s = 5.24 rad/s is a firmware limit).
//! - inertia: the 9 kg as a uniform 455 × 381 mm box, J = m (a² + b²) / 12 = 0.264 kg·m²,
//!   so J / K_ω = 0.215 s.

use serde::{Deserialize, Serialize};

/// A parameter that is out of its range (key, value, expectation, consequence): the
/// runtime's shared refusal type.
pub use node_runtime::params::Refusal as ParamError;

/// The largest empty arena side [cells] (the policy format's limit, grid_policy's
/// `MAX_GRID_CELLS`).
pub const MAX_ARENA_CELLS: u32 = 1000;

/// Every key of `sim: ros__parameters:`; unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Fixed physics step rate [Hz].
    pub physics_rate_hz: f64,
    /// Pacing: 1 = wall clock, k = k× faster, 0 = as fast as possible.
    pub real_time_factor: f64,
    /// Lockstep with the controller: after each `/wheel_states` the sim waits for the
    /// `/motor_cmd` that answers it before stepping on (a closed loop through DDS stays closed
    /// at any speed, `real_time_factor = 0` included).
    pub lockstep: bool,
    /// Longest wall-clock wait for that answer [s]; then the sim warns and steps on.
    pub lockstep_timeout_s: f64,
    /// Lockstep start [s wall]: until the first answer ever, the sim holds sim time at its
    /// first control period (sending that period's topics again every 0.2 s) for up to this
    /// long, so the run starts at the same sim time whichever node joins last; 0 = no hold.
    pub lockstep_start_timeout_s: f64,
    /// Lockstep pipelining: the command in force during a control period answers the
    /// `/wheel_states` of this many periods before the last (0 = the last one).
    pub lockstep_delay_periods: u32,
    /// `/clock` publication rate [Hz of sim time].
    pub clock_rate_hz: f64,
    /// `/wheel_states`, `/ground_truth/odom`, `/bumper` rate [Hz].
    pub wheel_states_rate_hz: f64,
    /// Sonar ring firing (and `/sonar/echo`) rate [Hz].
    pub sonar_rate_hz: f64,
    /// Seed of every random number in the sim (slip, sonar noise).
    pub seed: u64,
    /// Robot mass M [kg].
    pub mass_kg: f64,
    /// Yaw moment of inertia J [kg·m²].
    pub inertia_kgm2: f64,
    /// Wheel radius R [m].
    pub wheel_radius_m: f64,
    /// Wheel separation L [m].
    pub wheel_separation_m: f64,
    /// Radius of the robot's footprint disc [m].
    pub robot_radius_m: f64,
    /// K_m of eq. 3.17 [N/V].
    pub k_m_n_per_v: f64,
    /// K_v of eq. 3.17 [N·s/m].
    pub k_v_ns_per_m: f64,
    /// K_d of eq. 3.18 [N·m/V].
    pub k_d_nm_per_v: f64,
    /// K_ω of eq. 3.18 [N·m·s/rad].
    pub k_w_nms_per_rad: f64,
    /// Wheel voltages saturate at ± this [V].
    pub battery_voltage_v: f64,
    /// Motors are switched off when no `/motor_cmd` arrived for this long [s], 0 = never
    /// (the P3 firmware's watchdog).
    pub motor_watchdog_s: f64,
    /// Encoder ticks per wheel revolution.
    pub encoder_ticks_per_rev: u32,
    /// Standard deviation of the per-wheel slip fraction (0 = no slip).
    pub wheel_slip_std: f64,
    /// How long one slip draw lasts [s].
    pub wheel_slip_correlation_s: f64,
    /// Standard deviation of the sonar range noise [m].
    pub sonar_noise_std_m: f64,
    /// Full opening angle of the sonar cone [rad].
    pub sonar_field_of_view_rad: f64,
    /// Farthest echo a transducer receives [m].
    pub sonar_max_range_m: f64,
    /// Rays cast across each cone (1 = the axis only).
    pub sonar_rays_per_cone: u32,
    /// Speed of sound for the round-trip times [m/s].
    pub speed_of_sound_mps: f64,
    /// map_server YAML or ASCII map file; "" = use `map_ascii` or an empty arena.
    pub map_file: String,
    /// Inline ASCII map, rows top first (`#` occupied, `.` free); [] = none.
    pub map_ascii: Vec<String>,
    /// Rows of the empty arena used when no map is given.
    pub arena_rows: u32,
    /// Columns of the empty arena used when no map is given.
    pub arena_cols: u32,
    /// Cell size of the empty arena and of `map_ascii` [m].
    pub cell_size_m: f64,
    /// Start pose x in `map` [m].
    pub start_x_m: f64,
    /// Start pose y in `map` [m].
    pub start_y_m: f64,
    /// Start heading in `map` [rad].
    pub start_yaw_rad: f64,
    /// Frame of `/ground_truth/odom`.
    pub map_frame_id: String,
    /// Child frame of `/ground_truth/odom`.
    pub base_frame_id: String,
    /// JointState name of the left wheel.
    pub left_wheel_joint: String,
    /// JointState name of the right wheel.
    pub right_wheel_joint: String,
    /// Simulate the 3-DOF arm of seed 001 beside the base (`/arm/*` topics).
    pub arm_enabled: bool,
    /// Arm parameters file (ROS 2 params, section `arm`); "" = built-in defaults.
    pub arm_params_file: String,
    /// Lockstep with the arm's executor: wait for the answer to each `/arm/joint_states`.
    pub arm_lockstep: bool,
    /// A joint velocity command older than this stops the arm [s of sim time]; 0 = never.
    pub arm_command_timeout_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        let wheel_separation_m = 0.33;
        let k_m = 4.5;
        let k_v = 45.0;
        Params {
            physics_rate_hz: 1000.0,
            real_time_factor: 1.0,
            lockstep: false,
            lockstep_timeout_s: 0.5,
            lockstep_start_timeout_s: 0.0,
            lockstep_delay_periods: 0,
            clock_rate_hz: 100.0,
            wheel_states_rate_hz: 100.0,
            // Pioneer 3 operations manual: each sonar array fires at 25 Hz.
            sonar_rate_hz: 25.0,
            seed: 42,
            mass_kg: 9.0,
            inertia_kgm2: 0.264,
            wheel_radius_m: 0.0975,
            wheel_separation_m,
            robot_radius_m: 0.2,
            k_m_n_per_v: k_m,
            k_v_ns_per_m: k_v,
            k_d_nm_per_v: k_m * wheel_separation_m / 4.0,
            k_w_nms_per_rad: k_v * wheel_separation_m * wheel_separation_m / 4.0,
            battery_voltage_v: 12.0,
            motor_watchdog_s: 0.5,
            encoder_ticks_per_rev: 19_150,
            wheel_slip_std: 0.01,
            wheel_slip_correlation_s: 0.5,
            sonar_noise_std_m: 0.01,
            sonar_field_of_view_rad: sonar::P3DX_FIELD_OF_VIEW_RAD,
            sonar_max_range_m: sonar::P3DX_MAX_RANGE_M,
            sonar_rays_per_cone: 5,
            speed_of_sound_mps: sonar::SPEED_OF_SOUND_MPS,
            map_file: String::new(),
            map_ascii: Vec::new(),
            arena_rows: 10,
            arena_cols: 10,
            cell_size_m: 0.5,
            start_x_m: 0.0,
            start_y_m: 0.0,
            start_yaw_rad: 0.0,
            map_frame_id: "map".to_owned(),
            base_frame_id: "base_link".to_owned(),
            left_wheel_joint: "left_wheel_joint".to_owned(),
            right_wheel_joint: "right_wheel_joint".to_owned(),
            arm_enabled: false,
            arm_params_file: "params/arm.yaml".to_owned(),
            arm_lockstep: false,
            arm_command_timeout_s: 0.5,
        }
    }
}

/// Key and description of every parameter, for the runtime to declare.
pub const DESCRIPTIONS: &[(&str, &str)] = &[
    (
        "physics_rate_hz",
        "Hz, in [100, 100000]. Fixed physics step; below 100 Hz the motor dynamics (~0.2 s) are integrated too coarsely.",
    ),
    (
        "real_time_factor",
        "x, >= 0 (0 = as fast as possible). Sim seconds per wall second; nodes without use_sim_time see time run wrong if != 1.",
    ),
    (
        "lockstep",
        "bool. After each /wheel_states wait for the answering /motor_cmd before stepping on; off at real_time_factor 0 the controller falls behind and the loop is not closed.",
    ),
    (
        "lockstep_timeout_s",
        "s of wall time, > 0. Longest wait for that answer, then warn and step on; too short and a busy machine opens the loop.",
    ),
    (
        "lockstep_start_timeout_s",
        "s of wall time, >= 0 (0 = no hold). With lockstep, hold sim time at the first control period until the first /motor_cmd ever (resending that period's topics every 0.2 s), for up to this long: the run then starts at the same sim time whichever node joins last.",
    ),
    (
        "lockstep_delay_periods",
        "periods, in [0, 4]. 0: each period runs on the answer to the one before (strict); 1: on the answer before that, a 1-period actuation delay that doubles the DDS loop's speed.",
    ),
    (
        "clock_rate_hz",
        "Hz of sim time, in (0, physics_rate_hz]. /clock rate; too low and sim-time timers in other nodes jitter.",
    ),
    (
        "wheel_states_rate_hz",
        "Hz of sim time, in (0, physics_rate_hz]. /wheel_states, /ground_truth/odom, /bumper rate; odometry and control cannot run faster.",
    ),
    (
        "sonar_rate_hz",
        "Hz of sim time, in (0, physics_rate_hz]. Sonar firing rate (real P3-DX: 25 Hz); higher costs CPU, lower reacts late.",
    ),
    (
        "seed",
        "integer. Seed of slip and sonar noise; the same seed gives the same run.",
    ),
    (
        "mass_kg",
        "kg, > 0. M of eq. 3.17 (P3-DX: 9 kg); sets the linear time constant M/K_v.",
    ),
    (
        "inertia_kgm2",
        "kg m^2, > 0. J of eq. 3.18; sets the turning time constant J/K_w.",
    ),
    (
        "wheel_radius_m",
        "m, > 0. Wheel radius (P3-DX: 0.0975); must match odometry's or odometry is scaled wrong.",
    ),
    (
        "wheel_separation_m",
        "m, > 0. Wheel separation L; must match odometry's or the robot will not behave correctly in curves.",
    ),
    (
        "robot_radius_m",
        "m, in (0, cell_size_m]. Footprint disc for collisions; 0.2 (the P3-DX is 381 mm wide; ARIA's 250 mm RobotRadius is half a 0.5 m cell, so that disc would touch every obstacle beside a cell centre). The one radius of every run (launch scripts, executor_eval, tests).",
    ),
    (
        "k_m_n_per_v",
        "N/V, > 0. K_m of eq. 3.17; top speed = K_m * battery / K_v.",
    ),
    (
        "k_v_ns_per_m",
        "N s/m, > 0. K_v of eq. 3.17; with M sets the linear time constant.",
    ),
    (
        "k_d_nm_per_v",
        "N m/V, > 0. K_d of eq. 3.18; top turn rate = K_d * 2 battery / K_w.",
    ),
    (
        "k_w_nms_per_rad",
        "N m s/rad, > 0. K_w of eq. 3.18; with J sets the turning time constant.",
    ),
    (
        "battery_voltage_v",
        "V, > 0. Each wheel voltage saturates at +/- this (P3-DX: 12 V).",
    ),
    (
        "motor_watchdog_s",
        "s, >= 0 (0 = off). Motors stop when /motor_cmd is older; off lets a dead controller drive on.",
    ),
    (
        "encoder_ticks_per_rev",
        "ticks, >= 1. Encoder resolution per wheel turn (P3-DX: 500 x 38.3 = 19150); coarser = noisier odometry.",
    ),
    (
        "wheel_slip_std",
        "fraction, in [0, 0.5]. Per-wheel slip std; 0 = none. Odometry drifts from ground truth by about this.",
    ),
    (
        "wheel_slip_correlation_s",
        "s, > 0. Duration of one slip draw; longer = more systematic drift.",
    ),
    (
        "sonar_noise_std_m",
        "m, >= 0. Gaussian range noise; should match the sonar node's variance.",
    ),
    (
        "sonar_field_of_view_rad",
        "rad, in (0, pi). Cone opening (P3-DX: 30 deg); should match the sonar node's.",
    ),
    (
        "sonar_max_range_m",
        "m, > 0. Farther obstacles give no echo (NaN).",
    ),
    (
        "sonar_rays_per_cone",
        "rays, in [1, 64]. Rays across each cone; 1 misses obstacles off the axis.",
    ),
    (
        "speed_of_sound_mps",
        "m/s, > 0. For the round-trip times; must match the sonar node's or ranges are scaled.",
    ),
    (
        "map_file",
        "path or \"\". map_server YAML or ASCII map; a missing or broken file stops the node.",
    ),
    (
        "map_ascii",
        "list of rows, top first, '#' occupied '.' free, or []. Used when map_file is \"\".",
    ),
    (
        "arena_rows",
        "cells, 1 to 1000. Rows of the empty arena when no map is given (default 10: -2.5..2.5 m).",
    ),
    (
        "arena_cols",
        "cells, 1 to 1000. Columns of the empty arena when no map is given.",
    ),
    (
        "cell_size_m",
        "m, > 0. Cell size of the empty arena and map_ascii (seed: 0.5 m).",
    ),
    (
        "start_x_m",
        "m. Start x in map; must leave the robot disc free of obstacles.",
    ),
    ("start_y_m", "m. Start y in map."),
    (
        "start_yaw_rad",
        "rad. Start heading in map (0 = facing +x).",
    ),
    ("map_frame_id", "frame. Frame of /ground_truth/odom."),
    ("base_frame_id", "frame. Child frame of /ground_truth/odom."),
    (
        "left_wheel_joint",
        "name. JointState name of the left wheel; must match odometry's.",
    ),
    (
        "right_wheel_joint",
        "name. JointState name of the right wheel; must match odometry's.",
    ),
    (
        "arm_enabled",
        "bool. Simulate the 3-DOF arm (seed 001): /arm/joint_states, /arm/target, /arm/contact, /arm/joint_velocity_cmd. Off: no arm topics.",
    ),
    (
        "arm_params_file",
        "path. Arm parameters (section `arm`, params/arm.yaml documents them); \"\" = built-in defaults (the same values; also used when the default file is missing). Must be the arm the policy was trained on, or the executor refuses it.",
    ),
    (
        "arm_lockstep",
        "bool. Wait (up to lockstep_timeout_s, wall) for the /arm/joint_velocity_cmd answering each /arm/joint_states before stepping the arm: the DDS run then equals the in-process one at any real_time_factor. Off at real_time_factor 0 the executor falls behind.",
    ),
    (
        "arm_command_timeout_s",
        "s of sim time, >= 0 (0 = never). A joint velocity command older than this stops the arm; too short and a slow executor's arm stutters.",
    ),
];

impl Params {
    /// The physics step [s].
    pub fn step_dt_s(&self) -> f64 {
        1.0 / self.physics_rate_hz
    }

    /// Wall-clock time one physics step should take when paced, `None` for
    /// `real_time_factor = 0` (run as fast as possible).
    pub fn wall_time_per_step_s(&self) -> Option<f64> {
        (self.real_time_factor > 0.0).then(|| self.step_dt_s() / self.real_time_factor)
    }

    /// Checks every key, returning the first one out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let f = |key, v: f64, ok: bool, expected, consequence| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(ParamError {
                    key,
                    value: v.to_string(),
                    expected,
                    consequence,
                })
            }
        };
        let rate = self.physics_rate_hz;
        f(
            "physics_rate_hz",
            rate,
            (100.0..=100_000.0).contains(&rate),
            "a value in [100, 100000]",
            "the motor dynamics would be integrated too coarsely or the sim would crawl",
        )?;
        f(
            "real_time_factor",
            self.real_time_factor,
            self.real_time_factor >= 0.0,
            "a finite value >= 0 (0 = as fast as possible)",
            "time cannot run backwards",
        )?;
        f(
            "lockstep_timeout_s",
            self.lockstep_timeout_s,
            self.lockstep_timeout_s > 0.0,
            "a finite value > 0",
            "the sim could not wait for the controller at all",
        )?;
        f(
            "lockstep_start_timeout_s",
            self.lockstep_start_timeout_s,
            self.lockstep_start_timeout_s >= 0.0,
            "a finite value >= 0 (0 = no hold)",
            "a wait cannot be negative",
        )?;
        f(
            "arm_command_timeout_s",
            self.arm_command_timeout_s,
            self.arm_command_timeout_s >= 0.0,
            "a finite value >= 0 (0 = never)",
            "a negative age is never reached: a dead executor would drive the arm on",
        )?;
        for (key, v) in [
            ("clock_rate_hz", self.clock_rate_hz),
            ("wheel_states_rate_hz", self.wheel_states_rate_hz),
            ("sonar_rate_hz", self.sonar_rate_hz),
        ] {
            f(
                key,
                v,
                v > 0.0 && v <= rate,
                "a value in (0, physics_rate_hz]",
                "outputs cannot be produced faster than the physics steps",
            )?;
        }
        for (key, v, consequence) in [
            (
                "mass_kg",
                self.mass_kg,
                "the linear dynamics (eq. 3.17) are undefined",
            ),
            (
                "inertia_kgm2",
                self.inertia_kgm2,
                "the turning dynamics (eq. 3.18) are undefined",
            ),
            (
                "wheel_radius_m",
                self.wheel_radius_m,
                "wheel angles cannot be computed",
            ),
            (
                "wheel_separation_m",
                self.wheel_separation_m,
                "the robot will not behave correctly in curves",
            ),
            (
                "k_m_n_per_v",
                self.k_m_n_per_v,
                "the motors would produce no force",
            ),
            (
                "k_v_ns_per_m",
                self.k_v_ns_per_m,
                "speed would grow without bound",
            ),
            (
                "k_d_nm_per_v",
                self.k_d_nm_per_v,
                "the motors would produce no torque",
            ),
            (
                "k_w_nms_per_rad",
                self.k_w_nms_per_rad,
                "turn rate would grow without bound",
            ),
            (
                "battery_voltage_v",
                self.battery_voltage_v,
                "the motors could never be driven",
            ),
            (
                "wheel_slip_correlation_s",
                self.wheel_slip_correlation_s,
                "slip could never be redrawn",
            ),
            (
                "sonar_max_range_m",
                self.sonar_max_range_m,
                "no echo could ever be received",
            ),
            (
                "speed_of_sound_mps",
                self.speed_of_sound_mps,
                "echo times would be infinite",
            ),
            (
                "cell_size_m",
                self.cell_size_m,
                "the arena would have no extent",
            ),
        ] {
            f(key, v, v > 0.0, "a finite value > 0", consequence)?;
        }
        f(
            "robot_radius_m",
            self.robot_radius_m,
            self.robot_radius_m > 0.0 && self.robot_radius_m <= self.cell_size_m,
            "a value in (0, cell_size_m]",
            "a disc wider than a cell could not pass a one-cell corridor the planner uses",
        )?;
        f(
            "motor_watchdog_s",
            self.motor_watchdog_s,
            self.motor_watchdog_s >= 0.0,
            "a finite value >= 0 (0 = off)",
            "a negative watchdog would stop the motors on every step",
        )?;
        f(
            "wheel_slip_std",
            self.wheel_slip_std,
            (0.0..=0.5).contains(&self.wheel_slip_std),
            "a value in [0, 0.5]",
            "more than 50 % slip is a robot on ice, odometry would be meaningless",
        )?;
        f(
            "sonar_noise_std_m",
            self.sonar_noise_std_m,
            self.sonar_noise_std_m >= 0.0,
            "a finite value >= 0",
            "a negative standard deviation is meaningless",
        )?;
        f(
            "sonar_field_of_view_rad",
            self.sonar_field_of_view_rad,
            self.sonar_field_of_view_rad > 0.0
                && self.sonar_field_of_view_rad < std::f64::consts::PI,
            "a value in (0, pi)",
            "the cone would be empty or look backwards",
        )?;
        for (key, v) in [
            ("start_x_m", self.start_x_m),
            ("start_y_m", self.start_y_m),
            ("start_yaw_rad", self.start_yaw_rad),
        ] {
            f(
                key,
                v,
                true,
                "a finite value",
                "the start pose would be undefined",
            )?;
        }
        let int = |key, v: u32, ok: bool, expected, consequence| {
            if ok {
                Ok(())
            } else {
                Err(ParamError {
                    key,
                    value: v.to_string(),
                    expected,
                    consequence,
                })
            }
        };
        int(
            "encoder_ticks_per_rev",
            self.encoder_ticks_per_rev,
            self.encoder_ticks_per_rev >= 1,
            "an integer >= 1",
            "the encoders would never count",
        )?;
        int(
            "lockstep_delay_periods",
            self.lockstep_delay_periods,
            self.lockstep_delay_periods <= 4,
            "an integer in [0, 4]",
            "a longer actuation delay destabilises the velocity loop",
        )?;
        int(
            "sonar_rays_per_cone",
            self.sonar_rays_per_cone,
            (1..=64).contains(&self.sonar_rays_per_cone),
            "an integer in [1, 64]",
            "0 rays see nothing; more than 64 only costs time",
        )?;
        int(
            "arena_rows",
            self.arena_rows,
            (1..=MAX_ARENA_CELLS).contains(&self.arena_rows),
            "an integer in [1, 1000]",
            "0 cells is no arena; above 1000 the occupancy grid and sonar index take gigabytes and a minute to build",
        )?;
        int(
            "arena_cols",
            self.arena_cols,
            (1..=MAX_ARENA_CELLS).contains(&self.arena_cols),
            "an integer in [1, 1000]",
            "0 cells is no arena; above 1000 the occupancy grid and sonar index take gigabytes and a minute to build",
        )?;
        if !self.map_file.is_empty() && !self.map_ascii.is_empty() {
            return Err(ParamError {
                key: "map_ascii",
                value: format!("{} rows", self.map_ascii.len()),
                expected: "[] when map_file is set",
                consequence: "two maps given, it is unclear which one the robot is in",
            });
        }
        for (key, v) in [
            ("map_frame_id", &self.map_frame_id),
            ("base_frame_id", &self.base_frame_id),
        ] {
            if v.is_empty() || v.starts_with('/') {
                return Err(ParamError {
                    key,
                    value: format!("{v:?}"),
                    expected: "a non-empty frame id without a leading '/'",
                    consequence: "tf2 and RViz could not place the ground truth",
                });
            }
        }
        if self.left_wheel_joint.is_empty() || self.left_wheel_joint == self.right_wheel_joint {
            return Err(ParamError {
                key: "right_wheel_joint",
                value: format!("{:?} / {:?}", self.left_wheel_joint, self.right_wheel_joint),
                expected: "two different non-empty joint names",
                consequence: "odometry could not tell the wheels apart",
            });
        }
        Ok(())
    }
}

// The runtime's view of these parameters: the core's own checks, reported as the runtime's
// one-line refusal, and [`DESCRIPTIONS`] for `ros2 param describe`.
// Only the pacing is applied while the sim runs; the world, the robot and the topics are
// built at start, so every other key is read-only.
node_runtime::node_params!(Params, DESCRIPTIONS, run_time: |key: &str| key == "real_time_factor");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_every_description_is_a_key() {
        assert_eq!(
            node_runtime::params::check_defaults_and_descriptions::<Params>(DESCRIPTIONS),
            Ok(())
        );
    }

    #[test]
    fn default_motor_constants_give_the_datasheet_top_speed() {
        // Steady state of eq. 3.17 at e_am = 12 V: V = K_m · 12 / K_v = 4.5 · 12 / 45 = 1.2.
        let p = Params::default();
        let v = p.k_m_n_per_v * p.battery_voltage_v / p.k_v_ns_per_m;
        assert!((v - 1.2).abs() < 1e-12);
    }

    #[test]
    fn rtf_zero_means_unpaced_and_two_means_half_the_wall_time() {
        let p = Params {
            real_time_factor: 0.0,
            ..Params::default()
        };
        assert_eq!(p.wall_time_per_step_s(), None);
        let q = Params {
            real_time_factor: 2.0,
            ..Params::default()
        };
        // 1 ms of sim time per step at 2× → 0.5 ms of wall time.
        assert_eq!(q.wall_time_per_step_s(), Some(0.0005));
    }

    #[test]
    fn configure_fails_with_sonar_faster_than_physics() {
        let p = Params {
            sonar_rate_hz: 2000.0,
            ..Params::default()
        };
        assert_eq!(p.validate().expect_err("must fail").key, "sonar_rate_hz");
    }

    #[test]
    fn configure_fails_with_two_maps() {
        let p = Params {
            map_file: "a.yaml".into(),
            map_ascii: vec!["..".into()],
            ..Params::default()
        };
        assert_eq!(p.validate().expect_err("must fail").key, "map_ascii");
    }

    #[test]
    fn configure_fails_with_negative_slip() {
        let p = Params {
            wheel_slip_std: -0.1,
            ..Params::default()
        };
        let e = p.validate().expect_err("must fail");
        assert_eq!(e.key, "wheel_slip_std");
        assert!(e.to_string().contains("[0, 0.5]"));
    }
    #[test]
    fn params_file_parses_validates_and_documents_every_key() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/sim.yaml");
        let section = node_runtime::params::node_section_of_params_file(path, "sim");
        let p: Params = serde_yaml_ng::from_value(section.clone()).expect("keys match Params");
        assert_eq!(p.validate(), Ok(()));
        for (k, _) in DESCRIPTIONS {
            assert!(section.get(k).is_some(), "{k} missing from params/sim.yaml");
        }
    }
}
