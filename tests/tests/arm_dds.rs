//! The arm of issue 6 through DDS: `sim` (with `arm_enabled`) and `policy_executor` (with
//! `task: arm`) as separate processes, and a real rclpy peer (`tests/peer/arm_peer.py`).
//!
//! "Wins as often as in-process, within noise" (issue 6, done-when): the sim runs at
//! `real_time_factor` 0 with `arm_lockstep`, so every `/arm/joint_states` is answered before
//! the arm steps on, and the DDS loop is the in-process loop (`arm::nodeloop`, which equals
//! `q_trainer evaluate`) step for step: the same object placements (the sim's
//! `object_seed` 6 = `evaluate --seed 6`), the same decisions. So there is no noise: the
//! same wins and the same mean number of decisions. (The new `/arm/target`, on a fresh
//! latched writer, often reaches the executor a few ticks after the reset's first states;
//! the episode's decision clock starts at its first decision, with the arm still upright.
//! It used to start at the target's stamp, and the first decisions of a late episode came
//! one per tick until they had caught up: 198 of 200 won where in process all 200 did.)
//!
//! Each test has its own ROS_DOMAIN_ID. Run with `--nocapture` to see the figures.

use std::path::{Path, PathBuf};
use std::time::Duration;

use pioneer_tests::{Output, Proc, assert_peer_ok, bin, domains, root, run, run_peer};

/// Episodes through DDS per test (about 2 s each way at real_time_factor 0).
const EPISODES: u32 = 10;
/// The sim's default `object_seed` (params/arm.yaml): `q_trainer evaluate --seed` must match.
const OBJECT_SEED: u64 = 6;
/// Training seed and episodes: 30 000 episodes take 3-9 s and give ≥ 99 % in-process.
const TRAIN_SEED: u64 = 2019;
const TRAIN_EPISODES: u32 = 30_000;
/// Generous: nodes and trainers of parallel tests share 2 cores.
const TIMEOUT: Duration = Duration::from_secs(240);

fn params(node: &str) -> String {
    root()
        .join("params")
        .join(format!("{node}.yaml"))
        .to_string_lossy()
        .into_owned()
}

fn show(out: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status, out.stdout, out.stderr
    )
}

fn train(goal: &str, dir: &Path, domain: u16) -> PathBuf {
    let policy = dir.join(format!("arm_{goal}.policy"));
    let seed = TRAIN_SEED.to_string();
    let episodes = TRAIN_EPISODES.to_string();
    let out = run(
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "arm",
            "--goal",
            goal,
            "--episodes",
            &episodes,
            "--seed",
            &seed,
            "--out",
            &policy.to_string_lossy(),
        ],
        domain,
        &[],
        TIMEOUT,
    );
    assert!(out.success(), "training failed: {}", show(&out));
    policy
}

/// `q_trainer evaluate` in process: the success rate over `episodes` seeded placements.
fn evaluate(policy: &Path, episodes: u32, seed: u64, domain: u16) -> f64 {
    let (n, s) = (episodes.to_string(), seed.to_string());
    let out = run(
        &bin("q_trainer"),
        &[
            "evaluate",
            "--policy",
            &policy.to_string_lossy(),
            "--episodes",
            &n,
            "--seed",
            &s,
            "--format",
            "json",
        ],
        domain,
        &[],
        TIMEOUT,
    );
    assert!(out.success(), "evaluate failed: {}", show(&out));
    // evaluate pretty-prints one JSON document.
    let doc: serde_json::Value = serde_json::from_str(out.stdout.trim())
        .unwrap_or_else(|e| panic!("evaluate's JSON: {e}: {}", show(&out)));
    doc["success_rate"]
        .as_f64()
        .expect("success_rate in evaluate's JSON")
}

/// `/sim/reset` responses that do not decode, sent by `bad_sample --reply` while the
/// executor runs its episodes: a `std_srvs/srv/Trigger` response cut short after its bool,
/// and one whose message claims 2^31 bytes; ten of each.
const BAD_RESET_REPLIES: [&str; 2] = ["000000", "0100000000000080"];

