//! Q-learning over the continuous arm state with tile coding (seed 000: the Q-learning
//! algorithm box, "off-policy TD control", and the tile-coding pointer to Sherstov & Stone),
//! ε-greedy with a linear schedule, seeded throughout.
//!
//! Q(s, a) = Σ_tilings w[tile(s), a]; update w += (α / n) · (r + γ max_a' Q(s', a') − Q(s, a))
//! for the n active tiles (Q(terminal, ·) = 0).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::{ArmEnv, ArmObservation, EnvConfig, Goal, NUM_ACTIONS, Outcome};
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

/// Trains a tile-coded Q-learning policy for `params` under `config` from `seed`; calls
/// `progress` after each episode. Same inputs → bit-identical policy.
pub fn train(
    params: &ArmParams,
    config: &TrainConfig,
    seed: u64,
    mut progress: impl FnMut(&TrainProgress),
) -> Result<TrainResult, ArmError> {
    config.validate(params)?;
    // Independent streams: tiling offsets, object placements, exploration.
    let coder = TileCoder::new(
        config.num_tilings,
        config.tile_widths.to_vec(),
        config.memory_bits,
        seed ^ TILING_STREAM,
    )?;
    let mut env = ArmEnv::new(params.clone(), config.env, seed ^ OBJECT_STREAM)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ EXPLORATION_STREAM);
    let mut weights = vec![0.0f32; coder.memory_size() * NUM_ACTIONS];
    let n = coder.num_tilings;
    let step_size = (config.alpha / n as f64) as f32;
    let mut tiles = vec![0usize; n];
    let mut next_tiles = vec![0usize; n];
    let mut wins = Vec::with_capacity(config.episodes as usize);
    let mut steps: u64 = 0;
    for episode in 0..config.episodes {
        let epsilon = config.epsilon(episode);
        let obs = env.reset();
        let q_fn = QFunction {
            coder: &coder,
            weights: &weights,
        };
        q_fn.tiles(&obs, &mut tiles);
        let mut q = q_fn.values(&tiles);
        let mut ret = 0.0;
        let outcome = loop {
            let action = if rng.random::<f64>() < epsilon {
                rng.random_range(0..NUM_ACTIONS)
            } else {
                argmax(&q)
            };
            let step = env.step(action);
            steps += 1;
            ret += step.reward;
            let (target, next_q) = if step.done {
                (step.reward, [0.0; NUM_ACTIONS])
            } else {
                let q_fn = QFunction {
                    coder: &coder,
                    weights: &weights,
                };
                q_fn.tiles(&step.obs, &mut next_tiles);
                let nq = q_fn.values(&next_tiles);
                (step.reward + config.gamma * nq[argmax(&nq)], nq)
            };
            let delta = (target - q[action]) as f32;
            if delta.is_finite() {
                for t in &tiles {
                    weights[t * NUM_ACTIONS + action] += step_size * delta;
                }
            }
            if step.done {
                break step.outcome;
            }
            std::mem::swap(&mut tiles, &mut next_tiles);
            // The update may have moved Q(s', ·) if s and s' share tiles: recompute.
            q = if tiles.iter().any(|t| next_tiles.contains(t)) {
                QFunction {
                    coder: &coder,
                    weights: &weights,
                }
                .values(&tiles)
            } else {
                next_q
            };
        };
        wins.push(outcome == Outcome::Win);
        let recent = &wins[wins.len().saturating_sub(100)..];
        progress(&TrainProgress {
            episode,
            episodes: config.episodes,
            episode_return: ret,
            outcome,
            success_rate: recent.iter().filter(|w| **w).count() as f64 / recent.len() as f64,
            epsilon,
        });
    }
    let stats = TrainingStats {
        seed,
        episodes: config.episodes,
        steps,
        final_success_rate: {
            let recent = &wins[wins.len().saturating_sub(100)..];
            recent.iter().filter(|w| **w).count() as f64 / recent.len().max(1) as f64
        },
        alpha: config.alpha,
        epsilon_start: config.epsilon_start,
        epsilon_end: config.epsilon_end,
    };
    let policy = ArmPolicy::new(
        params.clone(),
        config.env,
        config.gamma,
        coder,
        weights,
        stats,
    );
    Ok(TrainResult {
        policy,
        wins,
        steps,
    })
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
}
