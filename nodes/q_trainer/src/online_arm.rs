//! `q_trainer train --task arm --online`: the arm (seed 001) learnt through DDS from the
//! running `sim`'s `/arm/*` topics, in lockstep (`arm_lockstep`, learn.sh starts the set).
//!
//! The episodes are `policy_executor`'s arm mode ([`policy_executor::arm_mode::drive`],
//! the [`arm::episodes`] state machine): `/sim/reset` re-places the object and starts one,
//! a decision is taken every `action_period_s` of sim time on the joint states of that tick
//! and held on the ticks between, and it ends on the first `/arm/contact` other than `none`
//! or after `max_steps` decisions. The decisions are [`arm::LearningDecider`]'s: the
//! tile-coded Q-learning the model trains with ([`arm::Learner`]), scored by the model's own
//! rule ([`arm::EpisodeScore`]) from what the next `/arm/joint_states` and `/arm/target`
//! show.
//!
//! The sim's arm steps as the model does, and in lockstep every `/arm/joint_states` is
//! answered before the arm steps on, so the file learnt through DDS equals, weight for
//! weight, the one the model learns from the same object placements (`arm::train_with` on
//! an `ArmEnv` with the sim's `object_seed`): `tests/tests/online_arm.rs` checks it. Two
//! things would break that, and are said: the sim stepping on without an answer after its
//! `lockstep_timeout_s` (the sim warns), and a `/arm/contact` arriving after the joint states
//! of its tick (never seen on one host: the sim's writers share one socket). The learner
//! checks each decision's joint states for a contact itself, and a touching arm that no
//! `/arm/contact` has ended counts as a late contact in the summary (and a warning).

use std::time::Instant;

use arm::{Learner, LearningDecider, TrainProgress, TrainResult};
use node_runtime::{NodeRuntimeCore, WireError, smol};
use policy_executor::arm_mode::{ArmLink, ArmModeError, Role, drive};

/// The training `mode` of an arm policy learnt here (see [`arm::policy::TrainingStats`]).
pub const ONLINE_MODE: &str = "online";

/// Why an online arm run stopped.
#[derive(Debug, thiserror::Error)]
pub enum OnlineArmError {
    /// The arm's endpoints could not be made.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// The episodes through DDS failed (an endpoint, the sim silent, `/sim/reset` refused).
    #[error(transparent)]
    Episodes(#[from] ArmModeError),
    /// Shutdown came before the last episode: no policy is written.
    #[error("stopped after {done} of {episodes} episodes")]
    Stopped {
        /// Episodes that ended.
        done: u32,
        /// Episodes asked for.
        episodes: u32,
    },
}

/// The figures of an online arm run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnlineArmSummary {
    /// Episodes run.
    pub episodes: u32,
    /// Decisions taken (agent steps).
    pub decisions: u64,
    /// Wins over the last 100 episodes (with exploration).
    pub success_rate: f64,
    /// Wall time of the episodes [s].
    pub wall_time_s: f64,
    /// Decisions taken with the arm already touching something by the joint states (its
    /// `/arm/contact` not yet arrived): 0 when the run equals the model's.
    pub late_contacts: u64,
}

/// The trainer's endpoints to the sim's arm ([`ArmLink`] in the trainer's role).
pub fn connect(node: &mut NodeRuntimeCore) -> Result<ArmLink, OnlineArmError> {
    Ok(ArmLink::connect(node, Role::Trainer)?)
}

/// Trains `learner` on its `config.episodes` episodes of the sim's arm through `link` (the
/// object placements are the sim's); calls `progress` after each episode.
pub fn train_online(
    node: &NodeRuntimeCore,
    link: &ArmLink,
    learner: Learner,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<(TrainResult, OnlineArmSummary), OnlineArmError> {
    let config = learner.config().clone();
    let decider = LearningDecider::new(learner, progress);
    let started = Instant::now();
    let (decider, _) = smol::block_on(drive(node, link, decider, &config.env, config.episodes))?;
    let wall_time_s = started.elapsed().as_secs_f64();
    let late_contacts = decider.late_contacts();
    let learner = decider.into_learner();
    let done = learner.episodes_done();
    if done < config.episodes {
        return Err(OnlineArmError::Stopped {
            done,
            episodes: config.episodes,
        });
    }
    let result = learner.finish();
    let summary = OnlineArmSummary {
        episodes: done,
        decisions: result.steps,
        success_rate: result.policy.training().final_success_rate,
        wall_time_s,
        late_contacts,
    };
    let result = TrainResult {
        policy: result.policy.with_training_mode(Some(ONLINE_MODE)),
        ..result
    };
    Ok((result, summary))
}
