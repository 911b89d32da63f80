//! Arm parameters: geometry, joint and velocity limits, ground threshold, the object and its
//! placement. Read from the `arm:` section of a ROS 2 params file (`params/arm.yaml`, the
//! `/**:` wildcard too); every key has a default, every value is range-checked, and an error
//! names the key, the file and the expected range (DESIGN.md, "Command line of every node").

use serde::{Deserialize, Serialize};
use serde_yaml_ng::Value;

use crate::ArmError;

/// Joint index of the base yaw joint (rotation about `arm_base` z).
pub const BASE: usize = 0;
/// Joint index of the shoulder pitch joint.
pub const SHOULDER: usize = 1;
/// Joint index of the elbow pitch joint.
pub const ELBOW: usize = 2;
/// Joint names on `/arm/joint_states`, in joint-index order (DESIGN.md, topics table).
pub const JOINT_NAMES: [&str; 3] = ["base_joint", "shoulder_joint", "elbow_joint"];

/// Everything the simulated arm needs; field names are the parameter keys.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmParams {
    /// Height of the shoulder axis above the ground [m].
    pub base_height_m: f64,
    /// Shoulder → elbow [m].
    pub upper_arm_length_m: f64,
    /// Elbow → wrist (gripper root) [m].
    pub forearm_length_m: f64,
    /// Wrist → gripper tip [m]; the gripper continues the forearm's direction.
    pub gripper_length_m: f64,
    /// Radius of the upper-arm and forearm capsules used for contacts [m].
    pub link_radius_m: f64,
    /// Half width of the gripper box (its capsule radius) [m].
    pub gripper_half_width_m: f64,
    /// Lower joint limits, order base, shoulder, elbow [rad].
    pub joint_min_rad: [f64; 3],
    /// Upper joint limits, order base, shoulder, elbow [rad].
    pub joint_max_rad: [f64; 3],
    /// Magnitude limit of each joint velocity command [rad/s].
    pub joint_velocity_limit_radps: [f64; 3],
    /// The draft's `groundContact`: an arm part whose lowest point is below this is in
    /// ground contact [m] (seed 001, section 4 listing).
    pub ground_contact_m: f64,
    /// Radius of the cylindrical object [m].
    pub object_radius_m: f64,
    /// Height of the object, standing on the ground [m].
    pub object_height_m: f64,
    /// Re-place the object at random on every reset (else it goes back to the fixed place).
    pub object_randomise: bool,
    /// Fixed placement: horizontal distance of the object axis from the base axis [m].
    pub object_distance_m: f64,
    /// Fixed placement: bearing of the object from `arm_base` x, counter-clockwise [rad].
    pub object_bearing_rad: f64,
    /// Random placement: distance drawn uniformly from [min, max] [m].
    pub object_distance_min_m: f64,
    /// Random placement: upper end of the distance range [m].
    pub object_distance_max_m: f64,
    /// Random placement: bearing drawn uniformly from [min, max] [rad].
    pub object_bearing_min_rad: f64,
    /// Random placement: upper end of the bearing range [rad].
    pub object_bearing_max_rad: f64,
    /// Seed of the object-placement RNG (ChaCha8) of the sim node.
    pub object_seed: u64,
}

impl Default for ArmParams {
    fn default() -> Self {
        ArmParams {
            base_height_m: 0.25,
            upper_arm_length_m: 0.35,
            forearm_length_m: 0.30,
            gripper_length_m: 0.10,
            link_radius_m: 0.03,
            gripper_half_width_m: 0.03,
            joint_min_rad: [-2.8, -1.8, -2.5],
            joint_max_rad: [2.8, 1.8, 2.5],
            joint_velocity_limit_radps: [1.5, 1.5, 1.5],
            ground_contact_m: 0.05,
            object_radius_m: 0.04,
            object_height_m: 0.15,
            object_randomise: true,
            object_distance_m: 0.50,
            object_bearing_rad: 0.0,
            object_distance_min_m: 0.30,
            object_distance_max_m: 0.70,
            object_bearing_min_rad: 0.0,
            object_bearing_max_rad: 0.0,
            object_seed: 6,
        }
    }
}

