//! Tasks, action sets and state encoders: the only way a (cell, goal, sonar) situation
//! becomes a row of the Q-table, shared by the trainer and the executor.

use gridmap::{Cell, GridMap};
use serde::{Deserialize, Serialize};

/// Which learning problem a policy solves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Seed 002 §4.6: no obstacles, state (m_rel, n_rel), 8 actions.
    Task1,
    /// Seed 002 §4.7: fixed map and goal, state (m, n), 8 actions.
    Task2,
    /// Seed 002 §4.8: state (m_rel, n_rel, O_N, O_W, O_E, O_S), 4 actions.
    Task3,
    /// Seed 002 §5.2.2: options (go to goal, follow the wall left/right) chosen by a
    /// learned policy over a local sonar state; see [`crate::navigator`].
    Task3Options,
    /// Any MDP spec file (`q_trainer solve`).
    Mdp,
}

impl Task {
    pub fn name(self) -> &'static str {
        match self {
            Task::Task1 => "task1",
            Task::Task2 => "task2",
            Task::Task3 => "task3",
            Task::Task3Options => "task3_options",
            Task::Mdp => "mdp",
        }
    }
}

/// Primitive moves are robot cell displacements (Δm, Δn); options have no displacement.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Action {
    pub name: String,
    pub dm: i32,
    pub dn: i32,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub option: bool,
}

impl Action {
    pub fn primitive(name: &str, dm: i32, dn: i32) -> Action {
        Action {
            name: name.into(),
            dm,
            dn,
            option: false,
        }
    }

    pub fn option(name: &str) -> Action {
        Action {
            name: name.into(),
            dm: 0,
            dn: 0,
            option: true,
        }
    }
}

/// Seed 002 §4.2 action list, in the report's index order, as the relative change
/// (m_change, n_change) of the Figure 4.5/4.17 code: m_rel = m_g − m_c grows by m_change,
/// so the robot's own cell moves by (−m_change, −n_change).
pub const REPORT_ACTIONS_8_REL: [(i32, i32); 8] = [
    (1, 1),
    (1, 0),
    (1, -1),
    (0, 1),
    (0, -1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
];

/// Seed 002 §4.8.1 reduced action list (relative change), index i ↔ obstacle bit i:
/// (1,0) ↔ O_N, (0,1) ↔ O_W, (0,−1) ↔ O_E, (−1,0) ↔ O_S (Figure 4.17, `obst(max_cur_index)`).
pub const REPORT_ACTIONS_4_REL: [(i32, i32); 4] = [(1, 0), (0, 1), (0, -1), (-1, 0)];

fn compass(dm: i32, dn: i32) -> &'static str {
    match (dm, dn) {
        (-1, 0) => "N",
        (1, 0) => "S",
        (0, 1) => "E",
        (0, -1) => "W",
        (-1, 1) => "NE",
        (-1, -1) => "NW",
        (1, 1) => "SE",
        (1, -1) => "SW",
        _ => "stay",
    }
}

/// Task 1 actions (robot displacement = −relative change, report order).
pub fn task1_actions() -> Vec<Action> {
    REPORT_ACTIONS_8_REL
        .iter()
        .map(|&(a, b)| Action::primitive(compass(-a, -b), -a, -b))
        .collect()
}

/// Task 2 actions: Figure 4.14 adds the change to the absolute cell (m_next = m + m_change).
pub fn task2_actions() -> Vec<Action> {
    REPORT_ACTIONS_8_REL
        .iter()
        .map(|&(a, b)| Action::primitive(compass(a, b), a, b))
        .collect()
}

/// Task 3 actions N, W, E, S (robot displacement), matching the obstacle bits.
pub fn task3_actions() -> Vec<Action> {
    REPORT_ACTIONS_4_REL
        .iter()
        .map(|&(a, b)| Action::primitive(compass(-a, -b), -a, -b))
        .collect()
}

/// The report's sonar zones of §4.8.2 as booleans (obstacle present).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct SonarZones {
    pub north: bool,
    pub west: bool,
    pub east: bool,
    pub south: bool,
}

impl SonarZones {
    /// Bit pattern O_N·8 + O_W·4 + O_E·2 + O_S (Figure 4.17's obst(1..4) as 1 + bit).
    pub fn bits(self) -> usize {
        usize::from(self.north) << 3
            | usize::from(self.west) << 2
            | usize::from(self.east) << 1
            | usize::from(self.south)
    }

    pub fn from_bits(bits: usize) -> SonarZones {
        SonarZones {
            north: bits & 8 != 0,
            west: bits & 4 != 0,
            east: bits & 2 != 0,
            south: bits & 1 != 0,
        }
    }

