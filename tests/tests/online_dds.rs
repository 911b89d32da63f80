//! Online learning through DDS (issue 14): how an episode starts (`/sim/set_pose` and
//! `/odometry/set_pose`, called from rclpy as a ROS 2 user would) and bad requests refused
//! with a reason. The physical loop runs as separate processes, the sim in lockstep with
//! the velocity controller. Each test has its own ROS_DOMAIN_ID.

use std::time::Duration;

use pioneer_tests::{Proc, assert_peer_ok, bin, domains, params_file, run, run_peer};

/// Generous: four nodes and a peer on a shared 2-core machine.
const PEER_TIMEOUT: Duration = Duration::from_secs(240);

/// sim (lockstep, `real_time_factor`), sonar, odometry and velocity_controller (triggered by
/// `/odom`, as in lockstep) on sim time; `sim_extra` are more `-p` overrides of the sim.
fn physical_loop(domain: u16, real_time_factor: &str, sim_extra: &[&str]) -> Vec<Proc> {
    let with_params = |node: &str, extra: &[String]| -> Vec<String> {
        let mut a = vec![
            "--ros-args".to_owned(),
            "--params-file".to_owned(),
            params_file(node),
        ];
        for p in extra {
            a.extend(["-p".to_owned(), p.clone()]);
        }
        a
    };
    let mut sim = vec![
        format!("real_time_factor:={real_time_factor}"),
        "lockstep:=true".to_owned(),
    ];
    sim.extend(sim_extra.iter().map(|s| (*s).to_owned()));
    let sim_time = ["use_sim_time:=true".to_owned()];
    let ctrl = [
        "use_sim_time:=true".to_owned(),
        "control_trigger:=odom".to_owned(),
    ];
    let spawn = |name: &str, args: Vec<String>| {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        Proc::node(name, &refs, domain)
    };
    vec![
        spawn("sim", with_params("sim", &sim)),
        spawn("sonar", with_params("sonar", &sim_time)),
        spawn("odometry", with_params("odometry", &sim_time)),
        spawn(
            "velocity_controller",
            with_params("velocity_controller", &ctrl),
        ),
    ]
}

