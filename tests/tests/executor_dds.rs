//! Issue 5 end to end through DDS: sim, sonar, odometry, velocity_controller and
//! policy_executor as separate processes on sim time, goals sent by our `goal_sender`
//! client (or an rclpy script), every figure measured on `/ground_truth/odom`. Runs that
//! assert outcomes are in lockstep at real-time factor 0 (the same on a busy or idle
//! machine, see executor_eval); the sim-killed run is at real time. Policies are trained by
//! `q_trainer` into a temp dir.
//!
//! The runs here share two cores with everything else, so they take a lock and run one at
//! a time (each still has its own ROS_DOMAIN_ID).

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use pioneer_graph::nav::NavRun;
use pioneer_tests::{
    Output, Proc, assert_peer_ok, bag_info_count, bin, domains, root, run, run_peer, start_loop,
};

static HEAVY: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|e| e.into_inner())
}

/// `q_trainer train ARGS --out DIR/NAME`.
fn train(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut all = vec!["train"];
    all.extend_from_slice(args);
    let out_s = out.display().to_string();
    all.extend(["--out", out_s.as_str()]);
    let o = run(&bin("q_trainer"), &all, 0, &[], Duration::from_secs(120));
    assert!(o.success(), "q_trainer {all:?} failed:\n{}", o.stderr);
    out
}

/// The node set of navigate.sh: `map` for the sim (and the executor when `exec_knows_map`).
struct NodeSet {
    nodes: Vec<Proc>,
    domain: u16,
}

impl NodeSet {
    /// At `rtf` 0 the set runs in lockstep on sim time, as executor_eval runs it; `exec`
    /// are more arguments of the executor.
    fn start(domain: u16, map: Option<&str>, rtf: f64, exec: &[String]) -> NodeSet {
        let mut run = NavRun::new(root(), rtf);
        run.extra.push(("policy_executor", exec.to_vec()));
        let map = map.map(|m| root().join(m));
        NodeSet {
            nodes: start_loop(&run, map.as_deref(), domain),
            domain,
        }
    }

    fn node(&mut self, name: &str) -> &mut Proc {
        self.nodes
            .iter_mut()
            .find(|p| p.label() == name)
            .expect("started")
    }

    fn logs(&self) -> String {
        self.nodes
            .iter()
            .map(|p| format!("--- {}\n{}", p.label(), p.stderr()))
            .collect()
    }

    /// Runs goal_sender to completion; returns its per-goal JSON objects.
    fn send_goals(&self, goals: &str, map: Option<&str>) -> (Vec<serde_json::Value>, Output) {
        let goals_arg = format!("--goals={goals}");
        let mut args = vec![goals_arg];
        if let Some(m) = map {
            args.extend(["--map".into(), root().join(m).display().to_string()]);
        }
        args.extend([
            "--ros-args".into(),
            "-p".into(),
            "use_sim_time:=true".into(),
        ]);
        let o = run(
            &bin("goal_sender"),
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
            self.domain,
            &[],
            Duration::from_secs(400),
        );
        assert!(
            o.success(),
            "goal_sender failed ({:?})\n{}\n{}\n{}",
            o.status,
            o.stdout,
            o.stderr,
            self.logs()
        );
        let goals = o.json()["goals"].as_array().cloned().unwrap_or_default();
        (goals, o)
    }
}

fn exec_params(policy: &Path, task: &str, map_file: Option<&str>) -> Vec<String> {
    let mut v = vec![
        "-p".to_string(),
        format!("policy_files:=[{}]", policy.display()),
        "-p".into(),
        format!("task:={task}"),
    ];
    if let Some(m) = map_file {
        v.extend([
            "-p".into(),
            format!("map_file:={}", root().join(m).display()),
        ]);
    }
    v
}

fn num(g: &serde_json::Value, key: &str) -> f64 {
    g[key].as_f64().unwrap_or(f64::NAN)
}

