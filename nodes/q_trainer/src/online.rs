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
//! - with `--planning N` (off by default: the report learns from its moves only) the moves
//!   also teach a model of the arena, and N planning updates follow each move (Dyna-Q,
//!   [`Planning`]).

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

/// Why the online learner refused its configuration, its `--init` table, or could not
/// make the policy file.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    #[error("task 1 is learnt in an empty arena: the sim's /map has obstacles")]
    ObstaclesInTask1,
    #[error("task 2 needs a goal cell")]
    NoGoal,
    #[error(transparent)]
    Task(#[from] tasks::TaskError),
    #[error(
        "--online learns task1, task2, task3 over options (--state options) and the arm (got {0})"
    )]
    NotOnline(&'static str),
    #[error(
        "--init policy is for {task} on a {rows}×{cols} grid; the online run is {run_task} on the sim's {arena_rows}×{arena_cols} arena"
    )]
    InitFor {
        task: &'static str,
        rows: usize,
        cols: usize,
        run_task: &'static str,
        arena_rows: usize,
        arena_cols: usize,
    },
    #[error("--init policy was trained on another map than the sim's")]
    InitOtherMap,
    #[error("no free cell to start an episode in")]
    NoStart,
    #[error("--alpha must be in (0, 1] (got {0})")]
    Alpha(f64),
    #[error(transparent)]
    Policy(#[from] grid_policy::PolicyError),
}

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
    /// Planning updates after each move; 0 = none, the report's learning.
    pub planning: u32,
}

/// Dyna-Q planning (Sutton & Barto §8.2, "Tabular Dyna-Q"), with expected updates (§8.5).
///
/// Every move driven is also remembered as what it did from its cell: the cell the robot
/// reached, or a contact, counted per (cell, action) — a sample model of the arena, built
/// from the robot's own moves and nothing else (no map is given to it). With planning on,
/// Q(s, a) is no longer moved towards the one sample just seen, but set to its expected
/// value under that model, Σ p̂(outcome) [R + γ max Q(s', ·)] (a contact: the robot stays,
/// R = [`BUMP_REWARD`]), first for the move just made and then for `planning` remembered
/// (cell, action) pairs drawn at random. Task 1's goal is drawn at random for each planning
/// update: a move's outcome does not depend on the goal, so one move taken towards one goal
/// teaches the same move towards every goal (its relative state differs per goal).
///
/// Task 1's state, the offset to the goal, stands for every arena position with that
/// offset, and the same move bumps from some of them (at the edge) and not from others. Its
/// model is therefore every sample of the action from all those positions, pooled: the
/// expectation at each position weighs as often as the action was tried from that cell
/// (towards any goal), so a contact repeated there counts as often as it happened, as it
/// does in the sample mean of α = 1/n without planning. Two earlier rules failed:
/// - updated from the one position at hand, the value flipped with the last position
///   planned (a straight move towards the goal that grazed once along a wall lost to a
///   diagonal that leaves the arena from the wall column);
/// - the mean over the positions, each weighing alike, let one wall position be outvoted
///   by its neighbours for good: on a perfect 10 × 10 grid (seed 4, 200 updates per move)
///   the move north from (m 0, n 0) for the goal at offset (5, 9) bumped 10 202 times and
///   stayed greedy (it arrives from (m 1..4, n 0)), as each episode started at the pair
///   the arena check failed on; seeds 2, 4 and 5 of 1–6 never converged. Pooled, the
///   contacts repeated there outweigh the arrivals seen elsewhere within a few episodes,
///   and every seed converges (`a_wall_position_is_not_outvoted_for_good`).
///
/// The expectation keeps what α = 1/n gives the samples (a graze among many arrivals
/// weighs as often as it happened) while the backups are exact, so the values settle in
/// sweeps of the model rather than in revisits of the arena.
struct Planning {
    /// Outcomes per arena cell (index of [`GridMap::index`]) and action.
    outcomes: Vec<[Outcomes; N_ACTIONS]>,
    /// Every (cell, action) tried at least once, in the order first tried (drawn from).
    tried: Vec<(Cell, usize)>,
    /// The cells each action was tried from, in the order first tried.
    tried_from: [Vec<Cell>; N_ACTIONS],
}

impl Planning {
    fn new(cells: usize) -> Planning {
        Planning {
            outcomes: vec![Default::default(); cells],
            tried: Vec::new(),
            tried_from: Default::default(),
        }
    }
}

