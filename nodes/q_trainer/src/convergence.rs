//! When a task-1 or task-2 policy is done: its greedy policy, rolled out cell by cell on the
//! arena the robot is really in, reaches the goal from every start without leaving the
//! arena, entering an obstacle, cutting an obstacle's corner or coming back to a cell it
//! has been in — for every start cell and every goal cell (task 1; task 2 has one goal).
//!
//! This is what `policy_executor` does with the same file (it takes
//! `Policy::greedy_move` in the state of the cell it is in and refuses a move off the map),
//! so a policy that passes is one the executor drives to every goal. The grid models of
//! `tasks` are not enough for task 1: its relative-cell model has no arena, and a greedy
//! detour outside the real 3 × 3 arena still reaches the goal there.

use std::fmt;

use grid_policy::{Policy, SonarZones, Task};
use gridmap::{Cell, GridMap};

/// Why a greedy rollout from `start` to `goal` failed, and where.
#[derive(Clone, Debug, PartialEq)]
pub enum RolloutFailure {
    /// The greedy move from `at` leads to `to`, off the arena.
    OffArena {
        start: Cell,
        goal: Cell,
        at: Cell,
        to: Cell,
    },
    /// The greedy move from `at` enters an obstacle at `to` or cuts one's corner.
    Blocked {
        start: Cell,
        goal: Cell,
        at: Cell,
        to: Cell,
    },
    /// The greedy path comes back to `at`: it would loop for ever.
    Loop { start: Cell, goal: Cell, at: Cell },
    /// No state for (`at`, `goal`) in the policy's encoding, or no admissible action in it.
    NoAction { start: Cell, goal: Cell, at: Cell },
}

impl std::error::Error for RolloutFailure {}

impl fmt::Display for RolloutFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RolloutFailure::OffArena {
                start,
                goal,
                at,
                to,
            } => write!(
                f,
                "from {start} to goal {goal} the greedy policy leaves the arena: {at} → {to}"
            ),
            RolloutFailure::Blocked {
                start,
                goal,
                at,
                to,
            } => write!(
                f,
                "from {start} to goal {goal} the greedy policy runs into an obstacle: {at} → {to}"
            ),
            RolloutFailure::Loop { start, goal, at } => write!(
                f,
                "from {start} to goal {goal} the greedy policy loops (back at {at})"
            ),
            RolloutFailure::NoAction { start, goal, at } => write!(
                f,
                "from {start} to goal {goal} the policy has no action at {at}"
            ),
        }
    }
}

impl RolloutFailure {
    /// The (start, goal) pair that failed.
    pub fn pair(&self) -> (Cell, Cell) {
        match *self {
            RolloutFailure::OffArena { start, goal, .. }
            | RolloutFailure::Blocked { start, goal, .. }
            | RolloutFailure::Loop { start, goal, .. }
            | RolloutFailure::NoAction { start, goal, .. } => (start, goal),
        }
    }
}

/// The outcome of [`check_on_arena`].
#[derive(Clone, Debug, PartialEq)]
pub struct ArenaCheck {
    /// (start, goal) pairs rolled out.
    pub pairs: usize,
    /// The first pair that failed (goals in row-major order, then starts), if any.
    pub failure: Option<RolloutFailure>,
}

impl ArenaCheck {
    pub fn converged(&self) -> bool {
        self.failure.is_none()
    }
}

