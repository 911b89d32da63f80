//! Online learning through DDS (issue 14): how an episode starts (`/sim/set_pose` and
//! `/odometry/set_pose`, called from rclpy as a ROS 2 user would) and bad requests refused
//! with a reason. The physical loop runs as separate processes, the sim in lockstep with
//! the velocity controller. Each test has its own ROS_DOMAIN_ID.

use std::time::Duration;

use pioneer_tests::{Proc, assert_peer_ok, domains, params_file, run_peer};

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
