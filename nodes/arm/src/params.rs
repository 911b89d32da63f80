//! Arm parameters: geometry, joint and velocity limits, ground threshold, the object and its
//! placement. Declared once (`pioneer_params::declare_params!`: type, default, unit, range,
//! consequence) and read from the `arm:` section of a ROS 2 params file (`params/arm.yaml`,
//! the `/**:` wildcard too) by the same reader every node's `--params-file` goes through
//! (`pioneer_params::table`); every key has a default, every value is range-checked, and an
//! error names the file, the key and the expected range (DESIGN.md, "Command line of every
//! node").

use std::f64::consts::PI;
use std::path::Path;

use pioneer_params::Refusal;
use pioneer_params::table::ParamTable;
use serde::{Deserialize, Serialize};

use crate::ArmError;

/// Joint index of the base yaw joint (rotation about `arm_base` z).
pub const BASE: usize = 0;
/// Joint index of the shoulder pitch joint.
pub const SHOULDER: usize = 1;
/// Joint index of the elbow pitch joint.
pub const ELBOW: usize = 2;
/// Joint names on `/arm/joint_states`, in joint-index order (DESIGN.md, topics table).
pub const JOINT_NAMES: [&str; 3] = ["base_joint", "shoulder_joint", "elbow_joint"];

/// The name the arm's section goes by in a params file (`arm:`, `/arm:` or `/**:`).
pub const PARAMS_NODE: &str = "/arm";

/// The arm parameters file the nodes default to (relative to the repository).
pub const DEFAULT_PARAMS_FILE: &str = "params/arm.yaml";

pioneer_params::declare_params! {
    /// Everything the simulated arm needs; field names are the parameter keys, in the order
    /// of `params/arm.yaml` (which is also the order of the canonical JSON behind
    /// [`ArmParams::fingerprint`]).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct ArmParams {
        /// Height of the shoulder axis above the ground.
        base_height_m: f64 = 0.25, "m", (0 < x <= 5),
            "the reach towards the ground is off: the gripper hits the ground or never gets down";
        /// Shoulder → elbow.
        upper_arm_length_m: f64 = 0.35, "m", (0 < x <= 5),
            "forward kinematics and so every contact are off";
        /// Elbow → wrist (gripper root).
        forearm_length_m: f64 = 0.30, "m", (0 < x <= 5),
            "forward kinematics and so every contact are off";
        /// Wrist → gripper tip [m]; the gripper continues the forearm's direction.
        gripper_length_m: f64 = 0.10, "m", (0 < x <= 5),
            "the gripper touch is detected too early or too late";
        /// Radius of the upper-arm and forearm capsules used for contacts (at most half the
        /// shorter link).
        link_radius_m: f64 = 0.03, "m", (x > 0),
            "the arm would pass through the object's edge";
        /// Half width of the gripper box (its capsule radius), no longer than
        /// gripper_length_m.
        gripper_half_width_m: f64 = 0.03, "m", (x > 0),
            "gripper touches and the ground check are off";
        /// Lower joint limits [base, shoulder, elbow], each in [-π, 0].
        joint_min_rad: [f64; 3] = [-2.8, -1.8, -2.5], "rad", -;
        /// Upper joint limits [base, shoulder, elbow], each in [0, π], above the minimum.
        joint_max_rad: [f64; 3] = [2.8, 1.8, 2.5], "rad", -;
        /// Magnitude limit of each joint velocity command [base, shoulder, elbow], each in
        /// (0, 20]; commands beyond it are clamped.
        joint_velocity_limit_radps: [f64; 3] = [1.5, 1.5, 1.5], "rad/s", (each x >= 0),
            "a negative limit would reverse the command";
        /// The draft's `groundContact`: an arm part whose lowest point is below this is in
        /// ground contact (seed 001, section 4 listing); below base_height_m.
        ground_contact_m: f64 = 0.05, "m", (x >= 0),
            "legal reaches would count as ground hits";
        /// Radius of the cylindrical object.
        object_radius_m: f64 = 0.04, "m", (0 < x <= 1), "touches are misjudged";
        /// Height of the object, standing on the ground; above ground_contact_m +
        /// gripper_half_width_m.
        object_height_m: f64 = 0.15, "m", (0 < x <= 5), "touches are misjudged";
        /// Re-place the object at random on every reset (else it goes back to the fixed
        /// place).
        object_randomise: bool = true, "bool", -;
        /// Fixed placement: horizontal distance of the object axis from the base axis, in
        /// (object_radius_m + link_radius_m, reach + object_radius_m].
        object_distance_m: f64 = 0.50, "m", (x > 0), "the object would be inside the base";
        /// Fixed placement: bearing of the object from `arm_base` x, counter-clockwise, in
        /// [-π, π].
        object_bearing_rad: f64 = 0.0, "rad", finite, "the object would be nowhere";
        /// Random placement: distance drawn uniformly from [min, max]; same range as
        /// object_distance_m.
        object_distance_min_m: f64 = 0.30, "m", (x > 0), "the object would be inside the base";
        /// Random placement: upper end of the distance range.
        object_distance_max_m: f64 = 0.70, "m", (x > 0), "the object would be inside the base";
        /// Random placement: bearing drawn uniformly from [min, max], in [-π, π].
        object_bearing_min_rad: f64 = 0.0, "rad", finite, "the object would be nowhere";
        /// Random placement: upper end of the bearing range.
        object_bearing_max_rad: f64 = 0.0, "rad", finite, "the object would be nowhere";
        /// Seed of the object-placement RNG (ChaCha8) of the sim node: same seed, same
        /// sequence of placements.
        object_seed: u64 = 6, "seed", -;
    }
    cross_checks: Self::links_fit, Self::joint_limits, Self::ground_below_the_shoulder,
        Self::object_touchable, Self::object_within_reach, Self::bearings;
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

