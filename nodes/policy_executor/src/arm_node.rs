//! Arm mode's core on the node contract ([`NodeCore`]): the [`arm::episodes`] state machine
//! fed the sim's arm messages, with the wall-clock limits of a run through DDS (the
//! `/sim/reset` call sent again when its target does not come, the run stopped when the
//! sim falls silent). [`crate::arm_mode`] wires it to the node's endpoints with
//! `node_runtime::CoreLoop`: `/arm/target` and `/arm/contact` are taken before the joint
//! states that follow them (the sim publishes them first in a tick), and `/sim/reset` is
//! a client whose requests are the core's [`ArmOutput::Reset`].

use std::time::{Duration, Instant};

use arm::episodes::{Decider, EpisodeRunner, Reply};
use arm::{ArmError, Contact, EnvConfig, Outcome};
use msgs::{
    Float64MultiArray, JointState, PointStamped, StringMsg, Time, TriggerRequest, TriggerResponse,
};
use pioneer_node::{Log, NodeCore, Streak, Wake, WallClock};

use crate::arm_mode::{ArmModeError, Role};

/// No `/sim/reset` effect (a new `/arm/target`) for this long [wall]: the request is sent
/// again (it can be lost while the service is still being discovered).
pub const RESET_RETRY: Duration = Duration::from_secs(3);
/// Nothing on `/arm/joint_states` for this long [wall]: the run stops with the reason.
pub const SIM_SILENT: Duration = Duration::from_secs(15);

/// What comes in.
#[derive(Clone, Debug)]
pub enum ArmInput {
    /// `/arm/joint_states`.
    JointStates(JointState),
    /// `/arm/target` (latched: the sim publishes one per reset).
    Target(PointStamped),
    /// `/arm/contact`.
    Contact(StringMsg),
    /// A response of `/sim/reset`.
    ResetAnswered(TriggerResponse),
}

/// What goes out.
#[derive(Clone, Debug, PartialEq)]
pub enum ArmOutput {
    /// `/arm/joint_velocity_cmd` [rad/s].
    Cmd(Float64MultiArray),
    /// `/executor/status` (the executor's role only).
    Status(StringMsg),
    /// A `/sim/reset` request.
    Reset(TriggerRequest),
    Log(Log),
}

pioneer_node::log_variant!(ArmOutput);

impl ArmOutput {
    /// The `/sim/reset` request this output is, if it is one.
    pub fn reset(&self) -> Option<TriggerRequest> {
        match self {
            ArmOutput::Reset(r) => Some(*r),
            _ => None,
        }
    }
}

/// The topics the core names in its log lines and errors (as the node resolved them).
#[derive(Clone, Debug)]
pub struct ArmTopics {
    pub joint_states: String,
    pub target: String,
}

/// Runs `episodes` episodes (0: until shutdown) of the sim's arm, every decision the
/// decider's: each starts with `/sim/reset` and the target the sim publishes for it, takes
/// a decision every `env.action_period_s` of sim time on the joint states of that tick,
/// answers every other joint state with the command in force, and ends on a contact or
/// after `env.max_steps` decisions. [`NodeCore::finished`] after the last episode.
pub struct ArmModeNode<D> {
    run: EpisodeRunner<D>,
    role: Role,
    topics: ArmTopics,
    wall: WallClock,
    /// When `/sim/reset` was last asked for [wall].
    reset_sent: Instant,
    /// When the last `/arm/joint_states` came [wall].
    heard: Option<Instant>,
    /// Joint states without the arm's joints (another publisher's): refused, said once per
    /// streak, not answered (the sim's own are).
    bad_states: Streak,
}

impl<D: Decider> ArmModeNode<D> {
    pub fn new(
        decider: D,
        env: &EnvConfig,
        episodes: u32,
        role: Role,
        topics: ArmTopics,
        wall: WallClock,
    ) -> ArmModeNode<D> {
        let reset_sent = wall();
        let bad_states = Streak::new(topics.joint_states.clone());
        ArmModeNode {
            run: EpisodeRunner::new(decider, env, episodes),
            role,
            topics,
            wall,
            reset_sent,
            heard: None,
            bad_states,
        }
    }

    /// The run's end: the decider and every episode's outcome with its decisions.
    pub fn into_parts(self) -> (D, Vec<(Outcome, u32)>) {
        self.run.into_parts()
    }

