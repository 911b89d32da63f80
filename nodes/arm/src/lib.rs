//! The 3-DOF arm of seed 001 (the deep-RL arm draft) and the lecture's reaching example
//! (seed 000), as pure logic for the `sim`, `q_trainer` and `policy_executor` nodes:
//!
//! | module | owns |
//! | --- | --- |
//! | [`params`] | arm parameters (`params/arm.yaml`, section `arm`), validation |
//! | [`kinematics`] | forward kinematics (nalgebra) |
//! | [`contact`] | capsule/cylinder/ground contacts, the `/arm/contact` strings |
//! | [`sim`] | joint velocity control, object placement, reset, ROS message builders |
//! | [`env`] | the draft's episode: `updateAgent` actions, rewards, win/loss, goals |
//! | [`tiles`] | tile coding (Sherstov & Stone) |
//! | [`learner`] | tile-coded Q-learning: `Learner`, `train` |
//! | [`learning`] | the learner as the decider of the executor's episodes (online learning) |
//! | [`policy`] | the policy file, the greedy executor loop, `evaluate` |
//! | [`episodes`] | the executor's episodes against the sim's arm: reset, decision clock, ends (one state machine for the executor, the online trainer and `nodeloop`) |
//! | [`nodeloop`] | the sim ↔ executor message loop in process (optional latency), for any decider |
//! | [`dqn`] | the draft's DQN (experience replay, fixed Q-targets) for comparison |
//!
//! No DDS here: the node wrappers call these per tick.

mod codec;
pub mod contact;
pub mod dqn;
pub mod env;
pub mod episodes;
mod error;
pub mod kinematics;
pub mod learner;
pub mod learning;
pub mod nodeloop;
pub mod params;
pub mod policy;
pub mod sim;
pub mod ticker;
pub mod tiles;

pub use contact::{Contact, ObjectCylinder};
pub use env::{
    ArmEnv, ArmObservation, EnvConfig, EpisodeScore, Goal, Outcome, RewardConfig, StepResult,
};
pub use error::ArmError;
pub use kinematics::{ArmPose, forward_kinematics};
pub use learner::{
    Learned, Learner, TrainConfig, TrainProgress, TrainResult, train, train_in, train_with,
};
pub use learning::LearningDecider;
pub use params::{ArmParams, DEFAULT_PARAMS_FILE};
pub use policy::{ArmPolicy, EvalReport, PolicyRunner, evaluate};
pub use sim::ArmSim;
