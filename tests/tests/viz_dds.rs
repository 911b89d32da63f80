//! Issue 16: the `viz` Foxglove bridge against a real WebSocket client (Python
//! `websockets`) and rclpy: advertised channels with the recorder's schema text, bridged
//! CDR that decodes to what rclpy gets from the nodes, the latched `/map` from the sim
//! checked against the map file, sonar cones on `/viz/markers`, a protocol error for a
//! malformed message, and flat memory over 100 connections.

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::time::Duration;

use pioneer_tests::{Proc, assert_peer_ok, domains, params_file, root, run_peer};

/// Every type the msgs crate knows, full name → the schema text the recorder writes.
fn schemas_file(dir: &std::path::Path) -> String {
    let all: BTreeMap<String, String> = msgs::all_types()
        .iter()
        .map(|t| (t.full_name(), t.schema_text()))
        .collect();
    let path = dir.join("schemas.json");
    std::fs::write(&path, serde_json::to_string(&all).unwrap()).unwrap();
    path.display().to_string()
}

#[test]
fn foxglove_client_sees_the_graph_as_rclpy_does() {
    let domain = domains::VIZ_BRIDGE;
    let port = (18_000 + domain).to_string();
    let map = root().join("params/maps/task2_fixed.txt");
    let map_arg = format!("map_file:={}", map.display());
    let sim_pf = params_file("sim");
    let sim = Proc::node(
        "sim",
        &["--ros-args", "--params-file", &sim_pf, "-p", &map_arg],
        domain,
    );
    let sonar_pf = params_file("sonar");
    let sonar = Proc::node("sonar", &["--ros-args", "--params-file", &sonar_pf], domain);
    let odom_pf = params_file("odometry");
    let odometry = Proc::node(
        "odometry",
        &["--ros-args", "--params-file", &odom_pf],
        domain,
    );
    let viz_pf = params_file("viz");
    let port_arg = format!("port:={port}");
    let viz = Proc::node(
        "viz",
        &["--ros-args", "--params-file", &viz_pf, "-p", &port_arg],
        domain,
    );
    let dir = tempfile::tempdir().unwrap();
    let schemas = schemas_file(dir.path());
    let pid = viz.pid().to_string();
    let out = run_peer(
        "viz_client.py",
        &[&port, &pid, &schemas, map.to_str().unwrap()],
        domain,
        Duration::from_secs(180),
    );
    assert_peer_ok(&out, Some(&viz));
    let r = out.json();
    eprintln!("viz_client: {r}");
    assert!(r["odom_matched"].as_u64().unwrap() >= 10, "{r}");
    drop((sim, sonar, odometry));
    let mut viz = viz;
    assert!(viz.is_running(), "viz died:\n{}", viz.stderr());
    let (status, _) = viz.stop();
    assert!(
        status.is_some_and(|s| s.success()),
        "viz did not stop cleanly: {status:?}\n{}",
        viz.stderr()
    );
}
