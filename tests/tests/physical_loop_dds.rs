//! The physical loop of issue 3 through DDS: `sim`, `sonar`, `odometry` and
//! `velocity_controller` as separate processes with their params files and
//! `use_sim_time:=true`, the sim in lockstep with the controller at `real_time_factor` 10,
//! and a real rclpy peer (`tests/peer/physical_peer.py`) driving the robot with Twist and
//! reading back what a ROS 2 user would. Each test has its own ROS_DOMAIN_ID.
//!
//! Every assertion is on simulated values (the peer waits on message stamps); wall time
//! appears only as generous timeouts. Run with `--nocapture` to see the measured figures.

use std::time::Duration;

use pioneer_tests::{Output, Proc, domains, root, run_peer, stop_recorder};

/// Generous: four nodes and a peer on a shared 2-core machine.
const PEER_TIMEOUT: Duration = Duration::from_secs(240);

/// One four-node loop at a time: eight loops plus their peers at once overload the two
/// cores enough to starve a parameter-service call (they still use distinct domains).
static ONE_LOOP_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The four nodes of the loop; stopped (SIGINT) when dropped.
struct Loop {
    nodes: Vec<Proc>,
    _turn: std::sync::MutexGuard<'static, ()>,
}

impl Loop {
    /// Starts the loop on `domain`. `sim` and `ctrl` are extra `-p` overrides
    /// (`name:=value`); `sim_file` an extra params file for the sim.
    fn start(domain: u16, sim: &[&str], ctrl: &[&str], sim_file: Option<&str>) -> Loop {
        let turn = ONE_LOOP_AT_A_TIME
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let params = |node: &str| {
            root()
                .join("params")
                .join(format!("{node}.yaml"))
                .to_string_lossy()
                .into_owned()
        };
        let mut sim_args: Vec<String> =
            vec!["--ros-args".into(), "--params-file".into(), params("sim")];
        if let Some(f) = sim_file {
            sim_args.extend(["--params-file".into(), f.to_owned()]);
        }
        // 10x faster than real time, and lockstep keeps the loop closed at that speed.
        for p in ["real_time_factor:=10.0", "lockstep:=true"]
            .iter()
            .chain(sim)
        {
            sim_args.extend(["-p".into(), (*p).to_owned()]);
        }
        let node_args = |node: &str, extra: &[&str]| {
            let mut a: Vec<String> = vec![
                "--ros-args".into(),
                "--params-file".into(),
                params(node),
                "-p".into(),
                "use_sim_time:=true".into(),
            ];
            for p in extra {
                a.extend(["-p".into(), (*p).to_owned()]);
            }
            a
        };
        let spawn = |name: &str, args: &[String]| {
            let refs: Vec<&str> = args.iter().map(String::as_str).collect();
            Proc::node(name, &refs, domain)
        };
        Loop {
            nodes: vec![
                spawn("sim", &sim_args),
                spawn("sonar", &node_args("sonar", &[])),
                spawn("odometry", &node_args("odometry", &[])),
                spawn(
                    "velocity_controller",
                    &node_args("velocity_controller", ctrl),
                ),
            ],
            _turn: turn,
        }
    }

    fn node(&self, name: &str) -> &Proc {
        self.nodes
            .iter()
            .find(|p| p.label() == name)
            .expect("a node of the loop")
    }

    /// Runs a peer mode and returns its JSON result; on failure prints every node's log.
    fn peer(&self, mode: &str, domain: u16) -> serde_json::Value {
        let out = run_peer("physical_peer.py", &[mode], domain, PEER_TIMEOUT);
        self.assert_ok(&out, mode);
        let j = out.json();
        println!("{mode}: {j}");
        j
    }

    fn assert_ok(&self, out: &Output, mode: &str) {
        if out.success() {
            return;
        }
        let logs: String = self
            .nodes
            .iter()
            .map(|p| format!("--- {} stderr\n{}\n", p.label(), p.stderr()))
            .collect();
        panic!(
            "peer mode {mode} failed ({:?})\n--- stdout\n{}\n--- stderr\n{}\n{logs}",
            out.status, out.stdout, out.stderr
        );
    }
}