    /// The zones of `c` read off a known map, as the trainer's task-3 model has them
    /// (§4.8.2): an orthogonal neighbour occupied or off the map.
    pub fn of_map(map: &GridMap, c: Cell) -> SonarZones {
        SonarZones {
            north: map.is_occupied(c.offset(-1, 0)),
            west: map.is_occupied(c.offset(0, -1)),
            east: map.is_occupied(c.offset(0, 1)),
            south: map.is_occupied(c.offset(1, 0)),
        }
    }

    /// Zone of action index i of [`task3_actions`] (N, W, E, S).
    pub fn blocked(self, action: usize) -> bool {
        match action {
            0 => self.north,
            1 => self.west,
            2 => self.east,
            3 => self.south,
            _ => true,
        }
    }
}

/// How a state becomes a Q-table row. Written into the policy file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StateEncoding {
    /// (m_rel, n_rel) = (m_g − m_c, n_g − n_c) ∈ [−(rows−1), rows−1] × [−(cols−1), cols−1];
    /// row = (m_rel + rows − 1)·(2·cols − 1) + (n_rel + cols − 1).
    RelativeCell { rows: usize, cols: usize },
    /// (m, n); row = m·cols + n.
    AbsoluteCell { rows: usize, cols: usize },
    /// (m_rel, n_rel, O_N, O_W, O_E, O_S); row = relative row · 16 + bits (O_N = 8 … O_S = 1).
    RelativeCellSonar4 { rows: usize, cols: usize },
    /// Decision state of the options navigator at a hit point
    /// (`navigator::decision_state`: goal offset class × sensed obstacle extents).
    HitPointExtents,
    /// Named states of an MDP spec, in file order.
    Named { states: Vec<String> },
}

impl StateEncoding {
    pub fn n_states(&self) -> usize {
        match self {
            StateEncoding::RelativeCell { rows, cols } => (2 * rows - 1) * (2 * cols - 1),
            StateEncoding::AbsoluteCell { rows, cols } => rows * cols,
            StateEncoding::RelativeCellSonar4 { rows, cols } => {
                (2 * rows - 1) * (2 * cols - 1) * 16
            }
            StateEncoding::HitPointExtents => crate::navigator::N_DECISION_STATES,
            StateEncoding::Named { states } => states.len(),
        }
    }

    /// The Q-table row of a situation for `task`: the one task → state dispatch, used by
    /// the trainer, the executor and the tools. Task 1: (current, goal); task 2: the
    /// current cell (the goal is the policy's own); task 3: (current, goal, `zones()`, asked
    /// only for task 3). `None`: the situation does not fit the table (off the grid, an
    /// offset beyond it, no goal for task 1 or 3, an encoding of another task), or the task
    /// has no cell states (options, MDP).
    pub fn state(
        &self,
        task: Task,
        current: Cell,
        goal: Option<Cell>,
        zones: impl FnOnce() -> SonarZones,
    ) -> Option<usize> {
        match task {
            Task::Task1 => self.relative(current, goal?),
            Task::Task2 => self.absolute(current),
            Task::Task3 => self.relative_sonar(current, goal?, zones()),
            Task::Task3Options | Task::Mdp => None,
        }
    }

    /// Task 1 row of (current, goal); `None` if the offset does not fit the grid.
    pub fn relative(&self, current: Cell, goal: Cell) -> Option<usize> {
        let (rows, cols) = match self {
            StateEncoding::RelativeCell { rows, cols }
            | StateEncoding::RelativeCellSonar4 { rows, cols } => (*rows, *cols),
            _ => return None,
        };
        relative_index(rows, cols, goal.m - current.m, goal.n - current.n)
    }

    /// Task 2 row of the current cell.
    pub fn absolute(&self, current: Cell) -> Option<usize> {
        let StateEncoding::AbsoluteCell { rows, cols } = self else {
            return None;
        };
        let inside = current.m >= 0
            && current.n >= 0
            && (current.m as usize) < *rows
            && (current.n as usize) < *cols;
        inside.then(|| current.m as usize * cols + current.n as usize)
    }

    /// Task 3 row of (current, goal, sonar zones).
    pub fn relative_sonar(&self, current: Cell, goal: Cell, zones: SonarZones) -> Option<usize> {
        let StateEncoding::RelativeCellSonar4 { rows, cols } = self else {
            return None;
        };
        relative_index(*rows, *cols, goal.m - current.m, goal.n - current.n)
            .map(|r| r * 16 + zones.bits())
    }
}

/// Row of (m_rel, n_rel) in a (2·rows − 1) × (2·cols − 1) table.
pub fn relative_index(rows: usize, cols: usize, m_rel: i32, n_rel: i32) -> Option<usize> {
    let (mr, nr) = (rows as i64 - 1, cols as i64 - 1);
    let (m, n) = (i64::from(m_rel), i64::from(n_rel));
    (m.abs() <= mr && n.abs() <= nr).then(|| ((m + mr) * (2 * nr + 1) + (n + nr)) as usize)
}
