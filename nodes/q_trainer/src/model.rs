//! The model interface every solver is generic over, and the explicit finite MDP.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A sampled transition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub next: usize,
    pub reward: f64,
}

/// A generative model with states and actions encoded as indices `0..n`.
/// Seed 002 Definition 1: (S, A_s, P(s'|s,a), R_a(s,s'), γ); γ is given to the solvers.
pub trait Model {
    fn n_states(&self) -> usize;
    fn n_actions(&self) -> usize;
    /// Whether `a` is in A_s.
    fn available(&self, s: usize, a: usize) -> bool;
    fn is_terminal(&self, s: usize) -> bool;
    /// Samples s' ~ P(·|s, a) and its reward.
    fn sample(&self, s: usize, a: usize, rng: &mut ChaCha8Rng) -> Step;
    /// A start state for a sampled episode.
    fn start(&self, rng: &mut ChaCha8Rng) -> usize;
}

/// One outcome of (s, a): probability, next state, reward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub p: f64,
    pub next: usize,
    pub reward: f64,
}

/// An explicit finite MDP (the MDP spec file's content, or a task model made explicit).
#[derive(Clone, Debug, PartialEq)]
pub struct FiniteMdp {
    pub states: Vec<String>,
    pub actions: Vec<String>,
    pub terminal: Vec<bool>,
    /// Outcomes of (s, a) at `s · n_actions + a`; empty = action not available in s.
    pub outcomes: Vec<Vec<Outcome>>,
    /// Fixed start state of sampled episodes; `None` = uniform over non-terminal states.
    pub start: Option<usize>,
    pub gamma: f64,
}

impl FiniteMdp {
    pub fn outcomes(&self, s: usize, a: usize) -> &[Outcome] {
        &self.outcomes[s * self.actions.len() + a]
    }

    /// Non-terminal states with at least one action, in index order.
    pub fn decision_states(&self) -> Vec<usize> {
        (0..self.states.len())
            .filter(|&s| !self.terminal[s] && (0..self.actions.len()).any(|a| self.available(s, a)))
            .collect()
    }
}

impl Model for FiniteMdp {
    fn n_states(&self) -> usize {
        self.states.len()
    }

    fn n_actions(&self) -> usize {
        self.actions.len()
    }

    fn available(&self, s: usize, a: usize) -> bool {
        !self.outcomes(s, a).is_empty()
    }

    fn is_terminal(&self, s: usize) -> bool {
        // A state with no action at all ends the episode too.
        self.terminal[s] || (0..self.actions.len()).all(|a| !self.available(s, a))
    }

    fn sample(&self, s: usize, a: usize, rng: &mut ChaCha8Rng) -> Step {
        let outs = self.outcomes(s, a);
        let u: f64 = rng.random();
        let mut acc = 0.0;
        for o in outs {
            acc += o.p;
            if u < acc {
                return Step {
                    next: o.next,
                    reward: o.reward,
                };
            }
        }
        // Rounding: the probabilities sum to 1 within 1e-9; take the last outcome.
        outs.last().map_or(
            Step {
                next: s,
                reward: 0.0,
            },
            |o| Step {
                next: o.next,
                reward: o.reward,
            },
        )
    }

    fn start(&self, rng: &mut ChaCha8Rng) -> usize {
        if let Some(s) = self.start {
            return s;
        }
        let candidates = self.decision_states();
        if candidates.is_empty() {
            return 0;
        }
        candidates[rng.random_range(0..candidates.len())]
    }
}
