//! Parameters of the `velocity_controller` node (`params/velocity_controller.yaml`).

use serde::{Deserialize, Serialize};

/// A parameter that is out of its range (key, value, expectation, consequence): the
/// runtime's shared refusal type.
pub use node_runtime::params::Refusal as ParamError;

/// The four gains of seed 002, eq. 3.21–3.22.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// K_P1 [V/(m/s)].
    pub kp_linear: f64,
    /// K_I1 [V/m].
    pub ki_linear: f64,
    /// K_P2 [V/(rad/s)].
    pub kp_angular: f64,
    /// K_I2 [V/rad].
    pub ki_angular: f64,
}

impl Gains {
    /// Checks the gains (also used by `set_gains` at run time).
    pub fn validate(&self) -> Result<(), ParamError> {
        for (key, v) in [
            ("kp_linear", self.kp_linear),
            ("ki_linear", self.ki_linear),
            ("kp_angular", self.kp_angular),
            ("ki_angular", self.ki_angular),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError {
                    key,
                    value: v.to_string(),
                    expected: "a finite gain >= 0",
                    consequence: "a negative gain is positive feedback and the robot runs away",
                });
            }
        }
        for (key, kp, ki) in [
            ("kp_linear", self.kp_linear, self.ki_linear),
            ("kp_angular", self.kp_angular, self.ki_angular),
        ] {
            if kp == 0.0 && ki == 0.0 {
                return Err(ParamError {
                    key,
                    value: "0 (with its ki also 0)".to_owned(),
                    expected: "kp > 0 or ki > 0",
                    consequence: "the channel would output 0 V and the robot never moves on it",
                });
            }
        }
        Ok(())
    }
}

/// Every key of `velocity_controller: ros__parameters:`; unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// K_P1 [V/(m/s)] (eq. 3.21).
    pub kp_linear: f64,
    /// K_I1 [V/m] (eq. 3.21).
    pub ki_linear: f64,
    /// K_P2 [V/(rad/s)] (eq. 3.22).
    pub kp_angular: f64,
    /// K_I2 [V/rad] (eq. 3.22).
    pub ki_angular: f64,
    /// Output clamp: no wheel gets more than ± this [V].
    pub battery_voltage_v: f64,
    /// |V| limit on the command [m/s].
    pub max_linear_velocity_mps: f64,
    /// |ω| limit on the command [rad/s].
    pub max_angular_velocity_radps: f64,
    /// Ramp limit on the linear reference [m/s²], 0 = unlimited.
    pub max_linear_acceleration_mps2: f64,
    /// Ramp limit on the angular reference [rad/s²], 0 = unlimited.
    pub max_angular_acceleration_radps2: f64,
    /// A command older than this brakes to zero [s], 0 = never.
    pub cmd_vel_timeout_s: f64,
    /// A measured twist older than this stops the output [s], 0 = never.
    pub odom_timeout_s: f64,
    /// Rate the wrapper runs `update` at [Hz] (with `control_trigger: timer`; with `odom`
    /// the step of the first `/odom` and of stamp gaps that are not > 0).
    pub control_rate_hz: f64,
    /// What runs a control step: each `/odom` or a timer at `control_rate_hz`.
    pub control_trigger: ControlTrigger,
    /// With `control_trigger: lockstep`: longest wall-clock wait for the `/cmd_vel_stamped`
    /// answering an `/odom` [s]; then the controller answers on the command it has (once per
    /// streak it warns, and it does not wait again until a stamped command comes).
    pub cmd_wait_timeout_s: f64,
}

