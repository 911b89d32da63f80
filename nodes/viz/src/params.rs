//! The `viz` node's parameters (`params/viz.yaml`).

use node_runtime::{Invalid, check_positive, check_range};
use serde::{Deserialize, Serialize};

/// Parameters of the bridge.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VizParams {
    /// TCP port of the Foxglove WebSocket server.
    pub port: i64,
    /// Address the server binds to.
    pub address: String,
    /// Graph search period [s].
    pub discovery_period: f64,
    /// `/viz/markers` period [s].
    pub markers_period: f64,
    /// Most samples per second forwarded per topic [Hz]; 0 = all.
    pub max_rate_hz: f64,
    /// Policy file whose greedy actions are drawn; empty = none.
    pub policy_file: String,
    /// Frame of the path, map and policy markers.
    pub map_frame_id: String,
}

impl Default for VizParams {
    fn default() -> Self {
        VizParams {
            port: 8765,
            address: "127.0.0.1".into(),
            discovery_period: 0.5,
            markers_period: 0.2,
            max_rate_hz: 100.0,
            policy_file: String::new(),
            map_frame_id: "map".into(),
        }
    }
}

/// `ros2 param describe` text of every key.
pub const DESCRIPTIONS: &[(&str, &str)] = &[
    (
        "port",
        "TCP port of the Foxglove WebSocket server (0: any free port); read at start",
    ),
    (
        "address",
        "Address the server binds to (127.0.0.1: this machine only); read at start",
    ),
    (
        "discovery_period",
        "How often the graph is searched for new and gone topics [s]",
    ),
    ("markers_period", "How often /viz/markers is published [s]"),
    (
        "max_rate_hz",
        "Most samples per second (wall clock) forwarded to the clients per topic [Hz]; 0 = all",
    ),
    (
        "policy_file",
        "Policy file whose greedy action per cell is drawn as arrows; empty: none",
    ),
    (
        "map_frame_id",
        "Frame of the policy arrows (the arena's frame)",
    ),
];

impl VizParams {
    /// Checks every key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_range("port", self.port as f64, 0.0, 65535.0)?;
        if self.address.parse::<std::net::IpAddr>().is_err() {
            return Err(Invalid::new("address", "an IPv4 or IPv6 address"));
        }
        check_positive("discovery_period", self.discovery_period)?;
        check_positive("markers_period", self.markers_period)?;
        check_range("max_rate_hz", self.max_rate_hz, 0.0, 1e6)?;
        if self.map_frame_id.is_empty() || self.map_frame_id.starts_with('/') {
            return Err(Invalid::new(
                "map_frame_id",
                "a frame id, not empty, not starting with /",
            ));
        }
        Ok(())
    }
}

node_runtime::node_params!(VizParams, DESCRIPTIONS);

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