/// What the moves of one (cell, action) did so far.
#[derive(Clone, Debug, Default)]
struct Outcomes {
    /// Moves that ended in a contact.
    bumps: u32,
    /// Cells reached, with how often.
    reached: Vec<(Cell, u32)>,
}

impl Outcomes {
    fn total(&self) -> u32 {
        self.bumps + self.reached.iter().map(|r| r.1).sum::<u32>()
    }

    fn add(&mut self, reached: Option<Cell>) {
        match reached {
            None => self.bumps += 1,
            Some(c) => match self.reached.iter_mut().find(|r| r.0 == c) {
                Some(r) => r.1 += 1,
                None => self.reached.push((c, 1)),
            },
        }
    }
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
    /// The arena model of `--planning` (`None` without it).
    planning: Option<Planning>,
}

impl OnlineLearner {
    /// A learner with Q = 0 (the report's start), or `init`'s table (`--init`), which must
    /// be for the same task and grid.
    pub fn new(cfg: OnlineConfig, init: Option<&Policy>) -> Result<OnlineLearner, LearnerError> {
        let (rows, cols) = (cfg.arena.rows(), cfg.arena.cols());
        // The task models are built only to refuse what they refuse (a grid too small, a
        // goal in an obstacle or unreachable); the learner does not use them.
        let (encoding, actions) = match cfg.task {
            Task::Task1 => {
                if cfg.arena.free_cells().len() != rows * cols {
                    return Err(LearnerError::ObstaclesInTask1);
                }
                tasks::task1(rows, cols)?;
                (StateEncoding::RelativeCell { rows, cols }, task1_actions())
            }
            Task::Task2 => {
                let goal = cfg.goal.ok_or(LearnerError::NoGoal)?;
                tasks::task2(&cfg.arena, goal)?;
                (StateEncoding::AbsoluteCell { rows, cols }, task2_actions())
            }
            other => return Err(LearnerError::NotOnline(other.name())),
        };
        let mut q = vec![[0.0; N_ACTIONS]; encoding.n_states()];
        if let Some(p) = init {
            let h = &p.header;
            if h.task != cfg.task || h.state_encoding != encoding || h.actions != actions {
                return Err(LearnerError::InitFor {
                    task: h.task.name(),
                    rows: h.grid.rows,
                    cols: h.grid.cols,
                    run_task: cfg.task.name(),
                    arena_rows: rows,
                    arena_cols: cols,
                });
            }
            if cfg.task == Task::Task2 && h.map_identity != Some(cfg.arena.identity()) {
                return Err(LearnerError::InitOtherMap);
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
            return Err(LearnerError::NoStart);
        }
        if let StepSize::Constant(a) = cfg.step_size
            && !(a > 0.0 && a <= 1.0)
        {
            return Err(LearnerError::Alpha(a));
        }
        // An --init table counts as one sample per entry: its first online outcome is
        // averaged with it, not written over it.
        let n0 = u32::from(init.is_some());
        let planning = (cfg.planning > 0).then(|| Planning::new(rows * cols));
        Ok(OnlineLearner {
            n: vec![[n0; N_ACTIONS]; q.len()],
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            planning,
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
        if self.planning.is_some() {
            self.remember_and_plan(from, a, Some(reached), goal);
            return (r, reached == goal);
        }
        let future = self.future(reached, goal);
        self.update(s, a, r + self.discounted(future));
        (r, reached == goal)
    }

    /// γ · `value` [the return's units]; 0 for γ = 0 whatever the value (an `--init` row of
    /// −∞ would make 0 · −∞ = NaN).
    fn discounted(&self, value: f64) -> f64 {
        if self.cfg.gamma == 0.0 {
            0.0
        } else {
            self.cfg.gamma * value
        }
    }

    /// max Q(s', ·) of the robot in `cell` with `goal`; 0 at the goal (terminal) or off the
    /// grid.
    fn future(&self, cell: Cell, goal: Cell) -> f64 {
        match self.state(cell, goal) {
            Some(nx) if cell != goal => {
                self.q[nx].iter().copied().fold(f64::NEG_INFINITY, f64::max)
            }
            _ => 0.0,
        }
    }

    /// `--planning`: the move from `from` with action `a` (reaching `reached`, or `None` for
    /// a contact) goes into the model; then its expected update for `goal`, and
    /// `cfg.planning` more for remembered moves drawn at random ([`Planning`]).
    fn remember_and_plan(&mut self, from: Cell, a: usize, reached: Option<Cell>, goal: Cell) {
        let Some(i) = self.cfg.arena.index(from) else {
            return;
        };
        let Some(plan) = self.planning.as_mut() else {
            return;
        };
        if plan.outcomes[i][a].total() == 0 {
            plan.tried.push((from, a));
            plan.tried_from[a].push(from);
        }
        plan.outcomes[i][a].add(reached);
        self.expected_update(from, a, goal);
        for _ in 0..self.cfg.planning {
            let Some(plan) = self.planning.as_ref() else {
                return;
            };
            let (cell, a) = plan.tried[self.rng.random_range(0..plan.tried.len())];
            let goal = match self.cfg.goal {
                Some(g) => g,
                None => {
                    // Any free cell but this one (task 1 is an empty arena: starts = all).
                    let last = self.starts.len() - 1;
                    let g = self.starts[self.rng.random_range(0..last)];
                    if g == cell { self.starts[last] } else { g }
                }
            };
            self.expected_update(cell, a, goal);
        }
    }

    /// Q(s, a) ← Σ p̂(o) [R(o) + γ max Q(s'(o), ·)] over the outcomes o of action `a` from
    /// the arena positions state s stands for (a contact: R = [`BUMP_REWARD`], s' = s),
    /// the samples of all of them pooled: each position's expectation weighted by how
    /// often `a` was tried from that cell, towards any goal ([`Planning`]). Task 2's state is one position (`cell`);
    /// task 1's every cell from which the goal lies at the same offset as from `cell`.
    fn expected_update(&mut self, cell: Cell, a: usize, goal: Cell) {
        let (Some(s), Some(plan)) = (self.state(cell, goal), self.planning.as_ref()) else {
            return;
        };
        if cell == goal {
            return;
        }
        let stay = self.q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (dm, dn) = (goal.m - cell.m, goal.n - cell.n);
        let one = [cell];
        let positions: &[Cell] = match self.cfg.task {
            Task::Task1 => &plan.tried_from[a],
            _ => &one,
        };
        let (mut sum, mut tries, mut seen, mut alone) = (0.0, 0.0, 0u32, 0.0);
        for &c in positions {
            let g = c.offset(dm, dn);
            let (Some(i), true) = (self.cfg.arena.index(c), self.cfg.arena.contains(g)) else {
                continue;
            };
            let o = &plan.outcomes[i][a];
            let total = f64::from(o.total());
            if total == 0.0 {
                continue;
            }
            // Only a contact seen weighs (an --init row of −∞ would make 0 · −∞ = NaN).
            let mut value = if o.bumps > 0 {
                f64::from(o.bumps) / total * (BUMP_REWARD + self.discounted(stay))
            } else {
                0.0
            };
            for &(to, k) in &o.reached {
                let r = report_reward(dm, dn, to.m - c.m, to.n - c.n);
                value += f64::from(k) / total * (r + self.discounted(self.future(to, g)));
            }
            sum += total * value;
            tries += total;
            seen += 1;
            alone = value;
        }
        self.q[s][a] = match seen {
            0 => return,
            // One position (task 2's only one): its expectation as it is.
            1 => alone,
            _ => sum / tries,
        };
    }

    /// Q(s,a) ← Q(s,a) + α [target − Q(s,a)] (seed 000's Q-learning update).
    fn update(&mut self, s: usize, a: usize, target: f64) {
        let n = &mut self.n[s][a];
        *n = n.saturating_add(1);
        let alpha = self.cfg.step_size.alpha(*n);
        let q = &mut self.q[s][a];
        *q += alpha * (target - *q);
    }

    /// A move from `from` that ended in a contact (`/bumper`): the robot stays in `s`, so
    /// the target is [`BUMP_REWARD`] + γ max Q(s, ·). Returns the reward.
    pub fn learn_bump(&mut self, s: usize, a: usize, from: Cell, goal: Cell) -> f64 {
        if self.planning.is_some() {
            self.remember_and_plan(from, a, None, goal);
            return BUMP_REWARD;
        }
        let stay = self.q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        self.update(s, a, BUMP_REWARD + self.discounted(stay));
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
    pub fn policy(&self, training: TrainingStats) -> Result<Policy, LearnerError> {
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
        .map_err(LearnerError::from)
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
        learner_on(task, arena, goal, 20, 3, 0)
    }

    /// A learner with γ 0.95 and α = 1/n on `arena`, as `train --online` makes it.
    fn learner_on(
        task: Task,
        arena: GridMap,
        goal: Option<Cell>,
        step_max: u64,
        seed: u64,
        planning: u32,
    ) -> OnlineLearner {
        let cfg = OnlineConfig {
            task,
            arena,
            goal,
            gamma: 0.95,
            step_max,
            seed,
            step_size: StepSize::SampleAverage,
            planning,
        };
        OnlineLearner::new(cfg, None).expect("learner")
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
        assert_eq!(l.learn_bump(s, 0, from, goal), BUMP_REWARD);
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
            planning: 0,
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
                    l.learn_bump(s, a, from, goal);
                }
            }
            for _ in 0..9 {
                l.learn_move(s, east, from, Cell::new(0, 1), goal);
            }
            // Then one graze of the legal move: with α = 1 its Q becomes −100 + γ·(−2)
            // and a bumped action, −100 + γ·0 when it was tried, is the greedy one.
            l.learn_bump(s, east, from, goal);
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
            planning: 0,
        };
        let p = learner(Task::Task1)
            .policy(TrainingStats::default())
            .expect("policy");
        let e = OnlineLearner::new(cfg, Some(&p))
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("5×5") && e.contains("4×4"), "{e}");
    }

