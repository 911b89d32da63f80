//! The draft's learning problem (seed 001, sections 3–5) as an episodic environment:
//! the `ArmPlugin::updateAgent()` action set, the episode ends on object touch (win), ground
//! contact or timeout (loss), the smoothed moving-average interim reward, and the lecture's
//! alternative reward (seed 000, "Example Application: Reaching").

use serde::{Deserialize, Serialize};

use crate::contact::Contact;
use crate::sim::ArmSim;
use crate::{ArmError, ArmParams};

/// Number of actions: one +Δ and one −Δ per joint (seed 001 §3, `updateAgent`).
pub const NUM_ACTIONS: usize = 6;

/// Action names in index order: action a acts on joint a/2, + for even a, − for odd a.
pub const ACTION_NAMES: [&str; NUM_ACTIONS] = [
    "base_joint+",
    "base_joint-",
    "shoulder_joint+",
    "shoulder_joint-",
    "elbow_joint+",
    "elbow_joint-",
];

/// Which touch wins (seed 001 §1: "the first is to touch the cylindrical object with any
/// part of the robot; the second, more difficult, goal is to touch [it] with the … end
/// effector").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Goal {
    /// Any part of the arm touching the object wins.
    Any,
    /// Only the gripper touching the object wins; a link touching it first loses.
    Gripper,
}

impl Goal {
    /// `any` or `gripper` (the `--goal` values of DESIGN.md).
    pub fn as_str(self) -> &'static str {
        match self {
            Goal::Any => "any",
            Goal::Gripper => "gripper",
        }
    }
}

impl std::str::FromStr for Goal {
    type Err = ArmError;
    fn from_str(s: &str) -> Result<Self, ArmError> {
        match s {
            "any" => Ok(Goal::Any),
            "gripper" => Ok(Goal::Gripper),
            _ => Err(ArmError::Config {
                key: "goal",
                expected: "any or gripper".to_owned(),
                got: s.to_owned(),
            }),
        }
    }
}

/// The interim and final rewards.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RewardConfig {
    /// Seed 001 §5 listing: `avgGoalDelta = avgGoalDelta·s + distDelta·(1 − s)` each step,
    /// `REWARD_WIN` / `REWARD_LOSS` at the end.
    Draft {
        /// The listing's smoothing factor s (0.5 there), in [0, 1).
        smoothing: f64,
        /// Scale of the interim reward per metre of distance decrease [1/m].
        interim_scale_per_m: f64,
        /// `REWARD_WIN`.
        win: f64,
        /// `REWARD_LOSS` (ground, link touch in gripper mode, timeout).
        loss: f64,
    },
    /// Seed 000, reaching: +100 at the goal, (d_{t−1} − d_t)·k per step, −1 per step.
    Lecture {
        /// Reward on reaching the goal (+100 in the lecture).
        goal: f64,
        /// Scale k of the distance decrease [1/m].
        progress_scale_per_m: f64,
        /// Reward of every step (−1 in the lecture).
        step: f64,
        /// Reward on a loss (the lecture has no ground; our choice).
        loss: f64,
    },
}

impl RewardConfig {
    /// The draft's reward with our scale: s = 0.5 as in the listing.
    pub fn draft() -> Self {
        RewardConfig::Draft {
            smoothing: 0.5,
            interim_scale_per_m: 20.0,
            win: 10.0,
            loss: -10.0,
        }
    }

    /// The lecture's reward: +100, d_{t−1} − d_t (per cm), −1 per step.
    pub fn lecture() -> Self {
        RewardConfig::Lecture {
            goal: 100.0,
            progress_scale_per_m: 100.0,
            step: -1.0,
            loss: -100.0,
        }
    }
}

