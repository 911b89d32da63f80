//! Sonar driver core: round-trip echo times (`/sonar/echo`) → one `sensor_msgs/Range` per
//! transducer, with optional median outlier rejection, and the P3-DX ring geometry for
//! `/tf_static`. No DDS here.
//!
//! The node is [`node::SonarNode`] (the node contract, `pioneer_node::NodeCore`): per
//! `/sonar/echo` message it calls [`SonarDriver::process`] and gives the 16 messages of
//! [`SonarDriver::range_msgs`]; at start it gives [`tf_static`] (transient local).

pub mod node;
mod params;
mod ring;

pub use params::{DESCRIPTIONS, Filter, ParamError, Params};
pub use ring::{
    P3DX_FIELD_OF_VIEW_RAD, P3DX_MAX_RANGE_M, P3DX_MIN_RANGE_M, P3DX_RING, SONAR_COUNT,
    SPEED_OF_SOUND_MPS, Transducer, frame_id, range_topic,
};

use msgs::{Header, Quaternion, Range, TfMessage, Time, Transform, TransformStamped, Vector3};

/// Errors of the sonar core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SonarError {
    /// The echo array does not have one entry per transducer.
    #[error("/sonar/echo carried {got} echo times, expected {SONAR_COUNT} (one per transducer)")]
    WrongLength {
        /// Entries received.
        got: usize,
    },
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// Label of `/sonar/echo`'s data dimension (16 round-trip times [s]).
pub const ECHO_LABEL: &str = "echo_round_trip_s";
/// Prefix of the label of `/sonar/echo`'s second layout dimension (size 1, so the data stays
/// 16 × 1): `fired_at_ns=<sim time of the firing, ns>`. std_msgs/Float64MultiArray has no
/// header; this carries the firing time to the ranges' stamps, so that a Range's stamp is the
/// sim time it was measured at (not the driver's clock when the echo happened to arrive).
pub const ECHO_STAMP_PREFIX: &str = "fired_at_ns=";

/// `/sonar/echo` for a firing at `fired_at`: the 16 round-trip times and the firing time.
pub fn echo_msg(echo_times_s: Vec<f64>, fired_at: Time) -> msgs::Float64MultiArray {
    let mut m = msgs::Float64MultiArray::vector(ECHO_LABEL, echo_times_s);
    m.layout.dim.push(msgs::MultiArrayDimension {
        label: format!("{ECHO_STAMP_PREFIX}{}", fired_at.to_nanos()),
        size: 1,
        stride: 1,
    });
    m
}

/// The firing time an `/sonar/echo` carries ([`echo_msg`]); `None` for an echo without one
/// (another publisher): the driver then stamps with its clock.
pub fn echo_stamp(m: &msgs::Float64MultiArray) -> Option<Time> {
    m.layout.dim.iter().find_map(|d| {
        d.label
            .strip_prefix(ECHO_STAMP_PREFIX)
            .and_then(|ns| ns.parse::<i64>().ok())
            .map(Time::from_nanos)
    })
}

/// One round-trip time of flight → range, classified the way sensor_msgs/Range documents:
/// `+inf` when nothing is within `max_range_m` (also for NaN = no echo, and for a negative
/// or infinite time, which no transducer can measure), `−inf` when closer than `min_range_m`.
pub fn echo_to_range_m(echo_time_s: f64, params: &Params) -> f64 {
    if !echo_time_s.is_finite() || echo_time_s < 0.0 {
        return f64::INFINITY;
    }
    // Sound travels out and back: range = c · t / 2.
    let range_m = params.speed_of_sound_mps * echo_time_s / 2.0;
    if range_m > params.max_range_m {
        f64::INFINITY
    } else if range_m < params.min_range_m {
        f64::NEG_INFINITY
    } else {
        range_m
    }
}

/// The sonar driver: per-transducer history for the median filter.
#[derive(Clone, Debug)]
pub struct SonarDriver {
    params: Params,
    /// Ring buffer of the last `median_window` classified readings per transducer.
    history: [[f64; 15]; SONAR_COUNT],
    /// Readings held per transducer (saturates at `median_window`).
    filled: usize,
    /// Next slot written in every ring buffer.
    next: usize,
}

