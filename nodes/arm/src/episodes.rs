//! The arm's episodes as the executor runs them against the sim's arm, without DDS: the one
//! state machine behind `policy_executor`'s arm mode, `q_trainer train --task arm --online`
//! (both through DDS) and [`crate::nodeloop`] (in process, on [`crate::ticker::ArmTicker`]).
//!
//! - A run starts an episode with a reset request (`/sim/reset`) as soon as the arm is
//!   heard; the episode starts with the first `/arm/target` stamped after the newest sim
//!   time seen when the reset was asked for (no target of an earlier episode, which a late
//!   joiner may get, can start it).
//! - Every `/arm/joint_states` is answered with exactly one command (the sim's
//!   `arm_lockstep` counts on it): zeros between episodes; at a decision time the
//!   [`Decider`]'s velocities; else the command in force. The first decision is on the
//!   first states at or after the target's stamp (the arm upright and still until then),
//!   and the decision clock starts there: one decision every `action_period_s` of sim time.
//! - An episode ends on the first `/arm/contact` other than `none` after the sim's `none` of
//!   this episode (contacts of the last one may still be in flight) under the goal
//!   ([`Outcome::of_contact`]), or when a decision is due after `max_steps` decisions
//!   (timeout). Then the next reset is asked for, until the run's episodes are done.
//!
//! Each input returns a [`Reply`]: what to send, announce or ask for.

use crate::ArmError;
use crate::contact::Contact;
use crate::env::{EnvConfig, Goal, Outcome};
use crate::policy::PolicyRunner;

/// What chooses the arm's joint velocities once per `action_period_s`: the greedy policy
/// ([`PolicyRunner`], the executor) or a learner (`q_trainer train --task arm --online`).
pub trait Decider {
    /// A decision on the tick's joint angles [rad] and the object's centroid [m]; `first`
    /// at an episode's start. Returns the joint velocities [rad/s] to hold until the next.
    fn decide(
        &mut self,
        first: bool,
        joint_positions_rad: [f64; 3],
        object_position_m: [f64; 3],
    ) -> Result<[f64; 3], ArmError>;

    /// The episode ended (a touch, a ground contact or the timeout) after `decisions`.
    fn episode_ended(&mut self, outcome: Outcome, decisions: u32) -> Result<(), ArmError>;
}

impl Decider for PolicyRunner {
    fn decide(
        &mut self,
        first: bool,
        joint_positions_rad: [f64; 3],
        object_position_m: [f64; 3],
    ) -> Result<[f64; 3], ArmError> {
        if first {
            self.reset();
        }
        Ok(PolicyRunner::decide(
            self,
            joint_positions_rad,
            object_position_m,
        ))
    }

    fn episode_ended(&mut self, _: Outcome, _: u32) -> Result<(), ArmError> {
        Ok(())
    }
}

/// What one input asks of the node.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reply {
    /// `/arm/joint_velocity_cmd` to publish [rad/s] (the answer to a joint state).
    pub command: Option<[f64; 3]>,
    /// `/executor/status` to announce (`driving`, `reached`, `failed: …`).
    pub status: Option<&'static str>,
    /// Call `/sim/reset`.
    pub reset: bool,
    /// An episode ended: its outcome and its number of decisions.
    pub ended: Option<(Outcome, u32)>,
}

struct Episode {
    start_ns: i64,
    next_decision_ns: i64,
    decisions: u32,
    /// The sim's `none` of this episode has been seen: contacts count from here on.
    armed: bool,
    held_radps: [f64; 3],
}

/// Where the run is.
enum Phase {
    /// Not started (the arm not heard yet) or done.
    Idle,
    /// `/sim/reset` asked for; waiting for a target stamped after `after_ns`.
    Resetting {
        after_ns: i64,
    },
    Episode(Episode),
}

/// A run of episodes, fed the sim's arm messages.
pub struct EpisodeRunner<D> {
    decider: D,
    goal: Goal,
    period_ns: i64,
    half_tick_ns: i64,
    max_steps: u32,
    episodes: u32,
    /// The newest target: stamp [ns of sim time] and centroid [m].
    target: Option<(i64, [f64; 3])>,
    /// Newest `/arm/joint_states` stamp [ns of sim time].
    sim_now_ns: i64,
    phase: Phase,
    outcomes: Vec<(Outcome, u32)>,
}

impl<D: Decider> EpisodeRunner<D> {
    /// `episodes` episodes (0: until stopped) of `env`'s settings, decided by `decider`.
    pub fn new(decider: D, env: &EnvConfig, episodes: u32) -> EpisodeRunner<D> {
        let period_ns = (env.action_period_s * 1e9).round() as i64;
        EpisodeRunner {
            decider,
            goal: env.goal,
            period_ns,
            half_tick_ns: period_ns / i64::from(env.substeps.max(1)) / 2,
            max_steps: env.max_steps,
            episodes,
            target: None,
            sim_now_ns: i64::MIN,
            phase: Phase::Idle,
            outcomes: Vec::new(),
        }
    }

