//! The `q_trainer` binary: DESIGN.md's command lines and their errors.

#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on bad fixtures by design

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_q_trainer"))
}

fn params(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../params")
        .join(name)
}

#[test]
fn solve_prints_design_json() {
    let out = bin()
        .args([
            "solve",
            params("lecture_2x3.yaml").to_str().unwrap(),
            "--method",
            "value-iteration",
            "--format",
            "json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["q"][2][1], 100.0);
    // Keys in DESIGN.md's order.
    let order: Vec<usize> = ["\"states\"", "\"actions\"", "\"q\"", "\"v\"", "\"policy\""]
        .iter()
        .map(|k| text.find(k).unwrap())
        .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{order:?}");
}

#[test]
fn train_evaluate_round_trip_and_truncated_policy_refused() {
    let dir = tempfile::tempdir().unwrap();
    let pol = dir.path().join("t2.policy");
    let plot = dir.path().join("t2.png");
    let out = bin()
        .args([
            "train",
            "--task",
            "task2",
            "--episodes",
            "3000",
            "--out",
            pol.to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(plot.exists() && dir.path().join("t2_policy.png").exists());
    let out = bin()
        .args([
            "evaluate",
            "--policy",
            pol.to_str().unwrap(),
            "--format",
            "json",
            "--episodes",
            "50",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["episodes"], 50);
    assert_eq!(v["success_rate"], 1.0);
    assert!(v["path_length_ratio"].as_f64().unwrap() >= 1.0);

    let bytes = std::fs::read(&pol).unwrap();
    std::fs::write(&pol, &bytes[..bytes.len() - 5]).unwrap();
    let out = bin()
        .args(["evaluate", "--policy", pol.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("truncated"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn an_unknown_arm_goal_is_refused_with_the_choices() {
    // `train --task arm` runs the arm crate's trainer; a goal it does not know stops it
    // before any training, naming the value.
    let out = bin()
        .args([
            "train",
            "--task",
            "arm",
            "--goal",
            "elbow",
            "--out",
            "/dev/null",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("elbow"), "{err}");
}

#[test]
fn a_bad_spec_fails_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("bad.yaml");
    std::fs::write(
        &spec,
        "gamma: 0.9\nmdp:\n  states: [a]\n  transitions: [{from: a, action: x, to: zz}]\n",
    )
    .unwrap();
    let out = bin()
        .args([
            "solve",
            spec.to_str().unwrap(),
            "--method",
            "value-iteration",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown state `zz`"));
}
