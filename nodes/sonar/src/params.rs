//! Parameters of the `sonar` node (`params/sonar.yaml`), validated once at start.

use serde::{Deserialize, Serialize};

use crate::ring;

/// A parameter that is out of its range (key, value, expectation, consequence): the
/// runtime's shared refusal type.
pub use node_runtime::params::Refusal as ParamError;

/// Outlier rejection applied per transducer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Filter {
    /// Publish each reading as it arrives.
    None,
    /// Publish the median of the last `median_window` readings of that transducer.
    Median,
}

/// Every key of `sonar: ros__parameters:`; unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Speed of sound used to turn round-trip times into ranges [m/s].
    pub speed_of_sound_mps: f64,
    /// Readings closer than this are published as −inf [m].
    pub min_range_m: f64,
    /// Readings beyond this (or no echo) are published as +inf [m].
    pub max_range_m: f64,
    /// Full cone opening angle written into each Range message [rad].
    pub field_of_view_rad: f64,
    /// Variance written into each Range message [m²].
    pub variance_m2: f64,
    /// `none` or `median`.
    pub filter: Filter,
    /// Readings per transducer the median runs over (1 = no filtering).
    pub median_window: usize,
    /// Parent frame of the transducer frames on `/tf_static`.
    pub base_frame_id: String,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            speed_of_sound_mps: ring::SPEED_OF_SOUND_MPS,
            min_range_m: ring::P3DX_MIN_RANGE_M,
            max_range_m: ring::P3DX_MAX_RANGE_M,
            field_of_view_rad: ring::P3DX_FIELD_OF_VIEW_RAD,
            // σ = 1 cm, the sim's default `sonar_noise_std_m`.
            variance_m2: 1e-4,
            filter: Filter::Median,
            median_window: 3,
            base_frame_id: "base_link".to_owned(),
        }
    }
}

/// Key and description of every parameter, for the runtime to declare (ros2 param describe).
pub const DESCRIPTIONS: &[(&str, &str)] = &[
    (
        "speed_of_sound_mps",
        "m/s, > 0. Converts round-trip echo times to ranges; if wrong every range is scaled wrong.",
    ),
    (
        "min_range_m",
        "m, >= 0 and < max_range_m. Closer readings are published as -inf; if too small, ringing artefacts pass as obstacles.",
    ),
    (
        "max_range_m",
        "m, > min_range_m. Farther readings (and no echo) are +inf; if larger than the sim's, far walls vanish as +inf.",
    ),
    (
        "field_of_view_rad",
        "rad, in (0, pi). Cone opening written into Range; consumers that model the cone get it wrong otherwise.",
    ),
    (
        "variance_m2",
        "m^2, >= 0. Range noise variance written into Range; filters downstream trust readings too much or too little.",
    ),
    (
        "filter",
        "none | median. Median over the last median_window readings rejects single spikes at the cost of lag.",
    ),
    (
        "median_window",
        "readings, 1..=15. Window of the median filter; too long and obstacles appear late.",
    ),
    (
        "base_frame_id",
        "frame, non-empty, no leading '/'. Parent of sonar_NN on /tf_static; if wrong, ranges cannot be placed on the robot.",
    ),
];

impl Params {
    /// Checks every key, returning the first one out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let err = |key, value: String, expected, consequence| ParamError {
            key,
            value,
            expected,
            consequence,
        };
        if !(self.speed_of_sound_mps.is_finite() && self.speed_of_sound_mps > 0.0) {
            return Err(err(
                "speed_of_sound_mps",
                self.speed_of_sound_mps.to_string(),
                "a finite value > 0",
                "every range would be scaled wrong",
            ));
        }
        if !(self.min_range_m.is_finite() && self.min_range_m >= 0.0) {
            return Err(err(
                "min_range_m",
                self.min_range_m.to_string(),
                "a finite value >= 0",
                "near obstacles could not be classified",
            ));
        }
        if !(self.max_range_m.is_finite() && self.max_range_m > self.min_range_m) {
            return Err(err(
                "max_range_m",
                self.max_range_m.to_string(),
                "a finite value > min_range_m",
                "no reading could ever be in range",
            ));
        }
        if !(self.field_of_view_rad > 0.0 && self.field_of_view_rad < std::f64::consts::PI) {
            return Err(err(
                "field_of_view_rad",
                self.field_of_view_rad.to_string(),
                "a value in (0, pi)",
                "consumers modelling the cone would place obstacles wrongly",
            ));
        }
        if !(self.variance_m2.is_finite() && self.variance_m2 >= 0.0) {
            return Err(err(
                "variance_m2",
                self.variance_m2.to_string(),
                "a finite value >= 0",
                "downstream filters would weight the readings wrongly",
            ));
        }
        if !(1..=15).contains(&self.median_window) {
            return Err(err(
                "median_window",
                self.median_window.to_string(),
                "an integer in 1..=15",
                "0 would publish nothing; a long window makes obstacles appear late",
            ));
        }
        if self.base_frame_id.is_empty() || self.base_frame_id.starts_with('/') {
            return Err(err(
                "base_frame_id",
                format!("{:?}", self.base_frame_id),
                "a non-empty frame id without a leading '/'",
                "tf2 could not place the transducers on the robot",
            ));
        }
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
    fn defaults_are_valid_and_every_key_is_described() {
        let p = Params::default();
        assert_eq!(p.validate(), Ok(()));
        let json = serde_json::json!({
            "speed_of_sound_mps": 343.0, "min_range_m": 0.1, "max_range_m": 5.0,
            "field_of_view_rad": 0.5, "variance_m2": 0.0, "filter": "none",
            "median_window": 1, "base_frame_id": "base_link"
        });
        let obj = json.as_object().expect("object");
        assert_eq!(obj.len(), DESCRIPTIONS.len());
        for (k, _) in DESCRIPTIONS {
            assert!(obj.contains_key(*k), "{k} described but not a key");
        }
        let parsed: Params = serde_json::from_value(json).expect("all keys parse");
        assert_eq!(parsed.filter, Filter::None);
    }

    #[test]
    fn unknown_key_is_refused() {
        let r: Result<Params, _> = serde_json::from_value(serde_json::json!({"max_rang_m": 4.0}));
        assert!(r.is_err());
    }

    #[test]
    fn max_range_not_above_min_range_names_the_key() {
        let p = Params {
            min_range_m: 1.0,
            max_range_m: 1.0,
            ..Params::default()
        };
        let e = p.validate().expect_err("must fail");
        assert_eq!(e.key, "max_range_m");
        assert!(e.to_string().contains("> min_range_m"));
    }

    #[test]
    fn zero_median_window_is_refused() {
        let p = Params {
            median_window: 0,
            ..Params::default()
        };
        assert_eq!(p.validate().expect_err("must fail").key, "median_window");
    }
    #[test]
    fn params_file_parses_validates_and_documents_every_key() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/sonar.yaml");
        let section = node_runtime::params::node_section_of_params_file(path, "sonar");
        let p: Params = serde_yaml_ng::from_value(section.clone()).expect("keys match Params");
        assert_eq!(p.validate(), Ok(()));
        for (k, _) in DESCRIPTIONS {
            assert!(
                section.get(k).is_some(),
                "{k} missing from params/sonar.yaml"
            );
        }
    }
}