    /// Episodes the run has (0: until stopped).
    pub fn episodes(&self) -> u32 {
        self.episodes
    }

    /// All the run's episodes have ended.
    pub fn done(&self) -> bool {
        self.episodes > 0 && self.outcomes.len() >= self.episodes as usize
    }

    /// A reset has been asked for and its target has not come yet.
    pub fn resetting(&self) -> bool {
        matches!(self.phase, Phase::Resetting { .. })
    }

    /// The outcome and decisions of every episode ended so far, in order.
    pub fn outcomes(&self) -> &[(Outcome, u32)] {
        &self.outcomes
    }

    /// The run's end: the decider and every outcome.
    pub fn into_parts(self) -> (D, Vec<(Outcome, u32)>) {
        (self.decider, self.outcomes)
    }

    /// Decisions of the episode under way, if one is.
    pub fn decisions(&self) -> Option<u32> {
        match &self.phase {
            Phase::Episode(ep) => Some(ep.decisions),
            _ => None,
        }
    }

    fn ask_reset(&mut self, reply: &mut Reply) {
        reply.reset = true;
        self.phase = Phase::Resetting {
            after_ns: self.sim_now_ns,
        };
    }

    /// An `/arm/target` stamped `stamp_ns` [ns of sim time] at `centroid_m` [m]: one newer
    /// than the reset request starts an episode.
    pub fn on_target(&mut self, stamp_ns: i64, centroid_m: [f64; 3]) -> Reply {
        let mut reply = Reply::default();
        if self.target.is_some_and(|(old, _)| old > stamp_ns) {
            return reply; // older than the one in use
        }
        self.target = Some((stamp_ns, centroid_m));
        if let Phase::Resetting { after_ns } = self.phase
            && stamp_ns > after_ns
        {
            self.phase = Phase::Episode(Episode {
                start_ns: stamp_ns,
                next_decision_ns: stamp_ns,
                decisions: 0,
                armed: false,
                held_radps: [0.0; 3],
            });
            reply.status = Some("driving");
        }
        reply
    }

    /// An `/arm/contact`.
    pub fn on_contact(&mut self, contact: Contact) -> Result<Reply, ArmError> {
        let mut reply = Reply::default();
        let Phase::Episode(ep) = &mut self.phase else {
            return Ok(reply);
        };
        if !ep.armed {
            // Contacts of the last episode may still be in flight: count from the sim's
            // `none` of this one.
            ep.armed = contact == Contact::None;
            return Ok(reply);
        }
        let outcome = Outcome::of_contact(contact, self.goal);
        if outcome != Outcome::Running {
            let decisions = ep.decisions;
            self.end_episode(outcome, decisions, &mut reply)?;
        }
        Ok(reply)
    }

    fn end_episode(
        &mut self,
        outcome: Outcome,
        decisions: u32,
        reply: &mut Reply,
    ) -> Result<(), ArmError> {
        self.decider.episode_ended(outcome, decisions)?;
        self.outcomes.push((outcome, decisions));
        reply.ended = Some((outcome, decisions));
        reply.status = Some(outcome.status());
        if self.done() {
            self.phase = Phase::Idle;
        } else {
            self.ask_reset(reply);
        }
        Ok(())
    }

    /// An `/arm/joint_states` stamped `stamp_ns` [ns of sim time] with the joint angles
    /// `positions_rad`: the reply always carries the one command that answers it.
    pub fn on_joint_states(
        &mut self,
        stamp_ns: i64,
        positions_rad: [f64; 3],
    ) -> Result<Reply, ArmError> {
        let mut reply = Reply::default();
        self.sim_now_ns = self.sim_now_ns.max(stamp_ns);
        if matches!(self.phase, Phase::Idle) && !self.done() {
            // The sim is there: the first episode starts with a reset too.
            self.ask_reset(&mut reply);
        }
        reply.command = Some(self.answer(stamp_ns, positions_rad, &mut reply)?);
        Ok(reply)
    }

