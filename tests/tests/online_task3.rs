//! Task 3 learnt online through DDS (issue 14): `launch_scripts/learn.sh --task task3`
//! starts sim, sonar, odometry and velocity_controller in lockstep at `real_time_factor 0`
//! and `q_trainer train --task task3 --online`, which drives policy_executor's own lockstep
//! loop with the options policy it fine-tunes, each episode on a random map that
//! `/sim/set_pose` (nav_msgs/srv/SetMap, with a map) puts into the sim. The file is then run
//! unchanged by `policy_executor` (executor_eval through DDS). Each run has its own
//! ROS_DOMAIN_ID.

use std::path::Path;
use std::time::Duration;

use grid_policy::{Policy, Task};
use pioneer_tests::{Output, bin, domains, root, run, train_task1};

/// Generous: five processes of a run share 2 cores with other tests.
const TIMEOUT: Duration = Duration::from_secs(300);
/// Episodes of the CI run: each is a random 10×10 map, about 10 s of sim time.
const EPISODES: usize = 6;

fn show(out: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status, out.stdout, out.stderr
    )
}

/// A model-trained options policy (`q_trainer train --task task3`, 2 000 episodes, seed 1).
fn model_policy(dir: &Path) -> std::path::PathBuf {
    let out = dir.join("model.policy");
    let o = run(
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "task3",
            "--grid",
            "10",
            "--episodes",
            "2000",
            "--seed",
            "1",
            "--out",
            out.to_str().unwrap_or_default(),
        ],
        domains::ONLINE_TASK3_REFUSED,
        &[],
        TIMEOUT,
    );
    assert!(o.success(), "{}", show(&o));
    out
}

/// `learn.sh --task task3 --init init --episodes EPISODES --seed 1` into `out` and `log`.
fn learn(init: &Path, out: &Path, log: &Path, domain: u16) -> Output {
    let script = root().join("launch_scripts/learn.sh");
    let episodes = EPISODES.to_string();
    run(
        Path::new("bash"),
        &[
            script.to_str().unwrap_or_default(),
            "--task",
            "task3",
            "--init",
            init.to_str().unwrap_or_default(),
            "--episodes",
            &episodes,
            "--seed",
            "1",
            "--episode-log",
            log.to_str().unwrap_or_default(),
            "--out",
            out.to_str().unwrap_or_default(),
        ],
        domain,
        &[("PIONEER_NO_BUILD", "1")],
        TIMEOUT,
    )
}

/// The number before `word` in the trainer's summary line.
fn summary_count(stderr: &str, word: &str) -> usize {
    let line = stderr
        .lines()
        .find(|l| l.contains("trained task 3 (options) online"))
        .unwrap_or_else(|| panic!("no summary line in\n{stderr}"));
    let before = line
        .split(word)
        .next()
        .and_then(|s| s.split_whitespace().last())
        .unwrap_or_default();
    before
        .trim_end_matches(',')
        .parse()
        .unwrap_or_else(|_| panic!("no count before {word} in {line}"))
}