/// Settings of the episode; they go into the policy file, since the executor must act with
/// the same Δ, clamp and period.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Which touch wins.
    pub goal: Goal,
    /// The listing's `actionVelDelta` [rad/s].
    pub action_vel_delta_radps: f64,
    /// The listing's `VELOCITY_MIN` [rad/s].
    pub velocity_min_radps: f64,
    /// The listing's `VELOCITY_MAX` [rad/s].
    pub velocity_max_radps: f64,
    /// Time between two agent actions [s].
    pub action_period_s: f64,
    /// Sim steps per action (contacts are checked after each) [1].
    pub substeps: u32,
    /// Episode timeout in actions (a loss, seed 001 §3) [1].
    pub max_steps: u32,
    /// Rewards.
    pub reward: RewardConfig,
}

impl EnvConfig {
    /// Our defaults for `goal`.
    pub fn new(goal: Goal) -> Self {
        EnvConfig {
            goal,
            action_vel_delta_radps: 0.25,
            velocity_min_radps: -1.0,
            velocity_max_radps: 1.0,
            action_period_s: 0.05,
            substeps: 5,
            max_steps: 150,
            reward: RewardConfig::draft(),
        }
    }

    /// Range checks.
    pub fn validate(&self, params: &ArmParams) -> Result<(), ArmError> {
        let bad = |key: &'static str, expected: String, got: f64| {
            Err(ArmError::Config {
                key,
                expected,
                got: got.to_string(),
            })
        };
        let vmax = params
            .joint_velocity_limit_radps
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if !(self.action_vel_delta_radps > 0.0 && self.action_vel_delta_radps <= vmax) {
            return bad(
                "action_vel_delta_radps",
                format!("in (0, {vmax}] rad/s"),
                self.action_vel_delta_radps,
            );
        }
        if !(self.velocity_max_radps > 0.0 && self.velocity_max_radps <= vmax) {
            return bad(
                "velocity_max_radps",
                format!("in (0, {vmax}] rad/s (the joint limit)"),
                self.velocity_max_radps,
            );
        }
        if !(self.velocity_min_radps < 0.0 && self.velocity_min_radps >= -vmax) {
            return bad(
                "velocity_min_radps",
                format!("in [-{vmax}, 0) rad/s"),
                self.velocity_min_radps,
            );
        }
        if !(self.action_period_s > 0.0 && self.action_period_s <= 1.0) {
            return bad(
                "action_period_s",
                "in (0, 1] s".to_owned(),
                self.action_period_s,
            );
        }
        if self.substeps == 0 || self.substeps > 1000 {
            return bad(
                "substeps",
                "in [1, 1000]".to_owned(),
                f64::from(self.substeps),
            );
        }
        if self.max_steps == 0 {
            return bad("max_steps", "≥ 1".to_owned(), 0.0);
        }
        if let RewardConfig::Draft { smoothing, .. } = self.reward
            && !(0.0..1.0).contains(&smoothing)
        {
            return bad("reward.smoothing", "in [0, 1)".to_owned(), smoothing);
        }
        Ok(())
    }
}

/// What the agent sees: the joint angles from `/arm/joint_states`, the velocities it commands
/// (the listing's `vel[]` array, held by the agent), and the object from `/arm/target`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmObservation {
    /// Joint angles [rad], base, shoulder, elbow.
    pub joint_positions_rad: [f64; 3],
    /// Commanded joint velocities (the listing's `vel`) [rad/s].
    pub joint_velocities_radps: [f64; 3],
    /// Object centroid in `arm_base` [m].
    pub object_position_m: [f64; 3],
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Still going.
    Running,
    /// The goal's touch happened.
    Win,
    /// Ground contact.
    Ground,
    /// A link (not the gripper) touched the object in gripper mode.
    LinkTouch,
    /// `max_steps` actions without a touch.
    Timeout,
}

