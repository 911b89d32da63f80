//! The arm learnt online through DDS (issue 14): `sim` (arm_enabled, `arm_lockstep`,
//! `real_time_factor 0`) and `q_trainer train --task arm --online` as separate processes.
//!
//! In lockstep nothing is lost or reordered and the sim's arm steps as the model does, so
//! the weights learnt through `/arm/joint_states`, `/arm/target`, `/arm/contact` and
//! `/arm/joint_velocity_cmd` must be the ones the arm model learns (`arm::train_with`) from
//! the same object placements (an `ArmEnv` with the sim's `object_seed`), bit for bit. A
//! decision taken a tick off, a reward scored from another gap or an episode started or
//! ended on the wrong message would change them. The policy file is then run unchanged by
//! `policy_executor` (arm mode) and wins as in process.
//!
//! Each test has its own ROS_DOMAIN_ID.

use std::path::Path;
use std::time::Duration;

use arm::{ArmEnv, ArmParams, ArmPolicy, Goal, Learner};
use pioneer_tests::{Output, bin, domains, params_file, run};
use q_trainer::arm_task::arm_train_config;

/// Generous: the nodes of parallel tests share 2 cores.
const TIMEOUT: Duration = Duration::from_secs(240);

fn show(out: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status, out.stdout, out.stderr
    )
}

fn arm_params() -> ArmParams {
    ArmParams::from_file(Path::new(&params_file("arm"))).expect("params/arm.yaml")
}

/// `q_trainer train --task arm --online` with `extra` flags, to completion.
fn train_online(
    goal: &str,
    episodes: u32,
    seed: u64,
    out: &Path,
    extra: &[&str],
    domain: u16,
) -> Output {
    let episodes = episodes.to_string();
    let seed = seed.to_string();
    let out = out.to_string_lossy();
    let mut args = vec![
        "train",
        "--task",
        "arm",
        "--goal",
        goal,
        "--online",
        "--episodes",
        &episodes,
        "--seed",
        &seed,
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    let arm_file = params_file("arm");
    args.extend(["--arm-params", &arm_file]);
    run(&bin("q_trainer"), &args, domain, &[], TIMEOUT)
}

/// What the arm model learns from `learner` on the sim's placements (`object_seed` of
/// params/arm.yaml, as the sim draws them: one placement at start, then one per reset).
fn model_policy(learner: Learner) -> ArmPolicy {
    let params = arm_params();
    let env = ArmEnv::new(params.clone(), learner.config().env, params.object_seed)
        .expect("the arm model");
    arm::train_with(env, learner, |_| {})
        .expect("model training")
        .policy
}

fn assert_same_policy(online: &ArmPolicy, model: &ArmPolicy) {
    assert_eq!(
        online.training().mode.as_deref(),
        Some("online"),
        "the file says where it learned"
    );
    let online = online.clone().with_training_mode(None);
    assert_eq!(
        online.training(),
        model.training(),
        "the same episodes and decisions"
    );
    assert!(
        online.to_json() == model.to_json(),
        "the weights learnt through DDS differ from the model's on the same placements"
    );
}

#[test]
fn the_arm_learnt_through_dds_is_the_arm_learnt_in_the_model_weight_for_weight() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("arm_online.policy");
    let log = dir.path().join("arm_online.csv");
    let log_text = log.to_string_lossy().into_owned();
    let (episodes, seed) = (120, 3);
    let sim = pioneer_tests::arm_sim(domains::ONLINE_ARM, true, "0.0");
    let trained = train_online(
        "any",
        episodes,
        seed,
        &out,
        &["--episode-log", &log_text],
        domains::ONLINE_ARM,
    );
    assert!(
        trained.success(),
        "online arm training failed: {}\n--- sim stderr\n{}",
        show(&trained),
        sim.stderr()
    );
    assert!(
        trained.stderr.contains("trained arm (any) online"),
        "{}",
        trained.stderr
    );
    drop(sim);
    let online = ArmPolicy::load(&out).expect("the online policy file");
    let config = arm_train_config(Goal::Any, Some(episodes));
    let model = model_policy(Learner::new(&arm_params(), &config, seed).expect("learner"));
    assert_same_policy(&online, &model);
    assert_eq!(online.training().episodes, episodes);
    // One row per episode, in order, as the model's episodes end.
    let rows = q_trainer::episode_log::read_episode_log(&log).expect("the episode log");
    assert_eq!(rows.len(), episodes as usize);
    assert!(rows.iter().enumerate().all(|(i, r)| r.episode == i as u64));
}

