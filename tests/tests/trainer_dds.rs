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
    // A budget no machine of this kind gets through while the peer listens (150 000 task-3
    // episodes take 1.2-1.5 s, so 10^8 take over ten minutes): the run is still training
    // when rclpy has heard its messages (20 a second once discovery is done), however fast
    // or busy the machine. A budget sized to last "long enough" was a race with discovery:
    // stop 31's CI run trained 150 000 in 1.21 s and the peer heard 1 message.
    std::thread::sleep(Duration::from_secs(2));
    let mut trainer = Proc::spawn(
        "q_trainer",
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "task3",
            "--episodes",
            "100000000",
            "--out",
            out_file.to_str().unwrap(),
            "--ros-args",
            "-p",
            "progress_rate_hz:=20.0",
        ],
        domain,
        &[],
    );
    let out = peer.join().unwrap();
    assert!(
        trainer.is_running(),
        "q_trainer ended before the peer was done:\n{}",
        trainer.stderr()
    );
    assert_peer_ok(&out, Some(&trainer));
    assert!(out.json()["count"].as_u64().unwrap() >= 3);
    // Ctrl-C ends the run at once, with its one line, and writes no half-trained policy.
    trainer.signal("INT");
    let status = trainer
        .wait_timeout(Duration::from_secs(10))
        .expect("q_trainer stops on SIGINT");
    assert_eq!(status.code(), Some(130), "{}", trainer.stderr());
    assert!(
        trainer
            .stderr()
            .contains("q_trainer: interrupted: training stopped, no policy written"),
        "{}",
        trainer.stderr()
    );
    assert!(!out_file.exists());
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
