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

#[test]
fn sensed_map_and_policy_arrows_reach_rclpy() {
    let domain = domains::VIZ_MARKERS;
    let dir = tempfile::tempdir().unwrap();
    let map = root().join("params/maps/task2_fixed.txt");
    let map_s = map.display().to_string();
    let policy = dir.path().join("task2.policy");
    let policy_s = policy.display().to_string();
    let o = pioneer_tests::run(
        &pioneer_tests::bin("q_trainer"),
        &[
            "train",
            "--task",
            "task2",
            "--map",
            &map_s,
            "--goal-cell",
            "5,5",
            "--out",
            &policy_s,
        ],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(o.success(), "q_trainer failed:\n{}", o.stderr);
    let map_arg = format!("map_file:={map_s}");
    let (sim_pf, exec_pf, viz_pf) = (
        params_file("sim"),
        params_file("policy_executor"),
        params_file("viz"),
    );
    let sim_time = ["-p", "use_sim_time:=true"];
    let _sim = Proc::node(
        "sim",
        &["--ros-args", "--params-file", &sim_pf, "-p", &map_arg],
        domain,
    );
    let _rest: Vec<Proc> = ["sonar", "odometry", "velocity_controller"]
        .iter()
        .map(|n| {
            let pf = params_file(n);
            let mut args = vec!["--ros-args", "--params-file", pf.as_str()];
            args.extend(sim_time);
            Proc::node(n, &args, domain)
        })
        .collect();
    let policies = format!("policy_files:=[{policy_s}]");
    let mut exec_args = vec![
        "--ros-args",
        "--params-file",
        &exec_pf,
        "-p",
        "task:=task2",
        "-p",
        &policies,
        "-p",
        &map_arg,
    ];
    exec_args.extend(sim_time);
    let exec = Proc::node("policy_executor", &exec_args, domain);
    let port = format!("port:={}", 18_000 + domain);
    let policy_arg = format!("policy_file:={policy_s}");
    let mut viz_args = vec![
        "--ros-args",
        "--params-file",
        &viz_pf,
        "-p",
        &port,
        "-p",
        &policy_arg,
    ];
    viz_args.extend(sim_time);
    let viz = Proc::node("viz", &viz_args, domain);
    // Cell (5, 5), the report's task-2 goal: (−2.5 + 5.5·0.5, 2.5 − 5.5·0.5) = (0.25, −0.25).
    let out = run_peer(
        "viz_markers.py",
        &[&map_s, "0.25", "-0.25"],
        domain,
        Duration::from_secs(120),
    );
    assert_peer_ok(&out, Some(&viz));
    eprintln!("viz_markers: {}", out.json());
    drop(exec);
}
