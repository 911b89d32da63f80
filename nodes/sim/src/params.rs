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
//!
//! Each parameter is one row of the table below (type, default, unit, range, what goes
//! wrong outside it, what it does); `pioneer_params::declare_params!` makes the struct,
//! `Default`, `validate` and the `ros2 param describe` table from it. The checks across
//! keys follow the table.

use serde::{Deserialize, Serialize};

/// A parameter that is out of its range (key, value, expectation, consequence): the shared
/// refusal type.
pub use pioneer_params::Refusal as ParamError;

/// The largest empty arena side [cells] (the policy format's limit, grid_policy's
/// `MAX_GRID_CELLS`; the `arena_rows` / `arena_cols` rows state it as their bound).
pub const MAX_ARENA_CELLS: u32 = 1000;

/// P3-DX wheel separation [m] (see the module doc).
const WHEEL_SEPARATION_M: f64 = 0.33;
/// K_m of eq. 3.17 [N/V] (see the module doc).
const K_M: f64 = 4.5;
/// K_v of eq. 3.17 [N·s/m] (see the module doc).
const K_V: f64 = 45.0;

pioneer_params::declare_params! {
    /// Every key of `sim: ros__parameters:`; unknown keys are refused.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct Params {
        /// Fixed physics step; below 100 Hz the motor dynamics (~0.2 s) are integrated too
        /// coarsely.
        physics_rate_hz: f64 = 1000.0, "Hz", (100 <= x <= 100000),
            "the motor dynamics would be integrated too coarsely or the sim would crawl";
        /// Sim seconds per wall second (1 = wall clock, k = k× faster); nodes without
        /// use_sim_time see time run wrong if != 1.
        real_time_factor: f64 = 1.0, "x", (x >= 0) "0 = as fast as possible",
            "time cannot run backwards";
        /// After each /wheel_states wait for the answering /motor_cmd before stepping on (a
        /// closed loop through DDS stays closed at any speed); off at real_time_factor 0 the
        /// controller falls behind and the loop is not closed.
        lockstep: bool = false, "bool", -;
        /// Longest wait for that answer, then warn and step on; too short and a busy machine
        /// opens the loop.
        lockstep_timeout_s: f64 = 0.5, "s of wall time", (x > 0),
            "the sim could not wait for the controller at all";
        /// With lockstep, hold sim time at the first control period until the first
        /// /motor_cmd ever (resending that period's topics every 0.2 s), for up to this
        /// long: the run then starts at the same sim time whichever node joins last.
        lockstep_start_timeout_s: f64 = 0.0, "s of wall time", (x >= 0) "0 = no hold",
            "a wait cannot be negative";
        /// 0: each period runs on the answer to the one before (strict); 1: on the answer
        /// before that, a 1-period actuation delay that doubles the DDS loop's speed.
        lockstep_delay_periods: u32 = 0, "periods", (0 <= n <= 4),
            "a longer actuation delay destabilises the velocity loop";
        /// /clock rate, at most physics_rate_hz; too low and sim-time timers in other nodes
        /// jitter.
        clock_rate_hz: f64 = 100.0, "Hz of sim time", (x > 0),
            "outputs cannot be produced faster than the physics steps";
        /// /wheel_states, /ground_truth/odom, /bumper rate, at most physics_rate_hz;
        /// odometry and control cannot run faster.
        wheel_states_rate_hz: f64 = 100.0, "Hz of sim time", (x > 0),
            "outputs cannot be produced faster than the physics steps";
        /// Sonar firing (and /sonar/echo) rate, at most physics_rate_hz (Pioneer 3
        /// operations manual: each array fires at 25 Hz); higher costs CPU, lower reacts
        /// late.
        sonar_rate_hz: f64 = 25.0, "Hz of sim time", (x > 0),
            "outputs cannot be produced faster than the physics steps";
        /// Seed of slip and sonar noise; the same seed gives the same run.
        seed: u64 = 42, "integer", -;
        /// M of eq. 3.17 (P3-DX: 9 kg); sets the linear time constant M/K_v.
        mass_kg: f64 = 9.0, "kg", (x > 0), "the linear dynamics (eq. 3.17) are undefined";
        /// J of eq. 3.18; sets the turning time constant J/K_w.
        inertia_kgm2: f64 = 0.264, "kg m^2", (x > 0),
            "the turning dynamics (eq. 3.18) are undefined";
        /// Wheel radius R (P3-DX: 0.0975); must match odometry's or odometry is scaled
        /// wrong.
        wheel_radius_m: f64 = 0.0975, "m", (x > 0), "wheel angles cannot be computed";
        /// Wheel separation L; must match odometry's or the robot will not behave correctly
        /// in curves.
        wheel_separation_m: f64 = WHEEL_SEPARATION_M, "m", (x > 0),
            "the robot will not behave correctly in curves";
        /// Footprint disc for collisions, at most cell_size_m; 0.2 (the P3-DX is 381 mm
        /// wide; ARIA's 250 mm RobotRadius is half a 0.5 m cell, so that disc would touch
        /// every obstacle beside a cell centre). The one radius of every run (launch
        /// scripts, executor_eval, tests).
        robot_radius_m: f64 = 0.2, "m", (x > 0),
            "a disc wider than a cell could not pass a one-cell corridor the planner uses";
        /// K_m of eq. 3.17; top speed = K_m * battery / K_v.
        k_m_n_per_v: f64 = K_M, "N/V", (x > 0), "the motors would produce no force";
        /// K_v of eq. 3.17; with M sets the linear time constant.
        k_v_ns_per_m: f64 = K_V, "N s/m", (x > 0), "speed would grow without bound";
        /// K_d of eq. 3.18 (K_m L / 4); top turn rate = K_d * 2 battery / K_w.
        k_d_nm_per_v: f64 = K_M * WHEEL_SEPARATION_M / 4.0, "N m/V", (x > 0),
            "the motors would produce no torque";
        /// K_w of eq. 3.18 (K_v L^2 / 4); with J sets the turning time constant.
        k_w_nms_per_rad: f64 = K_V * WHEEL_SEPARATION_M * WHEEL_SEPARATION_M / 4.0,
            "N m s/rad", (x > 0), "turn rate would grow without bound";
        /// Each wheel voltage saturates at +/- this (P3-DX: 12 V).
        battery_voltage_v: f64 = 12.0, "V", (x > 0), "the motors could never be driven";
        /// Motors stop when /motor_cmd is older (the P3 firmware's watchdog); off lets a
        /// dead controller drive on.
        motor_watchdog_s: f64 = 0.5, "s", (x >= 0) "0 = off",
            "a negative watchdog would stop the motors on every step";
        /// Encoder resolution per wheel turn (P3-DX: 500 x 38.3 = 19150); coarser = noisier
        /// odometry.
        encoder_ticks_per_rev: u32 = 19_150, "ticks", (n >= 1),
            "the encoders would never count";
        /// Per-wheel slip std; 0 = none. Odometry drifts from ground truth by about this.
        wheel_slip_std: f64 = 0.01, "fraction", (0 <= x <= 0.5),
            "more than 50 % slip is a robot on ice, odometry would be meaningless";
        /// Duration of one slip draw; longer = more systematic drift.
        wheel_slip_correlation_s: f64 = 0.5, "s", (x > 0), "slip could never be redrawn";
        /// Gaussian range noise; should match the sonar node's variance.
        sonar_noise_std_m: f64 = 0.01, "m", (x >= 0),
            "a negative standard deviation is meaningless";
        /// Cone opening (P3-DX: 30 deg); should match the sonar node's.
        sonar_field_of_view_rad: f64 = sonar::P3DX_FIELD_OF_VIEW_RAD, "rad", (0 < x < pi),
            "the cone would be empty or look backwards";
        /// Farther obstacles give no echo (NaN).
        sonar_max_range_m: f64 = sonar::P3DX_MAX_RANGE_M, "m", (x > 0),
            "no echo could ever be received";
        /// Rays across each cone; 1 misses obstacles off the axis.
        sonar_rays_per_cone: u32 = 5, "rays", (1 <= n <= 64),
            "0 rays see nothing; more than 64 only costs time";
        /// For the round-trip times; must match the sonar node's or ranges are scaled.
        speed_of_sound_mps: f64 = sonar::SPEED_OF_SOUND_MPS, "m/s", (x > 0),
            "echo times would be infinite";
        /// map_server YAML or ASCII map ("" = use map_ascii or an empty arena); a missing or
        /// broken file stops the node.
        map_file: String = String::new(), "path or \"\"", -;
        /// Inline ASCII map, rows top first ('#' occupied, '.' free), or []; used when
        /// map_file is "".
        map_ascii: Vec<String> = Vec::new(), "list of rows", -;
        /// Rows of the empty arena when no map is given (default 10: -2.5..2.5 m).
        arena_rows: u32 = 10, "cells", (1 <= n <= 1000),
            "0 cells is no arena; above 1000 the occupancy grid and sonar index take gigabytes and a minute to build";
        /// Columns of the empty arena when no map is given.
        arena_cols: u32 = 10, "cells", (1 <= n <= 1000),
            "0 cells is no arena; above 1000 the occupancy grid and sonar index take gigabytes and a minute to build";
        /// Cell size of the empty arena and map_ascii (seed: 0.5 m).
        cell_size_m: f64 = 0.5, "m", (x > 0), "the arena would have no extent";
        /// Start x in map; must leave the robot disc free of obstacles.
        start_x_m: f64 = 0.0, "m", finite, "the start pose would be undefined";
        /// Start y in map.
        start_y_m: f64 = 0.0, "m", finite, "the start pose would be undefined";
        /// Start heading in map (0 = facing +x).
        start_yaw_rad: f64 = 0.0, "rad", finite, "the start pose would be undefined";
        /// Frame of /ground_truth/odom.
        map_frame_id: String = "map".to_owned(), "frame", frame_id,
            "tf2 and RViz could not place the ground truth";
        /// Child frame of /ground_truth/odom.
        base_frame_id: String = "base_link".to_owned(), "frame", frame_id,
            "tf2 and RViz could not place the ground truth";
        /// JointState name of the left wheel (non-empty, not the right's); must match
        /// odometry's.
        left_wheel_joint: String = "left_wheel_joint".to_owned(), "name", -;
        /// JointState name of the right wheel; must match odometry's.
        right_wheel_joint: String = "right_wheel_joint".to_owned(), "name", -;
        /// Simulate the 3-DOF arm (seed 001): /arm/joint_states, /arm/target, /arm/contact,
        /// /arm/joint_velocity_cmd. Off: no arm topics.
        arm_enabled: bool = false, "bool", -;
        /// Arm parameters (section `arm`, params/arm.yaml documents them); "" = built-in
        /// defaults (the same values; also used when the default file is missing). Must be
        /// the arm the policy was trained on, or the executor refuses it.
        arm_params_file: String = "params/arm.yaml".to_owned(), "path", -;
        /// Wait (up to lockstep_timeout_s, wall) for the /arm/joint_velocity_cmd answering
        /// each /arm/joint_states before stepping the arm: the DDS run then equals the
        /// in-process one at any real_time_factor. Off at real_time_factor 0 the executor
        /// falls behind.
        arm_lockstep: bool = false, "bool", -;
        /// A joint velocity command older than this stops the arm; too short and a slow
        /// executor's arm stutters.
        arm_command_timeout_s: f64 = 0.5, "s of sim time", (x >= 0) "0 = never",
            "a negative age is never reached: a dead executor would drive the arm on";
    }
    // Only the pacing is applied while the sim runs; the world, the robot and the topics
    // are built at start, so every other key is read-only.
    applied_at_run_time: |key| key == "real_time_factor";
    cross_checks: Self::rates_within_physics, Self::robot_fits_a_cell, Self::one_map,
        Self::two_wheel_joints;
}

