//! Arm mode of `policy_executor` (seed 001; issue 6, item 3): the learned arm policy runs
//! against the `sim` node's arm through DDS, episode after episode. The episodes are
//! [`drive`]'s, for any [`ArmDecider`]: the greedy policy here, the learner of
//! `q_trainer train --task arm --online` there, so a learned and an executed action are the
//! same motion.
//!
//! - At start the policy file is loaded and checked against the arm the sim simulates
//!   (`arm_params_file`) and the requested goal; a mismatch stops the node with the reason.
//! - Every `/arm/joint_states` is answered with one `/arm/joint_velocity_cmd` (the sim's
//!   `arm_lockstep` counts on it): on the states stamped at a decision time (the episode's
//!   first decision + k · `action_period_s` of sim time) with the decider's next command,
//!   on the others with the command in force, between episodes with zeros.
//! - An episode starts with the `/arm/target` the sim publishes when it resets (a newer stamp
//!   than the last one); its first decision is on the first states at or after that stamp
//!   (the arm upright and still until then). It ends on the first `/arm/contact` other than
//!   `none` after the sim's `none` of the new episode ([`Outcome::of_contact`]), or after
//!   `max_steps` decisions (timeout). The outcome goes out on `/executor/status`
//!   (`reached`, `failed: <why>`), then `/sim/reset` (std_srvs/Trigger) starts the next
//!   episode.
//! - After `arm_episodes` episodes the run's counts are returned (the caller prints them).
//!
//! The first episode also starts with `/sim/reset`, so episode i uses the sim's placement
//! i + 1 of its `object_seed`, as `q_trainer evaluate --seed` and `arm::nodeloop` count.

use std::time::{Duration, Instant};

use crate::Params;
use arm::{
    ArmError, ArmParams, ArmPolicy, Contact, EnvConfig, EvalReport, Goal, Outcome, PolicyRunner,
};
use msgs::{
    Float64MultiArray, JointState, PointStamped, StringMsg, TriggerRequest, TriggerResponse,
};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{Logger, NodeRuntime, NodeRuntimeCore, Pub, Sub, Wire, WireError, qos, smol};

/// The `arm_params_file` default; missing, the built-in defaults (the same values) are used.
pub const DEFAULT_ARM_PARAMS_FILE: &str = "params/arm.yaml";

/// No `/sim/reset` effect (a new `/arm/target`) for this long [wall]: the request is sent
/// again (it can be lost while the service is still being discovered).
const RESET_RETRY: Duration = Duration::from_secs(3);
/// Nothing on `/arm/joint_states` for this long [wall]: the run stops with the reason.
const SIM_SILENT: Duration = Duration::from_secs(15);