    /// Drives `l` on a perfect arena (a move to a cell of the arena arrives, one off it or
    /// into an obstacle or across an obstacle's corner is a contact) with exploring starts,
    /// as `online_dds` drives the sim, until the arena check passes; the moves it took.
    fn moves_to_converge(l: &mut OnlineLearner, budget: u64) -> Option<u64> {
        let mut moves = 0;
        let mut failing = l.arena_check().failure.map(|f| f.pair());
        for _ in 0..budget {
            let ep = l.draw_episode_at(failing);
            let mut cell = ep.start;
            for _ in 0..l.step_max() {
                let s = l.state(cell, ep.goal).expect("state");
                let a = l.choose(s);
                let target = l.target(cell, a);
                let d = (target.m - cell.m, target.n - cell.n);
                moves += 1;
                if l.arena().contains(target) && l.arena().move_allowed(cell, d.0, d.1) {
                    let (_, done) = l.learn_move(s, a, cell, target, ep.goal);
                    cell = target;
                    if done {
                        break;
                    }
                } else {
                    l.learn_bump(s, a, cell, ep.goal);
                }
            }
            failing = l.arena_check().failure.map(|f| f.pair());
            if failing.is_none() {
                return Some(moves);
            }
        }
        None
    }

    #[test]
    fn planning_on_the_moves_model_converges_in_fewer_moves_than_the_reports_learning() {
        for task in [Task::Task1, Task::Task2] {
            let with = |planning| {
                let mut l = learner(task);
                l.cfg.planning = planning;
                l.planning =
                    (planning > 0).then(|| Planning::new(l.cfg.arena.rows() * l.cfg.arena.cols()));
                moves_to_converge(&mut l, 5_000)
            };
            let plain = with(0).expect("the report's learning converges");
            let planned = with(200).expect("Dyna-Q converges");
            eprintln!(
                "{}: {plain} moves without planning, {planned} with 200 per move",
                task.name()
            );
            assert!(planned * 2 < plain, "{}: {planned} vs {plain}", task.name());
        }
    }