/// What runs the PI update.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControlTrigger {
    /// One `/motor_cmd` per `/odom`, dt from the odometry stamps: the control rate is the
    /// odometry rate, and the sim's lockstep mode can wait for the answer.
    Odom,
    /// A timer at `control_rate_hz` on the node clock, on the latest `/odom`.
    Timer,
    /// As `Odom`, but each `/odom` stamped t is answered only once the commander's
    /// `/cmd_vel_stamped` stamped t (or later) has come, and the command applied is the one
    /// stamped for that instant: every input of the loop is then a function of sim time
    /// (policy_executor's `lockstep` publishes it). Plain `/cmd_vel` is ignored.
    Lockstep,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            // Tuned on the sim's default plant (params/sim.yaml): linear loop
            // 9 s² + (45 + 4.5 K_P1) s + 4.5 K_I1 has poles −5.0, −10.0 for K_P1 = 20,
            // K_I1 = 100; angular loop 0.264 s² + (1.225 + 0.371 K_P2) s + 0.371 K_I2 has
            // poles ≈ −5.2, −13.5 for K_P2 = 10, K_I2 = 50. Both real (no overshoot), ~1 s
            // to settle within 1 %.
            kp_linear: 20.0,
            ki_linear: 100.0,
            kp_angular: 10.0,
            ki_angular: 50.0,
            // P3-DX: 12 V lead-acid batteries (Pioneer 3 operations manual).
            battery_voltage_v: 12.0,
            // P3-DX datasheet: 1.2 m/s translation, 300 °/s rotation.
            max_linear_velocity_mps: 1.2,
            max_angular_velocity_radps: 300.0 * std::f64::consts::PI / 180.0,
            max_linear_acceleration_mps2: 1.5,
            max_angular_acceleration_radps2: 6.0,
            // diff_drive_controller's default.
            cmd_vel_timeout_s: 0.5,
            odom_timeout_s: 0.5,
            control_rate_hz: 100.0,
            control_trigger: ControlTrigger::Odom,
            cmd_wait_timeout_s: 10.0,
        }
    }
}

/// Key and description of every parameter, for the runtime to declare.
pub const DESCRIPTIONS: &[(&str, &str)] = &[
    (
        "kp_linear",
        "V/(m/s), >= 0. K_P1 of eq. 3.21; too high oscillates and saturates, too low is sluggish.",
    ),
    (
        "ki_linear",
        "V/m, >= 0. K_I1 of eq. 3.21; 0 leaves a steady-state speed error, too high overshoots.",
    ),
    (
        "kp_angular",
        "V/(rad/s), >= 0. K_P2 of eq. 3.22; as kp_linear for turning.",
    ),
    (
        "ki_angular",
        "V/rad, >= 0. K_I2 of eq. 3.22; 0 leaves a steady-state turn-rate error.",
    ),
    (
        "battery_voltage_v",
        "V, > 0. No wheel is driven beyond +/- this; above the real battery the integrator winds up.",
    ),
    (
        "max_linear_velocity_mps",
        "m/s, > 0. Commands are clamped to +/- this; above the robot's top speed the loop saturates.",
    ),
    (
        "max_angular_velocity_radps",
        "rad/s, > 0. Commands are clamped to +/- this.",
    ),
    (
        "max_linear_acceleration_mps2",
        "m/s^2, >= 0 (0 = unlimited). Ramp on the reference; too high saturates the motors on steps.",
    ),
    (
        "max_angular_acceleration_radps2",
        "rad/s^2, >= 0 (0 = unlimited). Ramp on the angular reference.",
    ),
    (
        "cmd_vel_timeout_s",
        "s, >= 0 (0 disables). A command older than this brakes to zero; disabling it lets a dead teleop drive on.",
    ),
    (
        "odom_timeout_s",
        "s, >= 0 (0 disables). With no /odom newer than this the output is 0 V and the integrators are emptied; disabled, a dead odometry lets the integrator drive the robot at full voltage.",
    ),
    (
        "control_trigger",
        "odom | timer | lockstep. odom: one /motor_cmd per /odom (needed by the sim's lockstep); timer: at control_rate_hz on the node clock; lockstep: as odom, but each /odom waits for the /cmd_vel_stamped of its stamp (policy_executor lockstep), /cmd_vel is ignored.",
    ),
    (
        "cmd_wait_timeout_s",
        "s of wall time, > 0. With control_trigger lockstep: longest wait for the /cmd_vel_stamped answering an /odom, then answer on the last command (warned once; no more waits until one comes). Must exceed policy_executor's waits and stay below the sim's lockstep_timeout_s.",
    ),
    (
        "control_rate_hz",
        "Hz, in [1, 1000]. Rate of the PI update; too slow for the motor time constant (~0.2 s) oscillates.",
    ),
];

impl Params {
    /// The gains as one value.
    pub fn gains(&self) -> Gains {
        Gains {
            kp_linear: self.kp_linear,
            ki_linear: self.ki_linear,
            kp_angular: self.kp_angular,
            ki_angular: self.ki_angular,
        }
    }