impl Outcome {
    /// The `/executor/status` wording for an ended episode.
    pub fn status(self) -> &'static str {
        match self {
            Outcome::Running => "driving",
            Outcome::Win => "reached",
            Outcome::Ground => "failed: ground contact",
            Outcome::LinkTouch => "failed: object touched by a link, not the gripper",
            Outcome::Timeout => "failed: timeout",
        }
    }

    /// The outcome of a contact under `goal` (`Running` for no contact).
    pub fn of_contact(contact: Contact, goal: Goal) -> Self {
        match (contact, goal) {
            (Contact::None, _) => Outcome::Running,
            (Contact::Ground, _) => Outcome::Ground,
            (Contact::ObjectGripper, _) | (Contact::ObjectLink, Goal::Any) => Outcome::Win,
            (Contact::ObjectLink, Goal::Gripper) => Outcome::LinkTouch,
        }
    }
}

/// Seed 001 §3, `ArmPlugin::updateAgent()`, line for line:
/// ```text
/// if (action % 2 == 0) velocity = vel[action/2] + actionVelDelta;
/// else                 velocity = vel[action/2] - actionVelDelta;
/// if (velocity < VELOCITY_MIN) velocity = VELOCITY_MIN;
/// if (velocity > VELOCITY_MAX) velocity = VELOCITY_MAX;
/// vel[action/2] = velocity;
/// ```
/// An action ≥ 6 leaves `vel` unchanged.
#[allow(clippy::manual_is_multiple_of)] // kept as the listing writes it
pub fn apply_action(vel_radps: &mut [f64; 3], action: usize, config: &EnvConfig) {
    let Some(v) = vel_radps.get_mut(action / 2) else {
        return;
    };
    let mut velocity = if action % 2 == 0 {
        *v + config.action_vel_delta_radps
    } else {
        *v - config.action_vel_delta_radps
    };
    if velocity < config.velocity_min_radps {
        velocity = config.velocity_min_radps;
    }
    if velocity > config.velocity_max_radps {
        velocity = config.velocity_max_radps;
    }
    *v = velocity;
}

/// One step's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    /// Observation after the step.
    pub obs: ArmObservation,
    /// Reward of the step.
    pub reward: f64,
    /// True when the episode is over.
    pub done: bool,
    /// How it ended (`Running` while not done).
    pub outcome: Outcome,
}

/// The rewards of one episode (seed 001 §5 listing, or the lecture's reaching example) from
/// the gripper–object gap after each step: what [`ArmEnv`] scores its steps with, and what
/// `q_trainer train --task arm --online` scores the sim's arm with through DDS, so both
/// learn from the same numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeScore {
    reward: RewardConfig,
    last_goal_distance_m: f64,
    avg_goal_delta_m: f64,
}

impl EpisodeScore {
    /// A new episode whose gripper starts `start_distance_m` from the object.
    pub fn new(reward: RewardConfig, start_distance_m: f64) -> Self {
        EpisodeScore {
            reward,
            last_goal_distance_m: start_distance_m,
            avg_goal_delta_m: 0.0,
        }
    }

    /// The reward of a step after which the gripper is `distance_m` from the object and the
    /// episode stands at `outcome` (constant once it has ended).
    pub fn reward(&mut self, outcome: Outcome, distance_m: f64) -> f64 {
        let dist_delta_m = self.last_goal_distance_m - distance_m;
        self.last_goal_distance_m = distance_m;
        match self.reward {
            RewardConfig::Draft {
                smoothing,
                interim_scale_per_m,
                win,
                loss,
            } => match outcome {
                Outcome::Running => {
                    // seed 001 §5 listing: avgGoalDelta = avgGoalDelta·0.5 + distDelta·(1 − 0.5)
                    self.avg_goal_delta_m =
                        self.avg_goal_delta_m * smoothing + dist_delta_m * (1.0 - smoothing);
                    self.avg_goal_delta_m * interim_scale_per_m
                }
                Outcome::Win => win,
                Outcome::Ground | Outcome::LinkTouch | Outcome::Timeout => loss,
            },
            RewardConfig::Lecture {
                goal,
                progress_scale_per_m,
                step,
                loss,
            } => match outcome {
                Outcome::Win => goal,
                Outcome::Running => dist_delta_m * progress_scale_per_m + step,
                Outcome::Ground | Outcome::LinkTouch | Outcome::Timeout => loss,
            },
        }
    }
}

