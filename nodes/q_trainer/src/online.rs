//! `q_trainer train --online` for tasks 1 and 2: the report's Q-learning (seed 002 §4.6.1,
//! §4.7.1; the seed-faithful loop of Figures 4.5 / 4.14) learnt by driving the simulated
//! P3-DX through DDS instead of on the grid model. This module is the learner's pure core
//! ([`OnlineLearner`]: states, actions, rewards, Q-updates); `online_dds` drives it.
//!
//! What changes against the model (`detmodel`):
//! - the state is the cell the robot is in by `/odom` (`grid_policy` encodings, as the
//!   executor computes it), not the one the model says it moved to;
//! - the reward is eq. 4.4–4.6 ([`report_reward`]) of the move that *happened* (from the
//!   cell left to the cell reached, which differs from the one aimed at if the robot drifts);
//! - a blocked move is one during which the sim's `/bumper` reports a contact (a wall, an
//!   obstacle, the arena's edge); the robot is then put back at the cell it left
//!   (`/sim/set_pose`), as the model's blocked move leaves it there. The report gives such
//!   a move −∞ for good; on the robot a *legal* move along a wall can also graze it (the
//!   disc has 5 cm to spare in a cell), and −∞ would forbid that move from that state for
//!   ever (first runs walled states in that way). So a contact costs [`BUMP_REWARD`] and
//!   is backed up like any move that stays put, with the sample-average step size
//!   ([`StepSize`]): a move that always bumps keeps its penalty, one that bumps from some
//!   of the positions a relative state stands for (or grazed once) gets the mean of its
//!   outcomes instead of flipping with the last one.

use grid_policy::encoding::{task1_actions, task2_actions};
use grid_policy::{Action, GridInfo, Policy, SonarZones, StateEncoding, Task, TrainingStats};
use gridmap::{Cell, GridMap};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::convergence::{ArenaCheck, check_rollouts};
use crate::detmodel::{argmax_first, report_reward};
use crate::tasks;

/// Actions of tasks 1 and 2.
pub const N_ACTIONS: usize = 8;

/// The reward of a move that ended in a contact. Far below any path's return on the
/// report's grids (eq. 4.6 gives −1 … about −30 per move, a path on 10 × 10 sums to a few
/// tens), so a move that always bumps is never the greedy one while another exists.
pub const BUMP_REWARD: f64 = -100.0;

/// What the online learner is set up with.
#[derive(Clone, Debug)]
pub struct OnlineConfig {
    /// Task 1 or task 2.
    pub task: Task,
    /// The arena the sim runs (its `/map`).
    pub arena: GridMap,
    /// Task 2's goal (task 1 draws one per episode).
    pub goal: Option<Cell>,
    pub gamma: f64,
    /// Moves per episode (the report's step_max).
    pub step_max: u64,
    pub seed: u64,
    /// The step size of the update ([`StepSize`]).
    pub step_size: StepSize,
}

/// α of the lecture's Q-learning update (seed 000, "Q-Learning Algorithm"):
/// Q(S,A) ← Q(S,A) + α [R + γ max_a Q(S',a) − Q(S,A)].
///
/// The report's loop uses α = 1 (Q(s,a) = r + γ max Q(s',a'), the lecture's deterministic
/// rule), right for its grid model, where a move always has the same outcome. On the robot
/// it does not: task 1's relative-cell state stands for every arena position with the same
/// offset to the goal, and a move that is legal from one of them bumps from another (or a
/// legal move grazes once), so under α = 1 the last outcome overwrites Q(s,a) and flips the
/// greedy choice for as long as that move is not tried again. The online default is
/// therefore the sample average α = 1/n(s,a) (n: the updates of (s,a) so far, this one
/// included): the seed's α = 1 on a first visit, and then the mean of every outcome seen,
/// the textbook step size for a stochastic target (Sutton & Barto §2.4, as the lecture's
/// pseudo-code leaves α to choose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepSize {
    /// α = 1/n(s,a) (the default online).
    SampleAverage,
    /// A constant α in (0, 1] (`--alpha`; 1 is the report's rule).
    Constant(f64),
}

impl StepSize {
    fn alpha(self, n: u32) -> f64 {
        match self {
            StepSize::SampleAverage => 1.0 / f64::from(n.max(1)),
            StepSize::Constant(a) => a,
        }
    }