/// The line the executor logs, once, for the streak of them.
const BAD_REPLY_LINE: &str = "/sim/reset: a response that does not decode";

/// Episodes of the run with hostile responses: about 60 ms each on an idle machine (24 s),
/// so the run outlasts bad_sample's discovery wait ([`BAD_REPLIES_WAIT_S`]) many times.
const EPISODES_HOSTILE: u32 = 400;
/// bad_sample's wait before it writes [s wall], from when the executor answers: the
/// executor's participant has discovered bad_sample's writer by then.
const BAD_REPLIES_WAIT_S: &str = "3";

fn dds_matches_in_process(goal: &str, domain: u16) {
    dds_run_matches_in_process(goal, domain, EPISODES, Hostile::No);
}

/// What else comes while the executor runs its episodes.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Hostile {
    No,
    /// `/sim/reset` responses that do not decode (bad_sample).
    BadReplies,
    /// Another publisher's joint states on `/arm/joint_states` (rclpy).
    ForeignStates,
}

/// What the executor says of a foreign joint state (the first of a streak).
const FOREIGN_STATES_LINE: &str =
    "/arm/joint_states: no joint named base_joint; dropped, going on (logged once per streak)";
/// How long the foreign publisher publishes [s wall]: well inside the 400 episodes.
const FOREIGN_STATES_S: &str = "8";

