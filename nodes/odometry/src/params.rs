//! Parameters of the `odometry` node (`params/odometry.yaml`), validated once at start.

use serde::{Deserialize, Serialize};

/// A parameter that is out of its range (key, value, expectation, consequence): the
/// runtime's shared refusal type.
pub use node_runtime::params::Refusal as ParamError;

/// What the pose is integrated from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegrateFrom {
    /// Encoder position deltas (what real odometry does; quantisation does not accumulate).
    Position,
    /// Wheel velocities × dt (diff_drive_controller's `open_loop`-like `update_from_vel`).
    Velocity,
}

/// Every key of `odometry: ros__parameters:`; unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Wheel radius R [m].
    pub wheel_radius_m: f64,
    /// Distance between the wheel contact points L [m].
    pub wheel_separation_m: f64,
    /// `JointState` name of the left wheel.
    pub left_wheel_joint: String,
    /// `JointState` name of the right wheel.
    pub right_wheel_joint: String,
    /// `position` or `velocity`.
    pub integrate_from: IntegrateFrom,
    /// Frame of the pose (header.frame_id).
    pub odom_frame_id: String,
    /// Frame of the robot (child_frame_id).
    pub base_frame_id: String,
    /// Publish `odom` → `base_link` on `/tf`.
    pub enable_odom_tf: bool,
    /// Diagonal of the pose covariance (x, y, z, rot x, rot y, rot z) [m², rad²].
    pub pose_covariance_diagonal: [f64; 6],
    /// Diagonal of the twist covariance [(m/s)², (rad/s)²].
    pub twist_covariance_diagonal: [f64; 6],
}

impl Default for Params {
    fn default() -> Self {
        Params {
            // P3-DX datasheet: 195 mm wheel diameter.
            wheel_radius_m: 0.0975,
            // P3-DX wheel base; see params/sim.yaml for the source.
            wheel_separation_m: 0.33,
            left_wheel_joint: "left_wheel_joint".to_owned(),
            right_wheel_joint: "right_wheel_joint".to_owned(),
            integrate_from: IntegrateFrom::Position,
            odom_frame_id: "odom".to_owned(),
            base_frame_id: "base_link".to_owned(),
            enable_odom_tf: true,
            // diff_drive_controller's defaults.
            pose_covariance_diagonal: [0.001, 0.001, 0.001, 0.001, 0.001, 0.01],
            twist_covariance_diagonal: [0.001, 0.001, 0.001, 0.001, 0.001, 0.01],
        }
    }
}

/// Key and description of every parameter, for the runtime to declare.
pub const DESCRIPTIONS: &[(&str, &str)] = &[
    (
        "wheel_radius_m",
        "m, > 0. Wheel radius R (eq. 3.3); if wrong, distances are scaled wrong.",
    ),
    (
        "wheel_separation_m",
        "m, > 0. Distance between the wheels L (eq. 3.5); if wrong, the robot will not behave correctly in curves.",
    ),
    (
        "left_wheel_joint",
        "JointState name of the left wheel, non-empty; if wrong, no odometry is published.",
    ),
    (
        "right_wheel_joint",
        "JointState name of the right wheel, non-empty; if wrong, no odometry is published.",
    ),
    (
        "integrate_from",
        "position | velocity. Encoder deltas (recommended) or velocity x dt; velocity accumulates timing jitter.",
    ),
    (
        "odom_frame_id",
        "frame, non-empty, no leading '/'. Parent frame of the pose; if wrong, tf2 cannot connect map to the robot.",
    ),
    (
        "base_frame_id",
        "frame, non-empty, no leading '/'. Child frame; if wrong, sensors on base_link float free.",
    ),
    (
        "enable_odom_tf",
        "bool. Publish odom -> base_link on /tf; turn off only if another node publishes it.",
    ),
    (
        "pose_covariance_diagonal",
        "[x, y, z, rx, ry, rz] m^2/rad^2, each >= 0. If wrong, fusion nodes trust the odometry too much or too little.",
    ),
    (
        "twist_covariance_diagonal",
        "[vx, vy, vz, wx, wy, wz] (m/s)^2/(rad/s)^2, each >= 0. As for the pose.",
    ),
];

impl Params {
    /// Checks every key, returning the first one out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive(
            "wheel_radius_m",
            self.wheel_radius_m,
            "distances would be scaled wrong",
        )?;
        positive(
            "wheel_separation_m",
            self.wheel_separation_m,
            "the robot will not behave correctly in curves",
        )?;
        for (key, v) in [
            ("left_wheel_joint", &self.left_wheel_joint),
            ("right_wheel_joint", &self.right_wheel_joint),
        ] {
            if v.is_empty() {
                return Err(ParamError {
                    key,
                    value: "\"\"".to_owned(),
                    expected: "a non-empty joint name",
                    consequence: "no wheel state would ever match, so no odometry is published",
                });
            }
        }
        if self.left_wheel_joint == self.right_wheel_joint {
            return Err(ParamError {
                key: "right_wheel_joint",
                value: format!("{:?}", self.right_wheel_joint),
                expected: "a name different from left_wheel_joint",
                consequence: "both wheels would read the same joint and the robot never turns",
            });
        }
        for (key, v) in [
            ("odom_frame_id", &self.odom_frame_id),
            ("base_frame_id", &self.base_frame_id),
        ] {
            if v.is_empty() || v.starts_with('/') {
                return Err(ParamError {
                    key,
                    value: format!("{v:?}"),
                    expected: "a non-empty frame id without a leading '/'",
                    consequence: "tf2 could not connect the frames",
                });
            }
        }
        for (key, diag) in [
            ("pose_covariance_diagonal", &self.pose_covariance_diagonal),
            ("twist_covariance_diagonal", &self.twist_covariance_diagonal),
        ] {
            if diag.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(ParamError {
                    key,
                    value: format!("{diag:?}"),
                    expected: "six finite values >= 0",
                    consequence: "a negative variance makes the covariance meaningless to fusion nodes",
                });
            }
        }
        Ok(())
    }
}

fn positive(key: &'static str, v: f64, consequence: &'static str) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError {
            key,
            value: v.to_string(),
            expected: "a finite value > 0",
            consequence,
        })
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
    fn defaults_are_valid_and_parse_from_a_flat_map() {
        assert_eq!(
            node_runtime::params::check_defaults_and_descriptions::<Params>(DESCRIPTIONS),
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
        let section = node_runtime::params::node_section_of_params_file(path, "odometry");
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