/// Parameter keys, in the order of `params/arm.yaml`.
pub const PARAM_KEYS: [&str; 20] = [
    "base_height_m",
    "upper_arm_length_m",
    "forearm_length_m",
    "gripper_length_m",
    "link_radius_m",
    "gripper_half_width_m",
    "joint_min_rad",
    "joint_max_rad",
    "joint_velocity_limit_radps",
    "ground_contact_m",
    "object_radius_m",
    "object_height_m",
    "object_randomise",
    "object_distance_m",
    "object_bearing_rad",
    "object_distance_min_m",
    "object_distance_max_m",
    "object_bearing_min_rad",
    "object_bearing_max_rad",
    "object_seed",
];

/// Keys that say where the object is placed, not what the arm or object is.
pub const PLACEMENT_KEYS: [&str; 8] = [
    "object_randomise",
    "object_distance_m",
    "object_bearing_rad",
    "object_distance_min_m",
    "object_distance_max_m",
    "object_bearing_min_rad",
    "object_bearing_max_rad",
    "object_seed",
];

fn param_err(
    file: &str,
    key: &str,
    expected: impl Into<String>,
    got: impl Into<String>,
) -> ArmError {
    ArmError::Param {
        file: file.to_owned(),
        key: key.to_owned(),
        expected: expected.into(),
        got: got.into(),
    }
}

fn show(v: &Value) -> String {
    serde_yaml_ng::to_string(v)
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| format!("{v:?}"))
}

fn as_f64(file: &str, key: &str, v: &Value) -> Result<f64, ArmError> {
    v.as_f64()
        .filter(|x| x.is_finite())
        .ok_or_else(|| param_err(file, key, "a finite number", show(v)))
}

fn as_f64x3(file: &str, key: &str, v: &Value) -> Result<[f64; 3], ArmError> {
    let expected = "a list of 3 finite numbers [base, shoulder, elbow]";
    let seq = v
        .as_sequence()
        .filter(|s| s.len() == 3)
        .ok_or_else(|| param_err(file, key, expected, show(v)))?;
    let mut out = [0.0; 3];
    for (o, item) in out.iter_mut().zip(seq) {
        *o = item
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| param_err(file, key, expected, show(v)))?;
    }
    Ok(out)
}

impl ArmParams {
    /// Sets one parameter from a YAML value (as ROS 2 parses `-p key:=value`), without the
    /// cross-key checks of [`ArmParams::validate`]. `file` names the source for errors.
    pub fn set(&mut self, file: &str, key: &str, v: &Value) -> Result<(), ArmError> {
        match key {
            "base_height_m" => self.base_height_m = as_f64(file, key, v)?,
            "upper_arm_length_m" => self.upper_arm_length_m = as_f64(file, key, v)?,
            "forearm_length_m" => self.forearm_length_m = as_f64(file, key, v)?,
            "gripper_length_m" => self.gripper_length_m = as_f64(file, key, v)?,
            "link_radius_m" => self.link_radius_m = as_f64(file, key, v)?,
            "gripper_half_width_m" => self.gripper_half_width_m = as_f64(file, key, v)?,
            "joint_min_rad" => self.joint_min_rad = as_f64x3(file, key, v)?,
            "joint_max_rad" => self.joint_max_rad = as_f64x3(file, key, v)?,
            "joint_velocity_limit_radps" => {
                self.joint_velocity_limit_radps = as_f64x3(file, key, v)?;
            }
            "ground_contact_m" => self.ground_contact_m = as_f64(file, key, v)?,
            "object_radius_m" => self.object_radius_m = as_f64(file, key, v)?,
            "object_height_m" => self.object_height_m = as_f64(file, key, v)?,
            "object_randomise" => {
                self.object_randomise = v
                    .as_bool()
                    .ok_or_else(|| param_err(file, key, "true or false", show(v)))?;
            }
            "object_distance_m" => self.object_distance_m = as_f64(file, key, v)?,
            "object_bearing_rad" => self.object_bearing_rad = as_f64(file, key, v)?,
            "object_distance_min_m" => self.object_distance_min_m = as_f64(file, key, v)?,
            "object_distance_max_m" => self.object_distance_max_m = as_f64(file, key, v)?,
            "object_bearing_min_rad" => self.object_bearing_min_rad = as_f64(file, key, v)?,
            "object_bearing_max_rad" => self.object_bearing_max_rad = as_f64(file, key, v)?,
            "object_seed" => {
                self.object_seed = v
                    .as_u64()
                    .ok_or_else(|| param_err(file, key, "an integer ≥ 0", show(v)))?;
            }
            _ => {
                return Err(param_err(
                    file,
                    key,
                    format!("one of the known keys ({})", PARAM_KEYS.join(", ")),
                    "an unknown key",
                ));
            }
        }
        Ok(())
    }