/// Trains a `goal` policy, runs it `episodes` episodes through DDS and in process, and
/// asserts the same wins and the same decisions; with `hostile` input meanwhile, which the
/// executor drops, said once per streak.
fn dds_run_matches_in_process(goal: &str, domain: u16, episodes: u32, hostile: Hostile) {
    let dir = tempfile::tempdir().expect("temp dir");
    let policy = train(goal, dir.path(), domain);
    let in_process = evaluate(&policy, episodes, OBJECT_SEED, domain);
    let same_loop = arm::evaluate(
        &arm::ArmPolicy::load(&policy).expect("the policy file"),
        episodes,
        OBJECT_SEED,
    )
    .expect("arm::evaluate");

    let sim = pioneer_tests::arm_sim(domain, true, "0.0");
    let mut foreign = None;
    let out = if hostile == Hostile::ForeignStates {
        let (p, g) = (policy.clone(), goal.to_owned());
        let exec = std::thread::spawn(move || {
            pioneer_tests::arm_executor(&p, &g, episodes, domain, TIMEOUT)
        });
        sim.wait_for_stderr("arm lockstep: executor answering");
        let peer = run_peer(
            "foreign_joint_states.py",
            &[FOREIGN_STATES_S],
            domain,
            Duration::from_secs(60),
        );
        assert_peer_ok(&peer, Some(&sim));
        foreign = Some(peer.json());
        exec.join().expect("the executor's thread")
    } else if hostile == Hostile::BadReplies {
        // The executor in a thread; once the sim says it answers (its `/sim/reset` client
        // and reply reader are up by then), bad_sample joins, waits for discovery and
        // writes the responses while the episodes go on.
        let (p, g) = (policy.clone(), goal.to_owned());
        let exec = std::thread::spawn(move || {
            pioneer_tests::arm_executor(&p, &g, episodes, domain, TIMEOUT)
        });
        sim.wait_for_stderr("arm lockstep: executor answering");
        let mut args = vec![
            "--reply",
            "/sim/reset",
            "--type",
            "std_srvs/srv/Trigger",
            "--wait",
            BAD_REPLIES_WAIT_S,
            "--repeat",
            "10",
        ];
        for p in BAD_RESET_REPLIES {
            args.extend(["--payload", p]);
        }
        let mut bad = Proc::spawn("bad_sample", &bin("bad_sample"), &args, domain, &[]);
        let status = bad.wait_timeout(Duration::from_secs(60));
        assert!(
            status.is_some_and(|s| s.success()),
            "bad_sample: {status:?}\n{}",
            bad.stderr()
        );
        exec.join().expect("the executor's thread")
    } else {
        pioneer_tests::arm_executor(&policy, goal, episodes, domain, TIMEOUT)
    };
    assert!(
        out.success(),
        "policy_executor (arm mode) failed: {}\n--- sim stderr\n{}",
        show(&out),
        sim.stderr()
    );
    let summary = out.json();
    let ran = summary["episodes"].as_u64().expect("episodes");
    let wins = summary["wins"].as_u64().expect("wins");
    let dds = summary["accuracy"].as_f64().expect("accuracy");
    println!(
        "arm {goal}: {episodes} episodes (object_seed {OBJECT_SEED}, training seed {TRAIN_SEED}): \
         DDS accuracy {dds:.3}, in-process {in_process:.3}; {summary}"
    );
    assert_eq!(ran, u64::from(episodes), "{}", show(&out));
    // Per-episode lines and statuses, as arm.sh shows them.
    let reported = out.stderr.matches("episode ").count();
    assert!(
        reported >= episodes as usize,
        "per-episode lines: {}",
        out.stderr
    );
    let in_process_wins = (in_process * f64::from(episodes)).round() as u64;
    assert_eq!(
        wins,
        in_process_wins,
        "DDS won {wins}/{episodes}, in-process {in_process_wins}/{episodes}\n{}\n--- sim stderr\n{}",
        show(&out),
        sim.stderr()
    );
    assert_eq!(
        summary["mean_steps"].as_f64(),
        Some(same_loop.mean_steps),
        "the same decisions, episode for episode: {summary}"
    );
    let warnings: Vec<&str> = out.stderr.lines().filter(|l| l.contains("WARN")).collect();
    if let Some(peer) = &foreign {
        // Interleaved with the sim's own states, the foreign ones are many short streaks:
        // at most one line per 10 s, each the same; the sim's states end each streak.
        println!("foreign joint states: {peer}");
        assert!(
            peer["matched"].as_u64() >= Some(1),
            "the executor's subscription never matched: {peer}"
        );
        assert!(
            !warnings.is_empty() && warnings.iter().all(|w| w.contains(FOREIGN_STATES_LINE)),
            "warnings for the foreign joint states only: {}",
            out.stderr
        );
        println!("policy_executor: {} x {}", warnings.len(), warnings[0]);
    } else if hostile == Hostile::BadReplies {
        // One line for the streak, however many responses it had; nothing else.
        assert!(
            warnings.len() == 1 && warnings[0].contains(BAD_REPLY_LINE),
            "one warning for the bad responses: {}",
            out.stderr
        );
        println!("policy_executor: {}", warnings[0]);
        // Counted: the sim's next reply ends the streak with its count.
        let good_again = out
            .stderr
            .lines()
            .find(|l| l.contains("/sim/reset: good again after"))
            .unwrap_or_else(|| panic!("no end of the streak: {}", out.stderr));
        println!("policy_executor: {good_again}");
        let total = good_again
            .rsplit_once("(total ")
            .and_then(|(_, t)| t.trim_end_matches(')').parse::<u64>().ok())
            .unwrap_or(0);
        let sent = (10 * BAD_RESET_REPLIES.len()) as u64;
        assert!(
            (1..=sent).contains(&total),
            "counted {total} of {sent}: {good_again}"
        );
    } else {
        assert!(
            warnings.is_empty(),
            "a lockstep run is quiet: {}",
            out.stderr
        );
    }
    // And the trained policy is as good as issue 6 asks, here too.
    assert!(dds >= 0.9, "DDS accuracy {dds} for goal {goal}");
}

#[test]
fn any_part_policy_through_dds_wins_as_often_as_in_process() {
    dds_matches_in_process("any", domains::ARM_DDS_ANY);
}

