//! Issue 15, across hosts: the robot (sim, sonar, odometry, velocity_controller) and the base
//! station (policy_executor, goal_sender) in two network namespaces joined by a veth link
//! (`pioneer_tests::Link`), each side with its own recorder. The link drops a share of the UDP
//! datagrams with nftables (both directions), or all of them for a while (a partition).
//!
//! What must hold: goals are still reached; the base records every reliable sample the robot
//! published (matched by stamp against the robot's own bag); a best-effort topic loses about
//! what the link dropped and nothing else; after a partition the robot has braked, the
//! executor has said why, and it goes on to the goal once the link is back, without a restart.
//!
//! The sim runs at real_time_factor 1 in lockstep with its controller (both on the robot), as a
//! robot runs in real time; the executor drives on what crosses the link.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use pioneer_tests::{Link, NetNs, Proc, bin, domains, params_file, stop_recorder, train_task1};

static HEAVY: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|e| e.into_inner())
}

/// Topics both recorders record: reliable ones checked for loss, a best-effort one for its share.
const RELIABLE: &[&str] = &["/odom", "/ground_truth/odom"];
const BEST_EFFORT: &[&str] = &["/sonar/range_00"];

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// One of our nodes with its params file, inside `ns`.
fn node(ns: &NetNs, name: &str, extra: &[&str], domain: u16) -> Proc {
    let pf = params_file(name);
    let mut args = vec!["--ros-args", "--params-file", pf.as_str()];
    args.extend_from_slice(extra);
    ns.spawn(name, &bin(name), &args, domain)
}

fn recorder(ns: &NetNs, out: &Path, domain: u16) -> Proc {
    let out_s = out.display().to_string();
    let mut args = vec!["record", "-o", out_s.as_str()];
    args.extend(RELIABLE.iter().chain(BEST_EFFORT));
    let mut p = ns.spawn("recorder", &bin("recorder"), &args, domain);
    p.set_label(&format!("recorder {}", out.display()));
    p
}

/// The robot's nodes, the base's executor and both recorders.
struct Run {
    nodes: Vec<Proc>,
    recorders: Vec<Proc>,
    bags: (PathBuf, PathBuf),
    _dir: tempfile::TempDir,
    domain: u16,
}

impl Run {
    fn start(link: &Link, domain: u16) -> Run {
        let dir = tempfile::tempdir().expect("tmp");
        let policy = train_task1(dir.path());
        let robot = link.robot();
        let sim_time = ["-p", "use_sim_time:=true"];
        let mut nodes = vec![node(
            robot,
            "sim",
            &[
                "-p",
                "real_time_factor:=1.0",
                "-p",
                "lockstep:=true",
                "-p",
                "robot_radius_m:=0.2",
            ],
            domain,
        )];
        for n in ["sonar", "odometry", "velocity_controller"] {
            nodes.push(node(robot, n, &sim_time, domain));
        }
        let policy_arg = format!("policy_files:=[{}]", policy.display());
        nodes.push(node(
            link.base(),
            "policy_executor",
            &[
                "-p",
                "use_sim_time:=true",
                "-p",
                &policy_arg,
                "-p",
                "task:=task1",
            ],
            domain,
        ));
        let bags = (dir.path().join("robot_bag"), dir.path().join("base_bag"));
        let recorders = vec![
            recorder(robot, &bags.0, domain),
            recorder(link.base(), &bags.1, domain),
        ];
        for r in &recorders {
            r.wait_for_stderr("recording");
        }
        Run {
            nodes,
            recorders,
            bags,
            _dir: dir,
            domain,
        }
    }

    fn logs(&self) -> String {
        self.nodes
            .iter()
            .chain(&self.recorders)
            .map(|p| format!("--- {}\n{}", p.label(), p.stderr()))
            .collect()
    }

    /// goal_sender on the base; it writes its results to [`Run::results`].
    fn goal_sender(&self, link: &Link, goals: &str) -> Proc {
        let goals = format!("--goals={goals}");
        let json = self.results().display().to_string();
        link.base().spawn(
            "goal_sender",
            &bin("goal_sender"),
            &[
                &goals,
                "--json",
                &json,
                "--ros-args",
                "-p",
                "use_sim_time:=true",
            ],
            self.domain,
        )
    }