fn assert_all_reached(goals: &[serde_json::Value], n: usize, o: &Output, set: &NodeSet) {
    assert_eq!(goals.len(), n, "{}", o.stdout);
    for g in goals {
        assert!(
            g["reached"].as_bool() == Some(true) && num(g, "final_error_m") < 0.25,
            "goal not reached within 0.25 m by ground truth: {g}\n{}\n{}",
            o.stdout,
            set.logs()
        );
        assert_eq!(g["collisions"].as_u64(), Some(0), "{g}");
    }
}

#[test]
fn task1_drives_the_reports_four_goals_across_the_empty_arena_within_half_a_cell() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let policy = train(
        dir.path(),
        "task1.policy",
        &["--task", "task1", "--grid", "10"],
    );
    let set = NodeSet::start(
        domains::EXECUTOR_TASK1,
        None,
        0.0,
        &exec_params(&policy, "task1", None),
    );
    // Seed 002 §4.6.2, Figure 4.8.
    let (goals, o) = set.send_goals("1.25,1.25;-0.75,1.25;-2.25,0.75;0.25,-0.25", None);
    println!("{}", o.stdout);
    assert_all_reached(&goals, 4, &o, &set);
}

#[test]
fn task2_reaches_goals_around_the_fixed_obstacles_of_the_params_map() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let map = "params/maps/task2_fixed.txt";
    let map_abs = root().join(map).display().to_string();
    let p1 = train(
        dir.path(),
        "a.policy",
        &["--task", "task2", "--map", &map_abs, "--goal-cell", "1,8"],
    );
    let p2 = train(
        dir.path(),
        "b.policy",
        &["--task", "task2", "--map", &map_abs, "--goal-cell", "3,4"],
    );
    let exec = vec![
        "-p".to_string(),
        format!("policy_files:=[{},{}]", p1.display(), p2.display()),
        "-p".into(),
        "task:=task2".into(),
        "-p".into(),
        format!("map_file:={map_abs}"),
    ];
    let set = NodeSet::start(domains::EXECUTOR_TASK2, Some(map), 0.0, &exec);
    // Cell (1, 8), then (3, 4) in the pocket of the upper obstacle.
    let (goals, o) = set.send_goals("1.75,1.75;-0.25,0.75", Some(map));
    println!("{}", o.stdout);
    assert_all_reached(&goals, 2, &o, &set);
}

#[test]
fn task3_reaches_goals_on_a_map_it_was_not_trained_on() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    // Trained on seeded random maps; driven on demo_clutter, which the executor does not
    // know (no map_file): it senses the obstacles with its sonar.
    let policy = train(
        dir.path(),
        "task3.policy",
        &["--task", "task3", "--grid", "10"],
    );
    let map = "params/maps/demo_clutter.txt";
    let set = NodeSet::start(
        domains::EXECUTOR_TASK3,
        Some(map),
        0.0,
        &exec_params(&policy, "task3", None),
    );
    // Cells (2, 8) and (8, 2): across the clutter, off its tightest gaps.
    let (goals, o) = set.send_goals("1.75,1.25;-1.25,-1.75", Some(map));
    println!("{}", o.stdout);
    assert_all_reached(&goals, 2, &o, &set);
}

#[test]
fn rclpy_sends_a_goal_and_sees_status_go_driving_then_reached() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let policy = train(
        dir.path(),
        "task1.policy",
        &["--task", "task1", "--grid", "10"],
    );
    let set = NodeSet::start(
        domains::EXECUTOR_RCLPY,
        None,
        0.0,
        &exec_params(&policy, "task1", None),
    );
    let out = run_peer(
        "executor_peer.py",
        &["1.25", "-0.75", "120"],
        domains::EXECUTOR_RCLPY,
        Duration::from_secs(200),
    );
    assert_peer_ok(
        &out,
        set.nodes.iter().find(|p| p.label() == "policy_executor"),
    );
    let j = out.json();
    let t = j["truth"].as_array().cloned().unwrap_or_default();
    let (x, y) = (
        t[0].as_f64().unwrap_or(f64::NAN),
        t[1].as_f64().unwrap_or(f64::NAN),
    );
    assert!((x - 1.25).hypot(y + 0.75) < 0.25, "{j}");
}