    /// Checks every key, returning the first one out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.gains().validate()?;
        let check = |key, v: f64, ok: bool, expected, consequence| {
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
        check(
            "battery_voltage_v",
            self.battery_voltage_v,
            self.battery_voltage_v > 0.0,
            "a finite value > 0",
            "the output clamp would forbid every voltage",
        )?;
        check(
            "max_linear_velocity_mps",
            self.max_linear_velocity_mps,
            self.max_linear_velocity_mps > 0.0,
            "a finite value > 0",
            "every forward command would be clamped to zero",
        )?;
        check(
            "max_angular_velocity_radps",
            self.max_angular_velocity_radps,
            self.max_angular_velocity_radps > 0.0,
            "a finite value > 0",
            "every turn command would be clamped to zero",
        )?;
        check(
            "max_linear_acceleration_mps2",
            self.max_linear_acceleration_mps2,
            self.max_linear_acceleration_mps2 >= 0.0,
            "a finite value >= 0 (0 = unlimited)",
            "a negative ramp never reaches the command",
        )?;
        check(
            "max_angular_acceleration_radps2",
            self.max_angular_acceleration_radps2,
            self.max_angular_acceleration_radps2 >= 0.0,
            "a finite value >= 0 (0 = unlimited)",
            "a negative ramp never reaches the command",
        )?;
        check(
            "cmd_vel_timeout_s",
            self.cmd_vel_timeout_s,
            self.cmd_vel_timeout_s >= 0.0,
            "a finite value >= 0 (0 disables the timeout)",
            "a negative timeout would brake on every command",
        )?;
        check(
            "cmd_wait_timeout_s",
            self.cmd_wait_timeout_s,
            self.cmd_wait_timeout_s > 0.0,
            "a finite value > 0",
            "the controller could not wait for the commander at all",
        )?;
        check(
            "odom_timeout_s",
            self.odom_timeout_s,
            self.odom_timeout_s >= 0.0,
            "a finite value >= 0 (0 disables the timeout)",
            "a negative timeout would stop the motors on every step",
        )?;
        check(
            "control_rate_hz",
            self.control_rate_hz,
            (1.0..=1000.0).contains(&self.control_rate_hz),
            "a value in [1, 1000]",
            "too slow a loop oscillates against the ~0.2 s motor time constant",
        )?;
        Ok(())
    }
}

// The runtime's view of these parameters: the core's own checks, reported as the runtime's
// one-line refusal, and [`DESCRIPTIONS`] for `ros2 param describe`.
// Every key is applied while the node runs (main.rs rebuilds the core or sets the gains).
node_runtime::node_params!(Params, DESCRIPTIONS, run_time: |_key: &str| true);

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
    fn configure_fails_with_a_negative_gain() {
        let p = Params {
            ki_angular: -1.0,
            ..Params::default()
        };
        let e = p.validate().expect_err("must fail");
        assert_eq!(e.key, "ki_angular");
        assert!(e.to_string().contains("runs away"));
    }

    #[test]
    fn configure_fails_with_both_linear_gains_zero() {
        let p = Params {
            kp_linear: 0.0,
            ki_linear: 0.0,
            ..Params::default()
        };
        assert_eq!(p.validate().expect_err("must fail").key, "kp_linear");
    }

    #[test]
    fn zero_cmd_vel_timeout_is_valid_and_negative_is_not() {
        let ok = Params {
            cmd_vel_timeout_s: 0.0,
            ..Params::default()
        };
        assert_eq!(ok.validate(), Ok(()));
        let bad = Params {
            cmd_vel_timeout_s: -0.1,
            ..Params::default()
        };
        assert_eq!(
            bad.validate().expect_err("must fail").key,
            "cmd_vel_timeout_s"
        );
    }

    #[test]
    fn unknown_key_is_refused() {
        let r: Result<Params, _> = serde_json::from_value(serde_json::json!({"kp": 1.0}));
        assert!(r.is_err());
    }
    #[test]
    fn params_file_parses_validates_and_documents_every_key() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../params/velocity_controller.yaml"
        );
        let text = std::fs::read_to_string(path).expect("params/velocity_controller.yaml exists");
        let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).expect("valid YAML");
        let section = doc["velocity_controller"]["ros__parameters"].clone();
        let p: Params = serde_yaml_ng::from_value(section.clone()).expect("keys match Params");
        assert_eq!(p.validate(), Ok(()));
        for (k, _) in DESCRIPTIONS {
            assert!(
                section.get(k).is_some(),
                "{k} missing from params/velocity_controller.yaml"
            );
        }
    }
}
