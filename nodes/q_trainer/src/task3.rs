//! Task 3 as the report trains it (seed 002 §4.8.1, Figure 4.17): state
//! (m_rel, n_rel, O_N, O_W, O_E, O_S), 4 actions, and a fresh random obstacle
//! configuration after every move — no map at all during training.

use grid_policy::encoding::{REPORT_ACTIONS_4_REL, SonarZones, relative_index};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::detmodel::{BLOCKED, EpisodeStats, argmax_first, report_reward};
use crate::tabular::td_update;
use crate::tasks::{TaskError, relative_of};

/// Figure 4.17 draws `obst_next = randi(2,1,4)` until fewer than two zones are occupied:
/// the five configurations "none" and one of N, W, E, S, each with probability 1/5.
pub const TRAINED_CONFIGS: [usize; 5] = [0, 8, 4, 2, 1];

/// The relative-coordinate part of the model; the obstacle bits are drawn per step.
#[derive(Clone, Debug, PartialEq)]
pub struct Task3Report {
    pub rows: usize,
    pub cols: usize,
    /// Next relative index of each relative state and action, or [`BLOCKED`].
    pub rel_next: Vec<[u32; 4]>,
    pub reward: Vec<[f64; 4]>,
}

impl Task3Report {
    pub fn new(rows: usize, cols: usize) -> Result<Task3Report, TaskError> {
        if rows < 2 || cols < 2 {
            return Err(TaskError::TooSmall { rows, cols });
        }
        let n = (2 * rows - 1) * (2 * cols - 1);
        let mut rel_next = vec![[BLOCKED; 4]; n];
        let mut reward = vec![[0.0; 4]; n];
        for r in 0..n {
            let (mr, nr) = relative_of(rows, cols, r);
            for (a, &(cm, cn)) in REPORT_ACTIONS_4_REL.iter().enumerate() {
                if let Some(nx) = relative_index(rows, cols, mr + cm, nr + cn) {
                    rel_next[r][a] = nx as u32;
                    reward[r][a] = report_reward(mr, nr, cm, cn);
                }
            }
        }
        Ok(Task3Report {
            rows,
            cols,
            rel_next,
            reward,
        })
    }

    /// Number of relative positions ((2 rows − 1)(2 cols − 1)).
    pub fn n_rel(&self) -> usize {
        self.rel_next.len()
    }

    /// Index of the goal offset (0, 0).
    pub fn goal_rel(&self) -> usize {
        relative_index(self.rows, self.cols, 0, 0).unwrap_or(0)
    }

    /// A random start: uniform over the non-zero goal offsets. The report draws "random
    /// start and end points" without saying how; uniform cells would reach the extreme
    /// offsets (±(rows − 1), ±(cols − 1)) with probability 1/(rows·cols)², so a 100 × 100
    /// table would never be trained there — uniform offsets train every row.
    pub fn draw_start(&self, rng: &mut ChaCha8Rng) -> usize {
        let goal = self.goal_rel();
        loop {
            let r = rng.random_range(0..self.n_rel());
            if r != goal {
                return r;
            }
        }
    }
}

pub fn draw_bits(rng: &mut ChaCha8Rng) -> usize {
    TRAINED_CONFIGS[rng.random_range(0..TRAINED_CONFIGS.len())]
}

#[inline]
fn row_max(row: &[f64; 4]) -> f64 {
    row.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// How the next state's value enters the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backup {
    /// max Q(s', bits') with the bits drawn for the next step (Figure 4.17).
    Sampled,
    /// The mean over the five trained configurations of max Q(s', bits'): the obstacle
    /// draw is exogenous with a known distribution, so its expectation can be taken
    /// exactly instead of sampled (variance-free targets; the robot still moves on the
    /// sampled bits).
    Expected,
}

/// One episode of Figure 4.17 (seed-faithful: greedy, α = 1, −∞ for a blocked move, which
/// neither moves nor counts a step nor redraws the obstacles) or of ε-greedy Q-learning
/// (`learning = Some((alpha, epsilon))`). `q` has 16 rows per relative position.
pub fn episode(
    q: &mut [[f64; 4]],
    t: &Task3Report,
    gamma: f64,
    step_max: u64,
    learning: Option<(f64, f64)>,
    backup: Backup,
    rng: &mut ChaCha8Rng,
) -> EpisodeStats {
    let goal = t.goal_rel();
    let mut st = EpisodeStats::default();
    let mut rel = t.draw_start(rng);
    let mut bits = draw_bits(rng);
    while rel != goal && st.steps <= step_max {
        let s = rel * 16 + bits;
        let a = match learning {
            Some((_, eps)) if rng.random::<f64>() < eps => rng.random_range(0..4),
            _ => argmax_first(&q[s]).0,
        };
        st.updates += 1;
        let nx = t.rel_next[rel][a];
        if nx == BLOCKED || SonarZones::from_bits(bits).blocked(a) {
            q[s][a] = f64::NEG_INFINITY;
            if learning.is_some() {
                st.steps += 1;
            }
            if row_max(&q[s]) == f64::NEG_INFINITY {
                break;
            }
            continue;
        }
        let r = t.reward[rel][a];
        let nx = nx as usize;
        let next_bits = draw_bits(rng);
        let future = if nx == goal {
            0.0
        } else if backup == Backup::Expected {
            TRAINED_CONFIGS
                .iter()
                .map(|&c| row_max(&q[nx * 16 + c]))
                .sum::<f64>()
                / TRAINED_CONFIGS.len() as f64
        } else {
            row_max(&q[nx * 16 + next_bits])
        };
        let target = r + gamma * future;
        q[s][a] = match learning {
            None => target,
            Some((alpha, _)) => td_update(q[s][a], target, alpha),
        };
        st.episode_return += r;
        rel = nx;
        bits = next_bits;
        st.steps += 1;
    }
    st.reached = rel == goal;
    st
}

/// Converged as defined for the benchmark: with no obstacle bits the greedy policy
/// reaches the goal from every relative offset, and in every trained configuration the
/// greedy action is not into the occupied zone.
pub fn converged(q: &[[f64; 4]], t: &Task3Report) -> bool {
    let goal = t.goal_rel();
    let budget = 2 * (t.rows + t.cols);
    for start in 0..t.n_rel() {
        for &bits in &TRAINED_CONFIGS {
            match grid_policy::greedy(&q[start * 16 + bits]) {
                Some(a) if !SonarZones::from_bits(bits).blocked(a) => {}
                _ if start == goal => {}
                _ => return false,
            }
        }
        let mut rel = start;
        let mut steps = 0;
        while rel != goal {
            let Some(a) = grid_policy::greedy(&q[rel * 16]) else {
                return false;
            };
            let nx = t.rel_next[rel][a];
            if nx == BLOCKED || steps > budget {
                return false;
            }
            rel = nx as usize;
            steps += 1;
        }
    }
    true
}