fn f(j: &serde_json::Value, key: &str) -> f64 {
    j[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {j}"))
}

/// Slip off (odometry then equals ground truth up to encoder ticks), a 10 m arena: the
/// (0.5 m/s, 0.5 rad/s) step drives a 1 m radius circle well inside it.
const STEP_SIM: &[&str] = &["wheel_slip_std:=0.0", "arena_rows:=20", "arena_cols:=20"];

#[test]
fn dds_step_response_reaches_half_a_metre_and_half_a_radian_per_second_within_one_percent() {
    let l = Loop::start(
        domains::DDS_STEP,
        STEP_SIM,
        &["cmd_vel_timeout_s:=0.0"],
        None,
    );
    let j = l.peer("step", domains::DDS_STEP);
    // PI: the integral term removes the steady-state error (seed 002, section 3.3.2).
    for key in ["gt_v_err", "gt_w_err", "odom_v_err", "odom_w_err"] {
        assert!(f(&j, key) < 0.01, "{key} = {} >= 1 %: {j}", f(&j, key));
    }
}

/// `control_trigger: timer`: the controller runs on a 100 Hz timer of sim time (waiting on
/// `/clock`), the sim paced at twice real time without lockstep, as with a sim that knows
/// nothing of its controller.
#[test]
fn dds_timer_triggered_controller_on_sim_time_reaches_the_step() {
    let mut sim: Vec<&str> = STEP_SIM.to_vec();
    sim.extend(["lockstep:=false", "real_time_factor:=2.0"]);
    let l = Loop::start(
        domains::DDS_TIMER_TRIGGER,
        &sim,
        &["cmd_vel_timeout_s:=0.0", "control_trigger:=timer"],
        None,
    );
    let j = l.peer("step", domains::DDS_TIMER_TRIGGER);
    for key in ["gt_v_err", "gt_w_err", "odom_v_err", "odom_w_err"] {
        assert!(f(&j, key) < 0.01, "{key} = {} >= 1 %: {j}", f(&j, key));
    }
}

#[test]
fn dds_step_response_without_integral_gain_keeps_a_steady_state_error() {
    let l = Loop::start(
        domains::DDS_STEP_NO_KI,
        STEP_SIM,
        &[
            "cmd_vel_timeout_s:=0.0",
            "ki_linear:=0.0",
            "ki_angular:=0.0",
        ],
        None,
    );
    let j = l.peer("step", domains::DDS_STEP_NO_KI);
    // P only: V/V_d = K_P1 K_m / (K_v + K_P1 K_m) = 90 / 135 → 33 % error; angular
    // K_P2 K_d / (K_w + K_P2 K_d) = 3.71 / 4.94 → 25 % (params/velocity_controller.yaml).
    assert!((f(&j, "gt_v_err") - 1.0 / 3.0).abs() < 0.02, "{j}");
    assert!((f(&j, "gt_w_err") - 0.248).abs() < 0.02, "{j}");
}

#[test]
fn dds_stale_cmd_vel_brakes_the_robot_to_a_stop() {
    let l = Loop::start(
        domains::DDS_STALE_CMD,
        &["arena_rows:=40", "arena_cols:=40", "start_x_m:=-8.0"],
        &[],
        None,
    );
    let j = l.peer("stale", domains::DDS_STALE_CMD);
    assert!(f(&j, "v_driving") > 0.3, "{j}");
    // cmd_vel_timeout_s 0.5 s, then the 1.5 m/s² ramp: stopped well within 3 s.
    assert!(f(&j, "v_end").abs() < 0.005, "{j}");
    assert!(f(&j, "moved_in_last_s_m") < 0.005, "{j}");
}

#[test]
fn dds_nan_command_is_refused_with_a_warning_and_not_driven() {
    let l = Loop::start(domains::DDS_NAN_CMD, &[], &[], None);
    let j = l.peer("nan", domains::DDS_NAN_CMD);
    assert!(f(&j, "moved_m") < 1e-6, "{j}");
    assert!(f(&j, "fastest_mps") < 1e-6, "{j}");
    let log = l.node("velocity_controller").stderr();
    assert!(
        log.contains("is not finite: ignored"),
        "no warning about the NaN command:\n{log}"
    );
}

#[test]
fn dds_collision_sets_bumper_and_the_robot_does_not_pass_the_wall() {
    // Column 7 of a 10 x 10 map of 0.5 m cells is a wall from x = 1.0 m to 1.5 m: the
    // 0.25 m disc starting at x = 0 facing it must stop with its centre at x <= 0.75 m.
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("wall.yaml");
    let rows: Vec<String> = (0..10).map(|_| "\".......#..\"".to_owned()).collect();
    std::fs::write(
        &file,
        format!(
            "sim:\n  ros__parameters:\n    robot_radius_m: 0.25\n    map_ascii: [{}]\n",
            rows.join(", ")
        ),
    )
    .expect("write params");
    let l = Loop::start(
        domains::DDS_BUMPER,
        &[],
        &["cmd_vel_timeout_s:=0.0"],
        file.to_str(),
    );
    let j = l.peer("bumper", domains::DDS_BUMPER);
    assert_eq!(j["bumper_first"], false, "{j}");
    assert_eq!(j["bumper_seen"], true, "{j}");
    assert!(f(&j, "max_x") <= 0.75, "{j}");
    // It got there (the last free sub-step is within r/4 of contact) and stays stopped.
    assert!(f(&j, "final_x") > 0.75 - 0.0625, "{j}");
    assert!(f(&j, "final_v").abs() < 1e-9, "{j}");
}

#[test]
fn dds_sim_and_odometry_reset_put_the_robot_and_its_estimate_back_at_the_start() {
    let l = Loop::start(domains::DDS_RESET, &[], &["cmd_vel_timeout_s:=0.0"], None);
    let j = l.peer("reset", domains::DDS_RESET);
    assert!(f(&j, "moved_x").hypot(f(&j, "moved_y")) > 0.3, "{j}");
    assert_eq!(j["success"], true, "{j}");
    // Exactly at the start when reset; 0.5 s later still within 1 mm and at rest within
    // 1 cm/s and 0.01 rad/s (the reset is a disturbance the PI loop still settles from: the
    // controller is not told, as with a robot carried back by hand).
    for key in ["x", "y", "yaw"] {
        assert!(f(&j, key).abs() < 1e-3, "{key}: {j}");
    }
    for key in ["v", "w"] {
        assert!(f(&j, key).abs() < 1e-2, "{key}: {j}");
    }
    // `/odometry/reset` after it: `/odom` starts again from the odom origin (the robot
    // settles by under a millimetre after the reset).
    assert!(
        f(&j, "odom_moved_x").hypot(f(&j, "odom_moved_y")) > 0.3,
        "{j}"
    );
    assert_eq!(j["odom_success"], true, "{j}");
    for key in ["odom_x", "odom_y", "odom_yaw"] {
        assert!(f(&j, key).abs() < 2e-3, "{key}: {j}");
    }
}

#[test]
fn dds_rclpy_decodes_ranges_tf_clock_odometry_and_wheels_with_the_right_values() {
    // A 10 m arena with the robot at (0, 1): the side sonars see the near wall at a known
    // distance and nothing on the far side (+inf); the peer checks the values.
    let l = Loop::start(
        domains::DDS_DECODE,
        &[
            "real_time_factor:=2.0",
            "arena_rows:=20",
            "arena_cols:=20",
            "start_y_m:=1.0",
        ],
        &["cmd_vel_timeout_s:=0.0"],
        None,
    );
    // rclpy cannot decode tf2_msgs/TFMessage (no PyPI wheel): our recorder records /tf and
    // /tf_static meanwhile, and mcap-ros2-support decodes the values from the bag.
    let dir = tempfile::tempdir().expect("temp dir");
    let bag = dir.path().join("tf_bag");
    let bag_arg = bag.to_string_lossy().into_owned();
    let mut recorder = Proc::node(
        "recorder",
        &["record", "-o", &bag_arg, "/tf", "/tf_static"],
        domains::DDS_DECODE,
    );
    let j = l.peer("decode", domains::DDS_DECODE);
    assert!((f(&j, "range_00") - 3.864).abs() < 0.05, "{j}");
    assert_eq!(j["range_07"], "inf", "{j}");
    stop_recorder(&mut recorder);
    let out = run_peer(
        "physical_peer.py",
        &["tfbag", &bag_arg],
        domains::DDS_DECODE,
        PEER_TIMEOUT,
    );
    l.assert_ok(&out, "tfbag");
    println!("tfbag: {}", out.json());
}

#[test]
fn dds_controller_gains_set_from_rclpy_change_the_loop() {
    let l = Loop::start(domains::DDS_GAINS, &[], &["cmd_vel_timeout_s:=0.0"], None);
    let j = l.peer("gains", domains::DDS_GAINS);
    assert_eq!(f(&j, "ki_before"), 100.0, "{j}");
    assert_eq!(f(&j, "ki_after"), 0.0, "{j}");
    assert!((f(&j, "v_before") - 0.5).abs() < 0.005, "{j}");
    // Without K_I1 the P loop settles at 2/3 of the command (the ki = 0 step test), so the
    // gain set at run time is the one in force; the angular loop keeps its integral term.
    assert!(
        (f(&j, "v_after") - 1.0 / 3.0).abs() < 0.01,
        "{j}\n--- controller\n{}",
        l.node("velocity_controller").stderr()
    );
    assert!((f(&j, "w_after") - 0.5).abs() < 0.01, "{j}");
    assert!(
        l.node("velocity_controller")
            .stderr()
            .contains("gains updated"),
        "{}",
        l.node("velocity_controller").stderr()
    );
}
