//! Issue 15 through DDS: faults of the graph end no node. `kill -9` of a node leaves its
//! readers matched, unacknowledging, in every node that publishes to it (finding 1: their
//! reliable send windows filled and they exited with `WouldBlock`), and samples that do
//! not decode (a participant using our type names with wrong CDR) used to end every node
//! whose loop passed the take error on with `?`. The node set here is navigate.sh's.
//! Node death mid-drive (`kill -9` of velocity_controller, odometry or sonar): the robot
//! stops by the sim's motor watchdog, the executor says why, no other node dies. Ctrl-C
//! ends every long run (`q_trainer train|evaluate|solve`, `executor_eval`) at once.
//!
//! Each test has its own ROS_DOMAIN_ID and temp dir, and shares nothing with the others.

use std::path::Path;
use std::time::{Duration, Instant};

use pioneer_graph::nav::NavRun;
use pioneer_tests::{Proc, bin, domains, params_file, run, stderr_of};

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
    // The finding's nodes died ~41 s after the kill. Here the sim's streak lasts until the
    // dead odometry's lease runs out (~42 s after its kill, README) and its window drains:
    // sim and sonar must live through all of it (polled, not a fixed 60 s).
    wait_alive(
        &mut [&mut sim, &mut sonar],
        0,
        "publish on /wheel_states: good again after",
        90,
    );
    println!(
        "the sim's /wheel_states window drained {:.1} s after the kill of velocity_controller",
        killed.elapsed().as_secs_f64()
    );
    let (sim_err, odo_err) = (sim.stderr(), odometry.stderr());
    // Logged once per streak, not once per dropped sample.
    assert!(
        count(&odo_err, "publish on /odom: reliable send window full") == 1
            && count(
                &sim_err,
                "publish on /wheel_states: reliable send window full"
            ) == 1,
        "{}",
        stderr_of([&sim, &odometry])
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

/// Starts `bad_sample`: `payloads` (hex) on `topic` under `type_name`, each `repeat` times.
fn spawn_bad(
    domain: u16,
    topic: &str,
    type_name: &str,
    payloads: &[String],
    repeat: usize,
) -> Proc {
    spawn_bad_on("--topic", domain, topic, type_name, payloads, repeat)
}

/// Starts `bad_sample` with `flag` `--topic` (a topic, `PKG/msg/TYPE`) or `--service` (the
/// requests of a service, `PKG/srv/TYPE`) `name`.
fn spawn_bad_on(
    flag: &str,
    domain: u16,
    name: &str,
    type_name: &str,
    payloads: &[String],
    repeat: usize,
) -> Proc {
    let mut args = vec![
        flag.to_string(),
        name.into(),
        "--type".into(),
        type_name.into(),
        "--repeat".into(),
        repeat.to_string(),
    ];
    for p in payloads {
        args.extend(["--payload".into(), p.clone()]);
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Proc::spawn(name, &bin("bad_sample"), &args, domain, &[])
}

#[test]
fn samples_that_do_not_decode_are_dropped_and_counted_and_every_node_goes_on() {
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
    // All topics at once (each bad_sample waits 3 s for discovery and 2 s for repairs; one
    // after the other they took 7 × 5 s).
    let mut senders: Vec<Proc> = cases
        .iter()
        .map(|(topic, type_name, payloads, _)| spawn_bad(d, topic, type_name, payloads, 20))
        .collect();
    for s in &mut senders {
        let status = s.wait_timeout(Duration::from_secs(60));
        assert!(
            status.is_some_and(|st| st.success()),
            "bad_sample on {}: {status:?}\n{}",
            s.label(),
            s.stderr()
        );
    }
    for (topic, _, _, reader) in &cases {
        let p = nodes
            .iter()
            .find(|p| p.label() == *reader)
            .expect("a node of the set");
        // The first bad sample of the streak is logged, with what was wrong.
        p.wait_for_stderr(&format!("{topic}: a sample that does not decode"));
    }
    for n in nodes.iter_mut() {
        assert!(
            n.is_running(),
            "{} died after the bad samples:\n{}",
            n.label(),
            n.stderr()
        );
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
    let (goals, report) = drive_to_one_goal(d, &nodes);
    assert!(
        goals.len() == 1 && goals[0]["reached"].as_bool() == Some(true),
        "{report}"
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
fn service_requests_that_do_not_decode_are_dropped_and_counted_and_odometry_answers_on() {
    // Before 64a9c98 a request that did not decode ended the node (the server's take
    // error passed on with `?`).
    let d = domains::UNDECODABLE_REQUESTS;
    let mut odometry = start("odometry", d, &[]);
    odometry.wait_for_stderr("started");
    // nav_msgs/srv/SetMap requests (its map's header first): a body cut short, and a
    // frame id 2^31 long; 20 in all, on the request topic ros2-client's server reads.
    let service = "/odometry/set_pose";
    let mut bad = spawn_bad_on(
        "--service",
        d,
        service,
        "nav_msgs/srv/SetMap",
        &["000000".into(), format!("0000000000000000{LEN_2_31}")],
        10,
    );
    let status = bad.wait_timeout(Duration::from_secs(60));
    assert!(
        status.is_some_and(|st| st.success()),
        "bad_sample on {service}: {status:?}\n{}",
        bad.stderr()
    );
    let line = format!("{service}: a request that does not decode");
    // The first bad request of the streak is logged, with what was wrong.
    wait_alive(&mut [&mut odometry], 0, &line, 20);
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        odometry.is_running(),
        "odometry died after the bad requests:\n{}",
        odometry.stderr()
    );
    let warned = |log: &str| {
        log.lines()
            .filter(|l| l.contains("WARN") && l.contains(&line))
            .count()
    };
    // One line for the streak, however many requests it had.
    let log = odometry.stderr();
    assert_eq!(warned(&log), 1, "{log}");
    // And the service still answers: a good call from rclpy is carried out.
    let o = pioneer_tests::run_peer(
        "set_pose_peer.py",
        &["once", service, "0.5", "-0.25", "0.3", "odom"],
        d,
        Duration::from_secs(150),
    );
    pioneer_tests::assert_peer_ok(&o, Some(&odometry));
    assert_eq!(o.json()["success"], true, "{}", odometry.stderr());
    let log = odometry.stderr();
    assert!(
        log.contains(&format!("{service}: estimate at (0.500, -0.250) yaw 0.300"))
            && log.contains(&format!("{service}: good again after")),
        "{log}"
    );
    assert_eq!(warned(&log), 1, "{log}");
    if let Some(l) = log.lines().find(|l| l.contains("good again after")) {
        println!("odometry: {l}");
    }
    let (status, by_itself) = odometry.stop();
    assert!(
        by_itself && status.is_some_and(|s| s.success()),
        "odometry did not stop cleanly ({status:?}):\n{}",
        odometry.stderr()
    );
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

/// Trains the task-1 policy into `dir` (a fraction of a second).
/// `goal_sender` sends (1.25, 1.25) m to the running `set` on `domain` and must exit 0;
/// returns its per-goal results and, for a failing assertion, its output and the set's logs.
fn drive_to_one_goal(domain: u16, set: &[Proc]) -> (Vec<serde_json::Value>, String) {
    let o = run(
        &bin("goal_sender"),
        &[
            "--goals=1.25,1.25",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ],
        domain,
        &[],
        Duration::from_secs(200),
    );
    assert!(
        o.success(),
        "{}\n{}\n{}",
        o.stdout,
        o.stderr,
        stderr_of(set)
    );
    let goals = o.json()["goals"].as_array().cloned().unwrap_or_default();
    (goals, format!("{}\n{}", o.stdout, stderr_of(set)))
}

fn task1_policy(dir: &Path) -> String {
    let policy = dir.join("task1.policy").display().to_string();
    let o = run(
        &bin("q_trainer"),
        &["train", "--task", "task1", "--grid", "10", "--out", &policy],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(o.success(), "q_trainer: {}", o.stderr);
    policy
}

/// navigate.sh's node set at real time on `domain` with the task-1 policy of `dir`.
fn drive_set(domain: u16, dir: &Path) -> Vec<Proc> {
    let run = NavRun {
        policy: Some(task1_policy(dir).into()),
        ..NavRun::new(pioneer_tests::root(), 1.0)
    }
    .param("policy_executor", "task:=task1");
    let set = pioneer_tests::start_loop(&run, None, domain);
    let exec = set.iter().find(|p| p.label() == "policy_executor");
    exec.expect("the set has an executor")
        .wait_for_stderr("waiting for goals");
    set
}

/// Kills `victim` of the set 1 s into a drive to (-1.75, 1.75), 2.5 m away (the rclpy peer
/// sends the goal and does the kill); returns the peer's report. Every other node must be
/// running afterwards and stop cleanly on SIGINT.
fn kill_mid_drive(domain: u16, victim: &str, expect: &str) -> serde_json::Value {
    let dir = tempfile::tempdir().expect("tmp");
    let mut set = drive_set(domain, dir.path());
    let at = set
        .iter()
        .position(|p| p.label() == victim)
        .expect("a node of the set");
    let pid = set[at].pid().to_string();
    let o = pioneer_tests::run_peer(
        "node_death.py",
        // Not a corner cell: there the disc has 5 cm to either wall, and after the sonar's
        // kill the executor drives on odometry alone, whose drift under the sim's 1 % wheel
        // slip grazed the north wall four times and failed the goal once in CI (the
        // online learner's grazes have this cause too, README "Online learning").
        &["-1.75", "1.75", &pid, expect, "60"],
        domain,
        Duration::from_secs(150),
    );
    let dead = set.remove(at);
    pioneer_tests::assert_peer_ok(&o, Some(&dead));
    assert!(o.success(), "{}", stderr_of(&set));
    for p in &mut set {
        assert!(
            p.is_running(),
            "{} died after the kill of {victim}:\n{}",
            p.label(),
            p.stderr()
        );
    }
    for p in &mut set {
        let (status, by_itself) = p.stop();
        assert!(
            by_itself && status.is_some_and(|s| s.success()),
            "{} did not stop cleanly after the kill of {victim} ({status:?}):\n{}",
            p.label(),
            p.stderr()
        );
    }
    let r = o.json();
    println!("kill -9 of {victim} mid-drive: {r}");
    r
}

/// The robot was driving when its motors lost their commands, and it was at rest within
/// 2 s of sim time of the last `/motor_cmd`: the sim's watchdog (0.5 s) cut the motors and
/// the robot coasted down (M/K_v = 0.2 s: from 0.5 m/s to rest in ~0.8 s). With the old
/// 2 s watchdog it took ≥ 2.8 s.
fn assert_stopped_by_the_watchdog(r: &serde_json::Value) {
    let num = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    assert!(num("speed_at_last_motor_cmd_m_s") > 0.1, "not driving: {r}");
    let rest = num("at_rest_after_last_motor_cmd_s");
    assert!(
        rest > 0.5 && rest < 2.0,
        "at rest {rest} s after the last /motor_cmd: {r}"
    );
}

#[test]
fn kill_9_of_the_controller_mid_drive_stops_the_robot_and_the_executor_says_why() {
    // Issue 15, finding 4: the status stayed `driving`.
    let r = kill_mid_drive(
        domains::CONTROLLER_KILLED,
        "velocity_controller",
        "waiting: the robot does not follow /cmd_vel",
    );
    assert_stopped_by_the_watchdog(&r);
}

#[test]
fn kill_9_of_odometry_mid_drive_stops_the_robot_and_the_executor_says_why() {
    let r = kill_mid_drive(
        domains::ODOMETRY_KILLED,
        "odometry",
        "waiting: lost odometry: /odom stopped",
    );
    assert_stopped_by_the_watchdog(&r);
}

#[test]
fn kill_9_of_sonar_mid_drive_ends_no_other_node_and_the_task1_drive_goes_on() {
    // Task 1 drives on odometry alone: the goal is still reached.
    let r = kill_mid_drive(domains::SONAR_KILLED, "sonar", "reached");
    assert!(r["motor_cmds_after_kill"].as_u64() > Some(10), "{r}");
}

/// Sends SIGINT to `p` once `ready` is in its stderr (or stdout file) and returns how long
/// it took to exit; it must exit within 10 s (a generous bound for a shared machine: the
/// figure measured alone is in README) with status `code`.
fn interrupt_and_time(p: &mut Proc, code: i32) -> Duration {
    p.signal("INT");
    let t = Instant::now();
    let status = p.wait_timeout(Duration::from_secs(10));
    let took = t.elapsed();
    assert!(
        status.is_some(),
        "{} still running 10 s after SIGINT:\n{}",
        p.label(),
        p.stderr()
    );
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(code),
        "{}:\n{}",
        p.label(),
        p.stderr()
    );
    println!("{}: exited {took:?} after SIGINT", p.label());
    took
}

/// Starts `q_trainer ARGS` as a background job of a non-interactive bash, which starts it
/// with SIGINT ignored (finding 6's case), waits `settle`, and interrupts it.
fn q_trainer_stops_on_sigint(args: &[&str], domain: u16, settle: Duration, line: &str) {
    let mut p = Proc::spawn("q_trainer", &bin("q_trainer"), args, domain, &[]);
    std::thread::sleep(settle);
    assert!(p.is_running(), "ended before the SIGINT:\n{}", p.stderr());
    interrupt_and_time(&mut p, 130);
    assert!(p.stderr().contains(line), "{}", p.stderr());
}

#[test]
fn ctrl_c_ends_q_trainer_train_at_once_writing_nothing() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("t.policy");
    let out_s = out.display().to_string();
    // ~10^10 Q-updates: minutes of training.
    q_trainer_stops_on_sigint(
        &[
            "train",
            "--task",
            "task2",
            "--episodes",
            "1000000000",
            "--out",
            &out_s,
        ],
        domains::CTRL_C_TRAIN,
        Duration::from_secs(3),
        "interrupted: training stopped, no policy written",
    );
    assert!(!out.exists(), "a policy was written");
}

#[test]
fn ctrl_c_ends_q_trainer_evaluate_and_solve_at_once_even_started_with_sigint_ignored() {
    let dir = tempfile::tempdir().expect("tmp");
    let policy = task1_policy(dir.path());
    // `cmd &` in a non-interactive shell starts cmd with SIGINT ignored (finding 6): the
    // process must take SIGINT back.
    let script = format!(
        "'{}' evaluate --policy '{policy}' --episodes 1000000000 --grid 10 & echo $! > '{}/pid'; wait",
        bin("q_trainer").display(),
        dir.path().display()
    );
    let mut sh = Proc::spawn("bash", Path::new("bash"), &["-c", &script], 0, &[]);
    let pid_file = dir.path().join("pid");
    let end = Instant::now() + Duration::from_secs(10);
    let pid = loop {
        if let Some(p) = std::fs::read_to_string(&pid_file)
            .ok()
            .and_then(|t| t.trim().parse::<u32>().ok())
        {
            break p;
        }
        assert!(Instant::now() < end, "no pid from bash:\n{}", sh.stderr());
        std::thread::sleep(Duration::from_millis(50));
    };
    std::thread::sleep(Duration::from_secs(2));
    let _ = std::process::Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status();
    let t = Instant::now();
    let status = sh.wait_timeout(Duration::from_secs(10));
    println!(
        "q_trainer evaluate (background job): exited {:?} after SIGINT",
        t.elapsed()
    );
    assert!(status.is_some(), "evaluate still running 10 s after SIGINT");
    assert!(
        sh.stderr()
            .contains("q_trainer: interrupted: evaluation stopped, no figures printed"),
        "{}",
        sh.stderr()
    );
    // solve: Q-learning on the lecture's 2×3 grid for 10^12 episodes.
    let spec = pioneer_tests::root().join("params/lecture_2x3.yaml");
    let spec_s = spec.display().to_string();
    q_trainer_stops_on_sigint(
        &[
            "solve",
            &spec_s,
            "--method",
            "q-learning",
            "--episodes",
            "1000000000000",
        ],
        0,
        Duration::from_secs(2),
        "interrupted: solve stopped, nothing printed",
    );
}

#[test]
fn ctrl_c_ends_executor_eval_and_its_node_set_at_once() {
    let dir = tempfile::tempdir().expect("tmp");
    let policy = task1_policy(dir.path());
    let out = dir.path().join("eval");
    let out_s = out.display().to_string();
    let mut p = Proc::spawn(
        "executor_eval",
        &bin("executor_eval"),
        &[
            "--policy",
            &policy,
            "--maps",
            "20",
            "--occupancy",
            "0",
            "--out",
            &out_s,
            "--root",
            pioneer_tests::root().to_str().unwrap_or_default(),
        ],
        domains::CTRL_C_EVAL,
        &[],
    );
    // Interrupt while the first map's node set runs (its sim is started 2 s after the
    // others).
    let sim_log = out.join("map_000/sim.log");
    let end = Instant::now() + Duration::from_secs(30);
    while !std::fs::read_to_string(&sim_log).is_ok_and(|t| t.contains("started")) {
        assert!(Instant::now() < end, "no sim started:\n{}", p.stderr());
        std::thread::sleep(Duration::from_millis(100));
    }
    interrupt_and_time(&mut p, 130);
    // Every node of the map stopped (each says so on SIGINT) and none is left.
    for n in [
        "sim",
        "sonar",
        "odometry",
        "velocity_controller",
        "policy_executor",
    ] {
        let log = std::fs::read_to_string(out.join(format!("map_000/{n}.log"))).unwrap_or_default();
        assert!(
            !log.contains("panicked") && !log.contains("ERROR"),
            "{n}:\n{log}"
        );
    }
    assert!(!out.join("map_001").exists(), "went on to the next map");
}

#[test]
fn executor_eval_refuses_a_corrupt_policy_at_once_in_one_line() {
    // Issue 15, finding 9: it ran every map (each executor refusing the policy) and exited 0.
    let dir = tempfile::tempdir().expect("tmp");
    let policy = task1_policy(dir.path());
    let mut bytes = std::fs::read(&policy).expect("policy");
    let last = bytes.len() - 1;
    bytes[last] ^= 0x55;
    std::fs::write(&policy, &bytes).expect("write");
    let out = dir.path().join("eval");
    let o = run(
        &bin("executor_eval"),
        &[
            "--policy",
            &policy,
            "--maps",
            "3",
            "--out",
            out.to_str().unwrap_or_default(),
        ],
        domains::CORRUPT_POLICY_EVAL,
        &[],
        Duration::from_secs(30),
    );
    assert_eq!(o.status.and_then(|s| s.code()), Some(2), "{o:?}");
    let lines: Vec<&str> = o.stderr.lines().collect();
    assert!(
        lines.len() == 1
            && lines[0].starts_with(&format!("executor_eval: error: --policy {policy}: "))
            && lines[0].contains("checksum"),
        "{o:?}"
    );
    assert!(!out.exists(), "it started a run");
}

/// A CDR body (little endian, XCDR1: each primitive aligned to its size from the start of
/// the body, after the 4-byte encapsulation header), as hex for `bad_sample --payload`.
#[derive(Default)]
struct Cdr(Vec<u8>);

impl Cdr {
    fn align(mut self, n: usize) -> Cdr {
        while !self.0.len().is_multiple_of(n) {
            self.0.push(0);
        }
        self
    }
    fn u32(self, v: u32) -> Cdr {
        let mut c = self.align(4);
        c.0.extend(v.to_le_bytes());
        c
    }
    fn u8(mut self, v: u8) -> Cdr {
        self.0.push(v);
        self
    }
    fn f32s(self, v: &[f32]) -> Cdr {
        v.iter().fold(self, |c, x| {
            let mut c = c.align(4);
            c.0.extend(x.to_le_bytes());
            c
        })
    }
    fn f64s(self, v: &[f64]) -> Cdr {
        v.iter().fold(self, |c, x| {
            let mut c = c.align(8);
            c.0.extend(x.to_le_bytes());
            c
        })
    }
    fn string(self, s: &str) -> Cdr {
        let mut c = self.u32(u32::try_from(s.len() + 1).unwrap_or(u32::MAX));
        c.0.extend(s.as_bytes());
        c.0.push(0);
        c
    }
    /// std_msgs/Header stamped 0.
    fn header(self, frame: &str) -> Cdr {
        self.u32(0).u32(0).string(frame)
    }
    /// A sequence of f64.
    fn f64_seq(self, v: &[f64]) -> Cdr {
        self.u32(u32::try_from(v.len()).unwrap_or(u32::MAX)).f64s(v)
    }
    fn hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// The values no field may pass on: NaN, ±inf, ±1e300 (finite, but squared it is inf).
const HOSTILE: [f64; 5] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300];

/// `n` copies of hostile value `k`, `k + 1`, … in turn (every field gets each in some sample).
fn hostile(k: usize, n: usize) -> Vec<f64> {
    (0..n).map(|i| HOSTILE[(k + i) % HOSTILE.len()]).collect()
}

/// Resident set size of `pid` [kB].
fn rss_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

#[test]
fn nan_inf_1e300_and_wrong_lengths_in_every_float_field_end_no_node_and_poison_no_state() {
    let d = domains::HOSTILE_VALUES;
    let dir = tempfile::tempdir().expect("tmp");
    let mut set = drive_set(d, dir.path());
    let rss_before: Vec<u64> = set.iter().map(|p| rss_kb(p.pid())).collect();
    let m_multi = |data: &[f64]| Cdr::default().u32(0).u32(0).f64_seq(data).hex();
    let k = HOSTILE.len();
    let wheels = |pos: &[f64], vel: &[f64]| {
        Cdr::default()
            .header("")
            .u32(2)
            .string("left_wheel_joint")
            .string("right_wheel_joint")
            .f64_seq(pos)
            .f64_seq(vel)
            .f64_seq(&[])
            .hex()
    };
    let odom = |i: usize| {
        Cdr::default()
            .header("odom")
            .string("base_link")
            .f64s(&hostile(i, 7 + 36 + 6 + 36))
            .hex()
    };
    let range = |i: usize| {
        let v: Vec<f32> = hostile(i, 5).iter().map(|x| *x as f32).collect();
        Cdr::default().header("sonar_00").u8(0).f32s(&v).hex()
    };
    // (topic, type, payloads, repeat): every float field of every subscribed topic gets
    // each hostile value; /wheel_states and /motor_cmd also get arrays of the wrong length.
    let cases: Vec<(&str, &str, Vec<String>, usize)> = vec![
        (
            "/wheel_states",
            "sensor_msgs/msg/JointState",
            (0..k)
                .map(|i| wheels(&hostile(i, 2), &hostile(i + 1, 2)))
                .chain([wheels(&[0.1], &[0.0, 0.0, 0.0]), wheels(&[], &[])])
                .collect(),
            20,
        ),
        (
            "/motor_cmd",
            "std_msgs/msg/Float64MultiArray",
            (0..k)
                .map(|i| m_multi(&hostile(i, 2)))
                .chain([m_multi(&[1.0]), m_multi(&[1.0, 2.0, 3.0]), m_multi(&[])])
                .collect(),
            20,
        ),
        (
            "/sonar/echo",
            "std_msgs/msg/Float64MultiArray",
            (0..k)
                .map(|i| m_multi(&hostile(i, 16)))
                .chain([m_multi(&[0.01; 3])])
                .collect(),
            20,
        ),
        (
            "/odom",
            "nav_msgs/msg/Odometry",
            (0..k).map(odom).collect(),
            20,
        ),
        (
            "/sonar/range_00",
            "sensor_msgs/msg/Range",
            (0..k).map(range).collect(),
            20,
        ),
        (
            "/cmd_vel_stamped",
            "geometry_msgs/msg/TwistStamped",
            (0..k)
                .map(|i| {
                    Cdr::default()
                        .header("base_link")
                        .f64s(&hostile(i, 6))
                        .hex()
                })
                .collect(),
            20,
        ),
        // Streams of 1 000 on the command inputs (bad_sample's reliable keep-all writer
        // sends ~1 500 samples/s here, so the 100 000 would take a minute: README).
        (
            "/cmd_vel",
            "geometry_msgs/msg/Twist",
            (0..k)
                .map(|i| Cdr::default().f64s(&hostile(i, 6)).hex())
                .collect(),
            200,
        ),
        (
            "/goal_pose",
            "geometry_msgs/msg/PoseStamped",
            (0..k)
                .map(|i| Cdr::default().header("map").f64s(&hostile(i, 7)).hex())
                .collect(),
            200,
        ),
    ];
    // All topics at once (each bad_sample waits 3 s for discovery and 2 s for repairs).
    let mut senders: Vec<Proc> = cases
        .iter()
        .map(|(topic, type_name, payloads, repeat)| {
            spawn_bad(d, topic, type_name, payloads, *repeat)
        })
        .collect();
    for s in &mut senders {
        let status = s.wait_timeout(Duration::from_secs(90));
        assert!(
            status.is_some_and(|st| st.success()),
            "bad_sample on {}: {status:?}\n{}",
            s.label(),
            s.stderr()
        );
    }
    survived_bounded_and_drives(d, &mut set, &rss_before, "the hostile values");
}

/// After a flood: every node of `set` still runs, none grew by 32 MB from `rss_before`
/// (every queue is keep-last, so a burst leaves nothing behind), and the set drives to a
/// goal within 0.25 m (a sim, odometry or executor pose that took a NaN stays NaN, and no
/// goal is reached from it).
fn survived_bounded_and_drives(d: u16, set: &mut [Proc], rss_before: &[u64], after: &str) {
    for n in set.iter_mut() {
        assert!(
            n.is_running(),
            "{} died after {after}:\n{}",
            n.label(),
            n.stderr()
        );
    }
    for (p, before) in set.iter().zip(rss_before) {
        let now = rss_kb(p.pid());
        println!("{}: RSS {before} kB before, {now} kB after", p.label());
        assert!(
            now < before + 32 * 1024,
            "{} grew from {before} to {now} kB:\n{}",
            p.label(),
            p.stderr()
        );
    }
    let (goals, report) = drive_to_one_goal(d, set);
    assert!(
        goals.len() == 1
            && goals[0]["reached"].as_bool() == Some(true)
            && goals[0]["final_error_m"].as_f64().is_some_and(|e| e < 0.25),
        "{report}"
    );
}

#[test]
fn a_burst_of_100_000_cmd_vel_from_rclpy_ends_no_node_and_leaves_memory_bounded() {
    let d = domains::CMD_VEL_BURST;
    let dir = tempfile::tempdir().expect("tmp");
    let mut set = drive_set(d, dir.path());
    let rss_before: Vec<u64> = set.iter().map(|p| rss_kb(p.pid())).collect();
    let o = pioneer_tests::run_peer("cmd_vel_burst.py", &["100000"], d, Duration::from_secs(240));
    pioneer_tests::assert_peer_ok(&o, None);
    let report = o.json();
    println!("cmd_vel burst: {report}");
    assert_eq!(report["published"].as_u64(), Some(100_000), "{report}");
    let ctrl = set
        .iter()
        .find(|p| p.label() == "velocity_controller")
        .expect("the set has a controller");
    let log = ctrl.stderr();
    let warnings = log.matches("WARN").count();
    println!("velocity_controller: {warnings} WARN lines");
    // The NaN commands were refused, and said so, once per streak: not one line each
    // (13 000 lines in 3 s before).
    assert!(
        log.contains("is not finite") && warnings <= 5,
        "{warnings} WARN lines for the refused commands:\n{log}"
    );
    survived_bounded_and_drives(d, &mut set, &rss_before, "the burst");
}
