//! Issue 15, findings 5–9 on the `q_trainer` binary: each bad flag or file is one line and
//! a non-zero exit, at once (no allocation for it, no loop that cannot end).

#![allow(clippy::unwrap_used)]

use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn q_trainer(args: &[&str]) -> Output {
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_q_trainer"))
        .args(args)
        .env("ROS_DOMAIN_ID", "229")
        .output()
        .unwrap();
    // Not a timing test: a refusal that took a minute would have allocated or looped.
    assert!(
        start.elapsed() < Duration::from_secs(60),
        "{args:?} took {:?}",
        start.elapsed()
    );
    out
}

/// Asserts a failure with exactly one stderr line containing `text`.
fn refused(args: &[&str], text: &str) {
    let o = q_trainer(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} was accepted:\n{err}");
    assert_eq!(
        o.status.code().map(|c| c != 134 && c != 101),
        Some(true),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{args:?}:\n{err}");
    assert!(err.contains(text), "{args:?}: expected `{text}` in:\n{err}");
}

fn spec(dir: &tempfile::TempDir, text: &str) -> String {
    let p = dir.path().join("s.yaml");
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn train_flags_are_range_checked_like_the_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.policy").display().to_string();
    // Finding 5: this aborted allocating 1.28 TB.
    refused(
        &[
            "train", "--task", "task1", "--grid", "100000", "--out", &out,
        ],
        "--grid: expected an integer in [2, 1000]",
    );
    refused(
        &["train", "--task", "task1", "--gamma", "1.5", "--out", &out],
        "--gamma",
    );
    refused(
        &[
            "train",
            "--task",
            "task1",
            "--cell-size-m=-1",
            "--out",
            &out,
        ],
        "--cell-size-m",
    );
    assert!(!std::path::Path::new(&out).exists());
}

#[test]
fn evaluate_refuses_flags_that_cannot_give_an_answer() {
    let dir = tempfile::tempdir().unwrap();
    let pol = dir.path().join("t1.policy").display().to_string();
    let o = q_trainer(&["train", "--task", "task1", "--grid", "4", "--out", &pol]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    refused(
        &["evaluate", "--policy", &pol, "--episodes", "0"],
        "--episodes 0",
    );
    refused(&["evaluate", "--policy", &pol, "--grid", "0"], "--grid 0");
    refused(&["evaluate", "--policy", &pol, "--grid", "1"], "--grid 1");
    refused(
        &["evaluate", "--policy", &pol, "--occupied-fraction", "1.0"],
        "--occupied-fraction 1",
    );
    refused(
        &["evaluate", "--policy", &pol, "--occupied-fraction", "NaN"],
        "--occupied-fraction NaN",
    );
    // Finding 8: an edited header is refused by evaluate (the executor loads the same way).
    // The same bytes but one digit of the header (the Q-table after it is binary).
    let mut bytes = std::fs::read(&pol).unwrap();
    let from = b"\"grid\":{\"rows\":4";
    let at = bytes
        .windows(from.len())
        .position(|w| w == from)
        .expect("grid rows in the header");
    bytes[at + from.len() - 1] = b'5';
    let edited = dir.path().join("edited.policy");
    std::fs::write(&edited, &bytes).unwrap();
    refused(
        &["evaluate", "--policy", edited.to_str().unwrap()],
        "checksum mismatch",
    );
    refused(&["evaluate", "--policy", "/dev/zero"], "not a policy file");
    refused(
        &["evaluate", "--policy", dir.path().to_str().unwrap()],
        "not a policy file: a directory",
    );
}

#[test]
fn solve_refuses_bad_numbers_and_says_when_it_did_not_converge() {
    let dir = tempfile::tempdir().unwrap();
    let lecture = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/lecture_2x3.yaml");
    for e in ["--exploration=nan", "--exploration=inf", "--exploration=-1"] {
        refused(&["solve", lecture, "--method", "mcts", e], "--exploration");
    }
    refused(
        &[
            "solve",
            lecture,
            "--method",
            "q-learning",
            "--episodes",
            "0",
        ],
        "--episodes 0",
    );
    // γ = 1 and a cycle of positive reward beside the terminal state: no finite value.
    let cycle = spec(
        &dir,
        "gamma: 1.0\nmdp:\n  states: [a, b, end]\n  terminal: [end]\n  transitions:\n    - {from: a, action: loop, to: b, reward: 1}\n    - {from: b, action: loop, to: a, reward: 1}\n    - {from: a, action: stop, to: end, reward: 0}\n    - {from: b, action: stop, to: end, reward: 0}\n",
    );
    refused(
        &["solve", &cycle, "--method", "value-iteration"],
        "did not converge",
    );
    refused(
        &["solve", "/dev/zero", "--method", "value-iteration"],
        "larger than",
    );
}
