//! Policy determinism, the policy file, the executor loop on wire types, and learning quality
//! with fixed seeds (accuracy = wins / episodes from the first evaluation episode).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns panic on purpose

use arm::env::Outcome;
use arm::policy::evaluate_outcomes;
use arm::{
    ArmParams, ArmPolicy, ArmSim, Contact, Goal, PolicyRunner, TrainConfig, evaluate, train,
};
use msgs::Time;

/// Seed of the small training runs of these tests.
const TEST_SEED: u64 = 77;
/// Evaluation placements, different from training.
const EVAL_SEED: u64 = 141;

fn small_config(goal: Goal, episodes: u32) -> TrainConfig {
    let mut c = TrainConfig::new(goal);
    c.episodes = episodes;
    c.epsilon_decay_episodes = episodes * 2 / 3;
    c
}

#[test]
fn same_seed_same_policy_other_seed_other_policy() {
    let p = ArmParams::default();
    let c = small_config(Goal::Gripper, 200);
    let a = train(&p, &c, TEST_SEED, |_| {}).unwrap();
    let b = train(&p, &c, TEST_SEED, |_| {}).unwrap();
    assert_eq!(a.policy, b.policy);
    assert_eq!(a.policy.to_json(), b.policy.to_json(), "file bytes too");
    assert_eq!(a.wins, b.wins);
    let other = train(&p, &c, TEST_SEED + 1, |_| {}).unwrap();
    assert_ne!(a.policy, other.policy);
}

#[test]
fn progress_is_reported_every_episode() {
    let p = ArmParams::default();
    let c = small_config(Goal::Any, 50);
    let mut seen = Vec::new();
    train(&p, &c, TEST_SEED, |pr| seen.push((pr.episode, pr.epsilon))).unwrap();
    assert_eq!(seen.len(), 50);
    assert_eq!(seen[0], (0, c.epsilon_start));
    assert!(seen.windows(2).all(|w| w[1].1 <= w[0].1), "ε never rises");
}

fn trained_small() -> ArmPolicy {
    train(
        &ArmParams::default(),
        &small_config(Goal::Any, 100),
        TEST_SEED,
        |_| {},
    )
    .unwrap()
    .policy
}

#[test]
fn policy_file_round_trip() {
    let policy = trained_small();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("arm.json");
    policy.save(&path).unwrap();
    let back = ArmPolicy::load(&path).unwrap();
    assert_eq!(back, policy);
    assert_eq!(
        evaluate(&back, 10, EVAL_SEED).unwrap(),
        evaluate(&policy, 10, EVAL_SEED).unwrap()
    );
    back.check_matches(&ArmParams::default(), Some(Goal::Any))
        .unwrap();
}

#[test]
fn truncated_file_is_refused_as_truncated() {
    let json = trained_small().to_json();
    for cut in [json.len() / 2, json.len() - 1, 10] {
        let e = ArmPolicy::from_json(&json[..cut], "p.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.json") && e.contains("truncated"), "{e}");
    }
    let e = ArmPolicy::from_json("", "p.json").unwrap_err().to_string();
    assert!(e.contains("truncated"), "{e}");
}

