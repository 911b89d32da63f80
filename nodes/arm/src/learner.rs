//! Q-learning over the continuous arm state with tile coding (seed 000: the Q-learning
//! algorithm box, "off-policy TD control", and the tile-coding pointer to Sherstov & Stone),
//! ε-greedy with a linear schedule, seeded throughout.
//!
//! Q(s, a) = Σ_tilings w[tile(s), a]; update w += (α / n) · (r + γ max_a' Q(s', a') − Q(s, a))
//! for the n active tiles (Q(terminal, ·) = 0).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::{ArmEnv, ArmObservation, EnvConfig, Goal, NUM_ACTIONS, Outcome, StepResult};
use crate::policy::{ArmPolicy, TrainingStats};
use crate::tiles::TileCoder;
use crate::{ArmError, ArmParams};

/// Name and layout of the state vector the tiles are laid over (goes into the policy file).
pub const STATE_ENCODING: &str = "arm-v1: [base_yaw_error_rad, shoulder_rad, elbow_rad, \
     base_vel_radps, shoulder_vel_radps, elbow_vel_radps, object_distance_m]";

/// Dimension of the state vector of [`STATE_ENCODING`].
pub const STATE_DIM: usize = 7;

/// The state vector from what the node observes: joint angles (`/arm/joint_states`), its
/// own commanded velocities (the listing's `vel[]`) and the object (`/arm/target`).
/// The object enters as its bearing relative to the base yaw and its horizontal distance, so
/// the policy is the same for every bearing.
pub fn state_vector(obs: &ArmObservation) -> [f64; STATE_DIM] {
    let [q0, q1, q2] = obs.joint_positions_rad;
    let [v0, v1, v2] = obs.joint_velocities_radps;
    let [ox, oy, _] = obs.object_position_m;
    let bearing = oy.atan2(ox);
    let yaw_error = wrap_angle(q0 - bearing);
    [yaw_error, q1, q2, v0, v1, v2, ox.hypot(oy)]
}

fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if w.is_finite() { w } else { 0.0 }
}

/// Training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Training episodes.
    pub episodes: u32,
    /// Step size α, shared among the active tiles (each gets α / num_tilings).
    pub alpha: f64,
    /// Discount γ.
    pub gamma: f64,
    /// ε at the first episode.
    pub epsilon_start: f64,
    /// ε from `epsilon_decay_episodes` on (linear in between).
    pub epsilon_end: f64,
    /// Episodes over which ε falls linearly.
    pub epsilon_decay_episodes: u32,
    /// Number of tilings.
    pub num_tilings: usize,
    /// Tile width per state dimension (order of [`STATE_ENCODING`]).
    pub tile_widths: [f64; STATE_DIM],
    /// log2 of the hashed tiles per action.
    pub memory_bits: u32,
    /// The episode settings.
    pub env: EnvConfig,
}

impl TrainConfig {
    /// Our tuned defaults for `goal`.
    pub fn new(goal: Goal) -> Self {
        TrainConfig {
            episodes: 30000,
            alpha: 0.2,
            gamma: 0.98,
            epsilon_start: 0.3,
            epsilon_end: 0.0,
            epsilon_decay_episodes: 20000,
            num_tilings: 16,
            tile_widths: [0.3, 0.3, 0.3, 0.5, 0.5, 0.5, 0.1],
            memory_bits: 20,
            env: EnvConfig::new(goal),
        }
    }

    /// ε of episode `episode` (linear schedule).
    pub fn epsilon(&self, episode: u32) -> f64 {
        if episode >= self.epsilon_decay_episodes || self.epsilon_decay_episodes == 0 {
            return self.epsilon_end;
        }
        let f = f64::from(episode) / f64::from(self.epsilon_decay_episodes);
        self.epsilon_start + (self.epsilon_end - self.epsilon_start) * f
    }

    fn validate(&self, params: &ArmParams) -> Result<(), ArmError> {
        let bad = |key: &'static str, expected: &str, got: f64| {
            Err(ArmError::Config {
                key,
                expected: expected.to_owned(),
                got: got.to_string(),
            })
        };
        if self.episodes == 0 {
            return bad("episodes", "≥ 1", 0.0);
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return bad("alpha", "in (0, 1]", self.alpha);
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", "in [0, 1]", self.gamma);
        }
        for (key, e) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ] {
            if !(0.0..=1.0).contains(&e) {
                return bad(key, "in [0, 1]", e);
            }
        }
        self.env.validate(params)
    }
}

