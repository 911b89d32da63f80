//! Parameters of the `velocity_controller` node (`params/velocity_controller.yaml`). Each
//! parameter is one row of the table below; `pioneer_params::declare_params!` makes the
//! struct, `Default`, `validate` and the `ros2 param describe` table from it.

use serde::{Deserialize, Serialize};

/// A parameter that is out of its range (key, value, expectation, consequence): the shared
/// refusal type.
pub use pioneer_params::Refusal as ParamError;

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
    /// Checks the gains (also used by `set_gains` at run time): their rows and cross-check
    /// in [`Params`], the one place they are declared.
    pub fn validate(&self) -> Result<(), ParamError> {
        Params {
            kp_linear: self.kp_linear,
            ki_linear: self.ki_linear,
            kp_angular: self.kp_angular,
            ki_angular: self.ki_angular,
            ..Params::default()
        }
        .validate()
    }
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

// The default gains are tuned on the sim's default plant (params/sim.yaml): linear loop
// 9 s² + (45 + 4.5 K_P1) s + 4.5 K_I1 has poles −5.0, −10.0 for K_P1 = 20, K_I1 = 100;
// angular loop 0.264 s² + (1.225 + 0.371 K_P2) s + 0.371 K_I2 has poles ≈ −5.2, −13.5 for
// K_P2 = 10, K_I2 = 50. Both real (no overshoot), ~1 s to settle within 1 %.
pioneer_params::declare_params! {
    /// Every key of `velocity_controller: ros__parameters:`; unknown keys are refused.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct Params {
        /// K_P1 of eq. 3.21; too high oscillates and saturates, too low is sluggish.
        kp_linear: f64 = 20.0, "V/(m/s)", (x >= 0),
            "a negative gain is positive feedback and the robot runs away";
        /// K_I1 of eq. 3.21; 0 leaves a steady-state speed error, too high overshoots.
        ki_linear: f64 = 100.0, "V/m", (x >= 0),
            "a negative gain is positive feedback and the robot runs away";
        /// K_P2 of eq. 3.22; as kp_linear for turning.
        kp_angular: f64 = 10.0, "V/(rad/s)", (x >= 0),
            "a negative gain is positive feedback and the robot runs away";
        /// K_I2 of eq. 3.22; 0 leaves a steady-state turn-rate error.
        ki_angular: f64 = 50.0, "V/rad", (x >= 0),
            "a negative gain is positive feedback and the robot runs away";
        /// No wheel is driven beyond +/- this (P3-DX: 12 V lead-acid batteries, Pioneer 3
        /// operations manual); above the real battery the integrator winds up.
        battery_voltage_v: f64 = 12.0, "V", (x > 0),
            "the output clamp would forbid every voltage";
        /// Commands are clamped to +/- this (P3-DX datasheet: 1.2 m/s); above the robot's
        /// top speed the loop saturates.
        max_linear_velocity_mps: f64 = 1.2, "m/s", (x > 0),
            "every forward command would be clamped to zero";
        /// Commands are clamped to +/- this (P3-DX datasheet: 300 °/s).
        max_angular_velocity_radps: f64 = 300.0 * std::f64::consts::PI / 180.0, "rad/s",
            (x > 0), "every turn command would be clamped to zero";
        /// Ramp on the reference; too high saturates the motors on steps.
        max_linear_acceleration_mps2: f64 = 1.5, "m/s^2", (x >= 0) "0 = unlimited",
            "a negative ramp never reaches the command";
        /// Ramp on the angular reference.
        max_angular_acceleration_radps2: f64 = 6.0, "rad/s^2", (x >= 0) "0 = unlimited",
            "a negative ramp never reaches the command";
        /// A command older than this brakes to zero (diff_drive_controller's default);
        /// disabling it lets a dead teleop drive on.
        cmd_vel_timeout_s: f64 = 0.5, "s", (x >= 0) "0 disables the timeout",
            "a negative timeout would brake on every command";
        /// With no /odom newer than this the output is 0 V and the integrators are emptied;
        /// disabled, a dead odometry lets the integrator drive the robot at full voltage.
        odom_timeout_s: f64 = 0.5, "s", (x >= 0) "0 disables the timeout",
            "a negative timeout would stop the motors on every step";
        /// Rate of the PI update (with control_trigger timer; with odom the step of the first
        /// /odom and of stamp gaps that are not > 0); too slow for the motor time constant
        /// (~0.2 s) oscillates.
        control_rate_hz: f64 = 100.0, "Hz", (1 <= x <= 1000),
            "too slow a loop oscillates against the ~0.2 s motor time constant";
        /// odom: one /motor_cmd per /odom (needed by the sim's lockstep); timer: at
        /// control_rate_hz on the node clock; lockstep: as odom, but each /odom waits for the
        /// /cmd_vel_stamped of its stamp (policy_executor lockstep), /cmd_vel is ignored.
        control_trigger: ControlTrigger = ControlTrigger::Odom, "odom | timer | lockstep", -;
        /// With control_trigger lockstep: longest wait for the /cmd_vel_stamped answering an
        /// /odom, then answer on the last command (warned once; no more waits until one
        /// comes). Must exceed policy_executor's waits and stay below the sim's
        /// lockstep_timeout_s.
        cmd_wait_timeout_s: f64 = 10.0, "s of wall time", (x > 0),
            "the controller could not wait for the commander at all";
    }
    // Every key is applied while the node runs (the node's core restarts the controller or
    // sets the gains).
    applied_at_run_time: |_key| true;
    cross_checks: Self::each_channel_has_a_gain;
}

/// Key and description of every parameter, for the runtime to declare.
pub const DESCRIPTIONS: &[(&str, &str)] = Params::DESCRIPTIONS;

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

    /// Each channel has kp > 0 or ki > 0.
    fn each_channel_has_a_gain(&self) -> Result<(), ParamError> {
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
