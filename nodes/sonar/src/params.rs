//! Parameters of the `sonar` node (`params/sonar.yaml`), validated once at start. Each
//! parameter is one row of the table below; `pioneer_params::declare_params!` makes the
//! struct, `Default`, `validate` and the `ros2 param describe` table from it.

use serde::{Deserialize, Serialize};

use crate::ring;

/// A parameter that is out of its range (key, value, expectation, consequence): the shared
/// refusal type.
pub use pioneer_params::Refusal as ParamError;

/// Outlier rejection applied per transducer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Filter {
    /// Publish each reading as it arrives.
    None,
    /// Publish the median of the last `median_window` readings of that transducer.
    Median,
}

pioneer_params::declare_params! {
    /// Every key of `sonar: ros__parameters:`; unknown keys are refused.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct Params {
        /// Speed of sound; converts round-trip echo times to ranges; if wrong every range is
        /// scaled wrong.
        speed_of_sound_mps: f64 = ring::SPEED_OF_SOUND_MPS, "m/s", (x > 0),
            "every range would be scaled wrong";
        /// Below max_range_m. Closer readings are published as -inf; if too small, ringing
        /// artefacts pass as obstacles.
        min_range_m: f64 = ring::P3DX_MIN_RANGE_M, "m", (x >= 0),
            "near obstacles could not be classified";
        /// Above min_range_m. Farther readings (and no echo) are +inf; if larger than the
        /// sim's, far walls vanish as +inf.
        max_range_m: f64 = ring::P3DX_MAX_RANGE_M, "m", (x > 0),
            "no reading could ever be in range";
        /// Cone opening written into Range; consumers that model the cone get it wrong
        /// otherwise.
        field_of_view_rad: f64 = ring::P3DX_FIELD_OF_VIEW_RAD, "rad", (0 < x < pi),
            "consumers modelling the cone would place obstacles wrongly";
        /// Range noise variance written into Range (σ = 1 cm, the sim's default
        /// `sonar_noise_std_m`); filters downstream trust readings too much or too little.
        variance_m2: f64 = 1e-4, "m^2", (x >= 0),
            "downstream filters would weight the readings wrongly";
        /// Median over the last median_window readings rejects single spikes at the cost of
        /// lag.
        filter: Filter = Filter::Median, "none | median", -;
        /// Window of the median filter (1 = no filtering); too long and obstacles appear
        /// late.
        median_window: usize = 3, "readings", (1 <= n <= 15),
            "0 would publish nothing; a long window makes obstacles appear late";
        /// Parent of sonar_NN on /tf_static; if wrong, ranges cannot be placed on the robot.
        base_frame_id: String = "base_link".to_owned(), "frame", frame_id,
            "tf2 could not place the transducers on the robot";
    }
    // Every key is applied while the node runs (the node's core is rebuilt from them).
    applied_at_run_time: |_key| true;
    cross_checks: Self::max_above_min;
}

/// Key and description of every parameter, for the runtime to declare (ros2 param describe).
pub const DESCRIPTIONS: &[(&str, &str)] = Params::DESCRIPTIONS;

impl Params {
    /// Some reading can be in range.
    fn max_above_min(&self) -> Result<(), ParamError> {
        if self.max_range_m > self.min_range_m {
            return Ok(());
        }
        Err(ParamError {
            key: "max_range_m",
            value: self.max_range_m.to_string(),
            expected: "a finite value > min_range_m",
            consequence: "no reading could ever be in range",
        })
    }
}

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
        let section = pioneer_params::node_section_of_params_file(path, "sonar");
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
