//! Issue 12 (part A): the DDS evaluation in lockstep on sim time. `executor_eval` at its
//! default `--rtf 0` runs sim, sonar, odometry, velocity_controller, policy_executor and
//! goal_sender as separate processes, every node waiting for the one before it each
//! control period; two runs with the same seed, at the same time (so each runs on a machine
//! the other makes busy), and with different nodes joining last (run a: the executor, 1 s
//! after the others; run b: all at once), must give the same goals, entry for entry, to the
//! last bit; and every goal is reached without a contact (issue 12's small CI evaluation).
//! A third run, `--in-process` (issue 11: the same nodes in one process on sim time, no
//! DDS), must give the same goals again, every field of every goal.

use std::path::{Path, PathBuf};
use std::time::Duration;

use pioneer_tests::{bin, domains, root, run};

fn eval(policy: &Path, out: &Path, domain: u16, start: &[&str]) -> (serde_json::Value, String) {
    let (p, o, r) = (
        policy.display().to_string(),
        out.display().to_string(),
        root().display().to_string(),
    );
    let mut args = vec![
        "--policy",
        &p,
        "--maps",
        "3",
        "--goals",
        "3",
        "--occupancy",
        "0.15",
        "--seed",
        "5",
        "--out",
        &o,
        "--root",
        &r,
    ];
    args.extend_from_slice(start);
    let run_out = run(
        &bin("executor_eval"),
        &args,
        domain,
        &[],
        Duration::from_secs(900),
    );
    assert!(
        run_out.success(),
        "executor_eval failed ({:?}):\n{}\n{}",
        run_out.status,
        run_out.stdout,
        run_out.stderr
    );
    let doc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("results.json")).expect("results.json"),
    )
    .expect("results.json is JSON");
    (doc, run_out.stdout)
}

