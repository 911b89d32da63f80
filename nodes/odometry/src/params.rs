//! Parameters of the `odometry` node (`params/odometry.yaml`), validated once at start.
//! Each parameter is one row of the table below (type, default, unit, range, what goes
//! wrong outside it, what it does); `pioneer_params::declare_params!` makes the struct,
//! `Default`, `validate` and the `ros2 param describe` table from it.

use serde::{Deserialize, Serialize};

/// A parameter that is out of its range (key, value, expectation, consequence): the shared
/// refusal type.
pub use pioneer_params::Refusal as ParamError;

/// What the pose is integrated from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegrateFrom {
    /// Encoder position deltas (what real odometry does; quantisation does not accumulate).
    Position,
    /// Wheel velocities × dt (diff_drive_controller's `open_loop`-like `update_from_vel`).
    Velocity,
}

pioneer_params::declare_params! {
    /// Every key of `odometry: ros__parameters:`; unknown keys are refused.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct Params {
        /// Wheel radius R (eq. 3.3; P3-DX datasheet: 195 mm wheels); if wrong, distances are
        /// scaled wrong.
        wheel_radius_m: f64 = 0.0975, "m", (x > 0), "distances would be scaled wrong";
        /// Distance between the wheels L (eq. 3.5; the P3-DX wheel base, see params/sim.yaml
        /// for the source); if wrong, the robot will not behave correctly in curves.
        wheel_separation_m: f64 = 0.33, "m", (x > 0),
            "the robot will not behave correctly in curves";
        /// JointState name of the left wheel; if wrong, no odometry is published.
        left_wheel_joint: String = "left_wheel_joint".to_owned(), "name", non_empty,
            "no wheel state would ever match, so no odometry is published";
        /// JointState name of the right wheel, not the left's; if wrong, no odometry is
        /// published.
        right_wheel_joint: String = "right_wheel_joint".to_owned(), "name", non_empty,
            "no wheel state would ever match, so no odometry is published";
        /// Encoder deltas (recommended) or velocity x dt; velocity accumulates timing jitter.
        integrate_from: IntegrateFrom = IntegrateFrom::Position, "position | velocity", -;
        /// Parent frame of the pose (header.frame_id); if wrong, tf2 cannot connect map to
        /// the robot.
        odom_frame_id: String = "odom".to_owned(), "frame", frame_id,
            "tf2 could not connect the frames";
        /// Child frame (child_frame_id); if wrong, sensors on base_link float free.
        base_frame_id: String = "base_link".to_owned(), "frame", frame_id,
            "tf2 could not connect the frames";
        /// Publish odom -> base_link on /tf; turn off only if another node publishes it.
        enable_odom_tf: bool = true, "bool", -;
        /// Diagonal of the pose covariance [x, y, z, rx, ry, rz] (diff_drive_controller's
        /// defaults). If wrong, fusion nodes trust the odometry too much or too little.
        pose_covariance_diagonal: [f64; 6] = [0.001, 0.001, 0.001, 0.001, 0.001, 0.01],
            "m^2/rad^2", (each x >= 0),
            "a negative variance makes the covariance meaningless to fusion nodes";
        /// Diagonal of the twist covariance [vx, vy, vz, wx, wy, wz]. As for the pose.
        twist_covariance_diagonal: [f64; 6] = [0.001, 0.001, 0.001, 0.001, 0.001, 0.01],
            "(m/s)^2/(rad/s)^2", (each x >= 0),
            "a negative variance makes the covariance meaningless to fusion nodes";
    }
    // Every key is applied while the node runs (the node's core is rebuilt from them).
    applied_at_run_time: |_key| true;
    cross_checks: Self::two_wheel_joints;
}

/// Key and description of every parameter, for the runtime to declare.
pub const DESCRIPTIONS: &[(&str, &str)] = Params::DESCRIPTIONS;

impl Params {
    /// The two wheels read different joints.
    fn two_wheel_joints(&self) -> Result<(), ParamError> {
        if self.left_wheel_joint == self.right_wheel_joint {
            return Err(ParamError {
                key: "right_wheel_joint",
                value: format!("{:?}", self.right_wheel_joint),
                expected: "a name different from left_wheel_joint",
                consequence: "both wheels would read the same joint and the robot never turns",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_parse_from_a_flat_map() {
        assert_eq!(
            pioneer_params::check_defaults_and_descriptions::<Params>(DESCRIPTIONS),
            Ok(())
        );
        let p: Params = serde_json::from_value(serde_json::json!({
            "wheel_separation_m": 0.4, "integrate_from": "velocity"
        }))
        .expect("parses");
        assert_eq!(p.wheel_separation_m, 0.4);
        assert_eq!(p.integrate_from, IntegrateFrom::Velocity);
        assert_eq!(p.wheel_radius_m, 0.0975);
    }

    #[test]
    fn configure_fails_with_zero_wheel_separation() {
        let p = Params {
            wheel_separation_m: 0.0,
            ..Params::default()
        };
        let e = p.validate().expect_err("must fail");
        assert_eq!(e.key, "wheel_separation_m");
        assert!(e.to_string().contains("curves"));
    }

    #[test]
    fn configure_fails_with_the_same_joint_for_both_wheels() {
        let p = Params {
            right_wheel_joint: "left_wheel_joint".to_owned(),
            ..Params::default()
        };
        assert_eq!(
            p.validate().expect_err("must fail").key,
            "right_wheel_joint"
        );
    }

    #[test]
    fn configure_fails_with_a_negative_variance() {
        let p = Params {
            twist_covariance_diagonal: [0.0, 0.0, 0.0, 0.0, 0.0, -1.0],
            ..Params::default()
        };
        assert_eq!(
            p.validate().expect_err("must fail").key,
            "twist_covariance_diagonal"
        );
    }

    #[test]
    fn unknown_key_and_every_description_match_the_struct() {
        let r: Result<Params, _> = serde_json::from_value(serde_json::json!({"wheel_radius": 1.0}));
        assert!(r.is_err());
        for (k, _) in DESCRIPTIONS {
            let one: Result<Params, _> =
                serde_json::from_value(serde_json::json!({ *k: serde_json::Value::Null }));
            // Null is the wrong type for every key, so the error must name the key's type,
            // not "unknown field": that proves the key exists.
            let msg = one.expect_err("null is never valid").to_string();
            assert!(!msg.contains("unknown field"), "{k}: {msg}");
        }
    }
    #[test]
    fn params_file_parses_validates_and_documents_every_key() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/odometry.yaml");
        let section = pioneer_params::node_section_of_params_file(path, "odometry");
        let p: Params = serde_yaml_ng::from_value(section.clone()).expect("keys match Params");
        assert_eq!(p.validate(), Ok(()));
        for (k, _) in DESCRIPTIONS {
            assert!(
                section.get(k).is_some(),
                "{k} missing from params/odometry.yaml"
            );
        }
    }
}