    /// What the policy file's `training.mode` says about it.
    pub fn describe(self) -> String {
        match self {
            StepSize::SampleAverage => "alpha=1/n".into(),
            StepSize::Constant(a) => format!("alpha={a}"),
        }
    }
}

/// One episode's start: the robot's cell and heading, and the goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeStart {
    pub start: Cell,
    pub yaw_rad: f64,
    pub goal: Cell,
}

/// The learner's state: Q, the encoding, the episode draws.
pub struct OnlineLearner {
    cfg: OnlineConfig,
    encoding: StateEncoding,
    actions: Vec<Action>,
    q: Vec<[f64; N_ACTIONS]>,
    /// Updates of each Q(s, a) so far (the n of α = 1/n).
    n: Vec<[u32; N_ACTIONS]>,
    /// Start cells that can reach the goal (task 2), every free cell (task 1).
    starts: Vec<Cell>,
    rng: ChaCha8Rng,
}

impl OnlineLearner {
    /// A learner with Q = 0 (the report's start), or `init`'s table (`--init`), which must
    /// be for the same task and grid.
    pub fn new(cfg: OnlineConfig, init: Option<&Policy>) -> Result<OnlineLearner, String> {
        let (rows, cols) = (cfg.arena.rows(), cfg.arena.cols());
        // The task models are built only to refuse what they refuse (a grid too small, a
        // goal in an obstacle or unreachable); the learner does not use them.
        let (encoding, actions) = match cfg.task {
            Task::Task1 => {
                if cfg.arena.free_cells().len() != rows * cols {
                    return Err(
                        "task 1 is learnt in an empty arena: the sim's /map has obstacles".into(),
                    );
                }
                tasks::task1(rows, cols).map_err(|e| e.to_string())?;
                (StateEncoding::RelativeCell { rows, cols }, task1_actions())
            }
            Task::Task2 => {
                let goal = cfg.goal.ok_or("task 2 needs a goal cell")?;
                tasks::task2(&cfg.arena, goal).map_err(|e| e.to_string())?;
                (StateEncoding::AbsoluteCell { rows, cols }, task2_actions())
            }
            other => {
                return Err(format!(
                    "--online learns task1 and task2 (got {})",
                    other.name()
                ));
            }
        };
        let mut q = vec![[0.0; N_ACTIONS]; encoding.n_states()];
        if let Some(p) = init {
            let h = &p.header;
            if h.task != cfg.task || h.state_encoding != encoding || h.actions != actions {
                return Err(format!(
                    "--init policy is for {} on a {}×{} grid; the online run is {} on the sim's {rows}×{cols} arena",
                    h.task.name(),
                    h.grid.rows,
                    h.grid.cols,
                    cfg.task.name()
                ));
            }
            if cfg.task == Task::Task2 && h.map_identity != Some(cfg.arena.identity()) {
                return Err("--init policy was trained on another map than the sim's".into());
            }
            for (row, src) in q.iter_mut().zip(p.q().chunks(N_ACTIONS)) {
                row.copy_from_slice(src);
            }
        }
        let starts = match cfg.task {
            Task::Task2 => {
                let goal = cfg.goal.unwrap_or(tasks::TASK2_GOAL);
                let dist = cfg.arena.distances_to(goal);
                cfg.arena
                    .free_cells()
                    .into_iter()
                    .filter(|&c| {
                        c != goal && cfg.arena.index(c).is_some_and(|i| dist[i].is_finite())
                    })
                    .collect()
            }
            _ => cfg.arena.free_cells(),
        };
        if starts.is_empty() {
            return Err("no free cell to start an episode in".into());
        }
        if let StepSize::Constant(a) = cfg.step_size
            && !(a > 0.0 && a <= 1.0)
        {
            return Err(format!("--alpha must be in (0, 1] (got {a})"));
        }
        // An --init table counts as one sample per entry: its first online outcome is
        // averaged with it, not written over it.
        let n0 = u32::from(init.is_some());
        Ok(OnlineLearner {
            n: vec![[n0; N_ACTIONS]; q.len()],
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
            encoding,
            actions,
            q,
            starts,
        })
    }