    /// The status line, as the executor's role says it.
    fn status(&self, text: &str) -> Option<ArmOutput> {
        (self.role == Role::Executor).then(|| {
            ArmOutput::Status(StringMsg {
                data: text.to_owned(),
            })
        })
    }

    /// What `reply` asks, in the order the executor has always done it: the episode's end
    /// (its log line), the status, the reset call, then the command that answers the
    /// joint states.
    fn outputs(&mut self, reply: Reply) -> Vec<ArmOutput> {
        let mut out = Vec::new();
        if let Some((outcome, decisions)) = reply.ended
            && self.role == Role::Executor
        {
            let outcomes = self.run.outcomes();
            let wins = outcomes.iter().filter(|(o, _)| *o == Outcome::Win).count();
            let of = if self.run.episodes() > 0 {
                format!("/{}", self.run.episodes())
            } else {
                String::new()
            };
            out.push(ArmOutput::Log(Log::Info(format!(
                "episode {n}{of}: {} after {decisions} decisions (accuracy so far {wins}/{n})",
                outcome.status(),
                n = outcomes.len(),
            ))));
        }
        out.extend(reply.status.and_then(|s| self.status(s)));
        if reply.reset {
            self.reset_sent = (self.wall)();
            out.push(ArmOutput::Reset(TriggerRequest::default()));
        }
        if let Some(radps) = reply.command {
            out.push(ArmOutput::Cmd(arm::sim::velocity_msg(radps)));
        }
        out
    }
}

impl<D: Decider> NodeCore for ArmModeNode<D> {
    type Input = ArmInput;
    type Output = ArmOutput;
    type Error = ArmModeError;

    fn start(&mut self, _now: Time) -> Result<Vec<ArmOutput>, ArmModeError> {
        let mut out: Vec<ArmOutput> = self.status("idle").into_iter().collect();
        out.push(ArmOutput::Log(Log::Info(format!(
            "waiting for the sim's arm on {}",
            self.topics.target
        ))));
        Ok(out)
    }

    fn on(&mut self, input: ArmInput, _now: Time) -> Result<Vec<ArmOutput>, ArmModeError> {
        self.take(input)
    }

    fn wake(&self) -> Option<Wake> {
        let retry = self
            .run
            .resetting()
            .then_some(self.reset_sent + RESET_RETRY);
        let silent = self.heard.map(|t| t + SIM_SILENT);
        retry.into_iter().chain(silent).min().map(Wake::Wall)
    }

    fn on_wake(&mut self, _now: Time) -> Result<Vec<ArmOutput>, ArmModeError> {
        self.limits()
    }

    fn stop(&mut self, _now: Time) -> Vec<ArmOutput> {
        vec![ArmOutput::Cmd(arm::sim::velocity_msg([0.0; 3]))]
    }

    fn finished(&self) -> bool {
        self.run.done()
    }
}

impl<D: Decider> ArmModeNode<D> {
    /// One input (see [`NodeCore::on`]).
    fn take(&mut self, input: ArmInput) -> Result<Vec<ArmOutput>, ArmModeError> {
        let reply = match input {
            ArmInput::JointStates(js) => {
                let q = match arm::sim::positions_from_joint_state(&js) {
                    Ok(q) => q,
                    Err(e) => {
                        let line = self.bad_states.fault(|| match e {
                            ArmError::Message { reason, .. } => reason,
                            other => other.to_string(),
                        });
                        return Ok(line
                            .map(|l| ArmOutput::Log(Log::Warn(l)))
                            .into_iter()
                            .collect());
                    }
                };
                self.heard = Some((self.wall)());
                let mut out: Vec<ArmOutput> = self
                    .bad_states
                    .ok()
                    .map(|l| ArmOutput::Log(Log::Info(l)))
                    .into_iter()
                    .collect();
                if !self.run.done() {
                    let reply = self.run.on_joint_states(js.header.stamp.to_nanos(), q)?;
                    out.extend(self.outputs(reply));
                }
                return Ok(out);
            }
            ArmInput::Target(t) => {
                let p = t.point;
                self.run
                    .on_target(t.header.stamp.to_nanos(), [p.x, p.y, p.z])
            }
            // A malformed `/arm/contact` is said and skipped.
            ArmInput::Contact(c) => match c.data.parse::<Contact>() {
                Ok(c) => self.run.on_contact(c)?,
                Err(e) => {
                    return Ok(vec![ArmOutput::Log(Log::Warn(format!(
                        "/arm/contact: {e}"
                    )))]);
                }
            },
            ArmInput::ResetAnswered(r) if !r.success => {
                return Err(ArmModeError::ResetRefused(r.message));
            }
            ArmInput::ResetAnswered(_) => return Ok(Vec::new()),
        };
        Ok(self.outputs(reply))
    }