    fn results(&self) -> PathBuf {
        self._dir.path().join("results.json")
    }

    /// Stops the recorders (cleanly) and compares the bags.
    fn compare(&mut self, link: &Link, drop_from_ns: u64, drop_to_ns: u64) -> serde_json::Value {
        for r in &mut self.recorders {
            stop_recorder(r);
        }
        let (from, to) = (drop_from_ns.to_string(), drop_to_ns.to_string());
        let (rb, bb) = (
            self.bags.0.display().to_string(),
            self.bags.1.display().to_string(),
        );
        let out = link.base().run_peer(
            "link_bags.py",
            &[
                &rb,
                &bb,
                &from,
                &to,
                &RELIABLE.join(","),
                &BEST_EFFORT.join(","),
            ],
            self.domain,
            Duration::from_secs(120),
        );
        assert!(
            out.success(),
            "link_bags.py: {}\n{}",
            out.stderr,
            out.stdout
        );
        out.json()
    }
}

/// Waits for goal_sender to end.
fn finish(sender: &mut Proc, limit: Duration, run: &Run) {
    let status = sender.wait_timeout(limit);
    assert!(
        status.is_some_and(|s| s.success()),
        "goal_sender: {status:?}\n{}\n{}",
        sender.stderr(),
        run.logs()
    );
}

/// Every one of the `n` goals reached within 0.25 m by ground truth, without a contact.
fn reached_all(sender: &Proc, n: usize, run: &Run) {
    let text = std::fs::read_to_string(run.results()).unwrap_or_default();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
    let goals = doc["goals"].as_array().cloned().unwrap_or_default();
    assert_eq!(goals.len(), n, "{text}\n{}", sender.stderr());
    for g in &goals {
        assert!(
            g["reached"].as_bool() == Some(true)
                && g["final_error_m"].as_f64().is_some_and(|e| e < 0.25)
                && g["collisions"].as_u64() == Some(0),
            "goal missed: {g}\n{}\n{}",
            sender.stderr(),
            run.logs()
        );
    }
}

fn lossy(percent: u32, domain: u16) {
    let _g = serial();
    let link = Link::new(&format!("loss{percent}"));
    let mut run = Run::start(&link, domain);
    // Everyone has met everyone over a perfect link first (as a robot that boots beside its
    // base), then the link turns lossy for the whole drive.
    std::thread::sleep(Duration::from_secs(3));
    let drop_from = wall_ns();
    link.drop_udp(percent);
    let mut sender = run.goal_sender(&link, "1.25,1.25;-1.25,-0.75");
    finish(&mut sender, Duration::from_secs(240), &run);
    let drop_to = wall_ns();
    let dropped = link.dropped_packets();
    link.drop_udp(0);
    // Let the reliable writers repair what the last heartbeats found missing.
    std::thread::sleep(Duration::from_secs(3));
    reached_all(&sender, 2, &run);
    let report = run.compare(&link, drop_from, drop_to);
    println!("{percent} % dropped ({dropped} datagrams): {report}");
    assert!(dropped > 100, "the link dropped only {dropped} datagrams");
    for t in RELIABLE {
        let r = &report["reliable"][t];
        assert!(
            r["in_window"].as_u64().unwrap_or(0) > 500,
            "{t}: too few samples to judge: {r}"
        );
        assert_eq!(
            r["missing"], 0,
            "{t}: reliable samples lost across the link: {r}"
        );
        assert_eq!(r["duplicates"], 0, "{t}: {r}");
    }
    for t in BEST_EFFORT {
        let r = &report["best_effort"][t];
        let sent = r["sent_while_dropping"].as_f64().unwrap_or(0.0);
        let loss = r["loss"].as_f64().unwrap_or(f64::NAN);
        assert!(sent > 200.0, "{t}: too few samples to judge: {r}");
        // One datagram per Range sample: each is lost with probability p, independently.
        let p = f64::from(percent) / 100.0;
        let sigma = (p * (1.0 - p) / sent).sqrt();
        assert!(
            (loss - p).abs() <= 5.0 * sigma + 0.01,
            "{t}: lost {loss:.3} of its samples where the link dropped {p}: {r}"
        );
    }
}