#[test]
fn reset_responses_that_do_not_decode_are_dropped_and_counted_and_every_episode_is_the_same() {
    // Before stop 31 the executor's `/sim/reset` client dropped them without a word
    // (`while let Ok(Some(..))` ended each poll's reading at one), and an error of the DDS
    // stack the same way; now a bad response is counted and said once per streak, and
    // only a stack error ends the run.
    dds_run_matches_in_process(
        "any",
        domains::ARM_BAD_RESET_REPLIES,
        EPISODES_HOSTILE,
        Hostile::BadReplies,
    );
}

#[test]
fn another_publishers_joint_states_are_refused_and_every_episode_is_the_same() {
    // Until stop 32 one joint state without the arm's joints ended arm mode (exit 1): on
    // a domain shared with another robot, or from a user's rclpy tool, the run stopped.
    dds_run_matches_in_process(
        "any",
        domains::ARM_FOREIGN_STATES,
        EPISODES_HOSTILE,
        Hostile::ForeignStates,
    );
}

#[test]
fn gripper_policy_through_dds_wins_as_often_as_in_process() {
    dds_matches_in_process("gripper", domains::ARM_DDS_GRIPPER);
}

#[test]
fn rclpy_decodes_the_arm_topics_drives_and_resets_the_arm() {
    let domain = domains::ARM_RCLPY_DECODE;
    // Real time, no lockstep: the peer is the only commander.
    let sim = pioneer_tests::arm_sim(domain, false, "1.0");
    let out = run_peer("arm_peer.py", &[], domain, TIMEOUT);
    assert_peer_ok(&out, Some(&sim));
    let r = out.json();
    println!("arm peer: {r}");
    assert_eq!(
        r["joint_names"],
        serde_json::json!(["base_joint", "shoulder_joint", "elbow_joint"])
    );
    assert_eq!(r["target_frame"], "arm_base");
    assert!(
        sim.stderr().contains("not finite"),
        "the NaN command was not warned about:\n{}",
        sim.stderr()
    );
}

#[test]
fn executor_refuses_a_policy_trained_for_another_goal() {
    let domain = domains::ARM_POLICY_REFUSED;
    let dir = tempfile::tempdir().expect("temp dir");
    // A short training is enough: only the goal recorded in the file matters.
    let policy = dir.path().join("arm_gripper.policy");
    let out = run(
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "arm",
            "--goal",
            "gripper",
            "--episodes",
            "50",
            "--out",
            &policy.to_string_lossy(),
        ],
        domain,
        &[],
        TIMEOUT,
    );
    assert!(out.success(), "training failed: {}", show(&out));
    let out = pioneer_tests::arm_executor(&policy, "any", 1, domain, TIMEOUT);
    assert!(
        !out.success(),
        "a gripper policy ran for goal any: {}",
        show(&out)
    );
    assert!(
        out.stderr
            .contains("trained for goal gripper, this run is for goal any"),
        "the refusal does not say why: {}",
        show(&out)
    );
}

#[test]
fn a_bad_arm_params_file_stops_the_sim_at_start_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("arm.yaml");
    std::fs::write(
        &bad,
        "arm:\n  ros__parameters:\n    forearm_length_m: -0.3\n",
    )
    .unwrap();
    for (file, expect) in [
        (
            dir.path()
                .join("missing.yaml")
                .to_string_lossy()
                .into_owned(),
            "missing.yaml",
        ),
        (bad.to_string_lossy().into_owned(), "forearm_length_m"),
    ] {
        let arm_file = format!("arm_params_file:={file}");
        let args = [
            "--ros-args",
            "--params-file",
            &params("sim"),
            "-p",
            "arm_enabled:=true",
            "-p",
            &arm_file,
        ];
        // Domain 0 is never used: the sim stops before it joins the graph.
        let out = run(&bin("sim"), &args, 0, &[], Duration::from_secs(20));
        assert_eq!(out.status.and_then(|s| s.code()), Some(2), "{}", show(&out));
        let lines: Vec<&str> = out.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{}", show(&out));
        assert!(
            lines[0].starts_with("sim: error: parameter 'arm_params_file'")
                && lines[0].contains(expect),
            "{}",
            lines[0]
        );
    }
}