/// What the progress callback receives after each training episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainProgress {
    /// Episode index, from 0.
    pub episode: u32,
    /// Total episodes.
    pub episodes: u32,
    /// Undiscounted return of the episode.
    pub episode_return: f64,
    /// How it ended.
    pub outcome: Outcome,
    /// Wins / episodes over the last (up to) 100 episodes.
    pub success_rate: f64,
    /// ε used in the episode.
    pub epsilon: f64,
}

/// A trained policy and its learning curve.
#[derive(Clone, Debug)]
pub struct TrainResult {
    /// The greedy policy.
    pub policy: ArmPolicy,
    /// Win (true) or loss of every training episode, in order.
    pub wins: Vec<bool>,
    /// Agent steps taken in training.
    pub steps: u64,
}

/// The Q-function being learned.
pub(crate) struct QFunction<'a> {
    pub(crate) coder: &'a TileCoder,
    pub(crate) weights: &'a [f32],
}

impl QFunction<'_> {
    /// Q(s, ·) for the active tiles.
    pub(crate) fn values(&self, tiles: &[usize]) -> [f64; NUM_ACTIONS] {
        let mut q = [0.0f64; NUM_ACTIONS];
        for t in tiles {
            let row = &self.weights[t * NUM_ACTIONS..(t + 1) * NUM_ACTIONS];
            for (qa, w) in q.iter_mut().zip(row) {
                *qa += f64::from(*w);
            }
        }
        q
    }

    /// The active tiles of an observation.
    pub(crate) fn tiles(&self, obs: &ArmObservation, out: &mut [usize]) {
        self.coder.active_tiles(&state_vector(obs), out);
    }
}

/// Index of the largest value; ties go to the lowest index, NaN never wins.
pub(crate) fn argmax(q: &[f64; NUM_ACTIONS]) -> usize {
    let mut best: Option<usize> = None;
    for (a, qa) in q.iter().enumerate() {
        if qa.is_nan() {
            continue;
        }
        match best {
            Some(b) if *qa <= q[b] => {}
            _ => best = Some(a),
        }
    }
    best.unwrap_or(0)
}

/// Seed salts of the three independent random streams of training (the training seed is
/// XORed with each): tiling offsets, object placements, ε-greedy exploration.
const TILING_STREAM: u64 = 0x0071_11e5;
const OBJECT_STREAM: u64 = 0x000b_1ec7;
const EXPLORATION_STREAM: u64 = 0x00e9_5110;

/// What [`Learner::learn`] gives back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Learned {
    /// The episode goes on with this action.
    Next(usize),
    /// The episode ended; its figures.
    Ended(TrainProgress),
}

/// Tile-coded Q-learning one step at a time, fed by any source of episodes: the arm model
/// ([`train`]), or the sim's arm through DDS (`q_trainer train --task arm --online`, which
/// scores its steps with the same [`crate::env::EpisodeScore`]). The same steps give the
/// same weights, bit for bit, whichever fed them.
pub struct Learner {
    params: ArmParams,
    config: TrainConfig,
    seed: u64,
    coder: TileCoder,
    weights: Vec<f32>,
    rng: ChaCha8Rng,
    step_size: f32,
    tiles: Vec<usize>,
    next_tiles: Vec<usize>,
    /// Q(s, ·) of the state the last action was taken in.
    q: [f64; NUM_ACTIONS],
    action: usize,
    /// Episodes ended so far.
    episode: u32,
    epsilon: f64,
    episode_return: f64,
    steps: u64,
    wins: Vec<bool>,
}

impl Learner {
    /// A learner with zero weights for `params` under `config`; `seed` drives the tiling
    /// offsets and the exploration (independent streams).
    pub fn new(params: &ArmParams, config: &TrainConfig, seed: u64) -> Result<Self, ArmError> {
        config.validate(params)?;
        let coder = TileCoder::new(
            config.num_tilings,
            config.tile_widths.to_vec(),
            config.memory_bits,
            seed ^ TILING_STREAM,
        )?;
        let weights = vec![0.0f32; coder.memory_size() * NUM_ACTIONS];
        Ok(Learner::with_q(params, config, seed, coder, weights))
    }

