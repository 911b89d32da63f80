//! The draft's deep variant (seed 001, §2.6): a DQN — a small MLP Q-network over the state
//! vector (not the draft's 64×64 camera image), trained from an experience-replay memory
//! (§2.6.1) against a periodically copied, fixed target network (§2.6.2). Huber loss, Adam.
//! For the comparison with tile coding; same environment, same seeds discipline.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::{ArmEnv, ArmObservation, EnvConfig, Goal, NUM_ACTIONS, Outcome};
use crate::learner::{STATE_DIM, argmax, state_vector};
use crate::policy::{EvalReport, rollout_outcomes};
use crate::{ArmError, ArmParams};

/// DQN settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DqnConfig {
    /// Training episodes.
    pub episodes: u32,
    /// Width of each of the two hidden ReLU layers.
    pub hidden: usize,
    /// Adam step size.
    pub learning_rate: f32,
    /// Discount γ.
    pub gamma: f32,
    /// Minibatch size (the draft's `BATCH_SIZE` is 8; we use more).
    pub batch_size: usize,
    /// Replay memory capacity (the draft's `REPLAY_MEMORY 10000`).
    pub replay_capacity: usize,
    /// Agent steps between two minibatch updates.
    pub train_every: u64,
    /// Steps between copies of the online network into the fixed target network.
    pub target_update_steps: u64,
    /// Double DQN (van Hasselt 2016): the online network picks a', the fixed one values it.
    pub double: bool,
    /// Transitions collected before learning starts.
    pub warmup_steps: u64,
    /// ε at the first episode.
    pub epsilon_start: f64,
    /// ε from `epsilon_decay_episodes` on.
    pub epsilon_end: f64,
    /// Episodes over which ε falls linearly.
    pub epsilon_decay_episodes: u32,
    /// The episode settings.
    pub env: EnvConfig,
}

impl DqnConfig {
    /// Our defaults for `goal`.
    pub fn new(goal: Goal) -> Self {
        DqnConfig {
            episodes: 8000,
            hidden: 64,
            learning_rate: 5e-4,
            gamma: 0.98,
            batch_size: 32,
            replay_capacity: 10_000,
            train_every: 4,
            target_update_steps: 1000,
            warmup_steps: 1000,
            double: true,
            epsilon_start: 0.5,
            epsilon_end: 0.02,
            epsilon_decay_episodes: 5000,
            env: EnvConfig::new(goal),
        }
    }

    fn epsilon(&self, episode: u32) -> f64 {
        if episode >= self.epsilon_decay_episodes {
            return self.epsilon_end;
        }
        let f = f64::from(episode) / f64::from(self.epsilon_decay_episodes.max(1));
        self.epsilon_start + (self.epsilon_end - self.epsilon_start) * f
    }
}

/// Network input: the tile coder's state vector scaled to about [−1, 1].
fn input(obs: &ArmObservation) -> [f32; STATE_DIM] {
    let s = state_vector(obs);
    let scale = [std::f64::consts::PI, 1.8, 2.5, 1.0, 1.0, 1.0, 0.2];
    let shift = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5];
    let mut x = [0.0f32; STATE_DIM];
    for i in 0..STATE_DIM {
        x[i] = ((s[i] - shift[i]) / scale[i]) as f32;
    }
    x
}

/// A 2-hidden-layer ReLU MLP, STATE_DIM → hidden → hidden → NUM_ACTIONS.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    layers: Vec<(DMatrix<f32>, DVector<f32>)>,
}

struct Adam {
    m: Vec<(DMatrix<f32>, DVector<f32>)>,
    v: Vec<(DMatrix<f32>, DVector<f32>)>,
    t: i32,
}

impl Mlp {
    fn new(hidden: usize, rng: &mut ChaCha8Rng) -> Self {
        let dims = [STATE_DIM, hidden, hidden, NUM_ACTIONS];
        let layers = dims
            .windows(2)
            .map(|d| {
                // He-uniform initialisation for ReLU layers.
                let bound = (6.0 / d[0] as f32).sqrt();
                let w = DMatrix::from_fn(d[1], d[0], |_, _| rng.random_range(-bound..bound));
                (w, DVector::zeros(d[1]))
            })
            .collect();
        Mlp { layers }
    }

    /// Forward pass of a batch (one column per sample); returns every layer's activation.
    fn forward(&self, x: &DMatrix<f32>) -> Vec<DMatrix<f32>> {
        let mut acts = vec![x.clone()];
        for (i, (w, b)) in self.layers.iter().enumerate() {
            let mut z = w * acts[i].clone();
            for mut col in z.column_iter_mut() {
                col += b;
            }
            if i + 1 < self.layers.len() {
                z.apply(|v| *v = v.max(0.0));
            }
            acts.push(z);
        }
        acts
    }