/// A `task` policy for the 10×10 arena, trained into `dir` (`q_trainer train`).
fn train(dir: &Path, task: &str) -> PathBuf {
    let policy = dir.join(format!("{task}.policy"));
    let policy_s = policy.display().to_string();
    let t = run(
        &bin("q_trainer"),
        &["train", "--task", task, "--grid", "10", "--out", &policy_s],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(t.success(), "q_trainer failed:\n{}", t.stderr);
    policy
}

#[test]
fn the_same_seed_gives_the_same_goals_bit_for_bit_on_a_busy_machine() {
    let dir = tempfile::tempdir().expect("tmp");
    let policy = train(dir.path(), "task3");
    let (a, b, c) = std::thread::scope(|s| {
        let c = s.spawn(|| {
            eval(
                &policy,
                &dir.path().join("c"),
                domains::EXECUTOR_LOCKSTEP_EVAL_A,
                &["--in-process"],
            )
        });
        let a = s.spawn(|| {
            eval(
                &policy,
                &dir.path().join("a"),
                domains::EXECUTOR_LOCKSTEP_EVAL_A,
                &["--start-last", "policy_executor", "--start-pause-s", "1"],
            )
        });
        let b = s.spawn(|| {
            eval(
                &policy,
                &dir.path().join("b"),
                domains::EXECUTOR_LOCKSTEP_EVAL_B,
                &[],
            )
        });
        (
            a.join().expect("run a"),
            b.join().expect("run b"),
            c.join().expect("run c"),
        )
    });
    let (da, db) = (&a.0, &b.0);
    println!("run a:\n{}\nrun b:\n{}", a.1, b.1);
    assert_eq!(da["incomplete_runs"], 0, "{}", a.1);
    assert_eq!(db["incomplete_runs"], 0, "{}", b.1);
    assert_eq!(da["lockstep"], true);
    let (ga, gb) = (
        da["goals"].as_array().cloned().unwrap_or_default(),
        db["goals"].as_array().cloned().unwrap_or_default(),
    );
    assert_eq!(ga.len(), 9, "3 maps × 3 goals:\n{}", a.1);
    assert_eq!(gb.len(), 9, "3 maps × 3 goals:\n{}", b.1);
    for (x, y) in ga.iter().zip(&gb) {
        for key in [
            "reached",
            "collisions",
            "path_length_m",
            "final_error_m",
            "optimal_m",
            "status",
            "time_s",
        ] {
            assert_eq!(x[key], y[key], "`{key}` differs:\nrun a {x}\nrun b {y}");
        }
    }
    // In process: the same goals, every field (the recoveries too: the in-process client
    // sees every status, and through DDS none was lost here either).
    let dc = &c.0;
    println!("run c (in process):\n{}", c.1);
    assert_eq!(dc["in_process"], true);
    assert_eq!(dc["incomplete_runs"], 0, "{}", c.1);
    let gc = dc["goals"].as_array().cloned().unwrap_or_default();
    assert_eq!(gc.len(), 9, "3 maps × 3 goals:\n{}", c.1);
    for (x, z) in ga.iter().zip(&gc) {
        assert_eq!(
            x, z,
            "in process and through DDS differ:\nDDS        {x}\nin process {z}"
        );
    }
    // The table is printed, the same both times, with the rate of goals per wall minute.
    let table = |out: &str| -> String {
        out.lines()
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert!(table(&a.1).lines().count() >= 3, "no table:\n{}", a.1);
    assert_eq!(table(&a.1), table(&b.1));
    assert_eq!(table(&a.1), table(&c.1));
    assert!(a.1.contains("goals per wall minute"), "{}", a.1);
    assert!(da["goals_per_wall_minute"].as_f64().unwrap_or(0.0) > 0.0);
    // Every goal reached, none with a contact (a deterministic run that reaches nothing
    // would also agree).
    for g in &ga {
        assert_eq!(g["reached"], true, "not reached: {g}\n{}", a.1);
        assert_eq!(g["collisions"], 0, "a contact: {g}\n{}", a.1);
    }
}

#[test]
fn executor_eval_in_process_refuses_what_it_cannot_run_in_one_line_before_any_figure() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("eval");
    let out_s = out.display().to_string();
    // Wall-time pacing is a DDS matter: refused before anything is read.
    let o = run(
        &bin("executor_eval"),
        &[
            "--policy",
            "none.policy",
            "--in-process",
            "--rtf",
            "1",
            "--out",
            &out_s,
        ],
        0,
        &[],
        Duration::from_secs(30),
    );
    assert_eq!(o.status.and_then(|s| s.code()), Some(2), "{o:?}");
    assert_eq!(o.stderr.lines().count(), 1, "{o:?}");
    assert!(o.stderr.contains("--in-process with --rtf 1"), "{o:?}");
    // A sim with an actuation delay (lockstep_delay_periods 1, from its params file): the
    // runner models strict lockstep only, so it says so once instead of running each map.
    let policy_s = train(dir.path(), "task1").display().to_string();
    let params = dir.path().join("params");
    std::fs::create_dir_all(&params).expect("params dir");
    for entry in std::fs::read_dir(root().join("params")).expect("params/") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|e| e == "yaml") {
            let text = std::fs::read_to_string(&p).expect("yaml");
            let text = text.replace("lockstep_delay_periods: 0 ", "lockstep_delay_periods: 1 ");
            std::fs::write(params.join(p.file_name().expect("name")), text).expect("write");
        }
    }
    let root_s = dir.path().display().to_string();
    let o = run(
        &bin("executor_eval"),
        &[
            "--policy",
            &policy_s,
            "--occupancy",
            "0",
            "--maps",
            "3",
            "--in-process",
            "--root",
            &root_s,
            "--out",
            &out_s,
        ],
        0,
        &[],
        Duration::from_secs(60),
    );
    assert_eq!(o.status.and_then(|s| s.code()), Some(2), "{o:?}");
    let lines: Vec<&str> = o.stderr.lines().collect();
    assert!(
        lines.len() == 1
            && lines[0]
                .starts_with("executor_eval: error: --in-process: sim: lockstep_delay_periods 1:"),
        "{o:?}"
    );
    assert!(!o.stdout.contains('|'), "a table was printed: {o:?}");
    assert!(!out.join("map_001").exists(), "went on to the next map");
}
