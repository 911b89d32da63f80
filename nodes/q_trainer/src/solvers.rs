//! The lecture's and the report's solvers over a model: value iteration, policy
//! iteration, policy evaluation (uniform random policy), Q-learning, SARSA, policy
//! rollout and Monte Carlo tree search (UCT).

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::model::{FiniteMdp, Model};
use crate::tabular::{
    Alpha, EpsilonSchedule, QTable, epsilon_greedy, greedy_among, max_among, td_update,
};

/// A solved table: Q (NaN where the action is unavailable), V = max_a Q (0 for terminal
/// states) and the greedy policy (`None` for terminal states).
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub q: QTable,
    pub v: Vec<f64>,
    pub policy: Vec<Option<usize>>,
    /// Sweeps (planning) or episodes (sampling).
    pub iterations: u64,
}

/// Progress of a sampling method, once per episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    pub episode: u64,
    pub episode_return: f64,
    /// Fraction of the last 100 episodes that ended in a terminal state.
    pub success_rate: f64,
    pub epsilon: f64,
}

fn finish<M: Model>(model: &M, mut q: QTable, iterations: u64) -> Solution {
    let (ns, na) = (model.n_states(), model.n_actions());
    let mut v = vec![0.0; ns];
    let mut policy = vec![None; ns];
    for s in 0..ns {
        for a in 0..na {
            if !model.available(s, a) {
                q.set(s, a, f64::NAN);
            }
        }
        if model.is_terminal(s) {
            continue;
        }
        policy[s] = greedy_among(q.row(s), |a| model.available(s, a));
        v[s] = policy[s].map_or(0.0, |a| q.get(s, a));
    }
    Solution {
        q,
        v,
        policy,
        iterations,
    }
}

fn v_of(mdp: &FiniteMdp, q: &QTable, s: usize) -> f64 {
    if mdp.is_terminal(s) {
        0.0
    } else {
        max_among(q.row(s), |a| mdp.available(s, a))
    }
}

/// Seed 002 Algorithm 1 with the Bellman operator of eq. 4.8:
/// Q_{k+1}(s,a) = Σ_{s'} P(s'|s,a) (R_a(s,s') + γ max_{a'} Q_k(s',a')), until
/// max |Q_{k+1} − Q_k| < `tolerance` (or `max_sweeps`).
pub fn value_iteration(mdp: &FiniteMdp, gamma: f64, tolerance: f64, max_sweeps: u64) -> Solution {
    let (ns, na) = (mdp.n_states(), mdp.n_actions());
    let mut q = QTable::new(ns, na, 0.0);
    let mut sweeps = 0;
    while sweeps < max_sweeps {
        sweeps += 1;
        let v: Vec<f64> = (0..ns).map(|s| v_of(mdp, &q, s)).collect();
        let mut delta: f64 = 0.0;
        for s in 0..ns {
            for a in 0..na {
                let outs = mdp.outcomes(s, a);
                if outs.is_empty() || mdp.terminal[s] {
                    continue;
                }
                let new: f64 = outs
                    .iter()
                    .map(|o| o.p * (o.reward + gamma * v[o.next]))
                    .sum();
                delta = delta.max((new - q.get(s, a)).abs());
                q.set(s, a, new);
            }
        }
        if delta < tolerance {
            break;
        }
    }
    finish(mdp, q, sweeps)
}

/// Iterative evaluation of a stochastic policy `pi(s) -> [(action, probability)]`.
fn evaluate(
    mdp: &FiniteMdp,
    gamma: f64,
    tolerance: f64,
    max_sweeps: u64,
    pi: &dyn Fn(usize) -> Vec<(usize, f64)>,
) -> (Vec<f64>, u64) {
    let ns = mdp.n_states();
    let mut v = vec![0.0; ns];
    let mut sweeps = 0;
    while sweeps < max_sweeps {
        sweeps += 1;
        let mut delta: f64 = 0.0;
        let old = v.clone();
        for (s, vs) in v.iter_mut().enumerate() {
            if mdp.is_terminal(s) {
                continue;
            }
            let new: f64 = pi(s)
                .iter()
                .map(|&(a, pa)| {
                    pa * mdp
                        .outcomes(s, a)
                        .iter()
                        .map(|o| o.p * (o.reward + gamma * old[o.next]))
                        .sum::<f64>()
                })
                .sum();
            delta = delta.max((new - *vs).abs());
            *vs = new;
        }
        if delta < tolerance {
            break;
        }
    }
    (v, sweeps)
}