    #[test]
    fn a_planned_value_is_the_mean_over_the_outcomes_seen() {
        let mut l = learner(Task::Task1);
        l.cfg.planning = 1;
        l.planning = Some(Planning::new(25));
        let (from, goal) = (Cell::new(2, 0), Cell::new(2, 4));
        let s = l.state(from, goal).expect("state");
        let east = 4;
        // Three arrivals at (2, 1) (R = −4, future max Q = 0 untried) and one contact
        // (−100 + γ · max Q(s, ·) = −100 + 0): the expectation is (3 · −4 − 100) / 4.
        for _ in 0..3 {
            l.learn_move(s, east, from, Cell::new(2, 1), goal);
        }
        l.learn_bump(s, east, from, goal);
        let p = l.planning.as_ref().expect("model");
        let o = &p.outcomes[l.cfg.arena.index(from).expect("cell")][east];
        assert_eq!(
            (o.bumps, o.reached.clone()),
            (1, vec![(Cell::new(2, 1), 3)])
        );
        assert_eq!(p.tried, vec![(from, east)]);
        assert!(
            (l.q[s][east] - (3.0 * -4.0 - 100.0) / 4.0).abs() < 1e-9,
            "{}",
            l.q[s][east]
        );
    }

    #[test]
    fn a_wall_position_is_not_outvoted_for_good() {
        // Task 1 on 5 × 5, the goal at offset (2, 4): the state stands for (m 0..2, n 0).
        // North arrives from (1, 0) and (2, 0) and bumps from (0, 0) on the north wall;
        // every other action is worth −60 (a detour). Each contact repeated at (0, 0)
        // weighs in, and north stops being the greedy move; weighing the three positions
        // alike, the same expectations keep it greedy however often the robot bumps.
        let mut l = learner(Task::Task1);
        l.planning = Some(Planning::new(25));
        let north = (0..N_ACTIONS)
            .find(|&a| l.target(Cell::new(2, 2), a) == Cell::new(1, 2))
            .expect("a move north");
        let goal_of = |c: Cell| c.offset(2, 4);
        let wall = Cell::new(0, 0);
        let s = l.state(wall, goal_of(wall)).expect("state");
        let detour = -60.0;
        for a in (0..N_ACTIONS).filter(|&a| a != north) {
            l.q[s][a] = detour;
        }
        let mut arrivals = 0.0;
        for from in [Cell::new(1, 0), Cell::new(2, 0)] {
            assert_eq!(l.state(from, goal_of(from)), Some(s));
            let to = from.offset(-1, 0);
            arrivals += report_reward(2, 4, -1, 0) + l.cfg.gamma * l.future(to, goal_of(from));
            l.learn_move(s, north, from, to, goal_of(from));
        }
        let mut contact = f64::NAN;
        for k in 1..=20 {
            let stay = l.q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            contact = BUMP_REWARD + l.cfg.gamma * stay;
            l.learn_bump(s, north, wall, goal_of(wall));
            let pooled = (arrivals + f64::from(k) * contact) / f64::from(k + 2);
            assert!(
                (l.q[s][north] - pooled).abs() < 1e-9,
                "after {k} contacts: {} against {pooled}",
                l.q[s][north]
            );
            if k == 1 {
                assert_eq!(l.choose(s), north, "one contact among three positions");
            }
        }
        assert_ne!(l.choose(s), north, "after 20 contacts: {:?}", l.q[s]);
        let alike = (arrivals + contact) / 3.0;
        assert!(alike > detour, "weighing positions alike: {alike}");
    }