/// The episodic environment over [`ArmSim`].
#[derive(Clone, Debug)]
pub struct ArmEnv {
    sim: ArmSim,
    config: EnvConfig,
    vel_radps: [f64; 3],
    steps: u32,
    score: EpisodeScore,
}

impl ArmEnv {
    /// An environment whose object placements follow `seed` (ChaCha8).
    pub fn new(params: ArmParams, config: EnvConfig, seed: u64) -> Result<Self, ArmError> {
        config.validate(&params)?;
        let sim = ArmSim::new(params, seed)?;
        let score = EpisodeScore::new(config.reward, sim.gripper_object_distance_m());
        Ok(ArmEnv {
            sim,
            config,
            vel_radps: [0.0; 3],
            steps: 0,
            score,
        })
    }

    /// Starts an episode: arm upright, object (re-)placed.
    pub fn reset(&mut self) -> ArmObservation {
        self.sim.reset();
        self.vel_radps = [0.0; 3];
        self.steps = 0;
        self.score = EpisodeScore::new(self.config.reward, self.sim.gripper_object_distance_m());
        self.observation()
    }

    /// The current observation.
    pub fn observation(&self) -> ArmObservation {
        let c = self.sim.object().centroid_m();
        ArmObservation {
            joint_positions_rad: self.sim.joint_positions_rad(),
            joint_velocities_radps: self.vel_radps,
            object_position_m: [c.x, c.y, c.z],
        }
    }

    /// The simulated arm (for drawing or checks).
    pub fn sim(&self) -> &ArmSim {
        &self.sim
    }