    /// Q(s, ·) of one observation.
    pub fn q_values(&self, obs: &ArmObservation) -> [f64; NUM_ACTIONS] {
        let x = DMatrix::from_column_slice(STATE_DIM, 1, &input(obs));
        let acts = self.forward(&x);
        let mut q = [0.0; NUM_ACTIONS];
        if let Some(out) = acts.last() {
            for (a, qa) in q.iter_mut().enumerate() {
                *qa = f64::from(out[(a, 0)]);
            }
        }
        q
    }

    /// Greedy action.
    pub fn act(&self, obs: &ArmObservation) -> usize {
        argmax(&self.q_values(obs))
    }

    /// One Adam step on the Huber loss of Q(s, a) against `targets` (one per column of `x`).
    fn train_step(
        &mut self,
        x: &DMatrix<f32>,
        actions: &[usize],
        targets: &[f32],
        adam: &mut Adam,
        lr: f32,
    ) {
        let acts = self.forward(x);
        let n = actions.len() as f32;
        let Some(out) = acts.last() else {
            return;
        };
        let mut grad = DMatrix::zeros(out.nrows(), out.ncols());
        for (j, (a, t)) in actions.iter().zip(targets).enumerate() {
            let err = out[(*a, j)] - t;
            grad[(*a, j)] = err.clamp(-1.0, 1.0) / n; // Huber (δ = 1) derivative
        }
        let mut grads = Vec::with_capacity(self.layers.len());
        for i in (0..self.layers.len()).rev() {
            let gw = &grad * acts[i].transpose();
            let gb = grad.column_sum();
            if i > 0 {
                let mut back = self.layers[i].0.transpose() * &grad;
                back.zip_apply(&acts[i], |g, a| {
                    if a <= 0.0 {
                        *g = 0.0;
                    }
                });
                grad = back;
            }
            grads.push((gw, gb));
        }
        grads.reverse();
        adam.t += 1;
        let (b1, b2, eps) = (0.9f32, 0.999f32, 1e-8f32);
        let c1 = 1.0 - b1.powi(adam.t);
        let c2 = 1.0 - b2.powi(adam.t);
        for (((layer, g), m), v) in self
            .layers
            .iter_mut()
            .zip(&grads)
            .zip(adam.m.iter_mut())
            .zip(adam.v.iter_mut())
        {
            m.0.zip_apply(&g.0, |mi, gi| *mi = b1 * *mi + (1.0 - b1) * gi);
            v.0.zip_apply(&g.0, |vi, gi| *vi = b2 * *vi + (1.0 - b2) * gi * gi);
            m.1.zip_apply(&g.1, |mi, gi| *mi = b1 * *mi + (1.0 - b1) * gi);
            v.1.zip_apply(&g.1, |vi, gi| *vi = b2 * *vi + (1.0 - b2) * gi * gi);
            layer.0.zip_zip_apply(&m.0, &v.0, |w, mi, vi| {
                *w -= lr * (mi / c1) / ((vi / c2).sqrt() + eps);
            });
            layer.1.zip_zip_apply(&m.1, &v.1, |w, mi, vi| {
                *w -= lr * (mi / c1) / ((vi / c2).sqrt() + eps);
            });
        }
    }
}

struct Transition {
    s: [f32; STATE_DIM],
    a: usize,
    r: f32,
    s2: [f32; STATE_DIM],
    done: bool,
}

/// A trained DQN and its learning curve.
#[derive(Clone, Debug)]
pub struct DqnResult {
    /// The online network (greedy policy).
    pub network: Mlp,
    /// Win flags per training episode.
    pub wins: Vec<bool>,
    /// Agent steps in training.
    pub steps: u64,
}

