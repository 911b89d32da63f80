//! Issue 15 through DDS: faults of the graph end no node. `kill -9` of a node leaves its
//! readers matched, unacknowledging, in every node that publishes to it (finding 1: their
//! reliable send windows filled and they exited with `WouldBlock`), and samples that do
//! not decode (a participant using our type names with wrong CDR) used to end every node
//! whose loop passed the take error on with `?`. The node set here is navigate.sh's.
//!
//! The runs take a lock and go one at a time (each on its own ROS_DOMAIN_ID): they share
//! two cores with everything else.

use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use pioneer_tests::{Proc, bin, domains, params_file, run};

static HEAVY: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|e| e.into_inner())
}

/// One node of the set with its params file, sim time (but the sim) and `extra` params.
fn start(name: &str, domain: u16, extra: &[String]) -> Proc {
    let mut args = vec![
        "--ros-args".to_string(),
        "--params-file".into(),
        params_file(name),
    ];
    if name != "sim" {
        args.extend(["-p".into(), "use_sim_time:=true".into()]);
    }
    for e in extra {
        args.extend(["-p".into(), e.clone()]);
    }
    Proc::node(
        name,
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        domain,
    )
}

fn logs(nodes: &[&Proc]) -> String {
    nodes
        .iter()
        .map(|p| format!("--- {}\n{}", p.label(), p.stderr()))
        .collect()
}