/// The cells the greedy policy `greedy_move` visits from `start` to `goal` on `arena`
/// (inclusive), with the state of a cell given by `state_of`; `Err` at the first move off
/// the arena, into an obstacle (or across its corner, [`GridMap::move_allowed`]), back to
/// a cell already visited, or where there is no action.
pub fn greedy_rollout(
    arena: &GridMap,
    start: Cell,
    goal: Cell,
    state_of: &dyn Fn(Cell, Cell) -> Option<usize>,
    greedy_move: &dyn Fn(usize) -> Option<(i32, i32)>,
) -> Result<Vec<Cell>, RolloutFailure> {
    let mut visited = vec![false; arena.rows() * arena.cols()];
    let mut path = vec![start];
    let mut at = start;
    loop {
        let Some(i) = arena.index(at) else {
            // Only a start off the arena gets here (every move is checked before).
            return Err(RolloutFailure::NoAction { start, goal, at });
        };
        if visited[i] {
            return Err(RolloutFailure::Loop { start, goal, at });
        }
        visited[i] = true;
        if at == goal {
            return Ok(path);
        }
        let (dm, dn) = state_of(at, goal)
            .and_then(greedy_move)
            .ok_or(RolloutFailure::NoAction { start, goal, at })?;
        let to = at.offset(dm, dn);
        if !arena.contains(to) {
            return Err(RolloutFailure::OffArena {
                start,
                goal,
                at,
                to,
            });
        }
        if !arena.move_allowed(at, dm, dn) {
            return Err(RolloutFailure::Blocked {
                start,
                goal,
                at,
                to,
            });
        }
        path.push(to);
        at = to;
    }
}

/// Rolls the greedy policy of `state_of` / `greedy_move` out on `arena` for every goal in
/// `goals` and every free start cell other than the goal from which the goal can be
/// reached; stops at the first failure. A cell once seen to reach a goal is not rolled out
/// again for that goal (the path from it is the same), so a 10 × 10 arena's 9 900 pairs
/// cost a few thousand steps.
pub fn check_rollouts(
    arena: &GridMap,
    goals: &[Cell],
    state_of: &dyn Fn(Cell, Cell) -> Option<usize>,
    greedy_move: &dyn Fn(usize) -> Option<(i32, i32)>,
) -> ArenaCheck {
    let mut pairs = 0;
    for &goal in goals {
        let dist = arena.distances_to(goal);
        let mut reaches = vec![false; dist.len()];
        for start in arena.free_cells() {
            let Some(i) = arena.index(start) else {
                continue;
            };
            if start == goal || !dist[i].is_finite() {
                continue;
            }
            pairs += 1;
            if reaches[i] {
                continue;
            }
            match greedy_rollout(arena, start, goal, state_of, greedy_move) {
                Ok(path) => {
                    for c in path {
                        if let Some(j) = arena.index(c) {
                            reaches[j] = true;
                        }
                    }
                }
                Err(f) => {
                    return ArenaCheck {
                        pairs,
                        failure: Some(f),
                    };
                }
            }
        }
    }
    ArenaCheck {
        pairs,
        failure: None,
    }
}

/// Why the arena check or the agreement of policy files could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum PolicyCheckError {
    #[error("the task-2 policy names no goal cell")]
    NoGoal,
    #[error("{what} task1 and task2 policies (got {task})")]
    Task {
        what: &'static str,
        task: &'static str,
    },
    #[error(
        "the policies are not of the same task and grid ({task} {rows}×{cols} against {ref_task} {ref_rows}×{ref_cols})"
    )]
    Mismatch {
        task: &'static str,
        rows: usize,
        cols: usize,
        ref_task: &'static str,
        ref_rows: usize,
        ref_cols: usize,
    },
    #[error(transparent)]
    Rollout(#[from] RolloutFailure),
    #[error("no state for {0}")]
    NoState(Cell),
}

/// [`check_rollouts`] for a task-1 or task-2 policy file as `policy_executor` reads it:
/// task 1 for every free goal cell of `arena`, task 2 for the file's goal. `Err` for
/// another task, or a task-2 file without a goal.
pub fn check_on_arena(policy: &Policy, arena: &GridMap) -> Result<ArenaCheck, PolicyCheckError> {
    let enc = &policy.header.state_encoding;
    let greedy_move = |s: usize| policy.greedy_move(s);
    match policy.header.task {
        Task::Task1 => Ok(check_rollouts(
            arena,
            &arena.free_cells(),
            &|c, g| enc.relative(c, g),
            &greedy_move,
        )),
        Task::Task2 => {
            let goal = policy.header.goal.ok_or(PolicyCheckError::NoGoal)?;
            Ok(check_rollouts(
                arena,
                &[goal],
                &|c, _| enc.absolute(c),
                &greedy_move,
            ))
        }
        other => Err(PolicyCheckError::Task {
            what: "the arena check is for",
            task: other.name(),
        }),
    }
}

