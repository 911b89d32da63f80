//! Online learning through DDS (issue 14): how an episode starts (`/sim/set_pose` and
//! `/odometry/set_pose`, called from rclpy as a ROS 2 user would) and bad requests refused
//! with a reason; a small task-1 run learnt online until its greedy policy passes the arena
//! check, then driven by `policy_executor` to goals. The physical loop runs as separate
//! processes, the sim in lockstep at `real_time_factor 0`. Each test has its own
//! ROS_DOMAIN_ID.

use std::time::Duration;

use pioneer_tests::{Proc, bin, domains, params_file, run, run_peer, stderr_of};

/// Generous: four nodes and a peer on a shared 2-core machine.
const PEER_TIMEOUT: Duration = Duration::from_secs(240);

/// sim (lockstep, `real_time_factor`), sonar, odometry and velocity_controller on sim time;
/// `sim_extra` are more `-p` overrides of the sim. With `commander`, a commander on
/// `/cmd_vel_stamped` is in the chain as learn.sh runs it (common.sh's `lockstep_args`:
/// the controller answers a period once its command came); without, the controller answers
/// each `/odom` at once on the last `/cmd_vel` (nothing drives: set-poses only).
fn physical_loop(
    domain: u16,
    real_time_factor: &str,
    sim_extra: &[&str],
    commander: bool,
) -> Vec<Proc> {
    let mut sim = vec![
        format!("real_time_factor:={real_time_factor}"),
        "lockstep:=true".to_owned(),
    ];
    let mut ctrl = vec!["use_sim_time:=true".to_owned()];
    if commander {
        sim.extend(
            [
                "lockstep_timeout_s:=50.0",
                "lockstep_start_timeout_s:=120.0",
            ]
            .map(String::from),
        );
        ctrl.extend(["control_trigger:=lockstep", "cmd_wait_timeout_s:=40.0"].map(String::from));
    } else {
        ctrl.push("control_trigger:=odom".to_owned());
    }
    sim.extend(sim_extra.iter().map(|s| (*s).to_owned()));
    let sim_time = ["use_sim_time:=true".to_owned()];
    vec![
        spawn_node(domain, "sim", &sim),
        spawn_node(domain, "sonar", &sim_time),
        spawn_node(domain, "odometry", &sim_time),
        spawn_node(domain, "velocity_controller", &ctrl),
    ]
}

/// `node --ros-args --params-file params/node.yaml -p extra…` on `domain`.
fn spawn_node(domain: u16, node: &str, extra: &[String]) -> Proc {
    let mut a = vec![
        "--ros-args".to_owned(),
        "--params-file".to_owned(),
        params_file(node),
    ];
    for p in extra {
        a.extend(["-p".to_owned(), p.clone()]);
    }
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    Proc::node(node, &refs, domain)
}

