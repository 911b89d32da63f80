//! Arm mode of `policy_executor` (seed 001; issue 6, item 3): the learned arm policy runs
//! against the `sim` node's arm through DDS, episode after episode. The episodes are
//! [`drive`]'s (the [`arm::episodes`] state machine), for any [`Decider`]: the greedy policy here, the learner of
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
pub use arm::episodes::Decider;
use arm::episodes::{EpisodeRunner, Reply};
use arm::{
    ArmError, ArmParams, ArmPolicy, Contact, EnvConfig, EvalReport, Goal, Outcome, PolicyRunner,
};
use msgs::{
    Float64MultiArray, JointState, PointStamped, StringMsg, TriggerRequest, TriggerResponse,
};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{
    Logger, NodeRuntime, NodeRuntimeCore, Pub, ServiceClient, Sub, WireError, qos, smol,
};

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
    /// The decider refused a decision (a malformed joint state, a learner's refusal).
    #[error(transparent)]
    Decide(Box<ArmError>),
}

impl From<ArmError> for ArmModeError {
    fn from(e: ArmError) -> ArmModeError {
        ArmModeError::Decide(Box::new(e))
    }
}

type ResetClient = ServiceClient<TriggerRequest, TriggerResponse>;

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
    let params = ArmParams::from_file_or_defaults(&config.arm_params_file)
        .map_err(|e| ArmModeError::ArmParams(e.into()))?;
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

impl ArmWires {
    /// Publishes `/arm/joint_velocity_cmd` [rad/s].
    fn send(&self, radps: [f64; 3]) -> Result<(), ArmModeError> {
        Ok(self.cmd.publish(arm::sim::velocity_msg(radps))?)
    }

    /// Publishes `/executor/status` (the executor's role only).
    fn status(&self, text: &str) -> Result<(), ArmModeError> {
        if let Some(status) = &self.status {
            status.publish(StringMsg {
                data: text.to_owned(),
            })?;
        }
        Ok(())
    }

    /// Calls `/sim/reset` (the response is not waited for).
    fn request_reset(&self) -> Result<(), ArmModeError> {
        Ok(self.reset.send(TriggerRequest::default())?)
    }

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
pub async fn drive<D: Decider>(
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
    let mut run = EpisodeRunner::new(decider, env, episodes);
    let mut out = Replies {
        wires,
        log,
        episode_lines: *role == Role::Executor,
        episodes,
        reset_sent: Instant::now(),
    };
    let mut heard: Option<Instant> = None;
    let mut poll = smol::Timer::interval(Duration::from_millis(100));
    log.info(format!(
        "waiting for the sim's arm on {}",
        wires.target.topic()
    ));
    while !run.done() {
        select! {
            m = wires.joint_states.recv().fuse() => {
                let js = m?;
                heard = Some(Instant::now());
                // Target and contact go out before the states of the same tick: take them
                // first, so a decision sees the tick it answers.
                while let Some(t) = wires.target.try_recv()? {
                    out.apply(on_target(&mut run, &t), run.outcomes())?;
                }
                while let Some(c) = wires.contact.try_recv()? {
                    out.apply(on_contact(&mut run, &c, log)?, run.outcomes())?;
                }
                if !run.done() {
                    let q = arm::sim::positions_from_joint_state(&js)?;
                    let reply = run.on_joint_states(js.header.stamp.to_nanos(), q)?;
                    out.apply(reply, run.outcomes())?;
                }
            }
            m = wires.target.recv().fuse() => {
                let reply = on_target(&mut run, &m?);
                out.apply(reply, run.outcomes())?;
            }
            m = wires.contact.recv().fuse() => {
                let reply = on_contact(&mut run, &m?, log)?;
                out.apply(reply, run.outcomes())?;
            }
            _ = node_runtime::futures::StreamExt::next(&mut poll).fuse() => {
                while let Some(resp) = wires.reset.try_response()? {
                    if !resp.success {
                        return Err(ArmModeError::ResetRefused(resp.message));
                    }
                }
                if run.resetting() && out.reset_sent.elapsed() > RESET_RETRY {
                    log.warn("no new /arm/target after /sim/reset: calling it again");
                    out.reset_sent = Instant::now();
                    wires.request_reset()?;
                }
                if heard.is_some_and(|t| t.elapsed() > SIM_SILENT) {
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
    Ok(run.into_parts())
}

fn on_target<D: Decider>(run: &mut EpisodeRunner<D>, t: &PointStamped) -> Reply {
    let p = t.point;
    run.on_target(t.header.stamp.to_nanos(), [p.x, p.y, p.z])
}

/// A malformed `/arm/contact` is said and skipped.
fn on_contact<D: Decider>(
    run: &mut EpisodeRunner<D>,
    msg: &StringMsg,
    log: &Logger,
) -> Result<Reply, ArmModeError> {
    match msg.data.parse::<Contact>() {
        Ok(c) => Ok(run.on_contact(c)?),
        Err(e) => {
            log.warn(format!("/arm/contact: {e}"));
            Ok(Reply::default())
        }
    }
}

/// Carries out what the episodes ask: the episode's log line, the status, the reset call,
/// the command.
struct Replies<'a> {
    wires: &'a ArmWires,
    log: &'a Logger,
    episode_lines: bool,
    episodes: u32,
    /// When `/sim/reset` was last called [wall].
    reset_sent: Instant,
}

impl Replies<'_> {
    /// In the order the executor always did it: the episode's end (`outcomes`: every one
    /// so far, this one last), then the reset call, then the command answering the joint
    /// states.
    fn apply(&mut self, reply: Reply, outcomes: &[(Outcome, u32)]) -> Result<(), ArmModeError> {
        if let Some((outcome, decisions)) = reply.ended
            && self.episode_lines
        {
            let wins = outcomes.iter().filter(|(o, _)| *o == Outcome::Win).count();
            let of = if self.episodes > 0 {
                format!("/{}", self.episodes)
            } else {
                String::new()
            };
            self.log.info(format!(
                "episode {n}{of}: {} after {decisions} decisions (accuracy so far {wins}/{n})",
                outcome.status(),
                n = outcomes.len(),
            ));
        }
        if let Some(status) = reply.status {
            self.wires.status(status)?;
        }
        if reply.reset {
            self.reset_sent = Instant::now();
            self.wires.request_reset()?;
        }
        if let Some(cmd) = reply.command {
            self.wires.send(cmd)?;
        }
        Ok(())
    }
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