fn refuse(
    key: &'static str,
    value: String,
    expected: &'static str,
    consequence: &'static str,
) -> Result<(), Refusal> {
    Err(Refusal {
        key,
        value,
        expected,
        consequence,
    })
}

impl ArmParams {
    /// Reads the `arm:` (and `/**:`, `/arm:`) `ros__parameters` of a ROS 2 params file over
    /// the defaults, through the reader of every node's `--params-file` (sections for other
    /// nodes are ignored; an unknown key, a wrong type or a value out of range is refused
    /// with the file and the key), then validates.
    pub fn from_file(path: &Path) -> Result<Self, ArmError> {
        let mut table = ParamTable::defaults::<ArmParams>();
        table.load(PARAMS_NODE, &[path.to_owned()], &[])?;
        Ok(table.to_params::<ArmParams>()?)
    }

    /// The arm of a node's arm-parameters key (the sim's and the executor's
    /// `arm_params_file`, q_trainer's `--arm-params`): the built-in defaults for `""`, or
    /// for [`DEFAULT_PARAMS_FILE`] when that file is missing (the same values: a run from
    /// outside the repository works as q_trainer's does); else [`ArmParams::from_file`].
    pub fn from_file_or_defaults(file: &str) -> Result<Self, ArmError> {
        let path = Path::new(file);
        if file.is_empty() || (file == DEFAULT_PARAMS_FILE && !path.exists()) {
            return Ok(ArmParams::default());
        }
        ArmParams::from_file(path)
    }

    /// Total reach from the shoulder axis to the gripper tip with the elbow straight [m].
    pub fn reach_m(&self) -> f64 {
        self.upper_arm_length_m + self.forearm_length_m + self.gripper_length_m
    }

    /// The link capsules fit their links; the gripper box fits the gripper.
    fn links_fit(&self) -> Result<(), Refusal> {
        let shortest = self.upper_arm_length_m.min(self.forearm_length_m);
        if self.link_radius_m > shortest / 2.0 {
            return refuse(
                "link_radius_m",
                self.link_radius_m.to_string(),
                "a radius in (0, half the shorter of upper_arm_length_m and forearm_length_m]",
                "the capsules would stick out of their links: phantom touches",
            );
        }
        if self.gripper_half_width_m > self.gripper_length_m.max(0.01) {
            return refuse(
                "gripper_half_width_m",
                self.gripper_half_width_m.to_string(),
                "a half width in (0, gripper_length_m]",
                "gripper touches and the ground check are off",
            );
        }
        Ok(())
    }