    /// A learner that goes on from `policy`'s tiles and weights (fine-tuning, `--init`):
    /// refused, naming what differs, if `policy` was trained for another arm, goal, episode
    /// settings or γ than `params` / `config`. The tiling is the policy's (`config`'s
    /// tiling settings are not used); `seed` drives the exploration.
    pub fn from_policy(
        policy: &ArmPolicy,
        params: &ArmParams,
        config: &TrainConfig,
        seed: u64,
    ) -> Result<Self, ArmError> {
        config.validate(params)?;
        policy.check_matches(params, Some(config.env.goal))?;
        let (coder, weights, gamma) = policy.q_parts();
        if *policy.env_config() != config.env {
            return Err(ArmError::Mismatch(format!(
                "trained with other episode settings ({:?}) than this run's ({:?})",
                policy.env_config(),
                config.env
            )));
        }
        if gamma != config.gamma {
            return Err(ArmError::Mismatch(format!(
                "trained with gamma (γ) {gamma}, this run has {}",
                config.gamma
            )));
        }
        Ok(Learner::with_q(
            params,
            config,
            seed,
            coder.clone(),
            weights.to_vec(),
        ))
    }

    fn with_q(
        params: &ArmParams,
        config: &TrainConfig,
        seed: u64,
        coder: TileCoder,
        weights: Vec<f32>,
    ) -> Self {
        let n = coder.num_tilings;
        Learner {
            params: params.clone(),
            config: config.clone(),
            seed,
            weights,
            coder,
            rng: ChaCha8Rng::seed_from_u64(seed ^ EXPLORATION_STREAM),
            step_size: (config.alpha / n as f64) as f32,
            tiles: vec![0usize; n],
            next_tiles: vec![0usize; n],
            q: [0.0; NUM_ACTIONS],
            action: 0,
            episode: 0,
            epsilon: config.epsilon(0),
            episode_return: 0.0,
            steps: 0,
            wins: Vec::with_capacity(config.episodes.min(1_000_000) as usize),
        }
    }

    /// Episodes ended so far.
    pub fn episodes_done(&self) -> u32 {
        self.episode
    }

    /// All of `config.episodes` have ended.
    pub fn done(&self) -> bool {
        self.episode >= self.config.episodes
    }

    /// The arm it learns for.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }

    /// The training settings.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    fn q_fn(&self) -> QFunction<'_> {
        QFunction {
            coder: &self.coder,
            weights: &self.weights,
        }
    }

    /// ε-greedy on `self.q` with the episode's ε.
    fn choose(&mut self) -> usize {
        self.action = if self.rng.random::<f64>() < self.epsilon {
            self.rng.random_range(0..NUM_ACTIONS)
        } else {
            argmax(&self.q)
        };
        self.action
    }

    /// Starts an episode at its first observation (arm upright, the object placed); returns
    /// the first action.
    pub fn begin(&mut self, obs: &ArmObservation) -> usize {
        self.epsilon = self.config.epsilon(self.episode);
        self.episode_return = 0.0;
        let mut tiles = std::mem::take(&mut self.tiles);
        self.q_fn().tiles(obs, &mut tiles);
        self.q = self.q_fn().values(&tiles);
        self.tiles = tiles;
        self.choose()
    }

    /// [`Self::step`] or [`Self::end`], as `step.done` says.
    pub fn learn(&mut self, step: &StepResult) -> Learned {
        if step.done {
            Learned::Ended(self.end(step.reward, step.outcome))
        } else {
            Learned::Next(self.step(step.reward, &step.obs))
        }
    }

    /// The last action gave `reward` and the episode goes on at `obs`: the Q-learning
    /// update w += (α / n) · δ on the active tiles, δ = r + γ max_a' Q(s', a') − Q(s, a);
    /// returns the next action.
    pub fn step(&mut self, reward: f64, obs: &ArmObservation) -> usize {
        let mut next_tiles = std::mem::take(&mut self.next_tiles);
        self.q_fn().tiles(obs, &mut next_tiles);
        let next_q = self.q_fn().values(&next_tiles);
        self.next_tiles = next_tiles;
        self.update(reward, reward + self.config.gamma * next_q[argmax(&next_q)]);
        std::mem::swap(&mut self.tiles, &mut self.next_tiles);
        // The update may have moved Q(s', ·) if s and s' share tiles: recompute.
        self.q = if self.tiles.iter().any(|t| self.next_tiles.contains(t)) {
            self.q_fn().values(&self.tiles)
        } else {
            next_q
        };
        self.choose()
    }

    /// The last action gave `reward` and ended the episode with `outcome` (Q(terminal, ·)
    /// = 0, δ = r − Q(s, a)); returns the episode's figures.
    pub fn end(&mut self, reward: f64, outcome: Outcome) -> TrainProgress {
        self.update(reward, reward);
        self.wins.push(outcome == Outcome::Win);
        let progress = TrainProgress {
            episode: self.episode,
            episodes: self.config.episodes,
            episode_return: self.episode_return,
            outcome,
            success_rate: last_100_rate(&self.wins),
            epsilon: self.epsilon,
        };
        self.episode += 1;
        progress
    }

    /// Counts the step and moves Q(s, a) of the last action towards `target`.
    fn update(&mut self, reward: f64, target: f64) {
        self.steps += 1;
        self.episode_return += reward;
        let action = self.action;
        let delta = (target - self.q[action]) as f32;
        if delta.is_finite() {
            for t in &self.tiles {
                self.weights[t * NUM_ACTIONS + action] += self.step_size * delta;
            }
        }
    }

    /// The greedy policy of the weights learned so far, with the statistics of the episodes
    /// that ended.
    pub fn finish(self) -> TrainResult {
        let stats = TrainingStats {
            seed: self.seed,
            episodes: self.episode,
            steps: self.steps,
            final_success_rate: last_100_rate(&self.wins),
            alpha: self.config.alpha,
            epsilon_start: self.config.epsilon_start,
            epsilon_end: self.config.epsilon_end,
            mode: None,
        };
        let policy = ArmPolicy::new(
            self.params,
            self.config.env,
            self.config.gamma,
            self.coder,
            self.weights,
            stats,
        );
        TrainResult {
            policy,
            wins: self.wins,
            steps: self.steps,
        }
    }
}