/// Waits up to `secs` for `text` in the stderr of `alive[watch]` while every node of
/// `alive` keeps running.
fn wait_alive(alive: &mut [&mut Proc], watch: usize, text: &str, secs: u64) {
    let end = Instant::now() + Duration::from_secs(secs);
    while !alive[watch].stderr().contains(text) {
        for a in alive.iter_mut() {
            assert!(a.is_running(), "{} died:\n{}", a.label(), a.stderr());
        }
        assert!(
            Instant::now() < end,
            "no '{text}' from {} in {secs} s:\n{}",
            alive[watch].label(),
            alive[watch].stderr()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Lines of `stderr` containing `text`.
fn count(stderr: &str, text: &str) -> usize {
    stderr.lines().filter(|l| l.contains(text)).count()
}

#[test]
fn kill_9_of_the_controller_then_of_odometry_ends_no_other_node() {
    let _g = serial();
    let d = domains::KILLED_READERS;
    // 4× real time and /wheel_states at 200 Hz: odometry writes /odom and /tf at 800
    // samples/s, so its 8192-sample send window to the dead controller fills in ~10 s
    // (finding 1 took ~41 s at real time).
    let mut sim = start(
        "sim",
        d,
        &[
            "real_time_factor:=4.0".into(),
            "wheel_states_rate_hz:=200.0".into(),
        ],
    );
    let mut sonar = start("sonar", d, &[]);
    let mut odometry = start("odometry", d, &[]);
    let mut controller = start("velocity_controller", d, &[]);
    odometry.wait_for_stderr("started");
    controller.wait_for_stderr("started");
    std::thread::sleep(Duration::from_secs(3));
    assert!(controller.is_running(), "{}", controller.stderr());
    controller.signal("KILL");
    let killed = Instant::now();
    wait_alive(
        &mut [&mut sim, &mut sonar, &mut odometry],
        2,
        "publish on /odom: reliable send window full",
        60,
    );
    // Now odometry: the sim's /wheel_states window to it fills the same way.
    odometry.signal("KILL");
    wait_alive(
        &mut [&mut sim, &mut sonar],
        0,
        "publish on /wheel_states: reliable send window full",
        60,
    );
    // The finding's nodes died ~41 s after the kill: give them 60 s.
    while killed.elapsed() < Duration::from_secs(60) {
        for p in [&mut sim, &mut sonar] {
            assert!(p.is_running(), "{} died:\n{}", p.label(), p.stderr());
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let (sim_err, odo_err) = (sim.stderr(), odometry.stderr());
    // Logged once per streak, not once per dropped sample.
    assert!(
        count(&odo_err, "publish on /odom: reliable send window full") == 1
            && count(
                &sim_err,
                "publish on /wheel_states: reliable send window full"
            ) == 1,
        "{}",
        logs(&[&sim, &odometry])
    );
    for p in [&mut sim, &mut sonar] {
        let (status, by_itself) = p.stop();
        assert!(
            by_itself && status.is_some_and(|s| s.success()),
            "{} did not stop cleanly ({status:?}):\n{}",
            p.label(),
            p.stderr()
        );
    }
}

/// The CDR of a header with stamp 0 and an empty frame id (`""`: length 1, the NUL), then
/// the padding to the next 4-byte boundary, as hex.
const EMPTY_HEADER: &str = "00000000000000000100000000000000";
/// A sequence (or string) length of 2^31, little endian.
const LEN_2_31: &str = "00000080";

/// Sends `payloads` (hex) on `topic` under `type_name`, each `repeat` times.
fn send_bad(domain: u16, topic: &str, type_name: &str, payloads: &[String], repeat: usize) {
    let mut args = vec![
        "--topic".to_string(),
        topic.into(),
        "--type".into(),
        type_name.into(),
        "--repeat".into(),
        repeat.to_string(),
    ];
    for p in payloads {
        args.extend(["--payload".into(), p.clone()]);
    }
    let o = run(
        &bin("bad_sample"),
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        domain,
        &[],
        Duration::from_secs(60),
    );
    assert!(o.success(), "bad_sample {args:?}: {}", o.stderr);
}

#[test]
fn samples_that_do_not_decode_are_dropped_and_counted_and_every_node_goes_on() {
    let _g = serial();
    let d = domains::UNDECODABLE_SAMPLES;
    let dir = tempfile::tempdir().expect("tmp");
    let policy = dir.path().join("task1.policy");
    let policy_s = policy.display().to_string();
    let o = run(
        &bin("q_trainer"),
        &[
            "train", "--task", "task1", "--grid", "10", "--out", &policy_s,
        ],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(o.success(), "q_trainer: {}", o.stderr);
    let mut nodes = [
        start("sim", d, &[]),
        start("sonar", d, &[]),
        start("odometry", d, &[]),
        start("velocity_controller", d, &[]),
        start(
            "policy_executor",
            d,
            &[
                format!("policy_files:=[{}]", Path::new(&policy_s).display()),
                "task:=task1".into(),
            ],
        ),
    ];
    nodes[4].wait_for_stderr("waiting for goals");
    let truncated = "000000".to_string();
    let huge = |prefix: &str| format!("{prefix}{LEN_2_31}");
    // (topic, type, payloads, node that reads it)
    let cases: [(&str, &str, Vec<String>, &str); 7] = [
        (
            "/wheel_states",
            "sensor_msgs/msg/JointState",
            vec![truncated.clone(), huge(EMPTY_HEADER)],
            "odometry",
        ),
        (
            "/motor_cmd",
            "std_msgs/msg/Float64MultiArray",
            vec![truncated.clone(), huge("")],
            "sim",
        ),
        (
            "/sonar/echo",
            "std_msgs/msg/Float64MultiArray",
            vec![truncated.clone(), huge("")],
            "sonar",
        ),
        (
            "/cmd_vel",
            "geometry_msgs/msg/Twist",
            vec![truncated.clone(), "00".repeat(40)],
            "velocity_controller",
        ),
        (
            "/odom",
            "nav_msgs/msg/Odometry",
            vec![truncated.clone(), huge(EMPTY_HEADER)],
            "policy_executor",
        ),
        (
            "/goal_pose",
            "geometry_msgs/msg/PoseStamped",
            vec![truncated.clone(), huge("0000000000000000")],
            "policy_executor",
        ),
        (
            "/bumper",
            "std_msgs/msg/Bool",
            vec!["02".into()],
            "policy_executor",
        ),
    ];
    for (topic, type_name, payloads, reader) in &cases {
        send_bad(d, topic, type_name, payloads, 20);
        let p = nodes
            .iter()
            .find(|p| p.label() == *reader)
            .expect("a node of the set");
        // The first bad sample of the streak is logged, with what was wrong.
        p.wait_for_stderr(&format!("{topic}: a sample that does not decode"));
        for n in nodes.iter_mut() {
            assert!(
                n.is_running(),
                "{} died after bad samples on {topic}:\n{}",
                n.label(),
                n.stderr()
            );
        }
    }
    // Each streak is one line, however many samples it had (/odom has two readers).
    for (topic, _, _, reader) in &cases {
        let p = nodes
            .iter()
            .find(|p| p.label() == *reader)
            .expect("a node of the set");
        let n = count(
            &p.stderr(),
            &format!("{topic}: a sample that does not decode"),
        );
        assert!(
            (1..=2).contains(&n),
            "{reader}: {n} lines for one streak on {topic}:\n{}",
            p.stderr()
        );
    }
    // And the set still works: a goal is driven to.
    let o = run(
        &bin("goal_sender"),
        &[
            "--goals=1.25,1.25",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ],
        d,
        &[],
        Duration::from_secs(200),
    );
    let all: Vec<&Proc> = nodes.iter().collect();
    assert!(o.success(), "{}\n{}\n{}", o.stdout, o.stderr, logs(&all));
    let goals = o.json()["goals"].as_array().cloned().unwrap_or_default();
    assert!(
        goals.len() == 1 && goals[0]["reached"].as_bool() == Some(true),
        "{}\n{}",
        o.stdout,
        logs(&all)
    );
    // Samples of real publishers after the bad ones end each streak.
    for reader in ["odometry", "velocity_controller", "sim"] {
        let p = nodes
            .iter()
            .find(|p| p.label() == reader)
            .expect("a node of the set");
        assert!(
            p.stderr().contains("good again after"),
            "{reader} never took a good sample after the bad ones:\n{}",
            p.stderr()
        );
    }
}

#[test]
fn launchers_refuse_a_flag_without_its_value_in_one_line() {
    // Issue 15, finding 9: `navigate.sh --task` printed `$2: unbound variable`.
    for (script, flag) in [
        ("navigate.sh", "--task"),
        ("navigate.sh", "--map"),
        ("arm.sh", "--goal"),
        ("demo.sh", "--out"),
    ] {
        let path = pioneer_tests::root().join("launch_scripts").join(script);
        let o = run(
            Path::new("bash"),
            &[path.to_str().unwrap_or_default(), flag],
            0,
            &[("PIONEER_NO_BUILD", "1")],
            Duration::from_secs(20),
        );
        assert_eq!(
            o.status.and_then(|s| s.code()),
            Some(2),
            "{script} {flag}: {o:?}"
        );
        assert_eq!(
            o.stderr.trim(),
            format!("[launch] {flag} needs a value (see --help)"),
            "{script}"
        );
    }
}
