use serde::{Deserialize, Serialize};

use crate::{NodeParams, Refusal, check_defaults_and_descriptions, describe_from};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Mode {
    Fast,
    Slow,
}

crate::declare_params! {
    /// A table with one row of every kind of check.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Demo {
        /// Positive.
        radius_m: f64 = 0.5, "m", (x > 0), "nothing would fit";
        /// Non-negative,
        /// over two lines.
        timeout_s: f64 = 0.0, "s", (x >= 0) "0 = never", "a negative age is never reached";
        /// Closed range.
        slip: f64 = 0.01, "fraction", (0 <= x <= 0.5), "a robot on ice";
        /// Half-open range.
        clock_hz: f64 = 100.0, "Hz", (0 < x <= 1000), "too fast";
        /// Open range to pi.
        fov_rad: f64 = 0.5, "rad", (0 < x < pi), "the cone looks backwards";
        /// Any finite value.
        start_x_m: f64 = 0.0, "m", finite, "the start is undefined";
        /// Integer bound.
        ticks: u32 = 10, "ticks", (n >= 1), "the encoders never count";
        /// Integer range.
        rays: usize = 5, "rays", (1 <= n <= 64), "0 rays see nothing";
        /// Each element.
        covariance: [f64; 2] = [0.1, 0.2], "m^2", (each x >= 0), "meaningless";
        /// A frame.
        frame: String = "odom".into(), "frame", frame_id, "tf2 cannot connect it";
        /// A name.
        joint: String = "left".into(), "name", non_empty, "no joint matches";
        /// A choice.
        mode: Mode = Mode::Fast, "fast | slow", -;
        /// A flag.
        enabled: bool = true, "bool", -;
    }
    applied_at_run_time: |key| key == "timeout_s";
    cross_checks: Self::start_inside;
}

impl Demo {
    fn start_inside(&self) -> Result<(), Refusal> {
        if self.start_x_m.abs() > self.radius_m * 100.0 {
            return Err(Refusal {
                key: "start_x_m",
                value: self.start_x_m.to_string(),
                expected: "|x| <= 100 radius_m",
                consequence: "the robot starts outside",
            });
        }
        Ok(())
    }
}

fn refusal(p: Demo) -> String {
    p.validate().expect_err("refused").to_string()
}

#[test]
fn defaults_come_from_the_rows_and_pass() {
    let d = Demo::default();
    assert_eq!((d.radius_m, d.rays, d.mode), (0.5, 5, Mode::Fast));
    assert_eq!(d.frame, "odom");
    assert_eq!(
        check_defaults_and_descriptions::<Demo>(Demo::DESCRIPTIONS),
        Ok(())
    );
}

#[test]
fn descriptions_are_unit_range_note_and_doc() {
    let d = |k| describe_from(Demo::DESCRIPTIONS, k).expect("described");
    assert_eq!(d("radius_m"), "m, > 0. Positive.");
    assert_eq!(
        d("timeout_s"),
        "s, >= 0 (0 = never). Non-negative, over two lines."
    );
    assert_eq!(d("slip"), "fraction, in [0, 0.5]. Closed range.");
    assert_eq!(d("clock_hz"), "Hz, in (0, 1000]. Half-open range.");
    assert_eq!(d("fov_rad"), "rad, in (0, pi). Open range to pi.");
    assert_eq!(d("rays"), "rays, in [1, 64]. Integer range.");
    assert_eq!(d("covariance"), "m^2, each >= 0. Each element.");
    assert_eq!(d("frame"), "frame, non-empty, no leading '/'. A frame.");
    assert_eq!(d("mode"), "fast | slow. A choice.");
    assert_eq!(Demo::DESCRIPTIONS.len(), 13);
    assert_eq!(<Demo as NodeParams>::describe("mode"), Some(d("mode")));
}