/// Wins / episodes over the last (up to) 100 of `wins`; 0 for none.
fn last_100_rate(wins: &[bool]) -> f64 {
    let recent = &wins[wins.len().saturating_sub(100)..];
    recent.iter().filter(|w| **w).count() as f64 / recent.len().max(1) as f64
}

/// Trains a tile-coded Q-learning policy for `params` under `config` from `seed`; calls
/// `progress` after each episode. Same inputs → bit-identical policy.
pub fn train(
    params: &ArmParams,
    config: &TrainConfig,
    seed: u64,
    progress: impl FnMut(&TrainProgress),
) -> Result<TrainResult, ArmError> {
    config.validate(params)?;
    let env = ArmEnv::new(params.clone(), config.env, seed ^ OBJECT_STREAM)?;
    train_in(env, config, seed, progress)
}

/// [`train`] on the episodes of `env` (its object placements: an [`ArmEnv`] made with a
/// sim's `object_seed` places the object as that sim does, episode for episode).
pub fn train_in(
    env: ArmEnv,
    config: &TrainConfig,
    seed: u64,
    progress: impl FnMut(&TrainProgress),
) -> Result<TrainResult, ArmError> {
    let learner = Learner::new(env.sim().params(), config, seed)?;
    train_with(env, learner, progress)
}