/// Trains a DQN from `seed` (deterministic: same seed, same network).
pub fn train_dqn(params: &ArmParams, config: &DqnConfig, seed: u64) -> Result<DqnResult, ArmError> {
    config.env.validate(params)?;
    if config.batch_size == 0 || config.replay_capacity < config.batch_size || config.hidden == 0 {
        return Err(ArmError::Config {
            key: "dqn",
            expected: "batch_size ≥ 1, replay_capacity ≥ batch_size, hidden ≥ 1".to_owned(),
            got: format!(
                "{}, {}, {}",
                config.batch_size, config.replay_capacity, config.hidden
            ),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0000_0d91);
    let mut env = ArmEnv::new(params.clone(), config.env, seed ^ 0x000b_1ec7)?;
    let mut online = Mlp::new(config.hidden, &mut rng);
    let mut target = online.clone();
    let zeros = |m: &Mlp| {
        m.layers
            .iter()
            .map(|(w, b)| {
                (
                    DMatrix::zeros(w.nrows(), w.ncols()),
                    DVector::zeros(b.len()),
                )
            })
            .collect::<Vec<_>>()
    };
    let mut adam = Adam {
        m: zeros(&online),
        v: zeros(&online),
        t: 0,
    };
    let mut memory: Vec<Transition> = Vec::with_capacity(config.replay_capacity);
    let mut next_slot = 0;
    let mut steps: u64 = 0;
    let mut wins = Vec::with_capacity(config.episodes as usize);
    let b = config.batch_size;
    for episode in 0..config.episodes {
        let epsilon = config.epsilon(episode);
        let mut obs = env.reset();
        let outcome = loop {
            let action = if rng.random::<f64>() < epsilon {
                rng.random_range(0..NUM_ACTIONS)
            } else {
                online.act(&obs)
            };
            let r = env.step(action);
            steps += 1;
            let t = Transition {
                s: input(&obs),
                a: action,
                r: r.reward as f32,
                s2: input(&r.obs),
                done: r.done,
            };
            if memory.len() < config.replay_capacity {
                memory.push(t);
            } else {
                memory[next_slot] = t;
            }
            next_slot = (next_slot + 1) % config.replay_capacity;
            if steps >= config.warmup_steps
                && memory.len() >= b
                && steps.is_multiple_of(config.train_every.max(1))
            {
                // §2.6.1: learn from a uniform sample of remembered transitions.
                let picks: Vec<usize> = (0..b).map(|_| rng.random_range(0..memory.len())).collect();
                let x = DMatrix::from_fn(STATE_DIM, b, |i, j| memory[picks[j]].s[i]);
                let x2 = DMatrix::from_fn(STATE_DIM, b, |i, j| memory[picks[j]].s2[i]);
                // §2.6.2: targets from the fixed network.
                let q2 = target.forward(&x2);
                let q2_online = if config.double {
                    Some(online.forward(&x2))
                } else {
                    None
                };
                let targets: Vec<f32> = picks
                    .iter()
                    .enumerate()
                    .map(|(j, p)| {
                        let tr = &memory[*p];
                        if tr.done {
                            return tr.r;
                        }
                        let Some(q_target) = q2.last() else {
                            return tr.r;
                        };
                        let next_value = match q2_online.as_ref().and_then(|q| q.last()) {
                            Some(q_online) => {
                                let col = q_online.column(j);
                                let a2 = (0..NUM_ACTIONS)
                                    .fold(0, |b, a| if col[a] > col[b] { a } else { b });
                                q_target[(a2, j)]
                            }
                            None => q_target.column(j).max(),
                        };
                        tr.r + config.gamma * next_value
                    })
                    .collect();
                let actions: Vec<usize> = picks.iter().map(|p| memory[*p].a).collect();
                online.train_step(&x, &actions, &targets, &mut adam, config.learning_rate);
            }
            if steps.is_multiple_of(config.target_update_steps.max(1)) {
                target = online.clone();
            }
            obs = r.obs;
            if r.done {
                break r.outcome;
            }
        };
        wins.push(outcome == Outcome::Win);
    }
    Ok(DqnResult {
        network: online,
        wins,
        steps,
    })
}

/// Greedy evaluation of the network over `episodes` fresh placements from `seed`.
pub fn evaluate_dqn(
    network: &Mlp,
    params: &ArmParams,
    env_config: EnvConfig,
    episodes: u32,
    seed: u64,
) -> Result<EvalReport, ArmError> {
    let outcomes = rollout_outcomes(|obs| network.act(obs), params, env_config, episodes, seed)?;
    Ok(EvalReport::from_outcomes(&outcomes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_step_reduces_the_loss_on_a_fixed_batch() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut net = Mlp::new(16, &mut rng);
        let x = DMatrix::from_fn(STATE_DIM, 4, |i, j| (i as f32 - j as f32) * 0.1);
        let actions = [0, 1, 2, 3];
        let targets = [1.0, -1.0, 0.5, 0.0];
        let loss = |net: &Mlp| {
            let q = net.forward(&x);
            let out = q.last().unwrap();
            actions
                .iter()
                .zip(&targets)
                .enumerate()
                .map(|(j, (a, t))| (out[(*a, j)] - t).powi(2))
                .sum::<f32>()
        };
        let before = loss(&net);
        let mut adam = Adam {
            m: net.layers.iter().map(|(w, b)| (w * 0.0, b * 0.0)).collect(),
            v: net.layers.iter().map(|(w, b)| (w * 0.0, b * 0.0)).collect(),
            t: 0,
        };
        for _ in 0..200 {
            net.train_step(&x, &actions, &targets, &mut adam, 1e-2);
        }
        assert!(loss(&net) < before * 0.1, "{} → {}", before, loss(&net));
    }

    #[test]
    fn same_seed_same_network() {
        let mut c = DqnConfig::new(Goal::Any);
        c.episodes = 5;
        c.warmup_steps = 50;
        let p = ArmParams::default();
        let a = train_dqn(&p, &c, 3).unwrap();
        let b = train_dqn(&p, &c, 3).unwrap();
        assert_eq!(a.network, b.network);
        assert_eq!(a.wins, b.wins);
    }
}