    #[test]
    fn task1_on_a_perfect_10x10_grid_converges_for_every_seed_with_planning() {
        // The mean over positions, each weighing alike, never converged for seeds 2, 4
        // and 5 ([`Planning`]); pooled, each does in 1 190–1 276 moves (200 updates each).
        for seed in 1..=6 {
            let mut l = learner_on(
                Task::Task1,
                GridMap::empty(10, 10, 0.5),
                None,
                40,
                seed,
                200,
            );
            let moves = moves_to_converge(&mut l, 400);
            assert!(
                moves.is_some(),
                "seed {seed}: not converged after 400 episodes: {:?}",
                l.arena_check().failure
            );
        }
    }

    #[test]
    fn an_aliased_relative_state_is_planned_from_every_position_it_stands_for() {
        // Task 1 on 5 × 5, the goal one row up (offset (−1, 0)). Straight north
        // arrived from (2, 2) and grazed once from (3, 0) along the west wall: both are
        // positions of the same state, and its value is their pooled samples' mean (one
        // each here) whichever is planned.
        let mut l = learner(Task::Task1);
        l.cfg.planning = 1;
        l.planning = Some(Planning::new(25));
        let north = (0..N_ACTIONS)
            .find(|&a| l.target(Cell::new(2, 2), a) == Cell::new(1, 2))
            .expect("a move north");
        let (a, b) = (Cell::new(2, 2), Cell::new(3, 0));
        let s = l.state(a, Cell::new(1, 2)).expect("state");
        assert_eq!(l.state(b, Cell::new(2, 0)), Some(s));
        l.learn_move(s, north, a, Cell::new(1, 2), Cell::new(1, 2));
        l.learn_bump(s, north, b, Cell::new(2, 0));
        l.expected_update(a, north, Cell::new(1, 2));
        let from_a = l.q[s][north];
        l.expected_update(b, north, Cell::new(2, 0));
        assert_eq!(l.q[s][north], from_a);
        // (−1 at the goal from (2, 2); −100 + γ · max Q(s, ·) from (3, 0)) / 2.
        let stay = l.q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (from_a - (-1.0 + BUMP_REWARD + 0.95 * stay) / 2.0).abs() < 1e-9,
            "{from_a}"
        );
    }
}