    /// The wall-clock limits, at a wake (see [`NodeCore::on_wake`]).
    fn limits(&mut self) -> Result<Vec<ArmOutput>, ArmModeError> {
        let now = (self.wall)();
        if self.heard.is_some_and(|t| now >= t + SIM_SILENT) {
            return Err(ArmModeError::SimSilent {
                topic: self.topics.joint_states.clone(),
                secs: SIM_SILENT.as_secs(),
            });
        }
        let mut out = Vec::new();
        if self.run.resetting() && now >= self.reset_sent + RESET_RETRY {
            out.push(ArmOutput::Log(Log::Warn(
                "no new /arm/target after /sim/reset: calling it again".into(),
            )));
            self.reset_sent = now;
            out.push(ArmOutput::Reset(TriggerRequest::default()));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    // Unit tests: a failed unwrap is a failed test.
    #![allow(clippy::unwrap_used)]

    use arm::ticker::ArmTicker;
    use arm::{ArmParams, ArmPolicy, ArmSim, Goal, PolicyRunner, TrainConfig};
    use pioneer_node::TestWall;

    use super::*;

    /// Seed of the tiny training run whose policy the tests drive with.
    const TRAIN_SEED: u64 = 1;
    /// The sim's `object_seed` in the in-process run.
    const OBJECT_SEED: u64 = 7;
    const MS: i64 = 1_000_000;

    /// A few training episodes: only the core around the policy is under test.
    fn policy() -> ArmPolicy {
        let mut config = TrainConfig::new(Goal::Any);
        config.episodes = 5;
        arm::train(&ArmParams::default(), &config, TRAIN_SEED, |_| {})
            .unwrap()
            .policy
    }

    fn core(role: Role, episodes: u32, wall: &TestWall) -> ArmModeNode<PolicyRunner> {
        let policy = policy();
        let env = *policy.env_config();
        ArmModeNode::new(
            PolicyRunner::new(policy),
            &env,
            episodes,
            role,
            ArmTopics {
                joint_states: "/arm/joint_states".into(),
                target: "/arm/target".into(),
            },
            wall.clock(),
        )
    }

    fn states(t_ms: i64) -> ArmInput {
        let sim = ArmSim::new(ArmParams::default(), OBJECT_SEED).unwrap();
        ArmInput::JointStates(sim.joint_state_msg(Time::from_nanos(t_ms * MS)))
    }

    fn target(t_ms: i64) -> ArmInput {
        let mut t = PointStamped::default();
        t.header.stamp = Time::from_nanos(t_ms * MS);
        t.point.x = 0.3;
        t.point.z = 0.1;
        ArmInput::Target(t)
    }

    fn contact(text: &str) -> ArmInput {
        ArmInput::Contact(StringMsg { data: text.into() })
    }

    fn status(text: &str) -> ArmOutput {
        ArmOutput::Status(StringMsg { data: text.into() })
    }

    fn zeros() -> ArmOutput {
        ArmOutput::Cmd(arm::sim::velocity_msg([0.0; 3]))
    }

    #[test]
    fn the_executor_says_idle_and_waits_the_trainer_only_waits() {
        let wall = TestWall::new();
        let waiting = ArmOutput::Log(Log::Info("waiting for the sim's arm on /arm/target".into()));
        let mut executor = core(Role::Executor, 1, &wall);
        assert_eq!(
            executor.start(Time::default()).unwrap(),
            vec![status("idle"), waiting.clone()]
        );
        let mut trainer = core(Role::Trainer, 1, &wall);
        assert_eq!(trainer.start(Time::default()).unwrap(), vec![waiting]);
        assert_eq!(
            executor.wake(),
            None,
            "nothing to wait for before the sim is heard"
        );
    }

    #[test]
    fn the_first_states_ask_for_a_reset_then_a_newer_target_starts_driving() {
        let wall = TestWall::new();
        let mut c = core(Role::Executor, 2, &wall);
        let first = c.on(states(1000), Time::default()).unwrap();
        assert_eq!(
            first,
            vec![ArmOutput::Reset(TriggerRequest::default()), zeros()]
        );
        // A target older than the reset request starts nothing.
        assert!(c.on(target(900), Time::default()).unwrap().is_empty());
        assert_eq!(
            c.on(target(1010), Time::default()).unwrap(),
            vec![status("driving")]
        );
        let decided = c.on(states(1010), Time::default()).unwrap();
        assert!(
            matches!(decided[..], [ArmOutput::Cmd(_)]),
            "one command answers the states: {decided:?}"
        );
        assert_eq!(c.run.decisions(), Some(1), "the command is a decision");
        // The trainer's role says no status.
        let mut t = core(Role::Trainer, 2, &wall);
        t.on(states(1000), Time::default()).unwrap();
        assert!(t.on(target(1010), Time::default()).unwrap().is_empty());
    }

    #[test]
    fn a_reset_whose_target_does_not_come_is_asked_again_after_three_seconds_of_wall_time() {
        let wall = TestWall::new();
        let mut c = core(Role::Executor, 1, &wall);
        let asked_at = wall.now();
        c.on(states(1000), Time::default()).unwrap();
        assert_eq!(c.wake(), Some(Wake::Wall(asked_at + RESET_RETRY)));
        wall.pass(RESET_RETRY - Duration::from_millis(1));
        assert!(c.on_wake(Time::default()).unwrap().is_empty(), "not yet");
        wall.pass(Duration::from_millis(1));
        assert_eq!(
            c.on_wake(Time::default()).unwrap(),
            vec![
                ArmOutput::Log(Log::Warn(
                    "no new /arm/target after /sim/reset: calling it again".into()
                )),
                ArmOutput::Reset(TriggerRequest::default()),
            ]
        );
        // The target came: no more retries, only the sim's silence is watched.
        c.on(target(1010), Time::default()).unwrap();
        c.on(states(1010), Time::default()).unwrap();
        assert_eq!(c.wake(), Some(Wake::Wall(wall.now() + SIM_SILENT)));
    }

    #[test]
    fn a_sim_silent_for_fifteen_seconds_of_wall_time_ends_the_run_with_the_topic() {
        let wall = TestWall::new();
        let mut c = core(Role::Executor, 1, &wall);
        c.on(states(1000), Time::default()).unwrap();
        c.on(target(1010), Time::default()).unwrap();
        wall.pass(SIM_SILENT - Duration::from_millis(1));
        assert!(c.on_wake(Time::default()).unwrap().is_empty(), "not yet");
        wall.pass(Duration::from_millis(1));
        let e = c.on_wake(Time::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no /arm/joint_states for 15 s: is sim running with arm_enabled?"
        );
        assert!(
            matches!(e, ArmModeError::SimSilent { secs: 15, .. }),
            "typed: {e:?}"
        );
    }

    #[test]
    fn a_refused_reset_ends_the_run_a_malformed_contact_is_said_and_skipped() {
        let wall = TestWall::new();
        let mut c = core(Role::Executor, 1, &wall);
        assert!(
            c.on(
                ArmInput::ResetAnswered(TriggerResponse {
                    success: true,
                    message: String::new()
                }),
                Time::default()
            )
            .unwrap()
            .is_empty()
        );
        // During an episode: said, and the episode goes on.
        c.on(states(1000), Time::default()).unwrap();
        c.on(target(1010), Time::default()).unwrap();
        c.on(contact("none"), Time::default()).unwrap();
        c.on(states(1010), Time::default()).unwrap();
        let out = c.on(contact("elbow"), Time::default()).unwrap();
        assert!(
            matches!(&out[..], [ArmOutput::Log(Log::Warn(w))] if w.starts_with("/arm/contact: ")),
            "{out:?}"
        );
        c.on(states(1060), Time::default()).unwrap();
        assert_eq!(c.run.decisions(), Some(2), "the episode went on");
        let e = c
            .on(
                ArmInput::ResetAnswered(TriggerResponse {
                    success: false,
                    message: "arm disabled".into(),
                }),
                Time::default(),
            )
            .unwrap_err();
        assert_eq!(e.to_string(), "/sim/reset refused: arm disabled");
    }

    #[test]
    fn joint_states_without_the_arms_joints_are_refused_once_per_streak_and_not_answered() {
        let wall = TestWall::new();
        let mut c = core(Role::Executor, 1, &wall);
        let bad = || ArmInput::JointStates(JointState::default());
        assert_eq!(
            c.on(bad(), Time::default()).unwrap(),
            vec![ArmOutput::Log(Log::Warn(
                "/arm/joint_states: no joint named base_joint; dropped, going on (logged once per streak)".into()
            ))]
        );
        assert!(
            c.on(bad(), Time::default()).unwrap().is_empty(),
            "said once"
        );
        assert_eq!(c.wake(), None, "a bad sample is not the sim heard");
        // The sim's own states: the streak's end said, then answered as ever.
        let out = c.on(states(1000), Time::default()).unwrap();
        assert_eq!(
            out,
            vec![
                ArmOutput::Log(Log::Info(
                    "/arm/joint_states: good again after 2 (total 2)".into()
                )),
                ArmOutput::Reset(TriggerRequest::default()),
                zeros(),
            ]
        );
    }

    /// The sim's arm (its own ticker) and the core in process, each command in force at the
    /// next tick (as `arm_lockstep`): the run is `arm::nodeloop`'s without latency, outcome
    /// for outcome, with a log line, a status and (but after the last) a reset per episode.
    #[test]
    fn in_process_with_the_sims_ticker_the_episodes_are_the_node_loops() {
        const EPISODES: u32 = 12;
        let policy = policy();
        let env = *policy.env_config();
        let wall = TestWall::new();
        let mut c = core(Role::Executor, EPISODES, &wall);
        let sim = ArmSim::new(policy.arm_params().clone(), OBJECT_SEED).unwrap();
        let tick_ns = (env.action_period_s / f64::from(env.substeps) * 1e9).round() as i64;
        let mut arm = ArmTicker::new(sim, tick_ns, 0.0, 0);
        let mut logs = Vec::new();
        let mut statuses = Vec::new();
        let mut resets = 0;
        let mut cmd: Option<Float64MultiArray> = None;
        c.start(Time::default()).unwrap();
        // The sim publishes its first target when it starts.
        let first = arm.sim().object().centroid_m();
        let mut t0 = PointStamped::default();
        (t0.point.x, t0.point.y, t0.point.z) = (first.x, first.y, first.z);
        let mut inputs = vec![ArmInput::Target(t0)];
        let mut now_ns = 0;
        while !c.finished() {
            for input in inputs.drain(..) {
                for o in c.on(input, Time::default()).unwrap() {
                    match o {
                        ArmOutput::Cmd(m) => cmd = Some(m),
                        ArmOutput::Status(s) => statuses.push(s.data),
                        ArmOutput::Reset(_) => {
                            resets += 1;
                            arm.request_reset();
                        }
                        ArmOutput::Log(l) => logs.push(l),
                    }
                }
                if c.finished() {
                    break;
                }
            }
            now_ns += tick_ns;
            let Some(stamp) = arm.due(now_ns) else {
                continue;
            };
            if let Some(m) = cmd.take() {
                arm.apply(&m, stamp).unwrap();
            }
            let t = arm.finish(stamp);
            inputs.extend(t.target.map(ArmInput::Target));
            inputs.push(ArmInput::Contact(t.contact));
            inputs.push(ArmInput::JointStates(t.joint_states));
        }
        assert_eq!(c.stop(Time::default()), vec![zeros()]);
        let (_, outcomes) = c.into_parts();
        let expected = arm::nodeloop::run_node_loop(&policy, EPISODES, OBJECT_SEED, 0).unwrap();
        assert_eq!(outcomes, expected);
        assert_eq!(resets, EPISODES, "one reset before each episode");
        let ends: Vec<&str> = statuses
            .iter()
            .map(String::as_str)
            .filter(|s| *s != "driving")
            .collect();
        let said: Vec<&str> = outcomes.iter().map(|(o, _)| o.status()).collect();
        assert_eq!(ends, said, "each episode's status");
        assert_eq!(logs.len(), EPISODES as usize, "{logs:?}");
        let (o, d) = outcomes[EPISODES as usize - 1];
        let wins = outcomes.iter().filter(|(o, _)| *o == Outcome::Win).count();
        assert_eq!(
            logs[EPISODES as usize - 1],
            Log::Info(format!(
                "episode {EPISODES}/{EPISODES}: {} after {d} decisions (accuracy so far {wins}/{EPISODES})",
                o.status()
            ))
        );
    }
}