#[test]
fn an_arm_policy_fine_tuned_online_with_init_is_the_models_fine_tuning_and_the_executor_runs_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let init = dir.path().join("arm_model.policy");
    let out = dir.path().join("arm_tuned.policy");
    let params = arm_params();
    // A model-trained start: 3 000 episodes in process (about a second).
    let init_config = arm_train_config(Goal::Any, Some(3000));
    let start = arm::train(&params, &init_config, 11, |_| {}).expect("model training");
    start.policy.save(&init).expect("write the --init policy");
    let (episodes, seed) = (60, 4);
    let domain = domains::ONLINE_ARM_INIT;
    let sim = pioneer_tests::arm_sim(domain, true, "0.0");
    let init_text = init.to_string_lossy().into_owned();
    let trained = train_online("any", episodes, seed, &out, &["--init", &init_text], domain);
    assert!(
        trained.success(),
        "online fine-tuning failed: {}\n--- sim stderr\n{}",
        show(&trained),
        sim.stderr()
    );
    drop(sim);
    let tuned = ArmPolicy::load(&out).expect("the fine-tuned policy file");
    let config = arm_train_config(Goal::Any, Some(episodes));
    let learner = Learner::from_policy(&start.policy, &params, &config, seed).expect("learner");
    assert_same_policy(&tuned, &model_policy(learner));
    // It went on from the start's weights: far ahead of the same 60 episodes from zero.
    let scratch = model_policy(Learner::new(&params, &config, seed).expect("learner"));
    let accuracy = |p: &ArmPolicy| {
        arm::evaluate(p, 100, params.object_seed)
            .expect("evaluate")
            .accuracy
    };
    let (tuned_acc, scratch_acc) = (accuracy(&tuned), accuracy(&scratch));
    println!("fine-tuned {tuned_acc:.2}, from zero {scratch_acc:.2} (100 episodes in process)");
    assert!(
        tuned_acc >= scratch_acc + 0.3,
        "fine-tuned {tuned_acc}, the same episodes from zero {scratch_acc}"
    );

    // policy_executor runs the file unchanged, winning as the same policy does in process.
    let sim = pioneer_tests::arm_sim(domain, true, "0.0");
    let executed = pioneer_tests::arm_executor(&out, "any", 10, domain, TIMEOUT);
    assert!(
        executed.success(),
        "policy_executor (arm mode) failed: {}\n--- sim stderr\n{}",
        show(&executed),
        sim.stderr()
    );
    let dds = executed.json();
    let in_process = arm::evaluate(&tuned, 10, params.object_seed).expect("evaluate");
    assert_eq!(
        dds["wins"].as_u64(),
        Some(u64::from(in_process.wins)),
        "{dds}"
    );
    assert_eq!(
        dds["mean_steps"].as_f64(),
        Some(in_process.mean_steps),
        "the same decisions, episode for episode: {dds}"
    );
}

#[test]
fn an_init_policy_for_another_goal_is_refused_with_the_reason_and_nothing_is_written() {
    let dir = tempfile::tempdir().expect("temp dir");
    let init = dir.path().join("arm_any.policy");
    let out = dir.path().join("never.policy");
    let config = arm_train_config(Goal::Any, Some(20));
    arm::train(&arm_params(), &config, 1, |_| {})
        .expect("model training")
        .policy
        .save(&init)
        .expect("write");
    let init_text = init.to_string_lossy().into_owned();
    let refused = train_online(
        "gripper",
        10,
        1,
        &out,
        &["--init", &init_text],
        domains::ONLINE_ARM_INIT_REFUSED,
    );
    assert_eq!(
        refused.status.and_then(|s| s.code()),
        Some(1),
        "{}",
        show(&refused)
    );
    let line = refused
        .stderr
        .lines()
        .find(|l| l.contains("error"))
        .unwrap_or_default();
    assert!(
        line.contains("--init") && line.contains(&*init_text) && line.contains("goal"),
        "the refusal names the flag, the file and what differs: {}",
        show(&refused)
    );
    assert!(!out.exists(), "a refused run wrote a policy");
}
