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

use std::time::Duration;

use crate::Params;
use crate::arm_node::{ArmInput, ArmModeNode, ArmOutput, ArmTopics};
pub use arm::episodes::Decider;
use arm::{ArmError, ArmParams, ArmPolicy, EnvConfig, EvalReport, Goal, Outcome, PolicyRunner};
use msgs::{
    Float64MultiArray, JointState, PointStamped, StringMsg, TriggerRequest, TriggerResponse,
};
use node_runtime::{
    CoreLoop, LoopError, NodeRuntime, NodeRuntimeCore, Pub, RequestId, ServiceClient, Sub,
    WireError, qos, smol,
};

/// How often `/sim/reset`'s responses are looked for [wall].
const RESET_POLL: Duration = Duration::from_millis(100);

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
    /// No `/arm/joint_states` for [`crate::arm_node::SIM_SILENT`].
    #[error("no {topic} for {secs} s: is sim running with arm_enabled?")]
    SimSilent {
        /// The resolved `/arm/joint_states` topic.
        topic: String,
        /// How long it has been silent [s].
        secs: u64,
    },
    /// The decider refused a decision (a learner's refusal; a joint state without the
    /// arm's joints is refused and the run goes on).
    #[error(transparent)]
    Decide(Box<ArmError>),
    /// The episodes' loop ended on an error that is not the core's.
    #[error(transparent)]
    Loop(LoopError),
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
    let (_, outcomes) = drive(
        node,
        &link,
        PolicyRunner::new(policy),
        &env,
        config.episodes,
    )
    .await?;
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
}

impl ArmLink {
    /// Subscribes `/arm/joint_states`, `/arm/target`, `/arm/contact`; publishes
    /// `/arm/joint_velocity_cmd` (and `/executor/status` as the executor); `/sim/reset`.
    pub fn connect(node: &mut NodeRuntimeCore, role: Role) -> Result<ArmLink, WireError> {
        Ok(ArmLink {
            wires: ArmWires::new(node, role)?,
            role,
        })
    }
}

/// Runs `episodes` episodes (0: until shutdown) of the sim's arm through DDS on `node`'s
/// loop ([`ArmModeNode`]), every decision `decider`'s. Returns the decider and each
/// episode's outcome with its number of decisions (those ended before a shutdown).
pub async fn drive<D: Decider>(
    node: &NodeRuntimeCore,
    link: &ArmLink,
    decider: D,
    env: &EnvConfig,
    episodes: u32,
) -> Result<(D, Vec<(Outcome, u32)>), ArmModeError> {
    let ArmLink { wires, role } = link;
    let topics = ArmTopics {
        joint_states: wires.joint_states.topic().to_owned(),
        target: wires.target.topic().to_owned(),
    };
    let mut core = ArmModeNode::new(
        decider,
        env,
        episodes,
        *role,
        topics,
        pioneer_node::system_wall_clock(),
    );
    let mut wiring = CoreLoop::new(node);
    // The sim publishes a tick's target and contact before its joint states: a decision
    // sees the tick it answers.
    wiring
        .input_first(&wires.target, ArmInput::Target)
        .input_first(&wires.contact, ArmInput::Contact)
        .input(&wires.joint_states, ArmInput::JointStates)
        // Any answer will do: the core asks again only while no new target comes, and a
        // refusal of any of its resets ends the run.
        .client(
            &wires.reset,
            |_, r| ArmInput::ResetAnswered(r),
            |o: &ArmOutput| o.reset().map(|r| (RequestId(0), r)),
            RESET_POLL,
        );
    let ran = wiring
        .run(&mut core, |o| match o {
            ArmOutput::Cmd(m) => wires.cmd.publish(m),
            ArmOutput::Status(m) => wires.status.as_ref().map_or(Ok(()), |p| p.publish(m)),
            // Sent by the client's wiring, logged by the loop.
            ArmOutput::Reset(_) | ArmOutput::Log(_) => Ok(()),
        })
        .await;
    match ran {
        Ok(()) => Ok(core.into_parts()),
        Err(LoopError::Wire(e)) => Err(ArmModeError::Wire(e)),
        Err(e) => Err(e
            .into_core::<ArmModeError>()
            .unwrap_or_else(ArmModeError::Loop)),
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