    fn answer(
        &mut self,
        stamp_ns: i64,
        positions_rad: [f64; 3],
        reply: &mut Reply,
    ) -> Result<[f64; 3], ArmError> {
        let Phase::Episode(ep) = &mut self.phase else {
            return Ok([0.0; 3]);
        };
        if stamp_ns < ep.start_ns {
            return Ok([0.0; 3]); // of the last episode, still in flight
        }
        if stamp_ns + self.half_tick_ns < ep.next_decision_ns {
            return Ok(ep.held_radps);
        }
        if ep.decisions >= self.max_steps {
            let decisions = ep.decisions;
            self.end_episode(Outcome::Timeout, decisions, reply)?;
            return Ok([0.0; 3]);
        }
        let Some((_, centroid_m)) = self.target else {
            return Ok([0.0; 3]);
        };
        let first = ep.decisions == 0;
        if first {
            // The episode's clock starts at its first decision: the arm has stood upright
            // and still since the reset (answered with zeros), and the sim's target, on a
            // fresh latched writer, may come a few ticks after the reset's first states.
            // Counted from the target's stamp, the decisions after a late start came one
            // per tick until they had caught up, each held 10 ms instead of 50.
            ep.next_decision_ns = stamp_ns;
        }
        ep.held_radps = self.decider.decide(first, positions_rad, centroid_m)?;
        ep.decisions += 1;
        ep.next_decision_ns += self.period_ns;
        Ok(ep.held_radps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ArmParams, ArmSim, Goal, TrainConfig};

    fn runner_of(episodes: u32) -> EpisodeRunner<PolicyRunner> {
        // A few training episodes: only the loop around the policy is under test.
        let mut config = TrainConfig::new(Goal::Any);
        config.episodes = 5;
        let policy = crate::train(&ArmParams::default(), &config, 1, |_| {})
            .unwrap()
            .policy;
        let env = *policy.env_config();
        EpisodeRunner::new(PolicyRunner::new(policy), &env, episodes)
    }

    const MS: i64 = 1_000_000;

    fn centroid() -> [f64; 3] {
        let c = ArmSim::new(ArmParams::default(), 6)
            .unwrap()
            .object()
            .centroid_m();
        [c.x, c.y, c.z]
    }

    fn states(r: &mut EpisodeRunner<PolicyRunner>, t_ms: i64) -> Reply {
        r.on_joint_states(t_ms * MS, [0.0; 3]).unwrap()
    }

    #[test]
    fn episode_starts_on_a_target_newer_than_the_reset_request_and_ends_on_a_touch() {
        let mut r = runner_of(2);
        // A late joiner may get old targets; none of them starts an episode.
        assert_eq!(r.on_target(1000 * MS, centroid()), Reply::default());
        let first = states(&mut r, 5000);
        assert!(first.reset, "the first states ask for /sim/reset");
        assert_eq!(
            first.command,
            Some([0.0; 3]),
            "answered with zeros between episodes"
        );
        assert_eq!(
            r.on_target(3000 * MS, centroid()).status,
            None,
            "an old target"
        );
        assert_eq!(r.on_target(5010 * MS, centroid()).status, Some("driving"));
        // A contact of the last episode, still in flight, is not this episode's.
        assert_eq!(r.on_contact(Contact::Ground).unwrap(), Reply::default());
        r.on_contact(Contact::None).unwrap();
        let sent: Vec<[f64; 3]> = [5010, 5020, 5030, 5040, 5050, 5060]
            .iter()
            .map(|t| states(&mut r, *t).command.expect("every state is answered"))
            .collect();
        // Decisions at 5010 and 5060 (period 50 ms); the ticks between hold the command.
        assert_eq!(sent[1..5], [sent[0]; 4]);
        assert_eq!(r.decisions(), Some(2));
        let end = r.on_contact(Contact::ObjectLink).unwrap();
        assert_eq!(end.status, Some("reached"));
        assert_eq!(end.ended, Some((Outcome::Win, 2)));
        assert!(end.reset, "the next episode is reset");
        assert_eq!(r.outcomes(), [(Outcome::Win, 2)]);
    }

    #[test]
    fn no_touch_within_max_steps_decisions_is_a_timeout() {
        let mut r = runner_of(1);
        states(&mut r, 0);
        r.on_target(10 * MS, centroid());
        r.on_contact(Contact::None).unwrap();
        let max = i64::from(r.max_steps);
        let mut last = Reply::default();
        for k in 0..=max {
            last = states(&mut r, 10 + 50 * k);
        }
        assert_eq!(r.outcomes(), [(Outcome::Timeout, r.max_steps)]);
        assert_eq!(last.status, Some("failed: timeout"));
        assert!(r.done());
        assert!(!last.reset, "no reset after the last episode");
        assert_eq!(last.command, Some([0.0; 3]));
    }

    #[test]
    fn a_late_target_starts_the_decision_clock_at_the_first_decision() {
        let mut r = runner_of(1);
        states(&mut r, 0);
        // The reset's first states (10, 20, 30 ms) come before its target, stamped 10 ms.
        for t in [10, 20, 30] {
            assert_eq!(states(&mut r, t).command, Some([0.0; 3]));
        }
        r.on_target(10 * MS, centroid());
        r.on_contact(Contact::None).unwrap();
        let sent: Vec<[f64; 3]> = (40..=140)
            .step_by(10)
            .map(|t| states(&mut r, t).command.unwrap())
            .collect();
        // Decisions at 40, 90 and 140 ms, one per 50 ms period from the first: not at
        // 40, 50, 60 (catching up with a clock started at the target's 10 ms).
        assert_eq!(r.decisions(), Some(3));
        assert_eq!(sent[1..5], [sent[0]; 4], "held from 40 to 80 ms");
        assert_eq!(sent[6..10], [sent[5]; 4], "held from 90 to 130 ms");
    }
}