    /// Each joint's limits: the minimum in [-π, 0], the maximum in [0, π] above it (upright
    /// must be allowed), the velocity limit in (0, 20].
    fn joint_limits(&self) -> Result<(), Refusal> {
        for (j, joint) in JOINT_NAMES.iter().enumerate() {
            let (lo, hi) = (self.joint_min_rad[j], self.joint_max_rad[j]);
            if !(lo.is_finite() && (-PI..=0.0).contains(&lo)) {
                return refuse(
                    "joint_min_rad",
                    format!("{lo} for {joint}"),
                    "each limit in [-π, 0] rad (upright must be allowed)",
                    "the arm folds into itself or cannot reach the object",
                );
            }
            if !(hi.is_finite() && (0.0..=PI).contains(&hi) && hi > lo) {
                return refuse(
                    "joint_max_rad",
                    format!("{hi} for {joint}"),
                    "each limit in [0, π] rad and above joint_min_rad",
                    "the arm folds into itself or cannot reach the object",
                );
            }
            let v = self.joint_velocity_limit_radps[j];
            if !(v > 0.0 && v <= 20.0) {
                return refuse(
                    "joint_velocity_limit_radps",
                    format!("{v} for {joint}"),
                    "each velocity limit in (0, 20] rad/s",
                    "the joint would not move, or move faster than any arm",
                );
            }
        }
        Ok(())
    }

    /// Ground contact is judged below the shoulder.
    fn ground_below_the_shoulder(&self) -> Result<(), Refusal> {
        if self.ground_contact_m < self.base_height_m {
            return Ok(());
        }
        refuse(
            "ground_contact_m",
            self.ground_contact_m.to_string(),
            "a height in [0, base_height_m)",
            "the arm would be in ground contact at its reset pose",
        )
    }

    /// The gripper can touch the object without touching the ground.
    fn object_touchable(&self) -> Result<(), Refusal> {
        if self.object_height_m > self.ground_contact_m + self.gripper_half_width_m {
            return Ok(());
        }
        refuse(
            "object_height_m",
            self.object_height_m.to_string(),
            "a height above ground_contact_m + gripper_half_width_m",
            "the gripper cannot touch the object without ground contact",
        )
    }

    /// Every placement distance is clear of the base column and within reach.
    fn object_within_reach(&self) -> Result<(), Refusal> {
        let near = self.object_radius_m + self.link_radius_m;
        let far = self.reach_m() + self.object_radius_m;
        for (key, d) in [
            ("object_distance_m", self.object_distance_m),
            ("object_distance_min_m", self.object_distance_min_m),
            ("object_distance_max_m", self.object_distance_max_m),
        ] {
            if !(d > near && d <= far) {
                return refuse(
                    key,
                    d.to_string(),
                    "a distance in (object_radius_m + link_radius_m, reach + object_radius_m] (clear of the base, within reach)",
                    "the object would be inside the base or out of reach",
                );
            }
        }
        if self.object_distance_max_m < self.object_distance_min_m {
            return refuse(
                "object_distance_max_m",
                self.object_distance_max_m.to_string(),
                "a distance >= object_distance_min_m",
                "the random placement range would be empty",
            );
        }
        Ok(())
    }