    pub fn arena(&self) -> &GridMap {
        &self.cfg.arena
    }

    pub fn step_max(&self) -> u64 {
        self.cfg.step_max
    }

    /// The next episode's start with exploring starts (Sutton & Barto §5.3): the (start,
    /// goal) pair on which the greedy policy still fails the arena check (`failing`, the
    /// check of the table as it is), else [`OnlineLearner::draw_episode`]'s random one; the
    /// heading is drawn either way. With the report's uniform draw, task 1's rarest
    /// relative states (an offset of (±2, ±2) on 3 × 3 comes from one start × goal pair in
    /// 72) are seen about once in 72 episodes, and each of their 8 actions must be tried
    /// before the greedy policy (an untried action's Q = 0 is the largest) passes the
    /// check: 575 episodes did not (README "Online learning"). Starting where it fails
    /// spends every episode on a state × action the check still needs.
    pub fn draw_episode_at(&mut self, failing: Option<(Cell, Cell)>) -> EpisodeStart {
        let random = self.draw_episode();
        match failing {
            Some((start, goal)) if self.arena().is_free(start) && start != goal => EpisodeStart {
                start,
                goal,
                ..random
            },
            _ => random,
        }
    }

    /// A seeded random start cell, heading (one of the four axes) and goal: task 1's goal
    /// is another random cell (the report's "new random start and end points").
    pub fn draw_episode(&mut self) -> EpisodeStart {
        let start = self.starts[self.rng.random_range(0..self.starts.len())];
        let yaw_rad = f64::from(self.rng.random_range(0..4u8)) * std::f64::consts::FRAC_PI_2;
        let goal = match self.cfg.goal {
            Some(g) => g,
            None => loop {
                let g = self.starts[self.rng.random_range(0..self.starts.len())];
                if g != start {
                    break g;
                }
            },
        };
        EpisodeStart {
            start,
            yaw_rad,
            goal,
        }
    }

    /// The Q-table row of the robot in `cell` with `goal` (`None` off the grid).
    pub fn state(&self, cell: Cell, goal: Cell) -> Option<usize> {
        // Task 3 is refused by `new`: no zones here.
        self.encoding
            .state(self.cfg.task, cell, Some(goal), SonarZones::default)
    }

    /// The report's action choice: greedy on Q, ties to the first (MATLAB `max`).
    pub fn choose(&self, state: usize) -> usize {
        argmax_first(&self.q[state]).0
    }

    /// The cell action `a` aims at from `cell`.
    pub fn target(&self, cell: Cell, a: usize) -> Cell {
        let act = &self.actions[a];
        cell.offset(act.dm, act.dn)
    }

    /// A completed move from `from` (state `s`) to the cell `reached`: the reward of eq.
    /// 4.4–4.6 for that displacement seen from `from` (seed 002, Figure 4.14's
    /// `get_reward`), and the update towards R + γ max Q(s', ·) ([`StepSize`]; with α = 1
    /// the report's Q(s, a) = R + γ max Q(s', ·)). Returns the reward and whether
    /// `reached` is the goal.
    pub fn learn_move(
        &mut self,
        s: usize,
        a: usize,
        from: Cell,
        reached: Cell,
        goal: Cell,
    ) -> (f64, bool) {
        let r = report_reward(
            goal.m - from.m,
            goal.n - from.n,
            reached.m - from.m,
            reached.n - from.n,
        );
        let future = match self.state(reached, goal) {
            Some(nx) if reached != goal => {
                self.q[nx].iter().copied().fold(f64::NEG_INFINITY, f64::max)
            }
            _ => 0.0,
        };
        self.update(s, a, r + self.cfg.gamma * future);
        (r, reached == goal)
    }

    /// Q(s,a) ← Q(s,a) + α [target − Q(s,a)] (seed 000's Q-learning update).
    fn update(&mut self, s: usize, a: usize, target: f64) {
        let n = &mut self.n[s][a];
        *n = n.saturating_add(1);
        let alpha = self.cfg.step_size.alpha(*n);
        let q = &mut self.q[s][a];
        *q += alpha * (target - *q);
    }

