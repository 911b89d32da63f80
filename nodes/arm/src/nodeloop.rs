//! The node set's loop, in process: the sim's arm ([`ArmTicker`], the code the DDS sim node
//! runs) ticks, gives `/arm/joint_states`, `/arm/target`, `/arm/contact`; `policy_executor`
//! (arm mode) decides once per action period from the latest messages and its
//! `/arm/joint_velocity_cmd` is put in force `latency_ticks` ticks after the joint states it
//! answers (0: at the next tick, as the DDS sim in `arm_lockstep`). With no latency this is
//! exactly [`crate::evaluate`]; with latency it shows how much a DDS hop may cost before
//! running the real processes. No command timeout (the node's `arm_command_timeout_s` 0).

use std::collections::VecDeque;

use crate::ArmError;
use crate::contact::Contact;
use crate::env::Outcome;
use crate::policy::{ArmPolicy, PolicyRunner};
use crate::sim::ArmSim;
use crate::ticker::ArmTicker;

/// Runs `episodes` episodes (object placements from `seed`, as `evaluate` draws them) and
/// returns each outcome with its number of decisions.
pub fn run_node_loop(
    policy: &ArmPolicy,
    episodes: u32,
    seed: u64,
    latency_ticks: u32,
) -> Result<Vec<(Outcome, u32)>, ArmError> {
    let env = *policy.env_config();
    let sim = ArmSim::new(policy.arm_params().clone(), seed)?;
    let tick_ns = (env.action_period_s / f64::from(env.substeps) * 1e9).round() as i64;
    let mut arm = ArmTicker::new(sim, tick_ns, 0.0, 0);
    let mut runner = PolicyRunner::new(policy.clone());
    let mut outcomes = Vec::with_capacity(episodes as usize);
    let mut now_ns = 0;
    for _ in 0..episodes {
        arm.request_reset(); // /sim/reset: the next tick resets instead of stepping
        runner.reset();
        // (tick at which it is put in force, command)
        let mut pending = VecDeque::new();
        let mut tick: u64 = 0;
        let mut decisions = 0;
        let outcome = loop {
            now_ns += tick_ns;
            let Some(stamp) = arm.due(now_ns) else {
                continue;
            };
            while pending.front().is_some_and(|(at, _)| *at <= tick) {
                if let Some((_, cmd)) = pending.pop_front() {
                    arm.apply(&cmd, stamp)?;
                }
            }
            let t = arm.finish(stamp);
            if !t.reset {
                let contact: Contact = t.contact.data.parse()?;
                let o = Outcome::of_contact(contact, env.goal);
                if o != Outcome::Running {
                    break o;
                }
            }
            // Ticks since the reset: one decision per action period, on this tick's joint
            // states and the target.
            if tick.is_multiple_of(u64::from(env.substeps)) {
                if decisions == env.max_steps {
                    break Outcome::Timeout;
                }
                let target = arm.sim().target_msg(stamp);
                let cmd = runner.decide_msgs(&t.joint_states, &target)?;
                decisions += 1;
                pending.push_back((tick + 1 + u64::from(latency_ticks), cmd));
            }
            tick += 1;
        };
        outcomes.push((outcome, decisions));
    }
    Ok(outcomes)
}
