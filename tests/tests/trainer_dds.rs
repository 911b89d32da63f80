//! `q_trainer train` is a ROS node while it trains: rclpy hears `/trainer/progress`, and
//! the node's parameters come from `--ros-args` (a bad one stops it with one line).

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use pioneer_tests::{Proc, assert_peer_ok, bin, domains, peer_python, peer_script, run};

#[test]
fn rclpy_hears_trainer_progress_while_training() {
    let domain = domains::TRAINER_PROGRESS;
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("t3.policy");
    let script = peer_script("trainer_peer.py");
    let peer = std::thread::spawn(move || {
        run(
            &peer_python(),
            &[script.to_str().unwrap(), "60"],
            domain,
            &[],
            Duration::from_secs(90),
        )
    });
    // Give the peer a moment to start listening, then train long enough for discovery to
    // complete and several progress messages (20 a second) to go out: 150 000 task-3
    // episodes take about 10 s on an idle 2-core machine (600 000 took 40-100 s, most of
    // it after the peer had its 3 messages).
    std::thread::sleep(Duration::from_secs(2));
    let mut trainer = Proc::spawn(
        "q_trainer",
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "task3",
            "--episodes",
            "150000",
            "--out",
            out_file.to_str().unwrap(),
            "--ros-args",
            "-p",
            "progress_rate_hz:=20.0",
        ],
        domain,
        &[],
    );
    let status = trainer
        .wait_timeout(Duration::from_secs(120))
        .expect("q_trainer finished");
    assert!(status.success(), "q_trainer failed:\n{}", trainer.stderr());
    assert!(out_file.exists());
    let out = peer.join().unwrap();
    assert_peer_ok(&out, Some(&trainer));
    assert!(out.json()["count"].as_u64().unwrap() >= 3);
}

#[test]
fn trainer_parameter_errors_stop_it_with_one_line() {
    let out = run(
        &bin("q_trainer"),
        &[
            "train",
            "--out",
            "/tmp/never.policy",
            "--ros-args",
            "-p",
            "task:=task9",
        ],
        0,
        &[],
        Duration::from_secs(20),
    );
    assert_eq!(out.status.and_then(|s| s.code()), Some(2), "{}", out.stderr);
    assert_eq!(out.stderr.lines().count(), 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("'task'") && out.stderr.contains("one of task1, task2, task3, arm")
    );
}

#[test]
fn arm_is_trained_and_evaluated_through_q_trainer() {
    let dir = tempfile::tempdir().unwrap();
    let policy = dir.path().join("arm_any.policy");
    let p = policy.to_str().unwrap();
    let trained = run(
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "arm",
            "--goal",
            "any",
            "--episodes",
            "3000",
            "--seed",
            "5",
            "--out",
            p,
        ],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(trained.success(), "{}", trained.stderr);
    assert!(
        trained.stderr.contains("trained arm (any)"),
        "{}",
        trained.stderr
    );
    let eval = run(
        &bin("q_trainer"),
        &[
            "evaluate",
            "--policy",
            p,
            "--episodes",
            "50",
            "--format",
            "json",
        ],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(eval.success(), "{}", eval.stderr);
    let j: serde_json::Value = serde_json::from_str(&eval.stdout).unwrap();
    assert_eq!(j["episodes"], 50);
    let rate = j["success_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&rate));
    assert!(
        j["path_length_ratio"].is_null(),
        "no path length for the arm"
    );
    // A truncated arm policy is refused with the reason, not half-read.
    let text = std::fs::read(&policy).unwrap();
    let cut = dir.path().join("cut.policy");
    std::fs::write(&cut, &text[..text.len() / 2]).unwrap();
    let refused = run(
        &bin("q_trainer"),
        &[
            "evaluate",
            "--policy",
            cut.to_str().unwrap(),
            "--format",
            "json",
        ],
        0,
        &[],
        Duration::from_secs(60),
    );
    assert!(!refused.success());
    assert!(refused.stderr.contains("cut.policy"), "{}", refused.stderr);
}