    /// Reads the `arm:` (and `/**:`) `ros__parameters` of a ROS 2 params file's text over the
    /// defaults, then validates. Sections for other nodes are ignored.
    pub fn from_ros_params_yaml(text: &str, file: &str) -> Result<Self, ArmError> {
        let doc: Value = serde_yaml_ng::from_str(text).map_err(|e| ArmError::ParamsFile {
            file: file.to_owned(),
            reason: format!("not valid YAML: {e}"),
        })?;
        let top = doc.as_mapping().ok_or_else(|| ArmError::ParamsFile {
            file: file.to_owned(),
            reason: "expected a mapping `arm: {ros__parameters: {...}}` at the top".to_owned(),
        })?;
        let mut params = ArmParams::default();
        // `/**` first so that the node's own section overrides the wildcard, as in rcl.
        for section in ["/**", "arm", "/arm"] {
            let Some(node) = top.get(section) else {
                continue;
            };
            let Some(ros) = node.get("ros__parameters") else {
                return Err(ArmError::ParamsFile {
                    file: file.to_owned(),
                    reason: format!("section `{section}` has no `ros__parameters` mapping"),
                });
            };
            let map = ros.as_mapping().ok_or_else(|| ArmError::ParamsFile {
                file: file.to_owned(),
                reason: format!("`{section}.ros__parameters` is not a mapping"),
            })?;
            for (k, v) in map {
                let key = k.as_str().ok_or_else(|| ArmError::ParamsFile {
                    file: file.to_owned(),
                    reason: format!("parameter name {} is not a string", show(k)),
                })?;
                if section == "/**" && !PARAM_KEYS.contains(&key) {
                    continue; // a wildcard key meant for other nodes (e.g. use_sim_time)
                }
                params.set(file, key, v)?;
            }
        }
        params.validate(file)?;
        Ok(params)
    }