    /// Every bearing in [-π, π], the random range not empty.
    fn bearings(&self) -> Result<(), Refusal> {
        for (key, b) in [
            ("object_bearing_rad", self.object_bearing_rad),
            ("object_bearing_min_rad", self.object_bearing_min_rad),
            ("object_bearing_max_rad", self.object_bearing_max_rad),
        ] {
            if !(-PI..=PI).contains(&b) {
                return refuse(
                    key,
                    b.to_string(),
                    "a bearing in [-π, π] rad",
                    "the object would be placed at an angle the arm_base frame does not use",
                );
            }
        }
        if self.object_bearing_max_rad < self.object_bearing_min_rad {
            return refuse(
                "object_bearing_max_rad",
                self.object_bearing_max_rad.to_string(),
                "a bearing >= object_bearing_min_rad",
                "the random placement range would be empty",
            );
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

    /// `text` as a params file in a temp dir, read as the sim reads `arm_params_file`.
    fn read(text: &str) -> Result<ArmParams, ArmError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("arm.yaml");
        std::fs::write(&path, text).unwrap();
        ArmParams::from_file(&path)
    }

    fn refusal(text: &str) -> String {
        read(text).unwrap_err().to_string()
    }

    #[test]
    fn defaults_are_valid() {
        ArmParams::default().validate().unwrap();
    }

    #[test]
    fn yaml_section_overrides_defaults_and_wildcard() {
        let text = "/**:\n  ros__parameters:\n    use_sim_time: true\n    link_radius_m: 0.02\n\
                    arm:\n  ros__parameters:\n    upper_arm_length_m: 0.4\n    joint_max_rad: [2.0, 1.5, 2.0]\n\
                    sim:\n  ros__parameters:\n    anything: 1\n";
        let p = read(text).unwrap();
        assert_eq!(p.upper_arm_length_m, 0.4);
        assert_eq!(p.link_radius_m, 0.02);
        assert_eq!(p.joint_max_rad, [2.0, 1.5, 2.0]);
    }

    #[test]
    fn unknown_key_is_named_with_the_file() {
        let e = refusal("arm:\n  ros__parameters:\n    upper_arm_lenght_m: 0.4\n");
        assert!(
            e.contains("arm.yaml") && e.contains("upper_arm_lenght_m"),
            "{e}"
        );
    }

    #[test]
    fn out_of_range_or_mistyped_values_name_key_and_range() {
        let e = refusal("arm:\n  ros__parameters:\n    forearm_length_m: -0.3\n");
        assert!(
            e.contains("arm.yaml") && e.contains("forearm_length_m") && e.contains("(0, 5]"),
            "{e}"
        );
        let e = refusal("arm:\n  ros__parameters:\n    joint_min_rad: [0.1, -1, -1]\n");
        assert!(
            e.contains("joint_min_rad") && e.contains("[0.1, -1.0, -1.0]") && e.contains("[-π, 0]"),
            "{e}"
        );
        let e = refusal("arm:\n  ros__parameters:\n    joint_max_rad: [1.0, 1.0]\n");
        assert!(e.contains("joint_max_rad"), "{e}");
        let e = refusal("arm:\n  ros__parameters:\n    object_randomise: 3\n");
        assert!(e.contains("object_randomise") && e.contains("bool"), "{e}");
        let e = refusal("arm:\n  ros__parameters:\n    object_distance_m: 0.9\n");
        assert!(
            e.contains("object_distance_m") && e.contains("within reach"),
            "{e}"
        );
        let e = refusal("arm:\n  ros__parameters:\n    object_bearing_rad: .nan\n");
        assert!(e.contains("object_bearing_rad"), "{e}");
    }

    #[test]
    fn no_file_or_the_missing_default_file_is_the_defaults_and_another_missing_file_is_refused() {
        // Run from the crate's directory: `params/arm.yaml` is not there.
        assert!(!Path::new(DEFAULT_PARAMS_FILE).exists());
        let d = ArmParams::default();
        assert_eq!(ArmParams::from_file_or_defaults("").unwrap(), d);
        assert_eq!(
            ArmParams::from_file_or_defaults(DEFAULT_PARAMS_FILE).unwrap(),
            d
        );
        let e = ArmParams::from_file_or_defaults("params/other_arm.yaml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("params/other_arm.yaml"), "{e}");
    }

    #[test]
    fn a_file_that_is_not_a_params_file_is_refused_in_one_line() {
        for text in [
            "",
            "[1, 2]",
            "arm: 3\n",
            "arm:\n  ros__parameters: [1]\n",
            "\u{0}\u{1}",
        ] {
            let e = refusal(text);
            assert!(e.contains("arm.yaml") && !e.contains('\n'), "{text:?}: {e}");
        }
        let e = ArmParams::from_file(Path::new("/nonexistent/arm.yaml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/arm.yaml"), "{e}");
    }

    #[test]
    fn shipped_params_file_parses() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/arm.yaml");
        let p = ArmParams::from_file(Path::new(path)).unwrap();
        assert_eq!(
            p,
            ArmParams::default(),
            "params/arm.yaml documents the defaults"
        );
        let keys: Vec<&str> = ArmParams::DESCRIPTIONS.iter().map(|(k, _)| *k).collect();
        assert_eq!(
            keys, PARAM_KEYS,
            "PARAM_KEYS lists the declared keys in order"
        );
    }

    #[test]
    fn fingerprint_tracks_values() {
        let a = ArmParams::default();
        // The canonical JSON (field order and names) is what policy files were written
        // with: the declared struct keeps it.
        assert_eq!(a.fingerprint(), FINGERPRINT_OF_THE_DEFAULTS);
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

    /// `ArmParams::default().fingerprint()` before the parameters were declared with
    /// `declare_params!` (commit de13541).
    const FINGERPRINT_OF_THE_DEFAULTS: &str = "413f686d84658d1a";
}