fn q_from_v(mdp: &FiniteMdp, gamma: f64, v: &[f64]) -> QTable {
    let (ns, na) = (mdp.n_states(), mdp.n_actions());
    let mut q = QTable::new(ns, na, 0.0);
    for s in 0..ns {
        for a in 0..na {
            if !mdp.terminal[s] {
                q.set(
                    s,
                    a,
                    mdp.outcomes(s, a)
                        .iter()
                        .map(|o| o.p * (o.reward + gamma * v[o.next]))
                        .sum(),
                );
            }
        }
    }
    q
}

/// V^π and Q^π of the uniform random policy (each available action equally likely);
/// the reported policy is greedy on Q^π (one step of policy improvement).
pub fn policy_evaluation_random(
    mdp: &FiniteMdp,
    gamma: f64,
    tolerance: f64,
    max_sweeps: u64,
) -> Solution {
    let pi = |s: usize| {
        let avail: Vec<usize> = (0..mdp.n_actions())
            .filter(|&a| mdp.available(s, a))
            .collect();
        let p = 1.0 / avail.len().max(1) as f64;
        avail.into_iter().map(|a| (a, p)).collect()
    };
    let (v, sweeps) = evaluate(mdp, gamma, tolerance, max_sweeps, &pi);
    let mut sol = finish(mdp, q_from_v(mdp, gamma, &v), sweeps);
    sol.v = v;
    sol
}

/// Policy iteration: evaluate, improve greedily (keeping the current action on ties so it
/// stops), until the policy is stable.
pub fn policy_iteration(mdp: &FiniteMdp, gamma: f64, tolerance: f64, max_sweeps: u64) -> Solution {
    let ns = mdp.n_states();
    let mut policy: Vec<Option<usize>> = (0..ns)
        .map(|s| (0..mdp.n_actions()).find(|&a| mdp.available(s, a)))
        .collect();
    let mut rounds = 0;
    loop {
        rounds += 1;
        let pi = |s: usize| policy[s].map(|a| vec![(a, 1.0)]).unwrap_or_default();
        let (v, _) = evaluate(
            mdp,
            gamma,
            tolerance * (1.0 - gamma).max(1e-3),
            max_sweeps,
            &pi,
        );
        let q = q_from_v(mdp, gamma, &v);
        let mut stable = true;
        for (s, p) in policy.iter_mut().enumerate() {
            let Some(cur) = *p else { continue };
            let best = greedy_among(q.row(s), |a| mdp.available(s, a)).unwrap_or(cur);
            if q.get(s, best) > q.get(s, cur) + tolerance {
                *p = Some(best);
                stable = false;
            }
        }
        if stable || rounds >= max_sweeps {
            return finish(mdp, q, rounds);
        }
    }
}

/// Settings of the sampling methods.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplingConfig {
    pub gamma: f64,
    pub alpha: Alpha,
    pub epsilon: EpsilonSchedule,
    pub episodes: u64,
    pub max_steps: u64,
    pub seed: u64,
}

struct SuccessWindow {
    last: std::collections::VecDeque<bool>,
}

impl SuccessWindow {
    fn push(&mut self, ok: bool) -> f64 {
        if self.last.len() == 100 {
            self.last.pop_front();
        }
        self.last.push_back(ok);
        self.last.iter().filter(|&&b| b).count() as f64 / self.last.len() as f64
    }
}

/// Tabular Q-learning (lecture: Q(S,A) ← Q(S,A) + α[R + γ max_a Q(S',a) − Q(S,A)]) with
/// ε-greedy behaviour; Q starts at 0.
pub fn q_learning<M: Model>(
    model: &M,
    cfg: &SamplingConfig,
    progress: &mut dyn FnMut(Progress),
) -> Solution {
    td_learning(model, cfg, false, progress)
}