impl SonarDriver {
    /// A driver with validated `params`.
    pub fn new(params: Params) -> Result<Self, SonarError> {
        params.validate()?;
        Ok(SonarDriver {
            params,
            history: [[0.0; 15]; SONAR_COUNT],
            filled: 0,
            next: 0,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Forget the filter history (e.g. after `/sim/reset`).
    pub fn reset(&mut self) {
        self.filled = 0;
        self.next = 0;
    }

    /// One `/sonar/echo` message (16 round-trip times [s], NaN = no echo) → 16 ranges [m]
    /// (±inf out of range), filtered if `filter: median`. A message of the wrong length is
    /// refused and leaves the filter history untouched.
    pub fn process(&mut self, echo_times_s: &[f64]) -> Result<[f64; SONAR_COUNT], SonarError> {
        if echo_times_s.len() != SONAR_COUNT {
            return Err(SonarError::WrongLength {
                got: echo_times_s.len(),
            });
        }
        let mut raw = [0.0; SONAR_COUNT];
        for (r, &t) in raw.iter_mut().zip(echo_times_s) {
            *r = echo_to_range_m(t, &self.params);
        }
        let window = match self.params.filter {
            Filter::None => return Ok(raw),
            Filter::Median => self.params.median_window,
        };
        for (hist, &r) in self.history.iter_mut().zip(&raw) {
            hist[self.next] = r;
        }
        self.next = (self.next + 1) % window;
        self.filled = (self.filled + 1).min(window);
        let mut out = [0.0; SONAR_COUNT];
        for (o, hist) in out.iter_mut().zip(&self.history) {
            *o = median_low(&hist[..self.filled]);
        }
        Ok(out)
    }

    /// The 16 Range messages for `ranges_m` (as returned by [`Self::process`]), stamped
    /// `stamp`, frames `sonar_00` … `sonar_15`, index = topic number.
    pub fn range_msgs(&self, ranges_m: &[f64; SONAR_COUNT], stamp: Time) -> Vec<Range> {
        ranges_m
            .iter()
            .enumerate()
            .map(|(i, &r)| Range {
                header: Header::new(stamp, frame_id(i)),
                radiation_type: Range::ULTRASOUND,
                field_of_view: self.params.field_of_view_rad as f32,
                min_range: self.params.min_range_m as f32,
                max_range: self.params.max_range_m as f32,
                range: r as f32,
                variance: self.params.variance_m2 as f32,
            })
            .collect()
    }
}

/// Median of `values`; for an even count the lower of the two middle values (the nearer
/// obstacle, the safe side). Infinities sort by `total_cmp`, so −inf < ranges < +inf.
fn median_low(values: &[f64]) -> f64 {
    let mut buf = [0.0; 15];
    let n = values.len().min(15);
    if n == 0 {
        return f64::INFINITY;
    }
    buf[..n].copy_from_slice(&values[..n]);
    let s = &mut buf[..n];
    s.sort_unstable_by(f64::total_cmp);
    s[(n - 1) / 2]
}

/// `/tf_static`: `base_frame_id` → `sonar_00` … `sonar_15` from [`P3DX_RING`] (z = 0: the
/// ring is modelled in the plane of `base_link`).
pub fn tf_static(base_frame_id: &str, stamp: Time) -> TfMessage {
    TfMessage {
        transforms: P3DX_RING
            .iter()
            .enumerate()
            .map(|(i, s)| TransformStamped {
                header: Header::new(stamp, base_frame_id),
                child_frame_id: frame_id(i),
                transform: Transform {
                    translation: Vector3 {
                        x: s.x_m,
                        y: s.y_m,
                        z: 0.0,
                    },
                    rotation: Quaternion::from_yaw(s.yaw_rad),
                },
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params_without_filter() -> Params {
        Params {
            filter: Filter::None,
            ..Params::default()
        }
    }

    #[test]
    fn echo_of_two_metres_takes_11_66_ms() {
        // t = 2 r / c = 2 · 2.0 / 343 = 0.011 661 8 s → back to 2.0 m.
        let p = params_without_filter();
        let r = echo_to_range_m(2.0 * 2.0 / 343.0, &p);
        assert!((r - 2.0).abs() < 1e-12);
    }

    #[test]
    fn out_of_range_readings_are_infinities_as_sensor_msgs_range_documents() {
        let p = params_without_filter();
        // 6 m > max 5 m → +inf; 5 cm < min 10 cm → −inf; NaN (no echo) → +inf.
        assert_eq!(echo_to_range_m(2.0 * 6.0 / 343.0, &p), f64::INFINITY);
        assert_eq!(echo_to_range_m(2.0 * 0.05 / 343.0, &p), f64::NEG_INFINITY);
        assert_eq!(echo_to_range_m(f64::NAN, &p), f64::INFINITY);
        assert_eq!(echo_to_range_m(-1.0, &p), f64::INFINITY);
        // Exactly at the limits is in range.
        assert!((echo_to_range_m(2.0 * 5.0 / 343.0, &p) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn wrong_length_echo_array_is_refused() {
        let mut d = SonarDriver::new(Params::default()).expect("valid");
        assert_eq!(
            d.process(&[0.01; 15]),
            Err(SonarError::WrongLength { got: 15 })
        );
    }

    #[test]
    fn median_of_three_rejects_a_single_spike() {
        let mut d = SonarDriver::new(Params::default()).expect("valid");
        let echo = |r: f64| [2.0 * r / 343.0; SONAR_COUNT];
        // Readings 1.0, then a spike 0.2, then 1.0: the median of {1.0, 0.2, 1.0} is 1.0.
        let first = d.process(&echo(1.0)).expect("ok");
        assert!((first[0] - 1.0).abs() < 1e-9);
        // Two readings {1.0, 0.2}: the lower middle (the nearer obstacle) is 0.2.
        let second = d.process(&echo(0.2)).expect("ok");
        assert!((second[0] - 0.2).abs() < 1e-9);
        let third = d.process(&echo(1.0)).expect("ok");
        assert!((third[5] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn median_passes_a_lost_echo_only_when_it_persists() {
        let mut d = SonarDriver::new(Params::default()).expect("valid");
        let near = [2.0 * 1.5 / 343.0; SONAR_COUNT];
        let lost = [f64::NAN; SONAR_COUNT];
        d.process(&near).expect("ok");
        d.process(&near).expect("ok");
        // {1.5, 1.5, +inf} → 1.5: one dropout is hidden.
        assert!((d.process(&lost).expect("ok")[0] - 1.5).abs() < 1e-9);
        // {1.5, +inf, +inf} → +inf: two in a row are believed.
        assert_eq!(d.process(&lost).expect("ok")[0], f64::INFINITY);
    }

    #[test]
    fn range_msgs_carry_frame_limits_and_variance() {
        let d = SonarDriver::new(Params::default()).expect("valid");
        let mut ranges = [1.0; SONAR_COUNT];
        ranges[9] = f64::NEG_INFINITY;
        let msgs = d.range_msgs(&ranges, Time::from_secs_f64(1.5));
        assert_eq!(msgs.len(), 16);
        assert_eq!(msgs[9].header.frame_id, "sonar_09");
        assert_eq!(msgs[9].range, f32::NEG_INFINITY);
        assert_eq!(msgs[0].radiation_type, Range::ULTRASOUND);
        assert_eq!(msgs[0].max_range, 5.0);
        assert_eq!(msgs[0].min_range, 0.1);
        assert!((msgs[0].field_of_view - 30f32.to_radians()).abs() < 1e-6);
        assert!((msgs[0].variance - 1e-4).abs() < 1e-10);
        assert_eq!(msgs[0].header.stamp, Time::from_secs_f64(1.5));
    }

    #[test]
    fn tf_static_places_sonar_07_on_the_right_facing_right() {
        let tf = tf_static("base_link", Time::default());
        assert_eq!(tf.transforms.len(), 16);
        let s7 = &tf.transforms[7];
        assert_eq!(s7.header.frame_id, "base_link");
        assert_eq!(s7.child_frame_id, "sonar_07");
        assert_eq!(s7.transform.translation.y, -0.136);
        assert!((s7.transform.rotation.yaw() + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
