//! Two robots in one domain (DESIGN.md: `-r __ns:=/robot1` and `-p frame_prefix:=robot1/`):
//! every frame id a node publishes carries its robot's prefix, and its log lines (stderr
//! and `/rosout`) carry rcl's logger name `robot1.odometry`. A bad prefix is refused at
//! start with one line.

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use pioneer_tests::{Proc, bin, domains, root, run, run_peer, stop_recorder};

const PEER_TIMEOUT: Duration = Duration::from_secs(120);

/// sim, sonar and odometry of robot `r` in namespace `/r` with `frame_prefix:=r/`, on wall
/// time (both sims publish the absolute `/clock`, so the robots do not follow it).
fn robot(r: &str, domain: u16) -> Vec<Proc> {
    ["sim", "sonar", "odometry"]
        .iter()
        .map(|node| {
            let params = root().join(format!("params/{node}.yaml"));
            let (params, ns, prefix) = (
                params.to_string_lossy().into_owned(),
                format!("__ns:=/{r}"),
                format!("frame_prefix:={r}/"),
            );
            let args = [
                "--ros-args",
                "--params-file",
                &params,
                "-r",
                &ns,
                "-p",
                &prefix,
            ];
            let mut p = Proc::node(node, &args, domain);
            p.set_label(&format!("{r}/{node}"));
            p
        })
        .collect()
}

fn logs(nodes: &[Proc]) -> String {
    nodes
        .iter()
        .map(|p| format!("--- {} stderr\n{}\n", p.label(), p.stderr()))
        .collect()
}

#[test]
fn two_robots_publish_their_own_prefixed_frames_and_namespaced_logger_names() {
    let domain = domains::FRAME_PREFIX_TWO_ROBOTS;
    let mut nodes = robot("robot1", domain);
    nodes.extend(robot("robot2", domain));
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("tf_bag").to_string_lossy().into_owned();
    let mut recorder = Proc::node(
        "recorder",
        &["record", "-o", &bag, "/tf", "/tf_static"],
        domain,
    );

    let out = run_peer("frame_prefix_peer.py", &["live"], domain, PEER_TIMEOUT);
    assert!(
        out.success(),
        "live: {:?}\n{}\n{}\n{}",
        out.status,
        out.stdout,
        out.stderr,
        logs(&nodes)
    );
    let j = out.json();
    println!("live: {j}");
    assert_eq!(
        j["robot1"]["odom"],
        serde_json::json!(["robot1/odom", "robot1/base_link"])
    );
    assert_eq!(j["robot2"]["range_00"], "robot2/sonar_00");
    let names = j["rosout_names"].as_array().unwrap();
    assert!(
        names.contains(&"robot1.odometry".into()) && names.contains(&"robot2.odometry".into()),
        "{j}"
    );

    stop_recorder(&mut recorder);
    let out = run_peer(
        "frame_prefix_peer.py",
        &["tfbag", &bag],
        domain,
        PEER_TIMEOUT,
    );
    assert!(
        out.success(),
        "tfbag: {}\n{}\n{}",
        out.stdout,
        out.stderr,
        logs(&nodes)
    );
    println!("tfbag: {}", out.json());

    // stderr lines carry the logger name as rcutils prints it: `[INFO] [t] [robot1.odometry]: …`.
    for p in &nodes {
        let (r, node) = p.label().split_once('/').unwrap();
        let tag = format!("] [{r}.{node}]: ");
        let text = p.stderr();
        assert!(
            text.lines()
                .any(|l| l.starts_with("[INFO] [") && l.contains(&tag)),
            "{}: {text}",
            p.label()
        );
        assert!(
            !text.lines().any(|l| l.contains(&format!("] [{node}]: "))),
            "{}: {text}",
            p.label()
        );
    }
}

#[test]
fn a_frame_prefix_with_a_leading_slash_is_refused_with_one_line() {
    for node in ["odometry", "sim", "sonar", "policy_executor"] {
        let out = run(
            &bin(node),
            &["--ros-args", "-p", "frame_prefix:=/robot1/"],
            domains::FRAME_PREFIX_REFUSED,
            &[],
            Duration::from_secs(30),
        );
        assert_eq!(
            out.status.and_then(|s| s.code()),
            Some(2),
            "{node}: {out:?}"
        );
        assert_eq!(
            out.stderr.trim_end(),
            format!(
                "{node}: error: command line (-p): parameter 'frame_prefix' = \"/robot1/\": \
                 expected a prefix without a leading '/' (tf2 frame ids never start with '/'), \
                 e.g. robot1/"
            ),
            "{node}"
        );
    }
}