#[test]
fn five_percent_udp_loss_reaches_the_goals_and_loses_no_reliable_sample() {
    lossy(5, domains::LINK_LOSS_5);
}

#[test]
fn twenty_percent_udp_loss_reaches_the_goals_and_loses_no_reliable_sample() {
    lossy(20, domains::LINK_LOSS_20);
}

#[test]
fn a_five_second_partition_brakes_the_robot_and_the_drive_goes_on_after_it() {
    let _g = serial();
    let link = Link::new("part");
    let mut run = Run::start(&link, domains::LINK_PARTITION);
    std::thread::sleep(Duration::from_secs(3));
    let mut sender = run.goal_sender(&link, "1.25,1.25;-1.25,-0.75");
    // Cut the link 3 s into the drive.
    let driving_by = Instant::now() + Duration::from_secs(60);
    while !run.nodes[4].stderr().contains("driving") {
        assert!(Instant::now() < driving_by, "never drove:\n{}", run.logs());
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(3));
    let cut_from = wall_ns();
    link.drop_udp(100);
    std::thread::sleep(Duration::from_secs(5));
    let cut_to = wall_ns();
    link.drop_udp(0);
    finish(&mut sender, Duration::from_secs(240), &run);
    reached_all(&sender, 2, &run);
    let exec_log = run.nodes[4].stderr();
    let report = run.compare(&link, cut_from, cut_to);
    println!("partition: {report}");
    let summary = run_peer_summary(&link, &run, cut_from, cut_to);
    println!("partition timeline: {summary}");
    // The robot braked: by its own ground truth it began to slow down within the command
    // timeout (velocity_controller's cmd_vel_timeout_s, 0.5 s) and was at rest well before
    // the link came back.
    assert!(
        summary["speed_at_cut_m_s"]
            .as_f64()
            .is_some_and(|v| v > 0.05),
        "the robot was not moving when the link was cut: {summary}"
    );
    let stopped_after = summary["stopped_after_s"].as_f64().unwrap_or(f64::NAN);
    assert!(
        stopped_after < 2.0,
        "the robot did not stop within 2 s (sim) of the cut: {summary}\n{}",
        run.logs()
    );
    let onset = summary["braking_after_s"].as_f64().unwrap_or(f64::NAN);
    assert!(
        onset <= 0.5 + 0.3,
        "braking began {onset} s (sim) after the cut (cmd_vel_timeout_s 0.5): {summary}"
    );
    // The executor said why, and went on without a restart.
    let waiting = exec_log.find("waiting: lost odometry");
    assert!(
        waiting.is_some_and(|w| exec_log[w..].contains("driving")),
        "the executor did not say it was waiting for /odom, then drive on:\n{exec_log}"
    );
    let back = summary["odom_back_after_s"].as_f64().unwrap_or(f64::NAN);
    assert!(
        back.is_finite(),
        "no /odom reached the base after the link came back: {summary}"
    );
}

/// When the robot stopped after the cut (from the robot's ground truth) and when /odom reached
/// the base again after the link came back (from the base bag), in seconds.
fn run_peer_summary(link: &Link, run: &Run, cut_from: u64, cut_to: u64) -> serde_json::Value {
    let (rb, bb) = (
        run.bags.0.display().to_string(),
        run.bags.1.display().to_string(),
    );
    let (from, to) = (cut_from.to_string(), cut_to.to_string());
    let out = link.base().run_peer(
        "link_bags.py",
        &["--timeline", &rb, &bb, &from, &to],
        run.domain,
        Duration::from_secs(120),
    );
    assert!(out.success(), "link_bags.py --timeline: {}", out.stderr);
    out.json()
}