/// SARSA: the on-policy target R + γ Q(S', A') with A' from the same ε-greedy policy.
pub fn sarsa<M: Model>(
    model: &M,
    cfg: &SamplingConfig,
    progress: &mut dyn FnMut(Progress),
) -> Solution {
    td_learning(model, cfg, true, progress)
}

fn td_learning<M: Model>(
    model: &M,
    cfg: &SamplingConfig,
    on_policy: bool,
    progress: &mut dyn FnMut(Progress),
) -> Solution {
    let (ns, na) = (model.n_states(), model.n_actions());
    let mut q = QTable::new(ns, na, 0.0);
    let mut visits = vec![0u32; ns * na];
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut window = SuccessWindow {
        last: Default::default(),
    };
    for episode in 0..cfg.episodes {
        let eps = cfg.epsilon.at(episode);
        let mut s = model.start(&mut rng);
        let mut ret = 0.0;
        let mut discount = 1.0;
        let mut a = epsilon_greedy(q.row(s), |a| model.available(s, a), eps, &mut rng);
        let mut t = 0;
        while t < cfg.max_steps && !model.is_terminal(s) {
            let Some(act) = a else { break };
            let step = model.sample(s, act, &mut rng);
            ret += discount * step.reward;
            discount *= cfg.gamma;
            let next_a = if model.is_terminal(step.next) {
                None
            } else {
                epsilon_greedy(
                    q.row(step.next),
                    |b| model.available(step.next, b),
                    eps,
                    &mut rng,
                )
            };
            let next_value = if model.is_terminal(step.next) {
                0.0
            } else if on_policy {
                next_a.map_or(0.0, |b| q.get(step.next, b))
            } else {
                max_among(q.row(step.next), |b| model.available(step.next, b))
            };
            let i = s * na + act;
            visits[i] = visits[i].saturating_add(1);
            let target = step.reward + cfg.gamma * next_value;
            q.values[i] = td_update(q.values[i], target, cfg.alpha.at(visits[i]));
            s = step.next;
            a = next_a;
            t += 1;
        }
        let success_rate = window.push(model.is_terminal(s));
        progress(Progress {
            episode,
            episode_return: ret,
            success_rate,
            epsilon: eps,
        });
    }
    finish(model, q, cfg.episodes)
}

/// Settings of the planners.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerConfig {
    pub gamma: f64,
    /// Simulations per action (rollout) or per root (MCTS).
    pub simulations: u64,
    pub horizon: u64,
    /// UCT exploration constant.
    pub exploration: f64,
    pub seed: u64,
}

fn random_available<M: Model>(model: &M, s: usize, rng: &mut ChaCha8Rng) -> Option<usize> {
    let avail: Vec<usize> = (0..model.n_actions())
        .filter(|&a| model.available(s, a))
        .collect();
    (!avail.is_empty()).then(|| avail[rng.random_range(0..avail.len())])
}

/// The lecture's SimQ(s, a, π, h): take `a`, then follow the uniform random policy for
/// h − 1 steps; the discounted sum of rewards.
fn sim_q<M: Model>(
    model: &M,
    s: usize,
    a: usize,
    gamma: f64,
    horizon: u64,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let step = model.sample(s, a, rng);
    step.reward + gamma * random_return(model, step.next, gamma, horizon.saturating_sub(1), rng)
}

fn random_return<M: Model>(
    model: &M,
    mut s: usize,
    gamma: f64,
    steps: u64,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let (mut ret, mut discount) = (0.0, 1.0);
    for _ in 0..steps {
        if model.is_terminal(s) {
            break;
        }
        let Some(a) = random_available(model, s, rng) else {
            break;
        };
        let step = model.sample(s, a, rng);
        ret += discount * step.reward;
        discount *= gamma;
        s = step.next;
    }
    ret
}

