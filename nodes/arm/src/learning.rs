//! The [`Learner`] as the [`Decider`] of the executor's episodes ([`crate::episodes`]): its
//! decisions are ε-greedy actions on what the node sees (joint angles, the commanded
//! velocities it holds, the object of `/arm/target`), applied to the velocities as the
//! draft's `updateAgent` does ([`apply_action`]), each scored from the next decision's joint
//! states by the model's own rule ([`EpisodeScore`]: the smoothed decrease of the
//! gripper–object gap, win or loss at the end). Fed the sim's arm, through DDS
//! (`q_trainer train --task arm --online`) or in process ([`crate::nodeloop`]), it learns
//! what [`crate::train_with`] learns on the same placements, bit for bit.

use crate::ArmError;
use crate::contact::{Contact, classify};
use crate::env::{ArmObservation, EpisodeScore, Outcome, apply_action};
use crate::episodes::Decider;
use crate::kinematics::forward_kinematics;
use crate::learner::{Learner, TrainProgress};
use crate::sim::{gripper_object_gap_m, object_of_target};

/// The learner deciding the episodes; `progress` gets each ended episode's figures.
pub struct LearningDecider<F> {
    learner: Learner,
    /// The listing's `vel[]`: the commanded joint velocities [rad/s].
    vel_radps: [f64; 3],
    score: EpisodeScore,
    /// The gripper–object gap at the last decision [m].
    gap_m: f64,
    late_contacts: u64,
    progress: F,
}

impl<F: FnMut(&TrainProgress)> LearningDecider<F> {
    /// `learner` deciding (its arm gives the gap and the contact check).
    pub fn new(learner: Learner, progress: F) -> Self {
        let reward = learner.config().env.reward;
        LearningDecider {
            learner,
            vel_radps: [0.0; 3],
            score: EpisodeScore::new(reward, 0.0),
            gap_m: 0.0,
            late_contacts: 0,
            progress,
        }
    }

    /// The learner, at the run's end.
    pub fn into_learner(self) -> Learner {
        self.learner
    }

    /// Decisions taken with the arm already touching something by the joint states (their
    /// `/arm/contact` not yet arrived): 0 when the run is the model's.
    pub fn late_contacts(&self) -> u64 {
        self.late_contacts
    }
}

impl<F: FnMut(&TrainProgress)> Decider for LearningDecider<F> {
    fn decide(
        &mut self,
        first: bool,
        joint_positions_rad: [f64; 3],
        object_position_m: [f64; 3],
    ) -> Result<[f64; 3], ArmError> {
        let params = self.learner.params();
        let object = object_of_target(params, object_position_m);
        let pose = forward_kinematics(params, &joint_positions_rad);
        self.gap_m = gripper_object_gap_m(params, &pose, &object);
        if classify(params, &pose, &object) != Contact::None {
            self.late_contacts += 1;
        }
        let env = self.learner.config().env;
        if first {
            self.vel_radps = [0.0; 3];
            self.score = EpisodeScore::new(env.reward, self.gap_m);
        }
        let obs = ArmObservation {
            joint_positions_rad,
            joint_velocities_radps: self.vel_radps,
            object_position_m,
        };
        let action = if first {
            self.learner.begin(&obs)
        } else {
            let reward = self.score.reward(Outcome::Running, self.gap_m);
            self.learner.step(reward, &obs)
        };
        apply_action(&mut self.vel_radps, action, &env);
        Ok(self.vel_radps)
    }

    fn episode_ended(&mut self, outcome: Outcome, decisions: u32) -> Result<(), ArmError> {
        if decisions == 0 {
            // The arm stands upright and still before its first decision: no episode the
            // learner could have taken part in.
            return Err(ArmError::NoDecision(outcome.status()));
        }
        let reward = self.score.reward(outcome, self.gap_m);
        let progress = self.learner.end(reward, outcome);
        (self.progress)(&progress);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nodeloop::run_decider_loop;
    use crate::{ArmEnv, ArmParams, Goal, TrainConfig, train_with};

    fn config(goal: Goal, episodes: u32) -> TrainConfig {
        let mut c = TrainConfig::new(goal);
        c.episodes = episodes;
        c.epsilon_decay_episodes = episodes * 2 / 3;
        c
    }

    /// The learner fed by the executor's episodes on the sim's arm (in process) and by the
    /// model: the same policy, byte for byte.
    fn same_as_the_model(goal: Goal, episodes: u32, seed: u64, object_seed: u64) {
        let params = ArmParams::default();
        let c = config(goal, episodes);
        let mut ended = Vec::new();
        let decider = LearningDecider::new(
            Learner::new(&params, &c, seed).unwrap(),
            |p: &TrainProgress| ended.push(p.episode),
        );
        let (decider, outcomes) =
            run_decider_loop(decider, &c.env, params.clone(), episodes, object_seed, 0).unwrap();
        assert_eq!(decider.late_contacts(), 0);
        let looped = decider.into_learner().finish();
        let env = ArmEnv::new(params.clone(), c.env, object_seed).unwrap();
        let model = train_with(env, Learner::new(&params, &c, seed).unwrap(), |_| {}).unwrap();
        assert_eq!(looped.policy.to_json(), model.policy.to_json());
        assert_eq!(looped.wins, model.wins);
        assert_eq!(outcomes.len(), episodes as usize);
        assert_eq!(ended, (0..episodes).collect::<Vec<_>>());
    }

    #[test]
    fn learning_through_the_executors_episodes_is_learning_in_the_model() {
        same_as_the_model(Goal::Any, 150, 3, 6);
        same_as_the_model(Goal::Gripper, 100, 8, 2);
    }

    #[test]
    fn an_episode_without_a_decision_is_refused_by_name() {
        let params = ArmParams::default();
        let c = config(Goal::Any, 5);
        let mut d = LearningDecider::new(
            Learner::new(&params, &c, 1).unwrap(),
            |_: &TrainProgress| {},
        );
        let e = d.episode_ended(Outcome::Ground, 0).expect_err("refused");
        assert!(e.to_string().contains("before its first decision"), "{e}");
    }
}
