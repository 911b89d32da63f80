//! The node runtime against a real ROS 2 peer (rclpy on Fast DDS): what crosses the wire in
//! both directions, parameters through the parameter services, `-p`/`--params-file`/`-r`/
//! `__ns`, sim time from an rclpy `/clock`, `/rosout`, leaving the graph on SIGINT, and the
//! one-line refusals of bad parameters. Each test has its own ROS_DOMAIN_ID.

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use pioneer_tests::{Proc, assert_peer_ok, bin, domains, run, run_peer};

const PEER_TIMEOUT: Duration = Duration::from_secs(60);

fn probe(args: &[&str], domain: u16) -> Proc {
    let mut all = vec!["--ros-args"];
    all.extend_from_slice(args);
    Proc::node("runtime_probe", &all, domain)
}

#[test]
fn rclpy_twist_is_relayed_back_with_the_cli_gain() {
    let node = probe(&["-p", "gain:=2.0"], domains::TWIST_RELAY);
    let out = run_peer(
        "runtime_peer.py",
        &["relay", "2.0", "/"],
        domains::TWIST_RELAY,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    let j = out.json();
    assert_eq!(j["linear_x"], 1.0);
    assert_eq!(j["angular_z"], -2.5);
}

/// Jazzy's localhost-only discovery on both ends: our participant advertises loopback only
/// and rclpy (Fast DDS) limits itself to localhost; they still find each other and talk.
#[test]
fn localhost_discovery_range_talks_to_rclpy_in_the_same_range() {
    let env = [("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")];
    let node = Proc::spawn(
        "runtime_probe",
        &bin("runtime_probe"),
        &["--ros-args", "-p", "gain:=2.0"],
        domains::LOCALHOST_RELAY,
        &env,
    );
    let script = pioneer_tests::peer_script("runtime_peer.py");
    let out = run(
        &pioneer_tests::peer_python(),
        &[script.to_str().unwrap(), "relay", "2.0", "/"],
        domains::LOCALHOST_RELAY,
        &env,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    let j = out.json();
    assert_eq!(j["linear_x"], 1.0);
    assert_eq!(j["angular_z"], -2.5);
}

#[test]
fn rclpy_decodes_every_field_of_our_messages() {
    let node = probe(&[], domains::SAMPLES_DECODE);
    let out = run_peer(
        "runtime_peer.py",
        &["decode"],
        domains::SAMPLES_DECODE,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    assert_eq!(
        out.json()["decoded"],
        serde_json::json!(["array", "clock", "joints", "odom", "range"])
    );
}

#[test]
fn rclpy_parameter_client_lists_gets_and_sets() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("probe.yaml");
    std::fs::write(
        &file,
        "runtime_probe:\n  ros__parameters:\n    label: from_file\n    gain: 1.5\n",
    )
    .unwrap();
    let node = probe(
        &["--params-file", file.to_str().unwrap()],
        domains::PARAM_CLIENT,
    );
    let out = run_peer(
        "runtime_peer.py",
        &["params", "/runtime_probe", "from_file"],
        domains::PARAM_CLIENT,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    let j = out.json();
    assert_eq!(j["gain"], 3.0);
    assert!(
        j["refused"]
            .as_str()
            .unwrap()
            .contains("expected a number in [0, 100]")
    );
    assert!(
        node.stderr().contains("parameters updated: gain 1.5 -> 3"),
        "{}",
        node.stderr()
    );
}

#[test]
fn command_line_param_overrides_params_file() {
    // ROS 2 precedence: file < command line, so gain comes from -p and label from the file.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("probe.yaml");
    std::fs::write(
        &file,
        "/**:\n  ros__parameters:\n    use_sim_time: false\nruntime_probe:\n  ros__parameters:\n    gain: 9.0\n    label: file_label\n",
    )
    .unwrap();
    let node = probe(
        &["--params-file", file.to_str().unwrap(), "-p", "gain:=4.0"],
        domains::PARAMS_CLI_FILE,
    );
    let out = run_peer(
        "runtime_peer.py",
        &["relay", "4.0", "/"],
        domains::PARAMS_CLI_FILE,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    assert!(
        node.stderr().contains("label \"file_label\", gain 4"),
        "{}",
        node.stderr()
    );
}

#[test]
fn remaps_node_name_and_namespace_work_as_in_ros2() {
    let node = probe(
        &[
            "-r",
            "__ns:=/robot1",
            "-r",
            "__node:=probe1",
            "-r",
            "cmd_vel:=teleop/cmd",
        ],
        domains::REMAP_NS,
    );
    let out = run_peer(
        "runtime_peer.py",
        &[
            "remap",
            "probe1",
            "/robot1",
            "/robot1/teleop/cmd",
            "/robot1/cmd_vel_echo",
        ],
        domains::REMAP_NS,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    assert!(
        node.stderr().contains("started as /robot1/probe1"),
        "{}",
        node.stderr()
    );
}

#[test]
fn use_sim_time_follows_an_rclpy_clock_publisher() {
    let node = probe(&["-p", "use_sim_time:=true"], domains::SIM_TIME);
    let out = run_peer(
        "runtime_peer.py",
        &["simtime"],
        domains::SIM_TIME,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    assert!(out.json()["last"].as_f64().unwrap() >= 5020.0);
}

#[test]
fn node_logs_reach_rosout() {
    let node = probe(&[], domains::ROSOUT);
    let out = run_peer(
        "runtime_peer.py",
        &["rosout", "runtime_probe"],
        domains::ROSOUT,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    assert!(
        out.json()["msg"]
            .as_str()
            .unwrap()
            .contains("parameters updated")
    );
}

/// rclcpp's outcome on a reliable, transient-local, keep-last-1 topic: a subscriber that
/// joins after five publications gets one sample, the fifth, whatever its own depth.
#[test]
fn late_joiner_on_a_latched_topic_gets_the_newest_value_only() {
    let node = probe(&["-p", "latched_count:=5"], domains::LATCHED_LATE_JOINER);
    node.wait_for_stderr("latched done");
    // The five went out within milliseconds; each superseded writer stays 0.5 s after its
    // sample (README: a joiner in that window gets the burst). Join well after it.
    std::thread::sleep(Duration::from_millis(1500));
    let out = run_peer(
        "runtime_peer.py",
        &["latched", "/probe/latched", "v4"],
        domains::LATCHED_LATE_JOINER,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    let j = out.json();
    assert_eq!(j["depth1"], serde_json::json!(["v4"]));
    assert_eq!(j["depth10"], serde_json::json!(["v4"]));
}

/// `/rosout` in a bag, as `ros2 bag record /rosout` would make it: the recorder knows
/// rcl_interfaces/msg/Log, so the bag carries its schema and rosbags decodes every record.
#[test]
fn rosout_recorded_in_a_bag_decodes_with_rosbags() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let mut rec = Proc::node(
        "recorder",
        &["record", "-o", bag.to_str().unwrap(), "/rosout"],
        domains::ROSOUT_BAG,
    );
    rec.wait_for_stderr("recording to");
    let node = probe(&[], domains::ROSOUT_BAG);
    node.wait_for_stderr("latched done");
    // Let the recorder discover the writer and take its records.
    std::thread::sleep(Duration::from_secs(3));
    let (status, by_itself) = rec.stop();
    assert!(
        by_itself && status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{}",
        rec.stderr()
    );
    assert!(
        !rec.stderr().contains("without a schema"),
        "{}",
        rec.stderr()
    );
    let out = run(
        &pioneer_tests::peer_python(),
        &[
            pioneer_tests::peer_script("rosout_bag.py")
                .to_str()
                .unwrap(),
            bag.to_str().unwrap(),
            "runtime_probe",
            "started as /runtime_probe",
        ],
        domains::ROSOUT_BAG,
        &[],
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&node));
    assert!(
        out.json()["records"].as_u64().unwrap() >= 2,
        "{}",
        out.stdout
    );
}

/// rcl's `/rosout` QoS has a 10 s lifespan: a late joiner within it gets the start-up
/// records, one that comes after it gets none of them (but what is logged next).
#[test]
fn rosout_late_joiner_gets_no_record_older_than_the_lifespan() {
    let node = probe(&[], domains::ROSOUT_LIFESPAN);
    node.wait_for_stderr("latched done");
    let early = run_peer(
        "runtime_peer.py",
        &[
            "rosout_late",
            "runtime_probe",
            "10",
            "started as /runtime_probe",
        ],
        domains::ROSOUT_LIFESPAN,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&early, Some(&node));
    // Past the lifespan of every record so far (the early peer's set logged one more).
    std::thread::sleep(Duration::from_secs(11));
    let late = run_peer(
        "runtime_peer.py",
        &["rosout_late", "runtime_probe", "10", "-"],
        domains::ROSOUT_LIFESPAN,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&late, Some(&node));
    assert_eq!(
        late.json()["offered"],
        serde_json::json!([]),
        "{}",
        late.stdout
    );
}

#[test]
fn sigint_stops_the_node_cleanly_and_it_leaves_the_graph() {
    let mut node = probe(&[], domains::SHUTDOWN_LEAVES_GRAPH);
    let peer = std::thread::spawn(|| {
        run_peer(
            "runtime_peer.py",
            &["leave", "runtime_probe"],
            domains::SHUTDOWN_LEAVES_GRAPH,
            PEER_TIMEOUT,
        )
    });
    // Let the peer see the node first.
    std::thread::sleep(Duration::from_secs(4));
    let (status, by_itself) = node.stop();
    assert!(by_itself, "runtime_probe did not stop on SIGINT within 5 s");
    assert!(
        status.is_some_and(|s| s.success()),
        "exit status {status:?}\n{}",
        node.stderr()
    );
    let out = peer.join().unwrap();
    assert_peer_ok(&out, None);
    assert!(out.stdout.contains("present"));
}

/// Runs runtime_probe with `args` and expects exit status 2 and exactly one stderr line
/// containing every fragment in `expect`.
fn refused(args: &[&str], env: &[(&str, &str)], expect: &[&str]) {
    let out = run(&bin("runtime_probe"), args, 0, env, Duration::from_secs(20));
    assert_eq!(
        out.status.and_then(|s| s.code()),
        Some(2),
        "{args:?}: {}",
        out.stderr
    );
    let lines: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(
        lines.len(),
        1,
        "{args:?}: expected one line, got:\n{}",
        out.stderr
    );
    for e in expect {
        assert!(lines[0].contains(e), "{args:?}: '{}' lacks '{e}'", lines[0]);
    }
}

fn params_file(text: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.yaml");
    std::fs::write(&path, text).unwrap();
    let p = path.to_str().unwrap().to_owned();
    (dir, p)
}

#[test]
fn bad_params_file_unknown_key_is_one_line_and_exit_2() {
    let (_d, f) = params_file("runtime_probe:\n  ros__parameters:\n    gian: 2.0\n");
    refused(
        &["--ros-args", "--params-file", &f],
        &[],
        &[&f, "unknown parameter 'gian'", "/runtime_probe", "gain"],
    );
}

#[test]
fn bad_params_file_wrong_type_is_one_line_and_exit_2() {
    let (_d, f) = params_file("runtime_probe:\n  ros__parameters:\n    gain: fast\n");
    refused(
        &["--ros-args", "--params-file", &f],
        &[],
        &[&f, "'gain'", "expected double, got string"],
    );
}

#[test]
fn bad_params_file_out_of_range_is_one_line_and_exit_2() {
    let (_d, f) = params_file("runtime_probe:\n  ros__parameters:\n    gain: 500.0\n");
    refused(
        &["--ros-args", "--params-file", &f],
        &[],
        &[&f, "'gain' = 500.0", "[0, 100]"],
    );
}

#[test]
fn missing_params_file_is_one_line_and_exit_2() {
    refused(
        &["--ros-args", "--params-file", "/nonexistent/probe.yaml"],
        &[],
        &["/nonexistent/probe.yaml", "cannot read params file"],
    );
}

#[test]
fn broken_yaml_params_file_is_one_line_and_exit_2() {
    let (_d, f) = params_file("runtime_probe:\n  ros__parameters:\n    gain: [1.0, 2.0\n");
    refused(
        &["--ros-args", "--params-file", &f],
        &[],
        &[&f, "not valid YAML"],
    );
}

#[test]
fn bad_command_line_values_are_one_line_and_exit_2() {
    refused(
        &["--ros-args", "-p", "gain:=abc"],
        &[],
        &["command line", "'gain'", "expected double"],
    );
    refused(
        &["--ros-args", "-p", "gain"],
        &[],
        &["not of the form name:=value"],
    );
    refused(
        &["--ros-args", "--frobnicate"],
        &[],
        &["unknown argument '--frobnicate'"],
    );
    refused(
        &[],
        &[("ROS_DOMAIN_ID", "999")],
        &["ROS_DOMAIN_ID='999'", "0..=232"],
    );
    refused(
        &[],
        &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LAN")],
        &["ROS_AUTOMATIC_DISCOVERY_RANGE='LAN'", "SUBNET, LOCALHOST"],
    );
    refused(
        &[],
        &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")],
        &["ROS_AUTOMATIC_DISCOVERY_RANGE=OFF is not supported"],
    );
}
