//! The `viz` node's parameters (`params/viz.yaml`). Each parameter is one row of the table
//! below; `declare_params!` makes the struct, `Default`, `validate` and the
//! `ros2 param describe` table from it. Every key is read at start.

use node_runtime::Refusal;
use serde::{Deserialize, Serialize};

node_runtime::declare_params! {
    /// Parameters of the bridge.
    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
    #[serde(deny_unknown_fields)]
    pub struct VizParams {
        /// TCP port of the Foxglove WebSocket server (0: any free port); read at start.
        port: i64 = 8765, "port", (0 <= n <= 65535), "no TCP port has that number";
        /// Address the server binds to, an IPv4 or IPv6 address (127.0.0.1: this machine
        /// only); read at start.
        address: String = "127.0.0.1".into(), "address", -;
        /// How often the graph is searched for new and gone topics.
        discovery_period: f64 = 0.5, "s", (x > 0), "the graph would be searched without pause";
        /// How often /viz/markers is published.
        markers_period: f64 = 0.2, "s", (x > 0), "markers would be published without pause";
        /// Most samples per second (wall clock) forwarded to the clients per topic.
        max_rate_hz: f64 = 100.0, "Hz", (0 <= x <= 1e6) "0 = all",
            "a negative rate forwards nothing";
        /// Policy file whose greedy action per cell is drawn as arrows; empty: none.
        policy_file: String = String::new(), "path", -;
        /// Frame of the path, map and policy arrows (the arena's frame).
        map_frame_id: String = "map".into(), "frame", frame_id,
            "the markers could not be placed in the arena";
    }
    cross_checks: Self::address_is_an_ip;
}

/// `ros2 param describe` text of every key.
pub const DESCRIPTIONS: &[(&str, &str)] = VizParams::DESCRIPTIONS;

impl VizParams {
    fn address_is_an_ip(&self) -> Result<(), Refusal> {
        if self.address.parse::<std::net::IpAddr>().is_ok() {
            return Ok(());
        }
        Err(Refusal {
            key: "address",
            value: format!("{:?}", self.address),
            expected: "an IPv4 or IPv6 address",
            consequence: "the server could not bind",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_every_key_is_described() {
        node_runtime::params::check_defaults_and_descriptions::<VizParams>(DESCRIPTIONS).unwrap();
    }

    #[test]
    fn bad_values_are_named() {
        let bad = |p: VizParams| p.validate().unwrap_err().key;
        let d = VizParams::default();
        assert_eq!(
            bad(VizParams {
                port: 70000,
                ..d.clone()
            }),
            "port"
        );
        assert_eq!(
            bad(VizParams {
                address: "localhost:1".into(),
                ..d.clone()
            }),
            "address"
        );
        assert_eq!(
            bad(VizParams {
                markers_period: 0.0,
                ..d.clone()
            }),
            "markers_period"
        );
        assert_eq!(
            bad(VizParams {
                map_frame_id: "/map".into(),
                ..d
            }),
            "map_frame_id"
        );
    }
}