    /// Reads and validates a params file from disk.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ArmError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| ArmError::Io {
            path: file.clone(),
            error,
        })?;
        Self::from_ros_params_yaml(&text, &file)
    }

    /// Total reach from the shoulder axis to the gripper tip with the elbow straight [m].
    pub fn reach_m(&self) -> f64 {
        self.upper_arm_length_m + self.forearm_length_m + self.gripper_length_m
    }

    /// Range and consistency checks; the error names the first offending key.
    pub fn validate(&self, file: &str) -> Result<(), ArmError> {
        let in_range = |key: &str, x: f64, lo: f64, hi: f64, what: &str| {
            if x.is_finite() && x > lo && x <= hi {
                Ok(())
            } else {
                Err(param_err(
                    file,
                    key,
                    format!("{what} in ({lo}, {hi}]"),
                    x.to_string(),
                ))
            }
        };
        in_range(
            "base_height_m",
            self.base_height_m,
            0.0,
            5.0,
            "a height [m]",
        )?;
        in_range(
            "upper_arm_length_m",
            self.upper_arm_length_m,
            0.0,
            5.0,
            "a length [m]",
        )?;
        in_range(
            "forearm_length_m",
            self.forearm_length_m,
            0.0,
            5.0,
            "a length [m]",
        )?;
        in_range(
            "gripper_length_m",
            self.gripper_length_m,
            0.0,
            5.0,
            "a length [m]",
        )?;
        let shortest = self.upper_arm_length_m.min(self.forearm_length_m);
        in_range(
            "link_radius_m",
            self.link_radius_m,
            0.0,
            shortest / 2.0,
            "a radius [m]",
        )?;
        in_range(
            "gripper_half_width_m",
            self.gripper_half_width_m,
            0.0,
            self.gripper_length_m.max(0.01),
            "a half width [m] no longer than gripper_length_m",
        )?;
        let pi = std::f64::consts::PI;
        for (j, joint) in JOINT_NAMES.iter().enumerate() {
            let (lo, hi) = (self.joint_min_rad[j], self.joint_max_rad[j]);
            if !(lo.is_finite() && (-pi..=0.0).contains(&lo)) {
                return Err(param_err(
                    file,
                    "joint_min_rad",
                    format!("{} limit in [-π, 0] rad (upright must be allowed)", joint),
                    lo.to_string(),
                ));
            }
            if !(hi.is_finite() && (0.0..=pi).contains(&hi) && hi > lo) {
                return Err(param_err(
                    file,
                    "joint_max_rad",
                    format!("{} limit in [0, π] rad and above joint_min_rad", joint),
                    hi.to_string(),
                ));
            }
            in_range(
                "joint_velocity_limit_radps",
                self.joint_velocity_limit_radps[j],
                0.0,
                20.0,
                "each velocity limit [rad/s]",
            )?;
        }
        if !(self.ground_contact_m.is_finite()
            && self.ground_contact_m >= 0.0
            && self.ground_contact_m < self.base_height_m)
        {
            return Err(param_err(
                file,
                "ground_contact_m",
                "a height [m] in [0, base_height_m)",
                self.ground_contact_m.to_string(),
            ));
        }
        in_range(
            "object_radius_m",
            self.object_radius_m,
            0.0,
            1.0,
            "a radius [m]",
        )?;
        if !(self.object_height_m.is_finite()
            && self.object_height_m > self.ground_contact_m + self.gripper_half_width_m
            && self.object_height_m <= 5.0)
        {
            return Err(param_err(
                file,
                "object_height_m",
                "a height [m] above ground_contact_m + gripper_half_width_m (else the gripper \
                 cannot touch it without ground contact) and ≤ 5",
                self.object_height_m.to_string(),
            ));
        }
        // The object must not overlap the base column and must be within reach.
        let near = self.object_radius_m + self.link_radius_m;
        let far = self.reach_m() + self.object_radius_m;
        let distance_ok = |key: &str, d: f64| {
            if d.is_finite() && d > near && d <= far {
                Ok(())
            } else {
                Err(param_err(
                    file,
                    key,
                    format!("a distance [m] in ({near}, {far}] (clear of the base, within reach)"),
                    d.to_string(),
                ))
            }
        };
        distance_ok("object_distance_m", self.object_distance_m)?;
        distance_ok("object_distance_min_m", self.object_distance_min_m)?;
        distance_ok("object_distance_max_m", self.object_distance_max_m)?;
        if self.object_distance_max_m < self.object_distance_min_m {
            return Err(param_err(
                file,
                "object_distance_max_m",
                format!("≥ object_distance_min_m = {}", self.object_distance_min_m),
                self.object_distance_max_m.to_string(),
            ));
        }
        for (key, b) in [
            ("object_bearing_rad", self.object_bearing_rad),
            ("object_bearing_min_rad", self.object_bearing_min_rad),
            ("object_bearing_max_rad", self.object_bearing_max_rad),
        ] {
            if !(b.is_finite() && (-pi..=pi).contains(&b)) {
                return Err(param_err(
                    file,
                    key,
                    "a bearing in [-π, π] rad",
                    b.to_string(),
                ));
            }
        }
        if self.object_bearing_max_rad < self.object_bearing_min_rad {
            return Err(param_err(
                file,
                "object_bearing_max_rad",
                format!("≥ object_bearing_min_rad = {}", self.object_bearing_min_rad),
                self.object_bearing_max_rad.to_string(),
            ));
        }
        Ok(())
    }

    /// A stable identity of these parameters (FNV-1a 64 over their canonical JSON), written
    /// into policy files so an executor can refuse a policy trained on another arm.
    pub fn fingerprint(&self) -> String {
        let json = serde_json::to_string(self).unwrap_or_default();
        format!("{:016x}", fnv1a64(json.as_bytes()))
    }

    /// The keys whose values differ between `self` and `other`, in key order, with both
    /// values.
    pub fn differing_keys(&self, other: &ArmParams) -> Vec<String> {
        self.differing(other, &[])
    }

    /// As [`ArmParams::differing_keys`] but only the arm and object shape: where the object
    /// is placed ([`PLACEMENT_KEYS`]) is a run-time choice a policy does not depend on.
    pub fn differing_shape_keys(&self, other: &ArmParams) -> Vec<String> {
        self.differing(other, &PLACEMENT_KEYS)
    }

    fn differing(&self, other: &ArmParams, skip: &[&str]) -> Vec<String> {
        let a = serde_json::to_value(self).unwrap_or_default();
        let b = serde_json::to_value(other).unwrap_or_default();
        PARAM_KEYS
            .iter()
            .filter(|k| !skip.contains(*k) && a.get(**k) != b.get(**k))
            .map(|k| {
                let show = |v: &serde_json::Value, key: &str| {
                    v.get(key).map(|x| x.to_string()).unwrap_or_default()
                };
                format!("{k} (policy {} vs params {})", show(&a, k), show(&b, k))
            })
            .collect()
    }
}