    /// A move that ended in a contact (`/bumper`): the robot stays in `s`, so the target
    /// is [`BUMP_REWARD`] + γ max Q(s, ·). Returns the reward.
    pub fn learn_bump(&mut self, s: usize, a: usize) -> f64 {
        let stay = self.q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        self.update(s, a, BUMP_REWARD + self.cfg.gamma * stay);
        BUMP_REWARD
    }

    /// Whether the greedy policy is done: rolled out on the sim's arena, as the executor
    /// drives the same table, it reaches the goal from every start cell (task 1: for every
    /// goal cell) without leaving the arena, entering an obstacle or looping
    /// ([`crate::convergence`]); the first failing pair otherwise.
    pub fn arena_check(&self) -> ArenaCheck {
        let enc = &self.encoding;
        let greedy_move = |s: usize| {
            let a = grid_policy::greedy(&self.q[s])?;
            let act = &self.actions[a];
            Some((act.dm, act.dn))
        };
        let arena = &self.cfg.arena;
        match self.cfg.goal {
            Some(goal) => check_rollouts(arena, &[goal], &|c, _| enc.absolute(c), &greedy_move),
            None => check_rollouts(
                arena,
                &arena.free_cells(),
                &|c, g| enc.relative(c, g),
                &greedy_move,
            ),
        }
    }