#[test]
fn goals_off_the_map_or_in_an_obstacle_fail_with_the_reason_without_moving() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let policy = train(
        dir.path(),
        "task1.policy",
        &["--task", "task1", "--grid", "10"],
    );
    let map = "params/maps/task2_fixed.txt";
    let set = NodeSet::start(
        domains::EXECUTOR_BAD_GOALS,
        Some(map),
        0.0,
        &exec_params(&policy, "task1", Some(map)),
    );
    // (3.0, 0.25) is beyond x = 2.5; (−0.75, 1.25) is cell (2, 3), an obstacle.
    let (goals, o) = set.send_goals("3.0,0.25;-0.75,1.25", Some(map));
    println!("{}", o.stdout);
    assert_eq!(goals.len(), 2);
    let s0 = goals[0]["status"].as_str().unwrap_or_default();
    let s1 = goals[1]["status"].as_str().unwrap_or_default();
    assert!(
        s0.starts_with("failed: ") && s0.contains("off the map"),
        "{s0}"
    );
    assert!(
        s1.starts_with("failed: ") && s1.contains("in an obstacle") && s1.contains("(m 2, n 3)"),
        "{s1}"
    );
    for g in &goals {
        assert!(num(g, "path_length_m") < 0.01, "moved: {g}");
    }
}

#[test]
fn a_policy_for_the_wrong_grid_is_refused_and_the_robot_does_not_move() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let policy = train(
        dir.path(),
        "task1_12.policy",
        &["--task", "task1", "--grid", "12"],
    );
    let set = NodeSet::start(
        domains::EXECUTOR_WRONG_GRID,
        None,
        0.0,
        &exec_params(&policy, "task1", None),
    );
    let (goals, o) = set.send_goals("1.25,1.25", None);
    println!("{}", o.stdout);
    let s = goals[0]["status"].as_str().unwrap_or_default();
    assert!(
        s.starts_with("failed: policy refused") && s.contains("grid 12×12, expected 10×10"),
        "{s}"
    );
    assert!(
        num(&goals[0], "path_length_m") < 0.01,
        "moved: {}",
        goals[0]
    );
}

#[test]
fn killing_sim_mid_run_makes_the_executor_stop_and_say_so() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let policy = train(
        dir.path(),
        "task1.policy",
        &["--task", "task1", "--grid", "10"],
    );
    // Real time: the 3.2 m diagonal takes ~10 s, so the kill lands mid-run.
    let mut set = NodeSet::start(
        domains::EXECUTOR_SIM_KILLED,
        None,
        1.0,
        &exec_params(&policy, "task1", None),
    );
    let json = dir.path().join("r.json");
    let json_s = json.display().to_string();
    let mut client = Proc::spawn(
        "goal_sender",
        &bin("goal_sender"),
        &[
            "--goals=-2.25,2.25",
            "--json",
            &json_s,
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ],
        domains::EXECUTOR_SIM_KILLED,
        &[],
    );
    // Wait until the robot drives (the executor logs `driving`), then a bit more.
    let end = Instant::now() + Duration::from_secs(60);
    while !set.node("policy_executor").stderr().contains("driving") {
        assert!(Instant::now() < end, "never drove:\n{}", set.logs());
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(3));
    set.node("sim").signal("KILL");
    let status = client.wait_timeout(Duration::from_secs(60));
    assert!(
        status.is_some(),
        "goal_sender still waiting:\n{}",
        set.logs()
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("results")).expect("json");
    let s = doc["goals"][0]["status"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert!(
        s.starts_with("failed: lost odometry") && s.contains("/clock stopped too"),
        "{s}\n{}",
        set.logs()
    );
    assert!(
        num(&doc["goals"][0], "path_length_m") > 0.1,
        "it had been driving"
    );
    // The executor itself keeps running (and would take the next goal once sim is back).
    assert!(set.node("policy_executor").is_running());
    // No node ends or spins with the sim gone: each waits, well below a busy loop's 100 %
    // of a core (the bound is loose: it tells waiting from spinning, not how fast).
    let waiting = [
        "sonar",
        "odometry",
        "velocity_controller",
        "policy_executor",
    ];
    let before: Vec<u64> = waiting
        .iter()
        .map(|n| cpu_ticks(set.node(n).pid()))
        .collect();
    let window = Duration::from_secs(3);
    std::thread::sleep(window);
    for (n, t0) in waiting.iter().zip(before) {
        assert!(set.node(n).is_running(), "{n} ended:\n{}", set.logs());
        let share =
            (cpu_ticks(set.node(n).pid()) - t0) as f64 / clock_ticks_per_s() / window.as_secs_f64();
        println!(
            "with the sim gone, {n} uses {:.1} % of a core",
            share * 100.0
        );
        assert!(
            share < 0.25,
            "{n} uses {:.0} % of a core with the sim gone",
            share * 100.0
        );
    }
}