/// Key and description of every parameter, for the runtime to declare.
pub const DESCRIPTIONS: &[(&str, &str)] = Params::DESCRIPTIONS;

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

    /// No output rate above the physics rate.
    fn rates_within_physics(&self) -> Result<(), ParamError> {
        for (key, v) in [
            ("clock_rate_hz", self.clock_rate_hz),
            ("wheel_states_rate_hz", self.wheel_states_rate_hz),
            ("sonar_rate_hz", self.sonar_rate_hz),
        ] {
            if v > self.physics_rate_hz {
                return Err(ParamError {
                    key,
                    value: v.to_string(),
                    expected: "a value in (0, physics_rate_hz]",
                    consequence: "outputs cannot be produced faster than the physics steps",
                });
            }
        }
        Ok(())
    }

    /// The robot disc fits a cell.
    fn robot_fits_a_cell(&self) -> Result<(), ParamError> {
        if self.robot_radius_m <= self.cell_size_m {
            return Ok(());
        }
        Err(ParamError {
            key: "robot_radius_m",
            value: self.robot_radius_m.to_string(),
            expected: "a value in (0, cell_size_m]",
            consequence: "a disc wider than a cell could not pass a one-cell corridor the planner uses",
        })
    }

    /// At most one map.
    fn one_map(&self) -> Result<(), ParamError> {
        if !self.map_file.is_empty() && !self.map_ascii.is_empty() {
            return Err(ParamError {
                key: "map_ascii",
                value: format!("{} rows", self.map_ascii.len()),
                expected: "[] when map_file is set",
                consequence: "two maps given, it is unclear which one the robot is in",
            });
        }
        Ok(())
    }

    /// Two different, non-empty wheel joint names.
    fn two_wheel_joints(&self) -> Result<(), ParamError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_every_description_is_a_key() {
        assert_eq!(
            pioneer_params::check_defaults_and_descriptions::<Params>(DESCRIPTIONS),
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
    fn the_arena_rows_state_max_arena_cells_as_their_bound() {
        for (rows, cols) in [(MAX_ARENA_CELLS, 1), (1, MAX_ARENA_CELLS)] {
            let p = Params {
                arena_rows: rows,
                arena_cols: cols,
                ..Params::default()
            };
            assert_eq!(p.validate(), Ok(()));
        }
        let rows = Params {
            arena_rows: MAX_ARENA_CELLS + 1,
            ..Params::default()
        };
        assert_eq!(rows.validate().expect_err("too many").key, "arena_rows");
        let cols = Params {
            arena_cols: MAX_ARENA_CELLS + 1,
            ..Params::default()
        };
        assert_eq!(cols.validate().expect_err("too many").key, "arena_cols");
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
        let section = pioneer_params::node_section_of_params_file(path, "sim");
        let p: Params = serde_yaml_ng::from_value(section.clone()).expect("keys match Params");
        assert_eq!(p.validate(), Ok(()));
        for (k, _) in DESCRIPTIONS {
            assert!(section.get(k).is_some(), "{k} missing from params/sim.yaml");
        }
    }
}