/// `learner` (new, or [`Learner::from_policy`]) trained on the episodes of `env` until its
/// `config.episodes` have ended; `env` must have the learner's episode settings.
pub fn train_with(
    mut env: ArmEnv,
    mut learner: Learner,
    mut progress: impl FnMut(&TrainProgress),
) -> Result<TrainResult, ArmError> {
    if *env.sim().params() != learner.params {
        return Err(ArmError::Mismatch(format!(
            "the episodes' arm differs from the learner's: {}",
            match env.sim().params().differing_shape_keys(&learner.params) {
                keys if keys.is_empty() => "object placement".to_owned(),
                keys => keys.join(", "),
            }
        )));
    }
    if *env.config() != learner.config().env {
        return Err(ArmError::Config {
            key: "env",
            expected: format!(
                "the training config's episode settings {:?}",
                learner.config().env
            ),
            got: format!("{:?}", env.config()),
        });
    }
    while !learner.done() {
        let mut action = learner.begin(&env.reset());
        loop {
            match learner.learn(&env.step(action)) {
                Learned::Next(a) => action = a,
                Learned::Ended(p) => {
                    progress(&p);
                    break;
                }
            }
        }
    }
    Ok(learner.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_vector_is_relative_to_the_object_bearing() {
        let obs = ArmObservation {
            joint_positions_rad: [0.5, 0.1, 0.2],
            joint_velocities_radps: [0.25, 0.0, -0.25],
            object_position_m: [0.0, 0.5, 0.075],
        };
        let s = state_vector(&obs);
        assert!((s[0] - (0.5 - std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
        assert!((s[6] - 0.5).abs() < 1e-12);
        assert_eq!(&s[1..6], &[0.1, 0.2, 0.25, 0.0, -0.25]);
        assert!((wrap_angle(3.5) - (3.5 - std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn epsilon_schedule_is_linear_then_flat() {
        let c = TrainConfig::new(Goal::Any);
        assert_eq!(c.epsilon(0), c.epsilon_start);
        let mid = c.epsilon(c.epsilon_decay_episodes / 2);
        assert!((mid - (c.epsilon_start + c.epsilon_end) / 2.0).abs() < 1e-12);
        assert_eq!(c.epsilon(c.epsilon_decay_episodes + 5), c.epsilon_end);
    }

    #[test]
    fn argmax_breaks_ties_low_and_ignores_nan() {
        assert_eq!(argmax(&[1.0, 3.0, 3.0, 0.0, 0.0, 0.0]), 1);
        assert_eq!(argmax(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]), 1);
    }

    fn trained(goal: Goal, episodes: u32) -> ArmPolicy {
        let mut c = TrainConfig::new(goal);
        c.episodes = episodes;
        train(&ArmParams::default(), &c, 5, |_| {}).unwrap().policy
    }

    #[test]
    fn a_learner_from_a_policy_starts_from_its_weights() {
        let policy = trained(Goal::Any, 200);
        let mut c = TrainConfig::new(Goal::Any);
        c.episodes = 1;
        // Tiling settings of the config are not the policy's: the policy's tiling is used.
        c.num_tilings = 4;
        let learner = Learner::from_policy(&policy, &ArmParams::default(), &c, 9).unwrap();
        assert_eq!(learner.tiles.len(), policy.q_parts().0.num_tilings);
        assert_eq!(learner.step_size, (c.alpha / 16.0) as f32);
        let resumed = learner.finish().policy;
        assert!(
            resumed.q_parts().0 == policy.q_parts().0 && resumed.q_parts().1 == policy.q_parts().1,
            "the same tiles and weights"
        );
        assert!(
            policy.q_parts().1.iter().any(|w| *w != 0.0),
            "something was learnt"
        );
        assert_eq!(resumed.training().episodes, 0, "no episode learnt yet");
    }

    #[test]
    fn a_policy_for_another_goal_or_discount_is_refused_as_a_start() {
        let policy = trained(Goal::Any, 5);
        let params = ArmParams::default();
        let gripper = TrainConfig::new(Goal::Gripper);
        let e = Learner::from_policy(&policy, &params, &gripper, 1)
            .err()
            .expect("another goal");
        assert!(e.to_string().contains("goal"), "{e}");
        let mut other_gamma = TrainConfig::new(Goal::Any);
        other_gamma.gamma = 0.9;
        let e = Learner::from_policy(&policy, &params, &other_gamma, 1)
            .err()
            .expect("another γ");
        assert!(e.to_string().contains("gamma"), "{e}");
    }

    #[test]
    fn training_with_an_env_of_other_episode_settings_is_refused() {
        let c = TrainConfig::new(Goal::Any);
        let mut other = c.env;
        other.max_steps = 10;
        let env = ArmEnv::new(ArmParams::default(), other, 1).unwrap();
        let e = train_in(env, &c, 1, |_| {}).expect_err("refused");
        assert!(e.to_string().contains("env"), "{e}");
    }

    #[test]
    fn train_writes_the_file_it_wrote_before_the_step_wise_learner() {
        // FNV-1a 64 of the file `q_trainer train --task arm --episodes 1000 --seed 1` wrote
        // at e264685, before `train` drove `Learner`: the same draws, the same bytes.
        let mut c = TrainConfig::new(Goal::Any);
        c.episodes = 1000;
        let policy = train(&ArmParams::default(), &c, 1, |_| {}).unwrap().policy;
        let hash = crate::params::fnv1a64(policy.to_json().as_bytes());
        assert_eq!(format!("{hash:016x}"), "0eea013edf50f6cd");
    }
}