/// User + system CPU time of process `pid` so far [clock ticks] (/proc/PID/stat fields 14, 15).
fn cpu_ticks(pid: u32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or_default();
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    // rest starts at field 3 (state): utime is field 14, stime 15.
    tick(11) + tick(12)
}

fn clock_ticks_per_s() -> f64 {
    std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8_lossy(&o.stdout).trim().parse().ok())
        .unwrap_or(100.0)
}

#[test]
fn navigate_sh_stops_every_node_on_ctrl_c() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let script = root().join("launch_scripts/navigate.sh");
    let pdir = dir.path().display().to_string();
    let mut sh = Proc::spawn(
        "navigate.sh",
        Path::new("bash"),
        &[
            script.to_str().unwrap_or_default(),
            "--task",
            "task1",
            "--rtf",
            "2",
        ],
        domains::EXECUTOR_NAVIGATE_SH,
        &[("PIONEER_NO_BUILD", "1"), ("PIONEER_POLICY_DIR", &pdir)],
    );
    let end = Instant::now() + Duration::from_secs(90);
    while !sh.stderr().contains("ready:") {
        assert!(
            Instant::now() < end && sh.is_running(),
            "not ready:\n{}",
            sh.stderr()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // Let every node come up (and log) before the Ctrl-C.
    std::thread::sleep(Duration::from_secs(3));
    let log = sh.stderr();
    let pids: Vec<(String, u32)> = log
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("[launch] started ")?;
            let (name, pid) = rest.split_once(" (pid ")?;
            Some((name.to_string(), pid.trim_end_matches(')').parse().ok()?))
        })
        .collect();
    let names: Vec<&str> = pids.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "sim",
            "sonar",
            "odometry",
            "velocity_controller",
            "policy_executor"
        ],
        "{log}"
    );
    let alive = |pid: u32| {
        std::process::Command::new("kill")
            .args(["-0", &pid.to_string()])
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    assert!(pids.iter().all(|(_, p)| alive(*p)), "{log}");
    sh.signal("INT");
    let status = sh.wait_timeout(Duration::from_secs(15));
    let log = sh.stderr();
    assert!(status.is_some(), "navigate.sh did not stop:\n{log}");
    for (name, pid) in &pids {
        assert!(
            !alive(*pid),
            "{name} (pid {pid}) still running after Ctrl-C:\n{log}"
        );
    }
    assert!(log.contains("stopping all nodes"), "{log}");
    assert!(status.is_some_and(|s| s.success()), "{status:?}\n{log}");
}

