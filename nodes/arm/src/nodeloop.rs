//! The node set's loop, in process: the sim's arm ([`ArmTicker`], the code the DDS sim node
//! runs) ticks and gives `/arm/target` (after a reset), `/arm/contact` and
//! `/arm/joint_states`, in that order; they go to an [`EpisodeRunner`] (the state machine
//! `policy_executor`'s arm mode and `q_trainer train --task arm --online` run through DDS),
//! whose `/arm/joint_velocity_cmd` answer is put in force `latency_ticks` ticks after the
//! joint states it answers (0: at the next tick, as the DDS sim in `arm_lockstep`) and whose
//! `/sim/reset` resets the arm at the next tick. With no latency this is exactly
//! [`crate::evaluate`] for the greedy policy and [`crate::train_with`] for a
//! [`crate::LearningDecider`]; with latency it shows what a DDS hop may cost before running
//! the real processes. No command timeout (the node's `arm_command_timeout_s` 0).

use std::collections::VecDeque;

use crate::ArmError;
use crate::env::{EnvConfig, Outcome};
use crate::episodes::{Decider, EpisodeRunner};
use crate::params::ArmParams;
use crate::policy::{ArmPolicy, PolicyRunner};
use crate::sim::{ArmSim, positions_from_joint_state};
use crate::ticker::ArmTicker;

/// Runs `episodes` episodes of the greedy `policy` (object placements from `seed`, as
/// `evaluate` draws them) and returns each outcome with its number of decisions.
pub fn run_node_loop(
    policy: &ArmPolicy,
    episodes: u32,
    seed: u64,
    latency_ticks: u32,
) -> Result<Vec<(Outcome, u32)>, ArmError> {
    let env = *policy.env_config();
    let runner = PolicyRunner::new(policy.clone());
    let params = policy.arm_params().clone();
    run_decider_loop(runner, &env, params, episodes, seed, latency_ticks).map(|(_, o)| o)
}

/// Runs `episodes` episodes (at least 1) of `env` decided by `decider` on the arm of
/// `params` (object placements from `object_seed`, as a sim with that `object_seed` draws
/// them); returns the decider and each outcome with its number of decisions.
pub fn run_decider_loop<D: Decider>(
    decider: D,
    env: &EnvConfig,
    params: ArmParams,
    episodes: u32,
    object_seed: u64,
    latency_ticks: u32,
) -> Result<(D, Vec<(Outcome, u32)>), ArmError> {
    let sim = ArmSim::new(params, object_seed)?;
    let tick_ns = (env.action_period_s / f64::from(env.substeps) * 1e9).round() as i64;
    let mut arm = ArmTicker::new(sim, tick_ns, 0.0, 0);
    let mut runner = EpisodeRunner::new(decider, env, episodes.max(1));
    // The sim publishes its first target when it starts.
    let c = arm.sim().object().centroid_m();
    runner.on_target(0, [c.x, c.y, c.z]);
    // (tick at which it is put in force, command)
    let mut pending = VecDeque::new();
    let mut now_ns = 0;
    let mut tick: u64 = 0;
    while !runner.done() {
        now_ns += tick_ns;
        let Some(stamp) = arm.due(now_ns) else {
            continue;
        };
        while pending.front().is_some_and(|(at, _)| *at <= tick) {
            if let Some((_, cmd)) = pending.pop_front() {
                arm.apply(&crate::sim::velocity_msg(cmd), stamp)?;
            }
        }
        let t = arm.finish(stamp);
        let mut replies = Vec::with_capacity(3);
        if let Some(target) = &t.target {
            let p = target.point;
            replies.push(runner.on_target(stamp.to_nanos(), [p.x, p.y, p.z]));
        }
        replies.push(runner.on_contact(t.contact.data.parse()?)?);
        if !runner.done() {
            let q = positions_from_joint_state(&t.joint_states)?;
            replies.push(runner.on_joint_states(stamp.to_nanos(), q)?);
        }
        for reply in replies {
            if reply.reset {
                arm.request_reset();
            }
            if let Some(cmd) = reply.command {
                pending.push_back((tick + 1 + u64::from(latency_ticks), cmd));
            }
        }
        tick += 1;
    }
    Ok(runner.into_parts())
}
