//! Deterministic task models as flat tables, and the two learning loops over them: the
//! report's seed-faithful loop (Figures 4.5 / 4.14) and standard ε-greedy Q-learning.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::model::{FiniteMdp, Model, Outcome, Step};
use crate::tabular::td_update;

/// Marks a move the report punishes with −∞ (off the arena, into an obstacle).
pub const BLOCKED: u32 = u32::MAX;

/// Seed 002 eq. 4.4–4.6 in the form of the Figure 4.14 code: with the goal offset
/// (m_rel, n_rel) = (m_g − m_p, n_g − n_p) seen from the previous cell and the move
/// (m_change, n_change),
///   dist_line = |m_rel·n_change − n_rel·m_change| / ‖rel‖            (d1, eq. 4.4)
///   dist_goal = ‖rel‖ − |m_rel·m_change + n_rel·n_change| / ‖rel‖    (d2, eq. 4.5 as coded)
///   R = −(1 + d1)(1 + d2)                                             (eq. 4.6).
/// The signs of the move cancel in the absolute values, so the robot's displacement and
/// the relative-coordinate change of Figures 4.5 / 4.17 give the same reward.
pub fn report_reward(m_rel: i32, n_rel: i32, m_change: i32, n_change: i32) -> f64 {
    let (mr, nr, mc, nc) = (
        f64::from(m_rel),
        f64::from(n_rel),
        f64::from(m_change),
        f64::from(n_change),
    );
    let norm = (mr * mr + nr * nr).sqrt();
    if norm == 0.0 {
        return 0.0;
    }
    let d1 = (mr * nc - nr * mc).abs() / norm;
    let d2 = norm - (mr * mc + nr * nc).abs() / norm;
    -((1.0 + d1) * (1.0 + d2))
}

/// Start-state distribution of a deterministic task.
#[derive(Clone, Debug, PartialEq)]
pub enum Starts {
    /// Uniform over these states.
    Uniform(Vec<u32>),
    /// Task 1: uniform over the non-zero goal offsets of a rows × cols arena (the report's
    /// "new random start and end points"; uniform offsets rather than uniform cells so the
    /// rare extreme offsets are trained too, see `task3::Task3Report::draw_start`).
    Offsets { rows: usize, cols: usize },
}

/// A deterministic model with `N` actions: `next[s][a]` (or [`BLOCKED`]), `reward[s][a]`.
#[derive(Clone, Debug, PartialEq)]
pub struct DetTable<const N: usize> {
    pub next: Vec<[u32; N]>,
    pub reward: Vec<[f64; N]>,
    pub terminal: Vec<bool>,
    pub starts: Starts,
}

impl<const N: usize> DetTable<N> {
    pub fn n_states(&self) -> usize {
        self.next.len()
    }

    /// Draws a start state.
    pub fn draw_start(&self, rng: &mut ChaCha8Rng) -> u32 {
        match &self.starts {
            Starts::Uniform(v) => v[rng.random_range(0..v.len())],
            Starts::Offsets { rows, cols } => {
                let n = ((2 * rows - 1) * (2 * cols - 1)) as u32;
                let centre = n / 2;
                loop {
                    let s = rng.random_range(0..n);
                    if s != centre {
                        return s;
                    }
                }
            }
        }
    }

    /// The same model as an explicit MDP (for value iteration); blocked moves stay put
    /// with reward −∞, as in the report.
    pub fn to_mdp(&self, gamma: f64) -> FiniteMdp {
        let ns = self.n_states();
        let mut outcomes = Vec::with_capacity(ns * N);
        for s in 0..ns {
            for a in 0..N {
                outcomes.push(if self.terminal[s] {
                    Vec::new()
                } else if self.next[s][a] == BLOCKED {
                    vec![Outcome {
                        p: 1.0,
                        next: s,
                        reward: f64::NEG_INFINITY,
                    }]
                } else {
                    vec![Outcome {
                        p: 1.0,
                        next: self.next[s][a] as usize,
                        reward: self.reward[s][a],
                    }]
                });
            }
        }
        FiniteMdp {
            states: (0..ns).map(|s| s.to_string()).collect(),
            actions: (0..N).map(|a| a.to_string()).collect(),
            terminal: self.terminal.clone(),
            outcomes,
            start: None,
            gamma,
        }
    }
}