#[test]
fn task3_fine_tuned_online_on_random_maps_is_the_same_for_the_same_seed_and_drives_the_executor() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = model_policy(dir.path());
    let (a, b) = (dir.path().join("a.policy"), dir.path().join("b.policy"));
    let (log_a, log_b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    let run_a = learn(&model, &a, &log_a, domains::ONLINE_TASK3_A);
    assert!(run_a.success(), "{}", show(&run_a));
    let err = &run_a.stderr;
    // One new arena per episode, put into the sim by /sim/set_pose, odometry re-seeded.
    let arenas = err.matches("in a new 10×10 arena").count();
    assert_eq!(arenas, EPISODES, "{err}");
    assert_eq!(
        err.matches("/odometry/set_pose: estimate at").count(),
        EPISODES
    );
    // The sim never stepped on without the trainer's answer (every decision in lockstep).
    assert!(!err.contains("stepping on without it"), "{err}");
    assert_eq!(summary_count(err, "episodes"), EPISODES, "{err}");
    let decisions = summary_count(err, "option decisions");
    let rows = std::fs::read_to_string(&log_a).expect("episode log");
    assert_eq!(rows.lines().count(), EPISODES + 1, "{rows}");

    // The file: an options policy learnt online, whose values moved only where the
    // executor took a decision (each decision updates one (state, option) entry).
    let online = Policy::load(&a).expect("the online policy loads");
    let init = Policy::load(&model).expect("the model policy");
    assert_eq!(online.header.task, Task::Task3Options);
    assert_eq!(online.header.training.mode, "online");
    assert_eq!(online.header.training.episodes, EPISODES as u64);
    assert_eq!(online.header.training.q_updates, decisions as u64);
    let changed = online
        .q()
        .iter()
        .zip(init.q())
        .filter(|(x, y)| x != y)
        .count();
    assert!(decisions > 0, "no hit point in {EPISODES} episodes:\n{err}");
    assert!(
        changed >= 1 && changed <= decisions,
        "{changed} entries moved for {decisions} decisions"
    );

    // Same seed, same run: the same values, the same episodes (each one's return, i.e.
    // path length, and its end), whatever else the machine runs.
    let run_b = learn(&model, &b, &log_b, domains::ONLINE_TASK3_B);
    assert!(run_b.success(), "{}", show(&run_b));
    let again = Policy::load(&b).expect("the second run's policy");
    assert_eq!(again.q(), online.q(), "same seed, same values");
    let returns = |csv: &Path| -> Vec<String> {
        std::fs::read_to_string(csv)
            .expect("episode log")
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap_or_default().to_owned())
            .collect()
    };
    assert_eq!(returns(&log_a), returns(&log_b));
    let ends = |log: &str| -> Vec<String> {
        log.lines()
            .filter(|l| {
                l.starts_with("[q_trainer]") && (l.ends_with("reached") || l.contains("failed:"))
            })
            .map(|l| l.rsplit("]: ").next().unwrap_or_default().to_owned())
            .collect()
    };
    assert_eq!(ends(err).len(), EPISODES, "{err}");
    assert_eq!(ends(err), ends(&run_b.stderr));
    // No sonar firing given up on: every decision had its ranges.
    for log in [err, &run_b.stderr] {
        assert!(!log.contains("did not all come"), "{log}");
    }

    // policy_executor runs the file unchanged, through DDS, on a map it was not trained on.
    let eval = dir.path().join("eval");
    let o = run(
        &bin("executor_eval"),
        &[
            "--policy",
            a.to_str().unwrap_or_default(),
            "--maps",
            "1",
            "--goals",
            "2",
            "--occupancy",
            "0.15",
            "--seed",
            "1",
            "--out",
            eval.to_str().unwrap_or_default(),
        ],
        domains::ONLINE_TASK3_EXECUTOR,
        &[],
        TIMEOUT,
    );
    assert!(o.success(), "{}", show(&o));
    let all = format!("{}{}", o.stdout, o.stderr);
    assert!(all.contains("2/2 reached"), "{all}");
}

#[test]
fn a_task3_init_of_another_task_is_refused_in_one_line_before_any_dds_traffic() {
    let dir = tempfile::tempdir().expect("tmp");
    let task1 = train_task1(dir.path());
    let out = dir.path().join("x.policy");
    let o = run(
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "task3",
            "--online",
            "--init",
            task1.to_str().unwrap_or_default(),
            "--out",
            out.to_str().unwrap_or_default(),
        ],
        domains::ONLINE_TASK3_REFUSED,
        &[],
        Duration::from_secs(30),
    );
    assert_eq!(o.status.and_then(|s| s.code()), Some(1), "{}", show(&o));
    let lines: Vec<&str> = o.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{}", o.stderr);
    assert!(
        lines[0].contains("--init")
            && lines[0].contains("is for task1")
            && lines[0].contains("task3-options"),
        "{}",
        lines[0]
    );
    assert!(!out.exists());
}