/// `navigate.sh --record DIR` records the run as a rosbag2 bag (issue 7, item 5): the bag is
/// closed complete when the set stops, and holds the robot's topics.
#[test]
fn navigate_sh_records_the_run_as_a_bag() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let script = root().join("launch_scripts/navigate.sh");
    let pdir = dir.path().display().to_string();
    let bag = dir.path().join("run_bag");
    let bag_s = bag.display().to_string();
    let mut sh = Proc::spawn(
        "navigate.sh",
        Path::new("bash"),
        &[
            script.to_str().unwrap_or_default(),
            "--task",
            "task1",
            "--rtf",
            "4",
            "--goals",
            "1.25,1.25",
            "--record",
            &bag_s,
        ],
        domains::EXECUTOR_NAVIGATE_RECORD,
        &[("PIONEER_NO_BUILD", "1"), ("PIONEER_POLICY_DIR", &pdir)],
    );
    let status = sh.wait_timeout(Duration::from_secs(240));
    let log = sh.stderr();
    assert!(status.is_some_and(|s| s.success()), "{status:?}\n{log}");
    assert!(
        bag.join("metadata.yaml").exists(),
        "no metadata.yaml: the bag was not closed\n{log}"
    );
    let info = pioneer_tests::run(
        &pioneer_tests::bin("recorder"),
        &["info", &bag_s],
        0,
        &[],
        Duration::from_secs(60),
    );
    assert!(info.success(), "{}", info.stderr);
    for topic in [
        "/odom",
        "/cmd_vel",
        "/clock",
        "/sonar/range_00",
        "/tf",
        "/ground_truth/odom",
    ] {
        let count = bag_info_count(&info.stdout, topic)
            .unwrap_or_else(|| panic!("{topic} not in the bag:\n{}", info.stdout));
        assert!(count > 0, "{topic}: no messages\n{}", info.stdout);
    }
    assert!(
        !info.stdout.contains("Note:"),
        "the bag needed recovery:\n{}",
        info.stdout
    );
}

/// `navigate.sh --respawn` (issue 15, node death): velocity_controller killed with SIGKILL
/// mid-drive is started again by the launcher, no other node dies, and the drive goes on to
/// both goals; the launcher exits 0.
#[test]
fn navigate_sh_respawns_a_killed_node_and_the_drive_goes_on() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let script = root().join("launch_scripts/navigate.sh");
    let pdir = dir.path().display().to_string();
    let json = dir.path().join("results.json");
    let json_s = json.display().to_string();
    let mut sh = Proc::spawn(
        "navigate.sh",
        Path::new("bash"),
        &[
            script.to_str().unwrap_or_default(),
            "--task",
            "task1",
            "--rtf",
            "1",
            "--respawn",
            "--goals",
            "1.25,1.25;-1.25,-0.75",
            "--json",
            &json_s,
        ],
        domains::EXECUTOR_NAVIGATE_RESPAWN,
        &[("PIONEER_NO_BUILD", "1"), ("PIONEER_POLICY_DIR", &pdir)],
    );
    let started = |log: &str, name: &str| -> Vec<u32> {
        log.lines()
            .filter_map(|l| l.strip_prefix(&format!("[launch] started {name} (pid ")))
            .filter_map(|p| p.trim_end_matches(')').parse().ok())
            .collect()
    };
    // Kill it 2 s into the drive.
    let end = Instant::now() + Duration::from_secs(120);
    while !sh.stderr().contains("[policy_executor]") || !sh.stderr().contains("driving") {
        assert!(Instant::now() < end, "never drove:\n{}", sh.stderr());
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(2));
    let first = started(&sh.stderr(), "velocity_controller");
    assert_eq!(first.len(), 1, "{}", sh.stderr());
    let killed = std::process::Command::new("kill")
        .args(["-KILL", &first[0].to_string()])
        .status()
        .is_ok_and(|s| s.success());
    assert!(killed, "kill -9 {}", first[0]);
    let status = sh.wait_timeout(Duration::from_secs(240));
    let log = sh.stderr();
    assert!(status.is_some_and(|s| s.success()), "{status:?}\n{log}");
    assert!(
        log.contains("velocity_controller exited with status 137; respawning it"),
        "{log}"
    );
    let again = started(&log, "velocity_controller");
    assert_eq!(again.len(), 2, "started once more: {again:?}\n{log}");
    assert!(
        !log.lines().any(|l| l.starts_with("[launch]")
            && l.contains("exited with status")
            && !l.contains("velocity_controller")),
        "another node died:\n{log}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap_or_default())
            .unwrap_or_default();
    let goals = doc["goals"].as_array().cloned().unwrap_or_default();
    assert_eq!(goals.len(), 2, "{doc}\n{log}");
    for g in &goals {
        assert!(
            g["reached"].as_bool() == Some(true) && num(g, "final_error_m") < 0.25,
            "goal not reached after the respawn: {g}\n{log}"
        );
    }
}