fn f(j: &serde_json::Value, key: &str) -> f64 {
    j[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {j}"))
}

#[test]
fn set_pose_puts_the_robot_at_rest_where_asked_and_odometry_follows_bad_poses_refused() {
    let nodes = physical_loop(domains::ONLINE_SET_POSE, "10.0", &[]);
    let out = run_peer(
        "set_pose_peer.py",
        &[],
        domains::ONLINE_SET_POSE,
        PEER_TIMEOUT,
    );
    assert_peer_ok(&out, nodes.first());
    let j = out.json();
    println!("set_pose: {j}");
    assert_eq!(j["sim_success"], true, "{j}");
    assert_eq!(j["odom_success"], true, "{j}");
    // Asked for (1.25, -0.75) yaw 1.0: placed exactly, and 0.5 s later still there (the
    // PI loop with a zero command settles from the jump by well under a millimetre).
    for (key, want) in [("x", 1.25), ("y", -0.75), ("yaw", 1.0)] {
        assert!((f(&j, key) - want).abs() < 2e-3, "{key}: {j}");
        // The estimate was re-seeded at the same pose: /odom agrees with the ground truth.
        let odom = f(&j, &format!("odom_{key}"));
        assert!((odom - want).abs() < 2e-3, "odom_{key}: {j}");
    }
    assert!(f(&j, "v").abs() < 0.01 && f(&j, "w").abs() < 0.01, "{j}");
    for bad in ["wall", "outside", "nan", "map", "odom_nan"] {
        assert_eq!(j[format!("{bad}_success")], false, "{bad}: {j}");
    }
    // A refused pose leaves the robot where it was.
    assert!((f(&j, "after_bad_x") - 1.25).abs() < 2e-3, "{j}");
    assert!((f(&j, "after_bad_y") + 0.75).abs() < 2e-3, "{j}");
    let reasons: Vec<String> = j["refusals"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    let said = |node: &str, what: &str| {
        reasons
            .iter()
            .any(|r| r.starts_with(&format!("{node}: ")) && r.contains(what))
    };
    assert!(said("sim", "into an obstacle or wall"), "{reasons:?}");
    assert!(said("sim", "outside the arena"), "{reasons:?}");
    assert!(said("sim", "is not finite"), "{reasons:?}");
    assert!(said("sim", "the arena cannot be changed"), "{reasons:?}");
    assert!(said("odometry", "is not finite"), "{reasons:?}");
}

/// `goal_sender --goals=…` on `domain` (sim time); its per-goal JSON objects.
fn send_goals(domain: u16, goals: &str, logs: &dyn Fn() -> String) -> Vec<serde_json::Value> {
    let goals_arg = format!("--goals={goals}");
    let o = run(
        &bin("goal_sender"),
        &[&goals_arg, "--ros-args", "-p", "use_sim_time:=true"],
        domain,
        &[],
        Duration::from_secs(400),
    );
    assert!(
        o.success(),
        "goal_sender failed ({:?})\n{}\n{}\n{}",
        o.status,
        o.stdout,
        o.stderr,
        logs()
    );
    println!("{}", o.stdout);
    o.json()["goals"].as_array().cloned().unwrap_or_default()
}

#[test]
fn an_online_task1_policy_learnt_through_dds_drives_the_executor_to_its_goals() {
    let dir = tempfile::tempdir().expect("tmp");
    let policy = dir.path().join("task1_online.policy");
    let policy_s = policy.display().to_string();
    // A 3 × 3 arena (25 relative states: a few hundred moves), the executor's 0.2 m disc,
    // flat out in lockstep.
    let arena = ["arena_rows:=3", "arena_cols:=3", "robot_radius_m:=0.2"];
    {
        let nodes = physical_loop(domains::ONLINE_TASK1, "0.0", &arena);
        let o = run(
            &bin("q_trainer"),
            &[
                "train",
                "--task",
                "task1",
                "--grid",
                "3",
                "--online",
                "--seed",
                "1",
                "--out",
                &policy_s,
                "--ros-args",
                "--params-file",
                &params_file("q_trainer"),
                "-p",
                "use_sim_time:=true",
            ],
            domains::ONLINE_TASK1,
            &[],
            Duration::from_secs(900),
        );
        let logs: String = nodes
            .iter()
            .map(|p| format!("--- {}\n{}", p.label(), p.stderr()))
            .collect();
        assert!(
            o.success(),
            "q_trainer --online failed ({:?})\n{}\n{logs}",
            o.status,
            o.stderr
        );
        println!("{}", o.stderr);
        // Without --episodes it stops at convergence: greedy reaches the goal from every
        // start on the grid.
        assert!(o.stderr.contains("converged after"), "{}", o.stderr);
    }
    // The policy file, unchanged, driven by policy_executor at real_time_factor 4.
    let mut nodes = physical_loop(domains::ONLINE_TASK1, "4.0", &arena);
    let exec_policy = format!("policy_files:=[{policy_s}]");
    nodes.push(Proc::node(
        "policy_executor",
        &[
            "--ros-args",
            "--params-file",
            &params_file("policy_executor"),
            "-p",
            "use_sim_time:=true",
            "-p",
            "task:=task1",
            "-p",
            &exec_policy,
            "-p",
            "grid_rows:=3",
            "-p",
            "grid_cols:=3",
        ],
        domains::ONLINE_TASK1,
    ));
    let logs = || -> String {
        nodes
            .iter()
            .map(|p| format!("--- {}\n{}", p.label(), p.stderr()))
            .collect()
    };
    let goals = send_goals(domains::ONLINE_TASK1, "0.5,0.5;-0.5,-0.5;0.5,-0.5", &logs);
    assert_eq!(goals.len(), 3, "{goals:?}");
    for g in &goals {
        let err = g["final_error_m"].as_f64().unwrap_or(f64::NAN);
        assert!(
            g["reached"].as_bool() == Some(true) && err < 0.25,
            "goal not reached within 0.25 m by ground truth: {g}\n{}",
            logs()
        );
        assert_eq!(g["collisions"].as_u64(), Some(0), "{g}");
    }
}