    /// The policy file, as the offline trainer writes it.
    pub fn policy(&self, training: TrainingStats) -> Result<Policy, String> {
        let grid = GridInfo {
            rows: self.cfg.arena.rows(),
            cols: self.cfg.arena.cols(),
            cell_size_m: self.cfg.arena.cell_size_m(),
        };
        let (goal, map_identity) = match self.cfg.task {
            Task::Task2 => (self.cfg.goal, Some(self.cfg.arena.identity())),
            _ => (None, None),
        };
        Policy::new(
            self.cfg.task,
            self.encoding.clone(),
            grid,
            self.actions.clone(),
            goal,
            map_identity,
            self.cfg.gamma,
            training,
            self.q.iter().flat_map(|r| r.iter().copied()).collect(),
        )
        .map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn learner(task: Task) -> OnlineLearner {
        let (arena, goal) = match task {
            Task::Task2 => (
                GridMap::from_ascii(&tasks::TASK2_MAP, 0.5).expect("map"),
                Some(tasks::TASK2_GOAL),
            ),
            _ => (GridMap::empty(5, 5, 0.5), None),
        };
        OnlineLearner::new(
            OnlineConfig {
                task,
                arena,
                goal,
                gamma: 0.95,
                step_max: 20,
                seed: 3,
                step_size: StepSize::SampleAverage,
            },
            None,
        )
        .expect("learner")
    }

    #[test]
    fn a_move_is_rewarded_by_what_happened_and_backed_up_as_the_report_does() {
        let mut l = learner(Task::Task1);
        let (from, goal) = (Cell::new(2, 0), Cell::new(2, 4));
        let s = l.state(from, goal).expect("state");
        // Aimed east (action 4 of task 1 is E: relative change (0, −1)), reached (2, 1):
        // on the line to the goal, d1 = 0, d2 = 4 − 1 = 3 → R = −(1 + 0)(1 + 3) = −4.
        let a = 4;
        assert_eq!(l.target(from, a), Cell::new(2, 1));
        let (r, done) = l.learn_move(s, a, from, Cell::new(2, 1), goal);
        assert_eq!((r, done), (-4.0, false));
        assert_eq!(l.q[s][a], -4.0); // + γ · max Q(s') = 0 (untried)
        // Drifted into (1, 1) instead, seen from `from`: rel (0, 4), change (−1, 1):
        // d1 = |0·1 − 4·(−1)| / 4 = 1, d2 = 4 − 4/4 = 3 → R = −(1 + 1)(1 + 3) = −8.
        let (r, _) = l.learn_move(s, a, from, Cell::new(1, 1), goal);
        assert_eq!(r, -8.0);
        // A contact: −100 + γ · max Q(s, ·), and max Q(s, ·) is 0 (actions 0–3 untried).
        assert_eq!(l.learn_bump(s, 0), BUMP_REWARD);
        assert_eq!(l.q[s][0], -100.0);
        assert_ne!(l.choose(s), 0);
    }

    #[test]
    fn an_aliased_move_that_bumps_once_is_averaged_not_overwritten() {
        // Task 1 on 3 × 3, goal two cells right of the robot: relative state (0, 2) stands
        // for the robot in any row of the left column. Straight right (action 4, E) is legal
        // from every row; a graze of it once (−100) must not make it lose to the diagonal
        // (which bumps from the bottom row) for good.
        let cfg = |step_size| OnlineConfig {
            task: Task::Task1,
            arena: GridMap::empty(3, 3, 0.5),
            goal: None,
            gamma: 0.95,
            step_max: 12,
            seed: 1,
            step_size,
        };
        let (from, goal) = (Cell::new(0, 0), Cell::new(0, 2));
        let east = 4;
        for (step, straight_wins) in [
            (StepSize::SampleAverage, true),
            (StepSize::Constant(1.0), false),
        ] {
            let mut l = OnlineLearner::new(cfg(step), None).expect("learner");
            let s = l.state(from, goal).expect("state");
            // Tried every action once: the diagonals and the moves away bump (−100), the
            // straight move gives −2 (d1 = 0, d2 = 1), future 0 (untried).
            for a in 0..N_ACTIONS {
                if a == east {
                    l.learn_move(s, a, from, Cell::new(0, 1), goal);
                } else {
                    l.learn_bump(s, a);
                }
            }
            for _ in 0..9 {
                l.learn_move(s, east, from, Cell::new(0, 1), goal);
            }
            // Then one graze of the legal move: with α = 1 its Q becomes −100 + γ·(−2)
            // and a bumped action, −100 + γ·0 when it was tried, is the greedy one.
            l.learn_bump(s, east);
            assert_eq!(l.choose(s) == east, straight_wins, "{step:?}: {:?}", l.q[s]);
            if straight_wins {
                // The mean of ten −2 and one −100 + γ·(−2): −11.08.
                let mean = (10.0 * -2.0 - 100.0 - 0.95 * 2.0) / 11.0;
                assert!((l.q[s][east] - mean).abs() < 1e-9, "{}", l.q[s][east]);
            }
        }
    }

    #[test]
    fn reaching_the_goal_ends_the_episode_without_a_future_term() {
        let mut l = learner(Task::Task2);
        let goal = tasks::TASK2_GOAL;
        let from = goal.offset(0, -1);
        let s = l.state(from, goal).expect("state");
        let (r, done) = l.learn_move(s, 3, from, goal, goal);
        assert!(done);
        // One cell straight at the goal: d1 = 0, d2 = 1 − 1 = 0 → R = −1.
        assert_eq!((r, l.q[s][3]), (-1.0, -1.0));
    }

    #[test]
    fn episodes_start_in_free_cells_away_from_the_goal_and_repeat_for_a_seed() {
        let mut a = learner(Task::Task2);
        let mut b = learner(Task::Task2);
        for _ in 0..50 {
            let e = a.draw_episode();
            assert_eq!(e, b.draw_episode());
            assert!(a.arena().is_free(e.start) && e.start != e.goal);
        }
    }

    #[test]
    fn an_episode_starts_where_the_greedy_policy_still_fails_the_arena_check() {
        let mut l = learner(Task::Task1);
        // Q = 0: the greedy move everywhere is action 0, which fails somewhere.
        let failing = l.arena_check().failure.map(|f| f.pair());
        let (start, goal) = failing.expect("an untrained table fails the check");
        let e = l.draw_episode_at(failing);
        assert_eq!((e.start, e.goal), (start, goal));
        // Passed (no failing pair): the report's random draw, the same as a twin's.
        let mut twin = learner(Task::Task1);
        twin.draw_episode();
        assert_eq!(l.draw_episode_at(None), twin.draw_episode());
    }

    #[test]
    fn an_init_policy_for_another_grid_is_refused_with_both_sizes() {
        let cfg = OnlineConfig {
            task: Task::Task1,
            arena: GridMap::empty(4, 4, 0.5),
            goal: None,
            gamma: 0.95,
            step_max: 20,
            seed: 1,
            step_size: StepSize::SampleAverage,
        };
        let p = learner(Task::Task1)
            .policy(TrainingStats::default())
            .expect("policy");
        let e = OnlineLearner::new(cfg, Some(&p)).err().expect("refused");
        assert!(e.contains("5×5") && e.contains("4×4"), "{e}");
    }
}