#[test]
fn every_row_refuses_with_key_value_expectation_and_consequence() {
    let base = Demo::default;
    assert_eq!(
        refusal(Demo {
            radius_m: 0.0,
            ..base()
        }),
        "parameter `radius_m` = 0: expected a finite value > 0; nothing would fit"
    );
    assert_eq!(
        refusal(Demo {
            radius_m: f64::NAN,
            ..base()
        }),
        "parameter `radius_m` = NaN: expected a finite value > 0; nothing would fit"
    );
    assert_eq!(
        refusal(Demo {
            timeout_s: -1.0,
            ..base()
        }),
        "parameter `timeout_s` = -1: expected a finite value >= 0 (0 = never); \
         a negative age is never reached"
    );
    assert!(
        Demo {
            timeout_s: 0.0,
            ..base()
        }
        .validate()
        .is_ok()
    );
    assert_eq!(
        refusal(Demo {
            slip: 0.6,
            ..base()
        }),
        "parameter `slip` = 0.6: expected a value in [0, 0.5]; a robot on ice"
    );
    assert!(
        Demo {
            slip: 0.5,
            ..base()
        }
        .validate()
        .is_ok()
    );
    assert!(
        Demo {
            clock_hz: 1000.0,
            ..base()
        }
        .validate()
        .is_ok()
    );
    assert!(
        refusal(Demo {
            clock_hz: 0.0,
            ..base()
        })
        .contains("a value in (0, 1000]")
    );
    assert!(
        refusal(Demo {
            fov_rad: 3.2,
            ..base()
        })
        .contains("a value in (0, pi)")
    );
    assert!(
        refusal(Demo {
            start_x_m: f64::INFINITY,
            ..base()
        })
        .contains("a finite value;")
    );
    assert_eq!(
        refusal(Demo { ticks: 0, ..base() }),
        "parameter `ticks` = 0: expected an integer >= 1; the encoders never count"
    );
    assert!(refusal(Demo { rays: 65, ..base() }).contains("= 65: expected an integer in [1, 64]"));
    assert_eq!(
        refusal(Demo {
            covariance: [0.0, -1.0],
            ..base()
        }),
        "parameter `covariance` = [0.0, -1.0]: expected finite values >= 0; meaningless"
    );
    assert!(
        refusal(Demo {
            frame: "/odom".into(),
            ..base()
        })
        .contains("`frame` = \"/odom\": expected a non-empty frame id without a leading '/'")
    );
    assert!(
        refusal(Demo {
            joint: String::new(),
            ..base()
        })
        .contains("`joint` = \"\": expected a non-empty name")
    );
}

#[test]
fn cross_checks_run_after_the_rows() {
    let p = Demo {
        start_x_m: 1e3,
        ..Demo::default()
    };
    assert_eq!(p.validate().expect_err("refused").key, "start_x_m");
    // A row refusal comes first.
    let q = Demo {
        start_x_m: 1e3,
        rays: 0,
        ..Demo::default()
    };
    assert_eq!(q.validate().expect_err("refused").key, "rays");
    let invalid = <Demo as NodeParams>::validate(&p).expect_err("refused");
    assert_eq!(invalid.key, "start_x_m");
    assert_eq!(
        invalid.expected,
        "|x| <= 100 radius_m; the robot starts outside"
    );
}

#[test]
fn run_time_keys_and_unknown_keys() {
    assert!(Demo::applied_at_run_time("timeout_s"));
    assert!(!Demo::applied_at_run_time("radius_m"));
    let r: Result<Demo, _> = serde_json::from_value(serde_json::json!({"radius": 1.0}));
    assert!(
        r.expect_err("unknown")
            .to_string()
            .contains("unknown field")
    );
    let m: Demo = serde_json::from_value(serde_json::json!({"mode": "slow"})).expect("parses");
    assert_eq!(m.mode, Mode::Slow);
}

#[test]
fn a_refusal_as_a_flag_names_the_flag_and_the_parameter() {
    let bad = Demo {
        start_x_m: 1e3,
        ..Demo::default()
    }
    .validate()
    .expect_err("refused");
    assert_eq!(
        bad.as_flag().to_string(),
        "--start-x-m: expected |x| <= 100 radius_m (as the parameter `start_x_m`); \
         the robot starts outside"
    );
}