    /// The episode settings.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Applies `action` (the listing's mapping), runs the arm for one action period and
    /// returns the reward and whether the episode ended.
    pub fn step(&mut self, action: usize) -> StepResult {
        apply_action(&mut self.vel_radps, action, &self.config);
        self.sim.set_velocity_command(self.vel_radps);
        let dt_s = self.config.action_period_s / f64::from(self.config.substeps);
        let mut contact = Contact::None;
        for _ in 0..self.config.substeps {
            contact = self.sim.step(dt_s);
            if contact != Contact::None {
                break;
            }
        }
        self.steps += 1;
        let mut outcome = Outcome::of_contact(contact, self.config.goal);
        if outcome == Outcome::Running && self.steps >= self.config.max_steps {
            outcome = Outcome::Timeout;
        }
        let reward = self
            .score
            .reward(outcome, self.sim.gripper_object_distance_m());
        StepResult {
            obs: self.observation(),
            reward,
            done: outcome != Outcome::Running,
            outcome,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_mapping_follows_the_listing() {
        let c = EnvConfig::new(Goal::Any); // Δ = 0.25, clamp [−1, 1]
        let mut vel = [0.0; 3];
        apply_action(&mut vel, 0, &c); // even: joint 0 += Δ
        assert_eq!(vel, [0.25, 0.0, 0.0]);
        apply_action(&mut vel, 3, &c); // odd: joint 1 −= Δ
        assert_eq!(vel, [0.25, -0.25, 0.0]);
        apply_action(&mut vel, 4, &c); // even: joint 2 += Δ
        assert_eq!(vel, [0.25, -0.25, 0.25]);
        apply_action(&mut vel, 1, &c); // odd: joint 0 −= Δ
        assert_eq!(vel, [0.0, -0.25, 0.25]);
        for _ in 0..10 {
            apply_action(&mut vel, 5, &c); // clamped at VELOCITY_MIN
            apply_action(&mut vel, 2, &c); // clamped at VELOCITY_MAX
        }
        assert_eq!(vel, [0.0, 1.0, -1.0]);
        apply_action(&mut vel, 6, &c); // not an action: unchanged
        assert_eq!(vel, [0.0, 1.0, -1.0]);
    }

    #[test]
    fn outcome_of_contact_per_goal() {
        use Contact::*;
        assert_eq!(Outcome::of_contact(ObjectLink, Goal::Any), Outcome::Win);
        assert_eq!(
            Outcome::of_contact(ObjectLink, Goal::Gripper),
            Outcome::LinkTouch
        );
        assert_eq!(
            Outcome::of_contact(ObjectGripper, Goal::Gripper),
            Outcome::Win
        );
        assert_eq!(Outcome::of_contact(Ground, Goal::Any), Outcome::Ground);
        assert_eq!(Outcome::of_contact(None, Goal::Any), Outcome::Running);
    }

    #[test]
    fn doing_nothing_times_out_with_the_loss_reward() {
        let mut c = EnvConfig::new(Goal::Any);
        c.max_steps = 5;
        let mut env = ArmEnv::new(ArmParams::default(), c, 3).unwrap();
        env.reset();
        // alternate +Δ/−Δ on the base: velocity 0.25, 0, 0.25, … never reaches the object
        let mut last = None;
        for i in 0..5 {
            last = Some(env.step(i % 2));
        }
        let last = last.unwrap();
        assert!(last.done);
        assert_eq!(last.outcome, Outcome::Timeout);
        assert_eq!(last.reward, -10.0);
    }

    #[test]
    fn interim_reward_is_the_smoothed_distance_decrease() {
        let mut env = ArmEnv::new(ArmParams::default(), EnvConfig::new(Goal::Any), 3).unwrap();
        env.reset();
        let d0 = env.sim().gripper_object_distance_m();
        let r1 = env.step(2); // shoulder forward: gripper moves towards the object
        let d1 = env.sim().gripper_object_distance_m();
        // avg = 0·0.5 + (d0 − d1)·0.5, times the scale 20
        assert!((r1.reward - (d0 - d1) * 0.5 * 20.0).abs() < 1e-12);
        assert!(r1.reward > 0.0);
        let r2 = env.step(2);
        let d2 = env.sim().gripper_object_distance_m();
        let avg = ((d0 - d1) * 0.5) * 0.5 + (d1 - d2) * 0.5;
        assert!((r2.reward - avg * 20.0).abs() < 1e-12);
    }

    #[test]
    fn swinging_forward_wins_any_part() {
        let mut env = ArmEnv::new(ArmParams::default(), EnvConfig::new(Goal::Any), 3).unwrap();
        env.reset();
        let mut r = env.step(2);
        while !r.done {
            r = env.step(2);
        }
        assert_eq!(r.outcome, Outcome::Win, "{:?}", env.sim().contact());
    }

    #[test]
    fn the_gap_from_the_messages_is_the_models_gap_exactly() {
        use crate::sim::{gripper_object_gap_m, object_of_target, positions_from_joint_state};
        let params = ArmParams::default();
        let mut env = ArmEnv::new(params.clone(), EnvConfig::new(Goal::Any), 3).unwrap();
        env.reset();
        let mut score =
            EpisodeScore::new(env.config().reward, env.sim().gripper_object_distance_m());
        for action in [2, 2, 4, 0, 3, 2] {
            let r = env.step(action);
            let stamp = msgs::Time::default();
            let q = positions_from_joint_state(&env.sim().joint_state_msg(stamp)).unwrap();
            let p = env.sim().target_msg(stamp).point;
            let object = object_of_target(&params, [p.x, p.y, p.z]);
            let pose = crate::forward_kinematics(&params, &q);
            let gap = gripper_object_gap_m(&params, &pose, &object);
            assert_eq!(gap, env.sim().gripper_object_distance_m());
            assert_eq!(
                score.reward(r.outcome, gap),
                r.reward,
                "scored as the model scores"
            );
        }
    }
}