/// Why arm mode stopped (each is the one line the node logs before it exits 1).
#[derive(Debug, thiserror::Error)]
pub enum ArmModeError {
    /// `arm_params_file` could not be read or was refused.
    #[error("parameter 'arm_params_file': {0}")]
    ArmParams(#[source] Box<ArmError>),
    /// The policy file could not be read or was refused.
    #[error("arm policy refused: {0}")]
    PolicyLoad(#[source] Box<ArmError>),
    /// The policy does not fit the sim's arm or the requested goal.
    #[error("arm policy {file} refused: {reason}")]
    PolicyMismatch {
        /// The policy file.
        file: String,
        /// What does not fit.
        #[source]
        reason: Box<ArmError>,
    },
    /// An endpoint failed (see [`WireError`]).
    #[error(transparent)]
    Wire(#[from] WireError),
    /// A `/sim/reset` request could not be sent.
    #[error("/sim/reset request: {0}")]
    ResetRequest(String),
    /// The sim answered `/sim/reset` with `success: false`.
    #[error("/sim/reset refused: {0}")]
    ResetRefused(String),
    /// No `/arm/joint_states` for [`SIM_SILENT`].
    #[error("no {topic} for {secs} s: is sim running with arm_enabled?")]
    SimSilent {
        /// The resolved `/arm/joint_states` topic.
        topic: String,
        /// How long it has been silent [s].
        secs: u64,
    },
    /// An episode ended before its first decision (a learner has nothing to learn from it).
    #[error("an episode ended ({}) before its first decision: the arm was touching at its reset", .0.status())]
    NoDecision(Outcome),
    /// The policy could not answer a joint state (a malformed message).
    #[error(transparent)]
    Decide(Box<ArmError>),
}

impl From<ArmError> for ArmModeError {
    fn from(e: ArmError) -> ArmModeError {
        ArmModeError::Decide(Box::new(e))
    }
}

type ResetClient = node_runtime::ros2_client::Client<Wire<TriggerRequest>, Wire<TriggerResponse>>;

/// What chooses the arm's joint velocities, once per `action_period_s`, in the episodes arm
/// mode runs: the greedy policy (the executor, [`PolicyRunner`]) or a learner
/// (`q_trainer train --task arm --online`). The episodes, their decision times and their
/// ends are arm mode's either way, so a learned action and an executed one are the same
/// motion.
pub trait ArmDecider {
    /// A decision on the tick's joint angles [rad] and the object's centroid [m]; `first`
    /// at an episode's start (the arm upright and still). Returns the joint velocities
    /// [rad/s] to hold until the next decision.
    fn decide(
        &mut self,
        first: bool,
        joint_positions_rad: [f64; 3],
        object_position_m: [f64; 3],
    ) -> Result<[f64; 3], ArmModeError>;

    /// The episode ended (a touch, a ground contact or the timeout) after `decisions`
    /// decisions.
    fn episode_ended(&mut self, outcome: Outcome, decisions: u32) -> Result<(), ArmModeError>;
}

impl ArmDecider for PolicyRunner {
    fn decide(
        &mut self,
        first: bool,
        joint_positions_rad: [f64; 3],
        object_position_m: [f64; 3],
    ) -> Result<[f64; 3], ArmModeError> {
        if first {
            self.reset();
        }
        Ok(PolicyRunner::decide(
            self,
            joint_positions_rad,
            object_position_m,
        ))
    }

    fn episode_ended(&mut self, _: Outcome, _: u32) -> Result<(), ArmModeError> {
        Ok(())
    }
}

/// What arm mode runs (the executor's `task: arm` parameters).
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModeConfig {
    /// Arm policy file written by `q_trainer train --task arm`.
    pub policy_file: String,
    /// Goal the policy must have been trained for; `None` = whichever it was.
    pub goal: Option<Goal>,
    /// Episodes to run, then return; 0 = until shutdown.
    pub episodes: u32,
    /// The arm the sim simulates (ROS 2 params, section `arm`); `""` = built-in defaults.
    pub arm_params_file: String,
}

impl ArmModeConfig {
    /// From the executor's parameters (`task: arm`): the first of `policy_files`,
    /// `arm_goal`, `arm_episodes`, `arm_params_file` (validated by [`Params`]).
    pub fn from_params(p: &Params) -> ArmModeConfig {
        ArmModeConfig {
            policy_file: p.policy_files.first().cloned().unwrap_or_default(),
            goal: p.arm_goal.required(),
            episodes: u32::try_from(p.arm_episodes).unwrap_or(0),
            arm_params_file: p.arm_params_file.clone(),
        }
    }
}

/// Arm mode as the node's whole run (`task: arm`): runs the episodes, logs the summary and
/// prints the counts as one JSON line on stdout; returns the exit status (0 after the
/// episodes or on shutdown, 1 with the reason logged).
pub fn main(node: &mut NodeRuntime<Params>) -> i32 {
    let config = ArmModeConfig::from_params(&node.params());
    match smol::block_on(run(node, &config)) {
        Ok(report) => {
            node.logger().info(summary_line(&report));
            println!("{}", serde_json::to_string(&report).unwrap_or_default());
            0
        }
        Err(e) => {
            node.logger().error(e);
            1
        }
    }
}

/// Loads the policy and refuses it, with the reason, if it does not fit the arm of
/// `config.arm_params_file` or the requested goal.
pub fn load_policy(config: &ArmModeConfig) -> Result<ArmPolicy, ArmModeError> {
    let file = config.arm_params_file.as_str();
    let path = std::path::Path::new(file);
    let params = if file.is_empty() || (file == DEFAULT_ARM_PARAMS_FILE && !path.exists()) {
        ArmParams::default()
    } else {
        ArmParams::from_file(path).map_err(|e| ArmModeError::ArmParams(e.into()))?
    };
    let policy = ArmPolicy::load(std::path::Path::new(&config.policy_file))
        .map_err(|e| ArmModeError::PolicyLoad(e.into()))?;
    policy
        .check_matches(&params, config.goal)
        .map_err(|reason| ArmModeError::PolicyMismatch {
            file: config.policy_file.clone(),
            reason: reason.into(),
        })?;
    Ok(policy)
}

/// Where the run is.
enum Phase {
    /// `/sim/reset` sent at `sent`; waiting for a target newer than `after_ns`.
    Resetting { sent: Instant, after_ns: i64 },
    /// An episode since `start_ns`.
    Episode(Episode),
}

struct Episode {
    start_ns: i64,
    next_decision_ns: i64,
    decisions: u32,
    /// The sim's `none` of this episode has been seen: contacts count from here on.
    armed: bool,
    held_radps: [f64; 3],
}

/// The endpoints of arm mode.
struct ArmWires {
    joint_states: Sub<JointState>,
    target: Sub<PointStamped>,
    contact: Sub<StringMsg>,
    cmd: Pub<Float64MultiArray>,
    /// `/executor/status` (the executor's role only).
    status: Option<Pub<StringMsg>>,
    reset: ResetClient,
}

/// What the run does to the outside world (the DDS endpoints, or a recorder in tests).
trait ArmOutputs {
    /// Publishes `/arm/joint_velocity_cmd` [rad/s].
    fn send(&self, radps: [f64; 3]) -> Result<(), ArmModeError>;
    /// Publishes `/executor/status`.
    fn status(&self, text: &str) -> Result<(), ArmModeError>;
    /// Calls `/sim/reset` (the response is not waited for).
    fn request_reset(&self) -> Result<(), ArmModeError>;
}

impl ArmOutputs for ArmWires {
    fn send(&self, radps: [f64; 3]) -> Result<(), ArmModeError> {
        Ok(self.cmd.publish(arm::sim::velocity_msg(radps))?)
    }

    fn status(&self, text: &str) -> Result<(), ArmModeError> {
        if let Some(status) = &self.status {
            status.publish(StringMsg {
                data: text.to_owned(),
            })?;
        }
        Ok(())
    }

    fn request_reset(&self) -> Result<(), ArmModeError> {
        self.reset
            .send_request(Wire(TriggerRequest::default()))
            .map(|_| ())
            .map_err(|e| ArmModeError::ResetRequest(format!("{e:?}")))
    }
}

impl ArmWires {
    fn new(node: &mut NodeRuntimeCore, role: Role) -> Result<ArmWires, WireError> {
        let reset = node.service_client("sim/reset", "std_srvs", "Trigger")?;
        Ok(ArmWires {
            joint_states: node.subscription("arm/joint_states", qos::reliable(10))?,
            target: node.subscription("arm/target", qos::transient_local(1))?,
            contact: node.subscription("arm/contact", qos::reliable(10))?,
            cmd: node.publisher("arm/joint_velocity_cmd", qos::reliable(10))?,
            status: match role {
                Role::Executor => Some(node.publisher("executor/status", qos::transient_local(1))?),
                Role::Trainer => None,
            },
            reset,
        })
    }
}

/// The run's state between messages.
struct ArmRun<D> {
    decider: D,
    goal: Goal,
    period_ns: i64,
    half_tick_ns: i64,
    max_steps: u32,
    episodes: u32,
    target: Option<PointStamped>,
    /// Newest `/arm/joint_states` stamp [ns of sim time].
    sim_now_ns: i64,
    phase: Option<Phase>,
    outcomes: Vec<(Outcome, u32)>,
    /// A log line per ended episode.
    episode_lines: bool,
    log: Logger,
}

impl<D: ArmDecider> ArmRun<D> {
    fn new(decider: D, env: &EnvConfig, episodes: u32, log: Logger) -> ArmRun<D> {
        let period_ns = (env.action_period_s * 1e9).round() as i64;
        ArmRun {
            goal: env.goal,
            period_ns,
            half_tick_ns: period_ns / i64::from(env.substeps) / 2,
            max_steps: env.max_steps,
            decider,
            episodes,
            target: None,
            sim_now_ns: i64::MIN,
            phase: None,
            outcomes: Vec::new(),
            episode_lines: true,
            log,
        }
    }

    fn done(&self) -> bool {
        self.episodes > 0 && self.outcomes.len() >= self.episodes as usize
    }

    /// Calls `/sim/reset`; the episode starts with the first target stamped after
    /// `sim_now_ns` (the newest sim time seen), so no target of an earlier episode (a late
    /// joiner may get several from the sim's history) can start it.
    fn reset(&mut self, wires: &impl ArmOutputs, sim_now_ns: i64) -> Result<(), ArmModeError> {
        wires.request_reset()?;
        self.phase = Some(Phase::Resetting {
            sent: Instant::now(),
            after_ns: sim_now_ns,
        });
        Ok(())
    }

    /// A `/arm/target`: one stamped after the reset request starts an episode.
    fn on_target(&mut self, t: PointStamped, wires: &impl ArmOutputs) -> Result<(), ArmModeError> {
        let stamp_ns = t.header.stamp.to_nanos();
        if self
            .target
            .as_ref()
            .is_some_and(|old| old.header.stamp.to_nanos() > stamp_ns)
        {
            return Ok(()); // older than the one in use
        }
        self.target = Some(t);
        match &self.phase {
            Some(Phase::Resetting { after_ns, .. }) if stamp_ns > *after_ns => {
                self.phase = Some(Phase::Episode(Episode {
                    start_ns: stamp_ns,
                    next_decision_ns: stamp_ns,
                    decisions: 0,
                    armed: false,
                    held_radps: [0.0; 3],
                }));
                wires.status("driving")?;
            }
            _ => {}
        }
        Ok(())
    }

    fn on_contact(&mut self, msg: &StringMsg, wires: &impl ArmOutputs) -> Result<(), ArmModeError> {
        let Some(Phase::Episode(ep)) = &mut self.phase else {
            return Ok(());
        };
        let contact: Contact = match msg.data.parse() {
            Ok(c) => c,
            Err(e) => {
                self.log.warn(format!("/arm/contact: {e}"));
                return Ok(());
            }
        };
        if !ep.armed {
            // Contacts of the last episode may still be in flight: count from the sim's
            // `none` of this one.
            ep.armed = contact == Contact::None;
            return Ok(());
        }
        let outcome = Outcome::of_contact(contact, self.goal);
        if outcome != Outcome::Running {
            let decisions = ep.decisions;
            self.end_episode(outcome, decisions, wires)?;
        }
        Ok(())
    }

    fn end_episode(
        &mut self,
        outcome: Outcome,
        decisions: u32,
        wires: &impl ArmOutputs,
    ) -> Result<(), ArmModeError> {
        self.decider.episode_ended(outcome, decisions)?;
        self.outcomes.push((outcome, decisions));
        let n = self.outcomes.len();
        let wins = self
            .outcomes
            .iter()
            .filter(|(o, _)| *o == Outcome::Win)
            .count();
        let of = if self.episodes > 0 {
            format!("/{}", self.episodes)
        } else {
            String::new()
        };
        if self.episode_lines {
            self.log.info(format!(
                "episode {n}{of}: {} after {decisions} decisions (accuracy so far {wins}/{n})",
                outcome.status()
            ));
        }
        wires.status(outcome.status())?;
        if self.done() {
            self.phase = None;
            Ok(())
        } else {
            self.reset(wires, self.sim_now_ns)
        }
    }

    /// A `/arm/joint_states`: answered with exactly one command.
    fn on_joint_states(
        &mut self,
        js: &JointState,
        wires: &impl ArmOutputs,
    ) -> Result<(), ArmModeError> {
        let stamp_ns = js.header.stamp.to_nanos();
        self.sim_now_ns = self.sim_now_ns.max(stamp_ns);
        if self.phase.is_none() && !self.done() {
            // The sim is there: the first episode starts with a reset too.
            self.reset(wires, self.sim_now_ns)?;
        }
        let Some(Phase::Episode(ep)) = &mut self.phase else {
            return wires.send([0.0; 3]);
        };
        if stamp_ns < ep.start_ns {
            return wires.send([0.0; 3]); // of the last episode, still in flight
        }
        if stamp_ns + self.half_tick_ns < ep.next_decision_ns {
            return wires.send(ep.held_radps);
        }
        if ep.decisions >= self.max_steps {
            let decisions = ep.decisions;
            self.end_episode(Outcome::Timeout, decisions, wires)?;
            return wires.send([0.0; 3]);
        }
        let Some(target) = &self.target else {
            return wires.send([0.0; 3]);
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
        let q = arm::sim::positions_from_joint_state(js)?;
        let p = target.point;
        ep.held_radps = self.decider.decide(first, q, [p.x, p.y, p.z])?;
        ep.decisions += 1;
        ep.next_decision_ns += self.period_ns;
        wires.send(ep.held_radps)
    }
}

/// Runs arm mode on `node` until `config.episodes` episodes are done (or shutdown); returns
/// the counts of the episodes run.
pub async fn run(
    node: &mut NodeRuntimeCore,
    config: &ArmModeConfig,
) -> Result<EvalReport, ArmModeError> {
    let policy = load_policy(config)?;
    let log = node.logger().clone();
    let t = policy.training();
    log.info(format!(
        "arm mode: policy {} (goal {}, trained {} episodes, seed {}), {} episodes",
        config.policy_file,
        policy.goal().as_str(),
        t.episodes,
        t.seed,
        if config.episodes == 0 {
            "unlimited".to_owned()
        } else {
            config.episodes.to_string()
        }
    ));
    let env = *policy.env_config();
    let link = ArmLink::connect(node, Role::Executor)?;
    let (_, outcomes) = drive(&link, PolicyRunner::new(policy), &env, config.episodes).await?;
    Ok(EvalReport::from_outcomes(&outcomes))
}

/// Who runs the arm's episodes, and so what [`drive`] says of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// `policy_executor`: a log line per episode, and `/executor/status`.
    Executor,
    /// `q_trainer train --online`: neither (the trainer reports its own progress).
    Trainer,
}

/// The endpoints arm mode runs the episodes through, made on a node for a [`Role`].
pub struct ArmLink {
    wires: ArmWires,
    role: Role,
    log: Logger,
    shutdown: node_runtime::Shutdown,
}

impl ArmLink {
    /// Subscribes `/arm/joint_states`, `/arm/target`, `/arm/contact`; publishes
    /// `/arm/joint_velocity_cmd` (and `/executor/status` as the executor); `/sim/reset`.
    pub fn connect(node: &mut NodeRuntimeCore, role: Role) -> Result<ArmLink, WireError> {
        Ok(ArmLink {
            wires: ArmWires::new(node, role)?,
            role,
            log: node.logger().clone(),
            shutdown: node.shutdown().clone(),
        })
    }
}

/// Runs `episodes` episodes (0: until shutdown) of the sim's arm through DDS, every
/// decision `decider`'s: each starts with `/sim/reset` and the target the sim publishes for
/// it, takes a decision every `env.action_period_s` of sim time on the joint states of that
/// tick, answers every other `/arm/joint_states` with the command in force, and ends on a
/// contact or after `env.max_steps` decisions. Returns the decider and each episode's
/// outcome with its number of decisions.
pub async fn drive<D: ArmDecider>(
    link: &ArmLink,
    decider: D,
    env: &EnvConfig,
    episodes: u32,
) -> Result<(D, Vec<(Outcome, u32)>), ArmModeError> {
    let ArmLink {
        wires,
        role,
        log,
        shutdown,
    } = link;
    wires.status("idle")?;
    let mut run = ArmRun::new(decider, env, episodes, log.clone());
    run.episode_lines = *role == Role::Executor;
    let mut heard = Instant::now();
    let mut poll = smol::Timer::interval(Duration::from_millis(100));
    log.info(format!(
        "waiting for the sim's arm on {}",
        wires.target.topic()
    ));
    while !run.done() {
        select! {
            m = wires.joint_states.recv().fuse() => {
                let js = m?;
                heard = Instant::now();
                // Target and contact go out before the states of the same tick: take them
                // first, so a decision sees the tick it answers.
                while let Some(t) = wires.target.try_recv()? {
                    run.on_target(t, wires)?;
                }
                while let Some(c) = wires.contact.try_recv()? {
                    run.on_contact(&c, wires)?;
                }
                if !run.done() {
                    run.on_joint_states(&js, wires)?;
                }
            }
            m = wires.target.recv().fuse() => run.on_target(m?, wires)?,
            m = wires.contact.recv().fuse() => run.on_contact(&m?, wires)?,
            _ = node_runtime::futures::StreamExt::next(&mut poll).fuse() => {
                while let Ok(Some((_, Wire(resp)))) = wires.reset.receive_response() {
                    if !resp.success {
                        return Err(ArmModeError::ResetRefused(resp.message));
                    }
                }
                if let Some(Phase::Resetting { sent, .. }) = &mut run.phase
                    && sent.elapsed() > RESET_RETRY
                {
                    log.warn("no new /arm/target after /sim/reset: calling it again");
                    *sent = Instant::now();
                    wires.request_reset()?;
                }
                if run.phase.is_some() && heard.elapsed() > SIM_SILENT {
                    return Err(ArmModeError::SimSilent {
                        topic: wires.joint_states.topic().to_owned(),
                        secs: SIM_SILENT.as_secs(),
                    });
                }
            }
            () = shutdown.wait().fuse() => break,
        }
    }
    wires.send([0.0; 3])?;
    Ok((run.decider, run.outcomes))
}

/// The summary line of a run (also what `launch_scripts/arm.sh` shows).
pub fn summary_line(report: &EvalReport) -> String {
    format!(
        "arm summary: {} episodes, {} reached, accuracy {:.3} (ground {}, link touch {}, timeout {}), mean {:.1} decisions",
        report.episodes,
        report.wins,
        report.accuracy,
        report.ground,
        report.link_touch,
        report.timeout,
        report.mean_steps
    )
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;

    use arm::{ArmSim, TrainConfig};
    use msgs::Time;
    use node_runtime::Clock;
    use node_runtime::log::Level;

    use super::*;

    #[derive(Default)]
    struct Recorder {
        sent: RefCell<Vec<[f64; 3]>>,
        statuses: RefCell<Vec<String>>,
        resets: RefCell<u32>,
    }

    impl ArmOutputs for Recorder {
        fn send(&self, radps: [f64; 3]) -> Result<(), ArmModeError> {
            self.sent.borrow_mut().push(radps);
            Ok(())
        }
        fn status(&self, text: &str) -> Result<(), ArmModeError> {
            self.statuses.borrow_mut().push(text.to_owned());
            Ok(())
        }
        fn request_reset(&self) -> Result<(), ArmModeError> {
            *self.resets.borrow_mut() += 1;
            Ok(())
        }
    }

    fn run_of(episodes: u32) -> ArmRun<PolicyRunner> {
        // A few training episodes: only the loop around the policy is under test.
        let mut config = TrainConfig::new(Goal::Any);
        config.episodes = 5;
        let policy = arm::train(&ArmParams::default(), &config, 1, |_| {})
            .unwrap()
            .policy;
        let env = *policy.env_config();
        ArmRun::new(
            PolicyRunner::new(policy),
            &env,
            episodes,
            Logger::new("test", Level::Error, Clock::wall(), None),
        )
    }

    fn ms(t: i64) -> Time {
        Time::from_nanos(t * 1_000_000)
    }

    fn sim() -> ArmSim {
        ArmSim::new(ArmParams::default(), 6).unwrap()
    }

    fn contact(s: &str) -> StringMsg {
        StringMsg { data: s.to_owned() }
    }

    #[test]
    fn episode_starts_on_a_target_newer_than_the_reset_request_and_ends_on_a_touch() {
        let (mut run, out, sim) = (run_of(2), Recorder::default(), sim());
        // A late joiner may get old targets; none of them starts an episode.
        run.on_target(sim.target_msg(ms(1000)), &out).unwrap();
        assert_eq!(*out.resets.borrow(), 0);
        run.on_joint_states(&sim.joint_state_msg(ms(5000)), &out)
            .unwrap();
        assert_eq!(
            *out.resets.borrow(),
            1,
            "the first states trigger /sim/reset"
        );
        run.on_target(sim.target_msg(ms(3000)), &out).unwrap();
        assert!(out.statuses.borrow().is_empty(), "an old target started it");
        run.on_target(sim.target_msg(ms(5010)), &out).unwrap();
        assert_eq!(*out.statuses.borrow(), ["driving"]);
        // A contact of the last episode, still in flight, is not this episode's.
        run.on_contact(&contact("ground"), &out).unwrap();
        run.on_contact(&contact("none"), &out).unwrap();
        for t in [5010, 5020, 5030, 5040, 5050, 5060] {
            run.on_joint_states(&sim.joint_state_msg(ms(t)), &out)
                .unwrap();
        }
        let sent = out.sent.borrow().clone();
        assert_eq!(sent.len(), 7, "every /arm/joint_states is answered once");
        assert_eq!(sent[0], [0.0; 3], "answered with zeros between episodes");
        // Decisions at 5010 and 5060 (period 50 ms); the ticks between hold the command.
        assert_eq!(sent[2..6], [sent[1]; 4]);
        let Some(Phase::Episode(ep)) = &run.phase else {
            panic!("not in an episode")
        };
        assert_eq!(ep.decisions, 2);
        run.on_contact(&contact("object:link"), &out).unwrap();
        assert_eq!(out.statuses.borrow().last().unwrap(), "reached");
        assert_eq!(*out.resets.borrow(), 2, "the next episode is reset");
        assert_eq!(run.outcomes, [(Outcome::Win, 2)]);
    }

    #[test]
    fn no_touch_within_max_steps_decisions_is_a_timeout() {
        let (mut run, out, sim) = (run_of(1), Recorder::default(), sim());
        run.on_joint_states(&sim.joint_state_msg(ms(0)), &out)
            .unwrap();
        run.on_target(sim.target_msg(ms(10)), &out).unwrap();
        run.on_contact(&contact("none"), &out).unwrap();
        let max = run.max_steps as i64;
        for k in 0..=max {
            run.on_joint_states(&sim.joint_state_msg(ms(10 + 50 * k)), &out)
                .unwrap();
        }
        assert_eq!(run.outcomes, [(Outcome::Timeout, run.max_steps)]);
        assert_eq!(out.statuses.borrow().last().unwrap(), "failed: timeout");
        assert!(run.done());
        assert_eq!(*out.resets.borrow(), 1, "no reset after the last episode");
        assert_eq!(out.sent.borrow().last(), Some(&[0.0; 3]));
    }

    #[test]
    fn a_late_target_starts_the_decision_clock_at_the_first_decision() {
        let (mut run, out, sim) = (run_of(1), Recorder::default(), sim());
        run.on_joint_states(&sim.joint_state_msg(ms(0)), &out)
            .unwrap();
        // The reset's first states (10, 20, 30 ms) come before its target, stamped 10 ms.
        for t in [10, 20, 30] {
            run.on_joint_states(&sim.joint_state_msg(ms(t)), &out)
                .unwrap();
        }
        run.on_target(sim.target_msg(ms(10)), &out).unwrap();
        run.on_contact(&contact("none"), &out).unwrap();
        for t in (40..=140).step_by(10) {
            run.on_joint_states(&sim.joint_state_msg(ms(t)), &out)
                .unwrap();
        }
        let Some(Phase::Episode(ep)) = &run.phase else {
            panic!("not in an episode")
        };
        // Decisions at 40, 90 and 140 ms, one per 50 ms period from the first: not at
        // 40, 50, 60 (catching up with a clock started at the target's 10 ms).
        assert_eq!(ep.decisions, 3);
        assert_eq!(ep.next_decision_ns, 190_000_000);
        let sent = out.sent.borrow();
        let held = &sent[sent.len() - 11..];
        assert_eq!(held[1..5], [held[0]; 4], "held from 40 to 80 ms");
        assert_eq!(held[6..10], [held[5]; 4], "held from 90 to 130 ms");
    }
}