/// Lecture "Policy Rollout Algorithm": for each a_i run SimQ(s, a_i, π, h) w times and
/// take the action with the best average, for every non-terminal state.
pub fn policy_rollout<M: Model>(model: &M, cfg: &PlannerConfig) -> Solution {
    let (ns, na) = (model.n_states(), model.n_actions());
    let mut q = QTable::new(ns, na, f64::NAN);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    for s in (0..ns).filter(|&s| !model.is_terminal(s)) {
        for a in (0..na).filter(|&a| model.available(s, a)) {
            let w = cfg.simulations.max(1);
            let total: f64 = (0..w)
                .map(|_| sim_q(model, s, a, cfg.gamma, cfg.horizon.max(1), &mut rng))
                .sum();
            q.set(s, a, total / w as f64);
        }
    }
    finish(model, q, cfg.simulations)
}

struct Node {
    state: usize,
    visits: u64,
    n: Vec<u64>,
    sum: Vec<f64>,
    /// (action, next state, node index), in creation order.
    children: Vec<(usize, usize, usize)>,
}

struct Tree<'a, M: Model> {
    model: &'a M,
    cfg: &'a PlannerConfig,
    nodes: Vec<Node>,
}

impl<M: Model> Tree<'_, M> {
    fn node(&mut self, state: usize) -> usize {
        let na = self.model.n_actions();
        self.nodes.push(Node {
            state,
            visits: 0,
            n: vec![0; na],
            sum: vec![0.0; na],
            children: Vec::new(),
        });
        self.nodes.len() - 1
    }

    /// UCB1: untried actions first (lowest index), then mean + c·√(ln N / n).
    fn select(&self, i: usize) -> Option<usize> {
        let node = &self.nodes[i];
        let avail = (0..self.model.n_actions()).filter(|&a| self.model.available(node.state, a));
        let mut best: Option<(usize, f64)> = None;
        for a in avail {
            if node.n[a] == 0 {
                return Some(a);
            }
            let mean = node.sum[a] / node.n[a] as f64;
            let ucb =
                mean + self.cfg.exploration * ((node.visits as f64).ln() / node.n[a] as f64).sqrt();
            if best.is_none_or(|(_, b)| ucb.total_cmp(&b).is_gt()) {
                best = Some((a, ucb));
            }
        }
        best.map(|(a, _)| a)
    }

    fn simulate(&mut self, i: usize, depth: u64, rng: &mut ChaCha8Rng) -> f64 {
        let s = self.nodes[i].state;
        if depth >= self.cfg.horizon || self.model.is_terminal(s) {
            return 0.0;
        }
        let Some(a) = self.select(i) else { return 0.0 };
        let step = self.model.sample(s, a, rng);
        let child = self.nodes[i]
            .children
            .iter()
            .find(|c| c.0 == a && c.1 == step.next)
            .map(|c| c.2);
        let g = step.reward
            + self.cfg.gamma
                * match child {
                    Some(c) => self.simulate(c, depth + 1, rng),
                    None => {
                        let c = self.node(step.next);
                        self.nodes[i].children.push((a, step.next, c));
                        let left = self.cfg.horizon - depth - 1;
                        random_return(self.model, step.next, self.cfg.gamma, left, rng)
                    }
                };
        let node = &mut self.nodes[i];
        node.visits += 1;
        node.n[a] += 1;
        node.sum[a] += g;
        g
    }
}

/// Monte Carlo tree search (UCT) from every non-terminal state as root; Q(s, a) is the
/// mean return of the root's action a after `simulations` iterations.
pub fn mcts<M: Model>(model: &M, cfg: &PlannerConfig) -> Solution {
    let (ns, na) = (model.n_states(), model.n_actions());
    let mut q = QTable::new(ns, na, f64::NAN);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    for s in (0..ns).filter(|&s| !model.is_terminal(s)) {
        let mut tree = Tree {
            model,
            cfg,
            nodes: Vec::new(),
        };
        let root = tree.node(s);
        for _ in 0..cfg.simulations.max(1) {
            tree.simulate(root, 0, &mut rng);
        }
        let r = &tree.nodes[root];
        for a in 0..na {
            if r.n[a] > 0 {
                q.set(s, a, r.sum[a] / r.n[a] as f64);
            }
        }
    }
    finish(model, q, cfg.simulations)
}