impl<const N: usize> Model for DetTable<N> {
    fn n_states(&self) -> usize {
        self.next.len()
    }
    fn n_actions(&self) -> usize {
        N
    }
    fn available(&self, s: usize, _a: usize) -> bool {
        !self.terminal[s]
    }
    fn is_terminal(&self, s: usize) -> bool {
        self.terminal[s]
    }
    fn sample(&self, s: usize, a: usize, _rng: &mut ChaCha8Rng) -> Step {
        match self.next[s][a] {
            BLOCKED => Step {
                next: s,
                reward: f64::NEG_INFINITY,
            },
            n => Step {
                next: n as usize,
                reward: self.reward[s][a],
            },
        }
    }
    fn start(&self, rng: &mut ChaCha8Rng) -> usize {
        self.draw_start(rng) as usize
    }
}

/// First index of the maximum (MATLAB `max`); NaN never wins a comparison.
#[inline]
pub fn argmax_first<const N: usize>(row: &[f64; N]) -> (usize, f64) {
    let mut best = 0;
    let mut value = row[0];
    for (a, &v) in row.iter().enumerate().skip(1) {
        if v > value {
            best = a;
            value = v;
        }
    }
    (best, value)
}

#[inline]
fn row_max<const N: usize>(row: &[f64; N]) -> f64 {
    row.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// Counters of one or more episodes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeStats {
    pub updates: u64,
    pub steps: u64,
    pub reached: bool,
    pub episode_return: f64,
}

/// One episode of the report's loop (Figure 4.14): act greedily on Q; a blocked move sets
/// Q(s, a) = −∞ and does not move or count a step; otherwise Q(s, a) = R + γ max Q(s', ·)
/// (α = 1) and the robot moves. Ends at the goal or after `step_max` steps; also when
/// every action of the current state is known to be −∞ (a walled-in start).
pub fn faithful_episode<const N: usize>(
    q: &mut [[f64; N]],
    t: &DetTable<N>,
    start: u32,
    gamma: f64,
    step_max: u64,
) -> EpisodeStats {
    let mut st = EpisodeStats::default();
    let mut s = start as usize;
    while !t.terminal[s] && st.steps <= step_max {
        let (a, best) = argmax_first(&q[s]);
        let nx = t.next[s][a];
        st.updates += 1;
        if nx == BLOCKED {
            q[s][a] = f64::NEG_INFINITY;
            if best == f64::NEG_INFINITY {
                break;
            }
            continue;
        }
        let r = t.reward[s][a];
        let nx = nx as usize;
        q[s][a] = r + gamma * row_max(&q[nx]);
        st.episode_return += r;
        s = nx;
        st.steps += 1;
    }
    st.reached = t.terminal[s];
    st
}

/// One episode of standard Q-learning (lecture): ε-greedy behaviour, α step; a blocked
/// move earns −∞ (Q set to −∞), leaves the robot where it is and counts as a step.
#[allow(clippy::too_many_arguments)] // the loop's settings, kept as plain values for speed
pub fn epsilon_episode<const N: usize>(
    q: &mut [[f64; N]],
    t: &DetTable<N>,
    start: u32,
    gamma: f64,
    alpha: f64,
    epsilon: f64,
    step_max: u64,
    rng: &mut ChaCha8Rng,
) -> EpisodeStats {
    let mut st = EpisodeStats::default();
    let mut s = start as usize;
    while !t.terminal[s] && st.steps <= step_max {
        let a = if rng.random::<f64>() < epsilon {
            rng.random_range(0..N)
        } else {
            argmax_first(&q[s]).0
        };
        st.updates += 1;
        st.steps += 1;
        let nx = t.next[s][a];
        if nx == BLOCKED {
            q[s][a] = f64::NEG_INFINITY;
            if row_max(&q[s]) == f64::NEG_INFINITY {
                break;
            }
            continue;
        }
        let r = t.reward[s][a];
        let nx = nx as usize;
        let target = if t.terminal[nx] {
            r
        } else {
            r + gamma * row_max(&q[nx])
        };
        q[s][a] = td_update(q[s][a], target, alpha);
        st.episode_return += r;
        s = nx;
    }
    st.reached = t.terminal[s];
    st
}

/// Follows the greedy policy (as the executor will: `grid_policy::greedy`, −∞ skipped)
/// from `start`; the states visited, or `None` if it does not reach a terminal state
/// within `max_steps`.
pub fn greedy_path<const N: usize>(
    q: &[[f64; N]],
    t: &DetTable<N>,
    start: usize,
    max_steps: usize,
) -> Option<Vec<usize>> {
    let mut s = start;
    let mut path = vec![s];
    for _ in 0..max_steps {
        if t.terminal[s] {
            return Some(path);
        }
        let a = grid_policy::greedy(&q[s])?;
        let nx = t.next[s][a];
        if nx == BLOCKED {
            return None;
        }
        s = nx as usize;
        path.push(s);
    }
    t.terminal[s].then_some(path)
}