fn f(j: &serde_json::Value, key: &str) -> f64 {
    j[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {j}"))
}

#[test]
fn set_pose_puts_the_robot_at_rest_where_asked_and_odometry_follows_bad_poses_refused() {
    let nodes = physical_loop(domains::ONLINE_SET_POSE, "10.0", &[], false);
    let out = run_peer(
        "set_pose_peer.py",
        &[],
        domains::ONLINE_SET_POSE,
        PEER_TIMEOUT,
    );
    // On a failure, every node's log (a CI run once saw no /odom reach the peer, and the
    // loop stall at sim time 82 s, with only the sim's log to go on).
    assert!(
        out.success(),
        "peer script failed ({:?})\n--- stdout\n{}\n--- stderr\n{}\n{}",
        out.status,
        out.stdout,
        out.stderr,
        stderr_of(&nodes)
    );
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
    assert!(said("sim", "is not a positive cell size"), "{reasons:?}");
    // SetMap with a map: the new arena, with its one obstacle more, is the sim's `/map`.
    assert_eq!(j["new_map_success"], true, "{j}");
    assert_eq!(j["map_before_obstacle"], 0, "{j}");
    assert_eq!(j["map_after_obstacle"], 100, "{j}");
    assert_eq!(j["map_after_occupied"], 1, "{j}");
    assert!(said("odometry", "is not finite"), "{reasons:?}");
}

/// The executor's node set in lockstep at `real_time_factor 0`, as `executor_eval` runs it
/// (the waits nest: executor 30 s < controller 40 s < sim 50 s), on the empty `sim_arena`;
/// the sim last, once the others have joined.
fn executor_in_lockstep(domain: u16, sim_arena: &[&str], policy: &str, grid: usize) -> Vec<Proc> {
    let st = || vec!["use_sim_time:=true".to_owned()];
    let mut ctrl = st();
    ctrl.extend([
        "control_trigger:=lockstep".to_owned(),
        "cmd_wait_timeout_s:=40.0".to_owned(),
    ]);
    let mut exec = st();
    exec.extend([
        "lockstep:=true".to_owned(),
        "lockstep_goal_wait_s:=30.0".to_owned(),
        "task:=task1".to_owned(),
        format!("policy_files:=[{policy}]"),
        format!("grid_rows:={grid}"),
        format!("grid_cols:={grid}"),
    ]);
    let mut nodes = vec![
        spawn_node(domain, "sonar", &st()),
        spawn_node(domain, "odometry", &st()),
        spawn_node(domain, "velocity_controller", &ctrl),
        spawn_node(domain, "policy_executor", &exec),
    ];
    std::thread::sleep(Duration::from_secs(2));
    let mut sim: Vec<String> = [
        "real_time_factor:=0.0",
        "lockstep:=true",
        "lockstep_timeout_s:=50.0",
        "lockstep_start_timeout_s:=120.0",
    ]
    .iter()
    .map(|s| (*s).to_owned())
    .collect();
    sim.extend(sim_arena.iter().map(|s| (*s).to_owned()));
    nodes.push(spawn_node(domain, "sim", &sim));
    nodes
}

#[test]
fn an_online_task1_policy_learnt_through_dds_drives_the_executor_to_every_corner() {
    let dir = tempfile::tempdir().expect("tmp");
    let policy = dir.path().join("task1_online.policy");
    let policy_s = policy.display().to_string();
    let log = dir.path().join("episodes.csv");
    let log_s = log.display().to_string();
    // A 3 × 3 arena (25 relative states), the executor's 0.2 m disc, flat out in lockstep.
    let arena = ["arena_rows:=3", "arena_cols:=3", "robot_radius_m:=0.2"];
    {
        let nodes = physical_loop(domains::ONLINE_TASK1, "0.0", &arena, true);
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
                // Dyna-Q on the moves' model (README "Online learning"): 82 moves driven
                // here, 257 with the report's learning alone (this test took 130 s then).
                "--planning",
                "200",
                "--out",
                &policy_s,
                "--episode-log",
                &log_s,
                "--ros-args",
                "--params-file",
                &params_file("q_trainer"),
                "-p",
                "use_sim_time:=true",
            ],
            domains::ONLINE_TASK1,
            &[],
            // Under nextest's 10-minute end of a hung test, so a stall fails here with
            // q_trainer's and every node's log (stop 30's CI run sat idle for 600 s in its
            // set-up and nextest ended it with no log at all); the run takes 45-140 s.
            Duration::from_secs(420),
        );
        assert!(
            o.success(),
            "q_trainer --online failed ({:?})\n{}\n{}",
            o.status,
            o.stderr,
            stderr_of(&nodes)
        );
        println!("{}", o.stderr);
        // Without --episodes it stops only when the greedy policy, rolled out on the
        // 3 × 3 arena, reaches every goal cell from every other cell: 9 × 8 pairs.
        assert!(
            o.stderr.contains(
                "the greedy policy reaches the goal on the arena for all 72 start × goal pairs"
            ),
            "{}",
            o.stderr
        );
        // The episode log has a row per episode the summary line counts, in order, and the
        // last-100 success of its last row is the one logged.
        let rows = q_trainer::episode_log::read_episode_log(&log).expect("episode log");
        let summary = o
            .stderr
            .lines()
            .find(|l| l.contains("trained task1 online"))
            .expect("summary line");
        let episodes: usize = summary
            .split(" episodes,")
            .next()
            .and_then(|h| h.rsplit(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("episode count in the summary line");
        assert_eq!(rows.len(), episodes, "{summary}");
        let last = rows.last().expect("a row");
        assert!(
            summary.contains(&format!(
                "last-100 success {:.0} %",
                100.0 * last.success_last100
            )),
            "{summary} vs {last:?}"
        );
        // In lockstep a run is a function of its seed (README "Online learning": these
        // figures on a busy machine and an idle one), and on the executor's fused pose no
        // legal move touches a wall.
        assert!(summary.contains("13 episodes, 82 moves"), "{summary}");
        assert!(
            summary.contains("0 of them grazes of a legal move"),
            "{summary}"
        );
    }
    // The file says so too.
    let bytes = std::fs::read(&policy).expect("policy written");
    let header_end = bytes.iter().position(|&b| b == b'\n').expect("header line");
    let header: serde_json::Value =
        serde_json::from_slice(&bytes[..header_end]).expect("header is JSON");
    assert_eq!(header["training"]["converged"], true, "{header}");
    assert_eq!(header["training"]["mode"], "dyna-q-online", "{header}");
    assert_eq!(
        header["training"]["method"],
        "dyna-q, 200 expected planning updates per move, aliased positions pooled",
        "{header}"
    );
    // The file, unchanged, driven by policy_executor in lockstep at real_time_factor 0,
    // from the centre to every corner and across, including the leg the weak check let
    // off the arena (from (−0.5, −0.5) to (0.5, −0.5)).
    let nodes = executor_in_lockstep(domains::ONLINE_TASK1, &arena, &policy_s, 3);
    let o = run(
        &bin("goal_sender"),
        &[
            "--goals=0.5,0.5;-0.5,-0.5;0.5,-0.5;-0.5,0.5;0.0,-0.5",
            "--grid",
            "3",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ],
        domains::ONLINE_TASK1,
        &[],
        Duration::from_secs(400),
    );
    assert!(
        o.success(),
        "goal_sender failed ({:?})\n{}\n{}\n{}",
        o.status,
        o.stdout,
        o.stderr,
        stderr_of(&nodes)
    );
    println!("{}", o.stdout);
    let goals = o.json()["goals"].as_array().cloned().unwrap_or_default();
    assert_eq!(goals.len(), 5, "{goals:?}");
    for g in &goals {
        let err = g["final_error_m"].as_f64().unwrap_or(f64::NAN);
        assert!(
            g["reached"].as_bool() == Some(true) && err < 0.25,
            "goal not reached within 0.25 m by ground truth: {g}\n{}",
            stderr_of(&nodes)
        );
        assert_eq!(g["collisions"].as_u64(), Some(0), "{g}");
    }
}
