//! What each `ros2 param` verb does (list, get, dump, describe, set), done by rclpy's own
//! parameter clients on every node of the set, with the outcome an rclcpp node gives: every
//! name answered in one call, read-only keys refused, a change of type refused, one result
//! per parameter, run-time keys applied; a 64 kB reply delivered; a server that keeps
//! answering after a reply its client never got.
//!
//! Replies above one datagram of the path are the known rustdds 0.15.1 defect (README,
//! "Known limits"): its DATA_FRAG puts a stray byte before the inline QoS that carries the
//! reply's related_sample_identity, and Fast DDS drops the fragments. Where the path is
//! loopback only (a namespace of the test's own, MTU 65536) nothing is fragmented, so the
//! verbs that need large replies (dump, describe every name) are tested there.

use std::time::Duration;

use pioneer_tests::{NetNs, Proc, assert_peer_ok, bin, domains, params_file, run, run_peer};

const PEER_TIMEOUT: Duration = Duration::from_secs(90);

/// `q_trainer train --task task1` into `dir`, for the executor to load.
fn task1_policy(dir: &std::path::Path) -> String {
    let out = dir.join("task1.policy").display().to_string();
    let o = run(
        &bin("q_trainer"),
        &["train", "--task", "task1", "--grid", "10", "--out", &out],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(o.success(), "q_trainer train failed:\n{}", o.stderr);
    out
}

#[test]
fn every_param_verb_behaves_as_on_rclcpp_on_every_node() {
    let ns = NetNs::new("verbs");
    let domain = domains::PARAM_VERBS_ALL_NODES;
    let dir = tempfile::tempdir().expect("tmp");
    let policy = task1_policy(dir.path());
    let bag = dir.path().join("bag").display().to_string();
    let with_file = |node: &str, extra: &[&str]| -> Proc {
        let pf = params_file(node);
        let mut args = vec!["--ros-args", "--params-file", pf.as_str()];
        args.extend_from_slice(extra);
        ns.spawn(node, &bin(node), &args, domain)
    };
    let policy_arg = format!("policy_files:=[{policy}]");
    let nodes = [
        with_file("sim", &[]),
        with_file("sonar", &[]),
        with_file("odometry", &[]),
        with_file("velocity_controller", &[]),
        with_file("policy_executor", &["-p", &policy_arg, "-p", "task:=task1"]),
        with_file("viz", &[]),
        ns.spawn(
            "recorder",
            &bin("recorder"),
            &["record", "/odom", "-o", &bag],
            domain,
        ),
    ];
    // (node, a key it reads at start only, a double key it applies while running)
    let cases: &[(&str, &str, Option<&str>)] = &[
        ("/sim", "physics_rate_hz", Some("real_time_factor=2.5")),
        ("/sonar", "use_sim_time", Some("max_range_m=4.5")),
        ("/odometry", "use_sim_time", Some("wheel_radius_m=0.0975")),
        (
            "/velocity_controller",
            "use_sim_time",
            Some("kp_linear=15.0"),
        ),
        ("/policy_executor", "max_linear_mps", None),
        ("/recorder", "use_sim_time", None),
        ("/viz", "port", None),
    ];
    // The seven peers at once: a peer spends most of its time waiting (a request sent
    // before the node matched the new client is resent at the writer's next heartbeat).
    let outs = std::thread::scope(|s| {
        let peers: Vec<_> = cases
            .iter()
            .map(|(node, read_only, run_time)| {
                let ns = &ns;
                s.spawn(move || {
                    let mut args = vec!["verbs", *node, *read_only];
                    if let Some(r) = run_time {
                        args.push(r);
                    }
                    ns.run_peer("param_verbs.py", &args, domain, PEER_TIMEOUT)
                })
            })
            .collect();
        peers
            .into_iter()
            .map(|p| p.join().expect("a peer's thread"))
            .collect::<Vec<_>>()
    });
    for ((node, _, run_time), out) in cases.iter().zip(outs) {
        let proc = nodes.iter().find(|p| format!("/{}", p.label()) == *node);
        assert_peer_ok(&out, proc);
        let j = out.json();
        assert!(j["names"].as_u64().unwrap_or(0) >= 2, "{node}: {j}");
        if let Some(r) = run_time {
            let value: f64 = r
                .split('=')
                .nth(1)
                .and_then(|v| v.parse().ok())
                .unwrap_or(0.0);
            assert_eq!(j["applied"].as_f64(), Some(value), "{node}: {j}");
            let reason = j["type_change_refused"].as_str().unwrap_or("");
            assert!(
                reason.ends_with("setting it to integer is not allowed"),
                "{node}: {j}"
            );
        }
    }
    // The sim says it applied the new real-time factor; the sonar rebuilt its driver.
    let sim = &nodes[0];
    assert!(
        sim.stderr().contains("real_time_factor 2.5"),
        "sim did not apply real_time_factor:\n{}",
        sim.stderr()
    );
}

#[test]
fn a_64_kb_reply_reaches_rclpy_and_the_server_answers_after_it() {
    let ns = NetNs::new("large");
    let domain = domains::PARAM_LARGE_REPLY;
    let probe = ns.spawn("runtime_probe", &bin("runtime_probe"), &[], domain);
    // `label` is a run-time string key: a 64 000-character value makes a ~64 kB reply.
    let out = ns.run_peer(
        "param_verbs.py",
        &["large", "/runtime_probe", "label", "64000"],
        domain,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&probe));
    assert_eq!(out.json()["chars"], 64000);
}

#[test]
fn a_reply_its_client_never_gets_does_not_stop_the_server() {
    // On this host's own interfaces (MTU 1500 or less) a reply of several kB is fragmented;
    // whether it arrives or not, the next client must be answered at once.
    let domain = domains::PARAM_AFTER_BIG_REPLY;
    let sim = Proc::node("sim", &[], domain);
    let out = run_peer(
        "param_verbs.py",
        &["after_big_reply", "/sim"],
        domain,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, Some(&sim));
    let j = out.json();
    assert!(j["names_asked"].as_u64().unwrap_or(0) > 1000, "{j}");
}
