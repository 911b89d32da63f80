//! QoS profiles as rosbag2 (metadata version 9) writes them: in `metadata.yaml` as a YAML
//! sequence under `offered_qos_profiles`, and in each MCAP channel's metadata as that same
//! sequence dumped to a YAML string.
//!
//! Policies are spelled the way `rmw_qos_*_policy_to_str` spells them (`keep_last`,
//! `best_effort`, `transient_local`, …); a policy discovery does not carry (history and depth
//! are local to the writer) is `unknown` with depth 0, as rosbag2 records it.

use serde::{Deserialize, Serialize};

use crate::BagError;

/// History policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum History {
    SystemDefault,
    KeepLast,
    KeepAll,
    Unknown,
}

/// Reliability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    SystemDefault,
    Reliable,
    BestEffort,
    Unknown,
    BestAvailable,
}

/// Durability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Durability {
    SystemDefault,
    TransientLocal,
    Volatile,
    Unknown,
    BestAvailable,
}

/// Liveliness policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Liveliness {
    SystemDefault,
    Automatic,
    ManualByTopic,
    Unknown,
    BestAvailable,
}

/// An `rmw_time_t`: whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RmwTime {
    pub sec: u64,
    pub nsec: u64,
}

impl RmwTime {
    /// `RMW_DURATION_INFINITE` (`{9223372036, 854775807}`: `i64::MAX` nanoseconds).
    pub const INFINITE: RmwTime = RmwTime {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };

    /// From nanoseconds; `None` or anything at or beyond `i64::MAX` ns is infinite.
    pub fn from_nanos(duration_ns: Option<i64>) -> RmwTime {
        match duration_ns {
            Some(ns) if (0..i64::MAX).contains(&ns) => RmwTime {
                sec: (ns / 1_000_000_000) as u64,
                nsec: (ns % 1_000_000_000) as u64,
            },
            _ => RmwTime::INFINITE,
        }
    }

    /// Nanoseconds, `None` when infinite.
    pub fn to_nanos(self) -> Option<i64> {
        if self == RmwTime::INFINITE {
            return None;
        }
        let ns = u128::from(self.sec) * 1_000_000_000 + u128::from(self.nsec);
        i64::try_from(ns).ok().filter(|&n| n < i64::MAX)
    }
}

/// One offered QoS profile, field for field as rosbag2 (metadata version 9) writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosProfile {
    pub history: History,
    pub depth: u32,
    pub reliability: Reliability,
    pub durability: Durability,
    pub deadline: RmwTime,
    pub lifespan: RmwTime,
    pub liveliness: Liveliness,
    pub liveliness_lease_duration: RmwTime,
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    /// What a discovered writer offers, with the history it does not advertise left unknown.
    pub fn offered(reliability: Reliability, durability: Durability) -> QosProfile {
        QosProfile {
            history: History::Unknown,
            depth: 0,
            reliability,
            durability,
            deadline: RmwTime::INFINITE,
            lifespan: RmwTime::INFINITE,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: RmwTime::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }

    /// True when the profile is reliable (what a reader must request to match it reliably).
    pub fn is_reliable(&self) -> bool {
        self.reliability == Reliability::Reliable
    }

    /// True when the profile keeps samples for late joiners.
    pub fn is_transient_local(&self) -> bool {
        self.durability == Durability::TransientLocal
    }
}

/// The channel-metadata text: the profile sequence dumped as YAML (empty list → `[]`).
pub fn profiles_to_yaml(profiles: &[QosProfile]) -> Result<String, BagError> {
    serde_yaml_ng::to_string(profiles).map_err(|e| BagError::Yaml(e.to_string()))
}

/// Parses channel-metadata text. Version-8 bags wrote enums as integers; those and any other
/// shape that does not parse give an error naming the problem.
pub fn profiles_from_yaml(text: &str) -> Result<Vec<QosProfile>, BagError> {
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    serde_yaml_ng::from_str(text).map_err(|e| BagError::Yaml(format!("offered_qos_profiles: {e}")))
}

/// The profile a recorder requests so it matches every offer (rosbag2's rule): reliable only
/// if every writer is reliable, transient local only if every writer is.
pub fn request_for_offers(offers: &[QosProfile]) -> QosProfile {
    let all_reliable = !offers.is_empty() && offers.iter().all(QosProfile::is_reliable);
    let all_transient = !offers.is_empty() && offers.iter().all(QosProfile::is_transient_local);
    QosProfile {
        history: History::KeepAll,
        depth: 0,
        ..QosProfile::offered(
            if all_reliable {
                Reliability::Reliable
            } else {
                Reliability::BestEffort
            },
            if all_transient {
                Durability::TransientLocal
            } else {
                Durability::Volatile
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_round_trip_uses_rmw_policy_names() {
        let p = QosProfile::offered(Reliability::BestEffort, Durability::TransientLocal);
        let text = profiles_to_yaml(&[p]).unwrap();
        assert!(text.contains("history: unknown"), "{text}");
        assert!(text.contains("reliability: best_effort"), "{text}");
        assert!(text.contains("durability: transient_local"), "{text}");
        assert!(text.contains("sec: 9223372036"), "{text}");
        assert_eq!(profiles_from_yaml(&text).unwrap(), vec![p]);
    }

    #[test]
    fn one_best_effort_writer_makes_the_request_best_effort() {
        let reliable = QosProfile::offered(Reliability::Reliable, Durability::Volatile);
        let best = QosProfile::offered(Reliability::BestEffort, Durability::Volatile);
        assert!(request_for_offers(&[reliable]).is_reliable());
        assert!(!request_for_offers(&[reliable, best]).is_reliable());
    }

    #[test]
    fn infinite_time_maps_to_none() {
        assert_eq!(RmwTime::INFINITE.to_nanos(), None);
        assert_eq!(
            RmwTime::from_nanos(Some(1_500_000_000)).to_nanos(),
            Some(1_500_000_000)
        );
        assert_eq!(RmwTime::from_nanos(None), RmwTime::INFINITE);
    }
}
