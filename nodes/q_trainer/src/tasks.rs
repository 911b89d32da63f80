//! The report's tasks 1 and 2 as deterministic models (the "virtual robot" of §4.6.1).

use grid_policy::encoding::{REPORT_ACTIONS_8_REL, relative_index};
use gridmap::{Cell, GridMap};

use crate::detmodel::{BLOCKED, DetTable, Starts, report_reward};

/// Errors of a task set-up.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    #[error("arena {rows}×{cols}: needs at least 2 cells on each axis")]
    TooSmall { rows: usize, cols: usize },
    #[error("the map has no free cell")]
    NoFreeCell,
    #[error("goal {goal} is {why}")]
    BadGoal { goal: Cell, why: &'static str },
    #[error("goal {goal} cannot be reached from any free cell")]
    UnreachableGoal { goal: Cell },
}

/// (m_rel, n_rel) of a task-1 state index.
pub fn relative_of(rows: usize, cols: usize, s: usize) -> (i32, i32) {
    let w = 2 * cols - 1;
    (
        (s / w) as i32 - (rows as i32 - 1),
        (s % w) as i32 - (cols as i32 - 1),
    )
}

/// Task 1 (seed 002 §4.6.1, Figure 4.5): state (m_rel, n_rel), the 8 report actions as
/// changes of the relative coordinates, a move outside ±(m_max − 1) gets −∞, the goal
/// (0, 0) is terminal. Action i moves the robot by −REPORT_ACTIONS_8_REL[i]
/// (`grid_policy::encoding::task1_actions`).
pub fn task1(rows: usize, cols: usize) -> Result<DetTable<8>, TaskError> {
    if rows < 2 || cols < 2 {
        return Err(TaskError::TooSmall { rows, cols });
    }
    let ns = (2 * rows - 1) * (2 * cols - 1);
    let mut next = vec![[BLOCKED; 8]; ns];
    let mut reward = vec![[0.0; 8]; ns];
    let mut terminal = vec![false; ns];
    for s in 0..ns {
        let (mr, nr) = relative_of(rows, cols, s);
        terminal[s] = mr == 0 && nr == 0;
        for (a, &(cm, cn)) in REPORT_ACTIONS_8_REL.iter().enumerate() {
            if let Some(nx) = relative_index(rows, cols, mr + cm, nr + cn) {
                next[s][a] = nx as u32;
                reward[s][a] = report_reward(mr, nr, cm, cn);
            }
        }
    }
    Ok(DetTable {
        next,
        reward,
        terminal,
        starts: Starts::Offsets { rows, cols },
    })
}

/// Task 2 (seed 002 §4.7.1, Figure 4.14): state (m, n) on a fixed map, the 8 report
/// actions added to the cell, −∞ for a move off the map, into an obstacle or (our one
/// addition, the same rule as `GridMap::shortest_path_8`) cutting an obstacle's corner.
/// Starts are uniform over the free cells that can reach the goal.
pub fn task2(map: &GridMap, goal: Cell) -> Result<DetTable<8>, TaskError> {
    if map.free_cells().is_empty() {
        return Err(TaskError::NoFreeCell);
    }
    if !map.contains(goal) {
        return Err(TaskError::BadGoal {
            goal,
            why: "off the map",
        });
    }
    if map.is_occupied(goal) {
        return Err(TaskError::BadGoal {
            goal,
            why: "in an obstacle",
        });
    }
    let ns = map.rows() * map.cols();
    let mut next = vec![[BLOCKED; 8]; ns];
    let mut reward = vec![[0.0; 8]; ns];
    let mut terminal = vec![false; ns];
    for s in 0..ns {
        let c = map.cell_of_index(s);
        terminal[s] = c == goal;
        if map.is_occupied(c) {
            continue;
        }
        let (mr, nr) = (goal.m - c.m, goal.n - c.n);
        for (a, &(dm, dn)) in REPORT_ACTIONS_8_REL.iter().enumerate() {
            if map.move_allowed(c, dm, dn) {
                next[s][a] = map.index(c.offset(dm, dn)).map_or(BLOCKED, |i| i as u32);
                reward[s][a] = report_reward(mr, nr, dm, dn);
            }
        }
    }
    let dist = map.distances_to(goal);
    let starts: Vec<u32> = (0..ns)
        .filter(|&s| dist[s].is_finite() && !terminal[s])
        .map(|s| s as u32)
        .collect();
    if starts.is_empty() {
        return Err(TaskError::UnreachableGoal { goal });
    }
    Ok(DetTable {
        next,
        reward,
        terminal,
        starts: Starts::Uniform(starts),
    })
}

/// The report's Figure 4.13 style fixed map for task 2 (10 × 10), top row first;
/// shipped as `params/maps/task2_fixed.txt` too.
pub const TASK2_MAP: [&str; 10] = [
    "..........",
    "..........",
    "...###....",
    "...#......",
    "...#...#..",
    "......##..",
    "..##......",
    "..........",
    ".....##...",
    "..........",
];

/// Task 2's default goal, the report's test point (2750, 2250) mm of Figure 4.15 measured
/// from the arena's bottom-left corner: column ⌊2.75 / 0.5⌋ = 5, row from the bottom
/// ⌊2.25 / 0.5⌋ = 4, so m = 10 − 1 − 4 = 5: cell (5, 5).
pub const TASK2_GOAL: Cell = Cell { m: 5, n: 5 };
