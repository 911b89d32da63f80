//! The node set's loop, in process: `sim` ticks the arm, publishes `/arm/joint_states`,
//! `/arm/target`, `/arm/contact`; `policy_executor` (arm mode) decides once per action period
//! from the latest messages and publishes `/arm/joint_velocity_cmd`, which reaches the sim
//! `latency_ticks` ticks later. With no latency this is exactly [`crate::evaluate`]; with
//! latency it shows how much a DDS hop may cost before running the real processes.

use std::collections::VecDeque;

use msgs::Time;

use crate::ArmError;
use crate::contact::Contact;
use crate::env::Outcome;
use crate::policy::{ArmPolicy, PolicyRunner};
use crate::sim::ArmSim;

/// Runs `episodes` episodes (object placements from `seed`, as `evaluate` draws them) and
/// returns each outcome with its number of decisions.
pub fn run_node_loop(
    policy: &ArmPolicy,
    episodes: u32,
    seed: u64,
    latency_ticks: u32,
) -> Result<Vec<(Outcome, u32)>, ArmError> {
    let env = *policy.env_config();
    let mut sim = ArmSim::new(policy.arm_params().clone(), seed)?;
    let mut runner = PolicyRunner::new(policy.clone());
    let tick_s = env.action_period_s / f64::from(env.substeps);
    let mut outcomes = Vec::with_capacity(episodes as usize);
    for _ in 0..episodes {
        sim.reset(); // /sim/reset
        runner.reset();
        let mut pending = VecDeque::new();
        let mut tick: u64 = 0;
        let mut decisions = 0;
        let outcome = loop {
            if tick.is_multiple_of(u64::from(env.substeps)) {
                if decisions == env.max_steps {
                    break Outcome::Timeout;
                }
                let stamp = Time::from_secs_f64(tick as f64 * tick_s);
                let cmd =
                    runner.decide_msgs(&sim.joint_state_msg(stamp), &sim.target_msg(stamp))?;
                decisions += 1;
                pending.push_back((tick + u64::from(latency_ticks), cmd));
            }
            while pending.front().is_some_and(|(at, _)| *at <= tick) {
                if let Some((_, cmd)) = pending.pop_front() {
                    sim.apply_velocity_msg(&cmd)?;
                }
            }
            sim.step(tick_s);
            tick += 1;
            let contact: Contact = sim.contact_msg().data.parse()?;
            let o = Outcome::of_contact(contact, env.goal);
            if o != Outcome::Running {
                break o;
            }
        };
        outcomes.push((outcome, decisions));
    }
    Ok(outcomes)
}
