//! Policies built by hand for tests (here and in `pioneer_graph`, feature `testing`):
//! independent of the trainer on purpose, so an executor test does not depend on what
//! training learnt.

use grid_policy::encoding::{relative_index, task1_actions};
use grid_policy::navigator::{N_DECISION_STATES, octile_cells, option_actions};
use grid_policy::{GridInfo, Policy, StateEncoding, Task, TrainingStats};
use gridmap::GridMap;

use crate::executor::{LoadError, Loaded};

/// A task-1 table whose greedy action is optimal: Q(s, a) = −(step length + octile
/// distance left), −∞ off the relative grid. Independent of the trainer on purpose.
pub fn task1_policy(rows: usize, cols: usize) -> Policy {
    let enc = StateEncoding::RelativeCell { rows, cols };
    let actions = task1_actions();
    let mut q = vec![f64::NEG_INFINITY; enc.n_states() * actions.len()];
    for mr in -(rows as i32 - 1)..rows as i32 {
        for nr in -(cols as i32 - 1)..cols as i32 {
            let s = relative_index(rows, cols, mr, nr).expect("in range");
            for (a, act) in actions.iter().enumerate() {
                // The robot moves by (dm, dn): the relative offset shrinks by it.
                let (m2, n2) = (mr - act.dm, nr - act.dn);
                if relative_index(rows, cols, m2, n2).is_some() {
                    q[s * actions.len() + a] =
                        -(octile_cells(act.dm, act.dn) + octile_cells(m2, n2));
                }
            }
        }
    }
    table_policy(Task::Task1, enc, rows, cols, actions, q)
}

/// An options policy that always follows the wall on the left (all-zero table, ties to
/// the lowest index).
pub fn options_policy(rows: usize, cols: usize) -> Policy {
    table_policy(
        Task::Task3Options,
        StateEncoding::HitPointExtents,
        rows,
        cols,
        option_actions(),
        vec![0.0; N_DECISION_STATES * 2],
    )
}

/// `policy` as the executor gets it from `load`, on `arena`.
pub fn loaded(policy: Policy, arena: GridMap) -> Result<Loaded, LoadError> {
    Ok(Loaded {
        task: policy.header.task,
        policies: vec![policy],
        arena,
    })
}

/// A policy of `task` with the table `q` over `enc` × `actions`, on a rows × cols grid of
/// 0.5 m cells (γ 0.95, no training record).
pub fn table_policy(
    task: Task,
    enc: StateEncoding,
    rows: usize,
    cols: usize,
    actions: Vec<grid_policy::encoding::Action>,
    q: Vec<f64>,
) -> Policy {
    Policy::new(
        task,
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
    .expect("consistent table")
}