/// FNV-1a, 64 bit: a tiny stable hash for identities and checksums (not for security).
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        ArmParams::default().validate("<defaults>").unwrap();
    }

    #[test]
    fn yaml_section_overrides_defaults_and_wildcard() {
        let text = "/**:\n  ros__parameters:\n    use_sim_time: true\n    link_radius_m: 0.02\n\
                    arm:\n  ros__parameters:\n    upper_arm_length_m: 0.4\n    joint_max_rad: [2.0, 1.5, 2.0]\n\
                    sim:\n  ros__parameters:\n    anything: 1\n";
        let p = ArmParams::from_ros_params_yaml(text, "t.yaml").unwrap();
        assert_eq!(p.upper_arm_length_m, 0.4);
        assert_eq!(p.link_radius_m, 0.02);
        assert_eq!(p.joint_max_rad, [2.0, 1.5, 2.0]);
    }

    #[test]
    fn unknown_key_is_named_with_the_file() {
        let text = "arm:\n  ros__parameters:\n    upper_arm_lenght_m: 0.4\n";
        let e = ArmParams::from_ros_params_yaml(text, "p/arm.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("p/arm.yaml") && e.contains("upper_arm_lenght_m"),
            "{e}"
        );
    }

    #[test]
    fn out_of_range_value_names_key_and_range() {
        let text = "arm:\n  ros__parameters:\n    forearm_length_m: -0.3\n";
        let e = ArmParams::from_ros_params_yaml(text, "a.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("forearm_length_m") && e.contains("(0, 5]"),
            "{e}"
        );
        let text = "arm:\n  ros__parameters:\n    joint_min_rad: [0.1, -1, -1]\n";
        let e = ArmParams::from_ros_params_yaml(text, "a.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("joint_min_rad") && e.contains("base_joint"),
            "{e}"
        );
        let text = "arm:\n  ros__parameters:\n    object_randomise: 3\n";
        let e = ArmParams::from_ros_params_yaml(text, "a.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("object_randomise") && e.contains("true or false"),
            "{e}"
        );
    }

    #[test]
    fn shipped_params_file_parses() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/arm.yaml");
        let p = ArmParams::from_file(std::path::Path::new(path)).unwrap();
        assert_eq!(
            p,
            ArmParams::default(),
            "params/arm.yaml documents the defaults"
        );
    }

    #[test]
    fn fingerprint_tracks_values() {
        let a = ArmParams::default();
        let mut b = a.clone();
        assert_eq!(a.fingerprint(), b.fingerprint());
        b.forearm_length_m = 0.31;
        assert_ne!(a.fingerprint(), b.fingerprint());
        let d = a.differing_keys(&b);
        assert_eq!(d.len(), 1);
        assert!(d[0].starts_with("forearm_length_m"));
        let moved = ArmParams {
            object_seed: 99,
            object_distance_m: 0.4,
            ..ArmParams::default()
        };
        assert_eq!(a.differing_keys(&moved).len(), 2);
        assert!(a.differing_shape_keys(&moved).is_empty());
    }
}
