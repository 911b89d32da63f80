//! Playback timing and topic remapping, independent of DDS.

use std::time::Duration;

use crate::BagError;

/// Maps bag time to wall time since playback start: message at bag time `t` goes out
/// `(t - bag_start) / rate` after the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaybackClock {
    pub bag_start_ns: u64,
    pub rate: f64,
}

impl PlaybackClock {
    /// A clock for a bag starting at `bag_start_ns` played at `rate` (> 0, finite).
    pub fn new(bag_start_ns: u64, rate: f64) -> Result<PlaybackClock, BagError> {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(BagError::Config(format!(
                "rate {rate}: expected a finite number > 0"
            )));
        }
        Ok(PlaybackClock { bag_start_ns, rate })
    }

    /// Wall time after playback start at which the message logged at `log_time_ns` is due.
    pub fn due_after(&self, log_time_ns: u64) -> Duration {
        let bag_offset_ns = log_time_ns.saturating_sub(self.bag_start_ns) as f64;
        Duration::from_secs_f64(bag_offset_ns / self.rate / 1e9)
    }

    /// Bag time reached `wall_elapsed` after playback start (for `/clock`).
    pub fn bag_time_at(&self, wall_elapsed: Duration) -> u64 {
        let offset_ns = wall_elapsed.as_secs_f64() * self.rate * 1e9;
        self.bag_start_ns.saturating_add(offset_ns as u64)
    }
}

/// Topic remaps `from:=to`, applied to whole topic names.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Remaps(Vec<(String, String)>);

impl Remaps {
    /// Parses `from:=to` items.
    pub fn parse<S: AsRef<str>>(items: &[S]) -> Result<Remaps, BagError> {
        let mut out = Vec::new();
        for item in items {
            let item = item.as_ref();
            match item.split_once(":=") {
                Some((from, to)) if !from.is_empty() && !to.is_empty() => {
                    out.push((absolute(from), absolute(to)));
                }
                _ => {
                    return Err(BagError::Config(format!(
                        "remap '{item}': expected from:=to"
                    )));
                }
            }
        }
        Ok(Remaps(out))
    }

    /// The name `topic` is played under.
    pub fn apply(&self, topic: &str) -> String {
        self.0
            .iter()
            .find(|(from, _)| from == topic)
            .map(|(_, to)| to.clone())
            .unwrap_or_else(|| topic.to_string())
    }
}

fn absolute(name: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else {
        format!("/{name}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_scales_offsets() {
        let c = PlaybackClock::new(1_000_000_000, 10.0).unwrap();
        // 2 s of bag time at rate 10 is 0.2 s of wall time.
        assert_eq!(c.due_after(3_000_000_000), Duration::from_millis(200));
        assert_eq!(c.due_after(0), Duration::ZERO);
        assert_eq!(c.bag_time_at(Duration::from_millis(200)), 3_000_000_000);
        assert!(PlaybackClock::new(0, 0.0).is_err());
        assert!(PlaybackClock::new(0, f64::NAN).is_err());
    }

    #[test]
    fn remaps_apply_to_whole_names() {
        let r = Remaps::parse(&["odom:=/robot1/odom"]).unwrap();
        assert_eq!(r.apply("/odom"), "/robot1/odom");
        assert_eq!(r.apply("/odometry"), "/odometry");
        assert!(Remaps::parse(&["nonsense"]).is_err());
    }
}