#[test]
fn mismatched_files_are_refused_with_the_reason() {
    let policy = trained_small();
    let mut v: serde_json::Value = serde_json::from_str(&policy.to_json()).unwrap();
    let refuse = |v: &serde_json::Value| {
        ArmPolicy::from_json(&v.to_string(), "p.json")
            .unwrap_err()
            .to_string()
    };

    let mut w = v.clone();
    w["format_version"] = 2.into();
    assert!(refuse(&w).contains("format version"), "{}", refuse(&w));

    let mut w = v.clone();
    w["task"] = "task3".into();
    assert!(refuse(&w).contains("task is \"task3\""), "{}", refuse(&w));

    let mut w = v.clone();
    w["format"] = "something-else".into();
    assert!(refuse(&w).contains("format is"), "{}", refuse(&w));

    let mut w = v.clone();
    w["arm_params"]["forearm_length_m"] = 0.5.into();
    assert!(refuse(&w).contains("fingerprint"), "{}", refuse(&w));

    let mut w = v.clone();
    w["weights"]["len"] = 12.into();
    assert!(
        refuse(&w).contains("weights for a tiling"),
        "{}",
        refuse(&w)
    );

    // an edited weight breaks the checksum; cut weight data is named as such
    let data = v["weights"]["data"].as_str().unwrap().to_owned();
    let edited = if data.starts_with('A') { "B" } else { "A" }.to_owned() + &data[1..];
    let mut w = v.clone();
    w["weights"]["data"] = edited.into();
    assert!(refuse(&w).contains("checksum"), "{}", refuse(&w));
    v["weights"]["data"] = data[..data.len() - 5].into();
    assert!(refuse(&v).contains("base64"), "{}", refuse(&v));

    // a valid file for another arm or goal is refused by the executor's check
    let other_arm = ArmParams {
        upper_arm_length_m: 0.4,
        ..ArmParams::default()
    };
    let e = policy
        .check_matches(&other_arm, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("upper_arm_length_m"), "{e}");
    let e = policy
        .check_matches(&ArmParams::default(), Some(Goal::Gripper))
        .unwrap_err()
        .to_string();
    assert!(e.contains("goal any") && e.contains("goal gripper"), "{e}");
}

/// Runs `episodes` episodes the way the nodes will: the sim publishes JointState and
/// PointStamped, the executor's runner answers with a Float64MultiArray once per action
/// period, the sim integrates it in `substeps` ticks and reports its contact string.
fn run_over_wire_types(policy: &ArmPolicy, episodes: u32, seed: u64) -> Vec<(Outcome, u32)> {
    let env = policy.env_config();
    let mut sim = ArmSim::new(policy.arm_params().clone(), seed).unwrap();
    let mut runner = PolicyRunner::new(policy.clone());
    let tick_s = env.action_period_s / f64::from(env.substeps);
    let mut outcomes = Vec::new();
    for _ in 0..episodes {
        sim.reset(); // /sim/reset
        runner.reset();
        let mut t_s = 0.0;
        let mut outcome = Outcome::Timeout;
        let mut steps = 0;
        while steps < env.max_steps {
            let stamp = Time::from_secs_f64(t_s);
            let cmd = runner
                .decide_msgs(&sim.joint_state_msg(stamp), &sim.target_msg(stamp))
                .unwrap();
            sim.apply_velocity_msg(&cmd).unwrap();
            for _ in 0..env.substeps {
                sim.step(tick_s);
                t_s += tick_s;
                if sim.contact() != Contact::None {
                    break;
                }
            }
            steps += 1;
            let contact: Contact = sim.contact_msg().data.parse().unwrap();
            let o = Outcome::of_contact(contact, env.goal);
            if o != Outcome::Running {
                outcome = o;
                break;
            }
        }
        outcomes.push((outcome, steps));
    }
    outcomes
}

#[test]
fn the_executor_loop_on_wire_types_matches_the_env() {
    let policy = train(
        &ArmParams::default(),
        &small_config(Goal::Gripper, 300),
        TEST_SEED,
        |_| {},
    )
    .unwrap()
    .policy;
    let env_outcomes = evaluate_outcomes(&policy, 30, EVAL_SEED).unwrap();
    assert_eq!(run_over_wire_types(&policy, 30, EVAL_SEED), env_outcomes);
    assert_eq!(
        arm::nodeloop::run_node_loop(&policy, 30, EVAL_SEED, 0).unwrap(),
        env_outcomes
    );
}

fn learns(goal: Goal, bar: f64) {
    let result = train(
        &ArmParams::default(),
        &TrainConfig::new(goal),
        TEST_SEED,
        |_| {},
    )
    .unwrap();
    let report = evaluate(&result.policy, 100, EVAL_SEED).unwrap();
    assert!(report.accuracy >= bar, "{report:?}");
    let json = report.design_json();
    assert_eq!(json["episodes"], 100);
    assert_eq!(json["success_rate"], report.accuracy);
    assert!(json["path_length_ratio"].is_null());
}

#[test]
fn any_part_reaches_98_percent_with_the_default_config() {
    learns(Goal::Any, 0.98);
}

#[test]
fn gripper_only_reaches_95_percent_with_the_default_config() {
    learns(Goal::Gripper, 0.95);
}