/// How often two policies of the same task choose the same move in the states one of them
/// visits ([`agreement`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Agreement {
    /// Cells visited leg by leg (start, then each goal in turn), goals included.
    pub legs: Vec<Vec<Cell>>,
    /// Decisions compared (every visited cell but a leg's goal).
    pub states: usize,
    /// Of those, where the reference's greedy move is the same.
    pub agree: usize,
    /// Where they differ.
    pub differ: Vec<Disagreement>,
}

/// A visited state where the two greedy moves differ.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Disagreement {
    pub cell: Cell,
    pub goal: Cell,
    /// The driven policy's (Δm, Δn), the reference's.
    pub policy_move: Option<(i32, i32)>,
    pub reference_move: Option<(i32, i32)>,
}

impl Agreement {
    /// agree / states (1 when nothing was compared).
    pub fn fraction(&self) -> f64 {
        if self.states == 0 {
            1.0
        } else {
            self.agree as f64 / self.states as f64
        }
    }
}

/// The states `policy` visits driving from `start` to each of `goals` in turn on `arena`
/// (its greedy rollout: the cells `policy_executor` drives through when it reaches each
/// goal without a recovery), and in each the greedy move of `reference` beside its own.
/// Both must be task-1 or task-2 policies of the same task, encoding and actions; `Err`
/// otherwise or when a leg fails ([`greedy_rollout`]).
pub fn agreement(
    policy: &Policy,
    reference: &Policy,
    arena: &GridMap,
    start: Cell,
    goals: &[Cell],
) -> Result<Agreement, PolicyCheckError> {
    let (h, r) = (&policy.header, &reference.header);
    if h.task != r.task || h.state_encoding != r.state_encoding || h.actions != r.actions {
        return Err(PolicyCheckError::Mismatch {
            task: h.task.name(),
            rows: h.grid.rows,
            cols: h.grid.cols,
            ref_task: r.task.name(),
            ref_rows: r.grid.rows,
            ref_cols: r.grid.cols,
        });
    }
    let enc = &h.state_encoding;
    let state_of = |c: Cell, g: Cell| enc.state(h.task, c, Some(g), SonarZones::default);
    if !matches!(h.task, Task::Task1 | Task::Task2) {
        return Err(PolicyCheckError::Task {
            what: "agreement is measured for",
            task: h.task.name(),
        });
    }
    let mut out = Agreement {
        legs: Vec::new(),
        states: 0,
        agree: 0,
        differ: Vec::new(),
    };
    let mut at = start;
    for &goal in goals {
        let path = greedy_rollout(arena, at, goal, &state_of, &|s| policy.greedy_move(s))?;
        for &c in &path[..path.len() - 1] {
            let s = state_of(c, goal).ok_or(PolicyCheckError::NoState(c))?;
            let (mine, theirs) = (policy.greedy_move(s), reference.greedy_move(s));
            out.states += 1;
            if mine == theirs {
                out.agree += 1;
            } else {
                out.differ.push(Disagreement {
                    cell: c,
                    goal,
                    policy_move: mine,
                    reference_move: theirs,
                });
            }
        }
        out.legs.push(path);
        at = goal;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use grid_policy::encoding::task1_actions;
    use grid_policy::{GridInfo, StateEncoding, TrainingStats};

    /// A task-1 policy on a rows × cols grid whose greedy action in relative state
    /// (m_rel, n_rel) is `pick(m_rel, n_rel)` (an index into `task1_actions`).
    fn task1_policy(rows: usize, cols: usize, pick: &dyn Fn(i32, i32) -> usize) -> Policy {
        let actions = task1_actions();
        let enc = StateEncoding::RelativeCell { rows, cols };
        let mut q = vec![-1.0; enc.n_states() * actions.len()];
        for s in 0..enc.n_states() {
            let (mr, nr) = crate::tasks::relative_of(rows, cols, s);
            q[s * actions.len() + pick(mr, nr)] = 0.0;
        }
        Policy::new(
            Task::Task1,
            enc,
            GridInfo {
                rows,
                cols,
                cell_size_m: 0.5,
            },
            actions,
            None,
            None,
            0.95,
            TrainingStats::default(),
            q,
        )
        .expect("policy")
    }

    /// The task-1 action whose robot move is (dm, dn).
    fn action(dm: i32, dn: i32) -> usize {
        task1_actions()
            .iter()
            .position(|a| (a.dm, a.dn) == (dm, dn))
            .expect("an 8-neighbour move")
    }

    /// Straight at the goal: one step of each sign of the goal offset.
    fn towards(mr: i32, nr: i32) -> usize {
        if (mr, nr) == (0, 0) {
            0
        } else {
            action(mr.signum(), nr.signum())
        }
    }

    #[test]
    fn a_policy_that_steps_straight_at_the_goal_reaches_every_goal_from_every_cell() {
        // It never leaves the box spanned by the start and the goal, so never the arena:
        // 9 goals × 8 starts on 3 × 3.
        let p = task1_policy(3, 3, &towards);
        let check = check_on_arena(&p, &GridMap::empty(3, 3, 0.5)).expect("task 1");
        assert_eq!(check.failure, None);
        assert_eq!(check.pairs, 9 * 8);
        assert!(check.converged());
    }

    #[test]
    fn a_detour_outside_the_arena_fails_though_it_reaches_the_goal_in_relative_cells() {
        // The withdrawn CI run's defect: goal straight "up" (m_rel = −2, n_rel = 0) taken
        // by a step up-and-left (−1, −1) and then up-and-right. In relative cells both
        // moves exist and the goal is reached; from the left column the first one leaves
        // the arena.
        let pick = |mr: i32, nr: i32| match (mr, nr) {
            (-2, 0) => action(-1, -1),
            (-1, 1) => action(-1, 1),
            _ => towards(mr, nr),
        };
        let p = task1_policy(3, 3, &pick);
        let check = check_on_arena(&p, &GridMap::empty(3, 3, 0.5)).expect("task 1");
        // Goals in row-major order: goal (0, 0) from start (2, 0) is the first pair with
        // offset (−2, 0); its first move goes to (1, −1).
        assert_eq!(
            check.failure,
            Some(RolloutFailure::OffArena {
                start: Cell::new(2, 0),
                goal: Cell::new(0, 0),
                at: Cell::new(2, 0),
                to: Cell::new(1, -1),
            })
        );
        // On a wider arena the same detour stays inside from the middle column, and the
        // relative model's check (every offset reaches (0, 0)) would have passed it.
        let s = StateEncoding::RelativeCell { rows: 3, cols: 3 };
        let mid = greedy_rollout(
            &GridMap::empty(3, 3, 0.5),
            Cell::new(2, 1),
            Cell::new(0, 1),
            &|c, g| s.relative(c, g),
            &|st| p.greedy_move(st),
        );
        assert_eq!(
            mid,
            Ok(vec![Cell::new(2, 1), Cell::new(1, 0), Cell::new(0, 1)])
        );
    }

    #[test]
    fn a_policy_that_oscillates_is_a_loop_not_a_success() {
        // Absolute cells of an empty 3 × 3 arena, goal (2, 2): (0, 0) steps right, (0, 1)
        // steps back left, every other cell straight at the goal: from (0, 0) the robot
        // goes back and forth between two cells for ever.
        let arena = GridMap::empty(3, 3, 0.5);
        let enc = StateEncoding::AbsoluteCell { rows: 3, cols: 3 };
        let goal = Cell::new(2, 2);
        let greedy = |s: usize| {
            let c = Cell::new((s / 3) as i32, (s % 3) as i32);
            Some(match (c.m, c.n) {
                (0, 0) => (0, 1),
                (0, 1) => (0, -1),
                _ => ((goal.m - c.m).signum(), (goal.n - c.n).signum()),
            })
        };
        let f = check_rollouts(&arena, &[goal], &|c, _| enc.absolute(c), &greedy).failure;
        assert_eq!(
            f,
            Some(RolloutFailure::Loop {
                start: Cell::new(0, 0),
                goal,
                at: Cell::new(0, 0),
            })
        );
        assert!(f.is_some_and(|f| f.to_string().contains("loops (back at")));
    }

    #[test]
    fn a_task2_policy_into_an_obstacle_or_across_its_corner_fails() {
        let arena = GridMap::from_ascii(&["...", ".#.", "..."], 0.5).expect("map");
        let goal = Cell::new(0, 2);
        let enc = StateEncoding::AbsoluteCell { rows: 3, cols: 3 };
        let state_of = |c: Cell, _g: Cell| enc.absolute(c);
        // Bottom-left (2, 0) to the top-right goal: the diagonal up-right enters the
        // obstacle (1, 1).
        let diagonal = |_s: usize| Some((-1, 1));
        let start = Cell::new(2, 0);
        assert_eq!(
            greedy_rollout(&arena, start, goal, &state_of, &diagonal),
            Err(RolloutFailure::Blocked {
                start,
                goal,
                at: start,
                to: Cell::new(1, 1),
            })
        );
        // Around the obstacle by the edges: up the left column, then right along the top.
        let around = |s: usize| {
            let c = Cell::new((s / 3) as i32, (s % 3) as i32);
            Some(if c.n == 0 && c.m > 0 {
                (-1, 0)
            } else if c.m == 0 {
                (0, 1)
            } else if c.n == 2 {
                (-1, 0)
            } else {
                // (2, 1) and (1, …) not on an edge: left then up.
                (0, -1)
            })
        };
        let check = check_rollouts(&arena, &[goal], &state_of, &around);
        assert_eq!(check.failure, None);
        assert_eq!(check.pairs, 7); // 8 free cells but the goal
        // From (1, 2) a diagonal up-left to (0, 1) would cut the obstacle's corner.
        // (0, 2) steps left to that goal instead of right.
        let cut = |s: usize| match s {
            5 => Some((-1, -1)),
            2 => Some((0, -1)),
            _ => around(s),
        };
        let f = check_rollouts(&arena, &[Cell::new(0, 1)], &state_of, &cut).failure;
        assert_eq!(
            f,
            Some(RolloutFailure::Blocked {
                start: Cell::new(1, 2),
                goal: Cell::new(0, 1),
                at: Cell::new(1, 2),
                to: Cell::new(0, 1),
            })
        );
    }

    #[test]
    fn agreement_counts_the_decisions_on_the_way_and_names_where_they_differ() {
        // Straight at the goal against the detour of the relative-cell test: on a 5 × 5
        // arena from (2, 2) to (0, 2) (offset (−2, 0)) the detour goes (2, 2) → (1, 1)
        // → (0, 2): 2 decisions, the first differs (up-left against up), the second,
        // offset (−1, 1), is up-right in both.
        let detour = |mr: i32, nr: i32| match (mr, nr) {
            (-2, 0) => action(-1, -1),
            _ => towards(mr, nr),
        };
        let (p, r) = (task1_policy(5, 5, &detour), task1_policy(5, 5, &towards));
        let arena = GridMap::empty(5, 5, 0.5);
        let a = agreement(&p, &r, &arena, Cell::new(2, 2), &[Cell::new(0, 2)]).expect("same task");
        assert_eq!(
            a.legs,
            vec![vec![Cell::new(2, 2), Cell::new(1, 1), Cell::new(0, 2)]]
        );
        assert_eq!((a.states, a.agree), (2, 1));
        assert_eq!(
            a.differ,
            vec![Disagreement {
                cell: Cell::new(2, 2),
                goal: Cell::new(0, 2),
                policy_move: Some((-1, -1)),
                reference_move: Some((-1, 0)),
            }]
        );
        assert_eq!(a.fraction(), 0.5);
        // A policy for another grid is refused with both sizes.
        let e = agreement(
            &p,
            &task1_policy(3, 3, &towards),
            &arena,
            Cell::new(2, 2),
            &[],
        )
        .expect_err("refused")
        .to_string();
        assert!(e.contains("5×5") && e.contains("3×3"), "{e}");
    }
}
