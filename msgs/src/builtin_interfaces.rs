//! builtin_interfaces: Time and Duration.

use serde::{Deserialize, Serialize};

use crate::schema::ros_msg;

/// builtin_interfaces/msg/Time: seconds and nanoseconds since an epoch (ROS or sim time).
#[derive(
    Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash,
)]
pub struct Time {
    /// Whole seconds [s].
    pub sec: i32,
    /// Nanoseconds past `sec`, 0 ≤ nanosec < 1e9 [ns].
    pub nanosec: u32,
}
ros_msg!(
    Time,
    "builtin_interfaces",
    "Time",
    "int32 sec\nuint32 nanosec\n",
    []
);

impl Time {
    /// Time from nanoseconds since the epoch. Negative values keep `nanosec` in range.
    pub fn from_nanos(nanos: i64) -> Self {
        let sec = nanos.div_euclid(1_000_000_000);
        let nanosec = nanos.rem_euclid(1_000_000_000);
        Time {
            sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            nanosec: nanosec as u32,
        }
    }

    /// Time from seconds [s]; NaN maps to zero.
    pub fn from_secs_f64(secs: f64) -> Self {
        if secs.is_nan() {
            return Time::default();
        }
        Self::from_nanos((secs * 1e9).round() as i64)
    }

    /// Nanoseconds since the epoch.
    pub fn to_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// Seconds since the epoch [s].
    pub fn to_secs_f64(self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// builtin_interfaces/msg/Duration.
#[derive(
    Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash,
)]
pub struct Duration {
    /// Whole seconds [s].
    pub sec: i32,
    /// Nanoseconds past `sec` [ns].
    pub nanosec: u32,
}
ros_msg!(
    Duration,
    "builtin_interfaces",
    "Duration",
    "int32 sec\nuint32 nanosec\n",
    []
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nanos_round_trip_including_negative() {
        for n in [0_i64, 1, 999_999_999, 1_000_000_000, -1, -1_500_000_000] {
            assert_eq!(Time::from_nanos(n).to_nanos(), n);
        }
        assert_eq!(
            Time::from_nanos(-1),
            Time {
                sec: -1,
                nanosec: 999_999_999
            }
        );
    }

    #[test]
    fn seconds_conversion() {
        let t = Time::from_secs_f64(12.25);
        assert_eq!(
            t,
            Time {
                sec: 12,
                nanosec: 250_000_000
            }
        );
        assert_eq!(t.to_secs_f64(), 12.25);
        assert_eq!(Time::from_secs_f64(f64::NAN), Time::default());
    }
}
