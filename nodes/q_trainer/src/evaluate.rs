//! `q_trainer evaluate`: greedy roll-outs of a policy file on the model, with fresh seeded
//! starts, goals and maps; success, collisions and driven / optimal path length.

use grid_policy::navigator::FOLLOW_LEFT;
use grid_policy::{Policy, SonarZones, Task};
use gridmap::{Cell, GridMap};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::options::{Case, drive_options, random_case};

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalResult {
    pub policy: String,
    pub task: String,
    pub grid: usize,
    pub episodes: u64,
    pub success_rate: f64,
    pub collision_rate: f64,
    /// Mean over successful episodes of driven length / 8-connected Dijkstra length.
    pub path_length_ratio: f64,
}

#[derive(Clone, Debug)]
pub struct EvalConfig {
    pub episodes: u64,
    pub seed: u64,
    /// Map size for task 3 (square); `None` = the policy's grid.
    pub grid: Option<usize>,
    /// Task 2's map (must be the one the policy was trained on).
    pub map: Option<GridMap>,
    pub occupied_fraction: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{0}")]
    Mismatch(String),
}

#[derive(Default)]
struct Tally {
    episodes: u64,
    reached: u64,
    collided: u64,
    ratio_sum: f64,
}

impl Tally {
    fn add(&mut self, reached: bool, collided: bool, length_m: f64, optimal_m: f64) {
        self.episodes += 1;
        if collided {
            self.collided += 1;
        }
        if reached {
            self.reached += 1;
            self.ratio_sum += if optimal_m > 0.0 {
                length_m / optimal_m
            } else {
                1.0
            };
        }
    }

    fn result(&self, policy: &str, task: Task, grid: usize) -> EvalResult {
        let n = self.episodes.max(1) as f64;
        EvalResult {
            policy: policy.into(),
            task: task.name().into(),
            grid,
            episodes: self.episodes,
            success_rate: self.reached as f64 / n,
            collision_rate: self.collided as f64 / n,
            path_length_ratio: if self.reached > 0 {
                self.ratio_sum / self.reached as f64
            } else {
                f64::NAN
            },
        }
    }
}

/// Result of one greedy drive.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rollout {
    pub reached: bool,
    pub collided: bool,
    pub length_m: f64,
    pub cells: Vec<Cell>,
}

/// Drives a primitive-action policy (task 1, 2 or 3) greedily from `start` to `goal` on
/// `map` (task 1: an empty map); leaving the map or entering an obstacle is a collision.
pub fn rollout(
    policy: &Policy,
    map: &GridMap,
    start: Cell,
    goal: Cell,
    max_steps: usize,
) -> Rollout {
    let enc = &policy.header.state_encoding;
    let mut r = Rollout {
        cells: vec![start],
        ..Default::default()
    };
    let mut c = start;
    for _ in 0..max_steps {
        if c == goal {
            r.reached = true;
            return r;
        }
        // Task 3: the report's four zones from the orthogonal neighbours (§4.8.2).
        let state = enc.state(policy.header.task, c, Some(goal), || {
            SonarZones::of_map(map, c)
        });
        let Some(a) = state.and_then(|s| policy.greedy_action(s)) else {
            return r;
        };
        let act = &policy.header.actions[a];
        if !map.move_allowed(c, act.dm, act.dn) {
            r.collided = true;
            return r;
        }
        r.length_m += if act.dm != 0 && act.dn != 0 {
            std::f64::consts::SQRT_2
        } else {
            1.0
        } * map.cell_size_m();
        c = c.offset(act.dm, act.dn);
        r.cells.push(c);
    }
    r.reached = c == goal;
    r
}

/// Evaluates any navigation policy.
pub fn evaluate(name: &str, policy: &Policy, cfg: &EvalConfig) -> Result<EvalResult, EvalError> {
    let h = &policy.header;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut tally = Tally::default();
    let cs = h.grid.cell_size_m;
    match h.task {
        Task::Task1 => {
            let map = GridMap::empty(h.grid.rows, h.grid.cols, cs);
            for _ in 0..cfg.episodes {
                let (s, g) = loop {
                    let s = Cell::new(
                        rng.random_range(0..h.grid.rows as i32),
                        rng.random_range(0..h.grid.cols as i32),
                    );
                    let g = Cell::new(
                        rng.random_range(0..h.grid.rows as i32),
                        rng.random_range(0..h.grid.cols as i32),
                    );
                    if s != g {
                        break (s, g);
                    }
                };
                let opt = map.shortest_path_8(s, g).map_or(f64::INFINITY, |p| p.1);
                let r = rollout(policy, &map, s, g, 4 * (h.grid.rows + h.grid.cols));
                tally.add(r.reached, r.collided, r.length_m, opt);
            }
            Ok(tally.result(name, h.task, h.grid.rows))
        }
        Task::Task2 => {
            let map = cfg.map.clone().ok_or_else(|| {
                EvalError::Mismatch("task 2 needs --map (the training map)".into())
            })?;
            if h.map_identity.as_deref() != Some(map.identity().as_str()) {
                return Err(EvalError::Mismatch(format!(
                    "policy was trained on map {}, given map is {}",
                    h.map_identity.as_deref().unwrap_or("none"),
                    map.identity()
                )));
            }
            let goal = h
                .goal
                .ok_or_else(|| EvalError::Mismatch("task 2 policy has no goal".into()))?;
            let dist = map.distances_to(goal);
            let starts: Vec<Cell> = map
                .free_cells()
                .into_iter()
                .filter(|&c| c != goal && map.index(c).is_some_and(|i| dist[i].is_finite()))
                .collect();
            if starts.is_empty() {
                return Err(EvalError::Mismatch(
                    "no free start cell reaches the goal".into(),
                ));
            }
            for _ in 0..cfg.episodes {
                let s = starts[rng.random_range(0..starts.len())];
                let opt = map.index(s).map_or(f64::INFINITY, |i| dist[i]);
                let r = rollout(policy, &map, s, goal, 4 * map.rows() * map.cols());
                tally.add(r.reached, r.collided, r.length_m, opt);
            }
            Ok(tally.result(name, h.task, h.grid.rows))
        }
        Task::Task3 | Task::Task3Options => {
            let size = cfg.grid.unwrap_or(h.grid.rows);
            if h.task == Task::Task3 && (size > h.grid.rows || size > h.grid.cols) {
                return Err(EvalError::Mismatch(format!(
                    "the report's task-3 state covers offsets of a {}×{} arena; train with --grid {size} to evaluate on {size}×{size}",
                    h.grid.rows, h.grid.cols
                )));
            }
            for _ in 0..cfg.episodes {
                let case = random_case(size, cs, cfg.occupied_fraction, &mut rng);
                let (reached, collided, len) = drive_case(policy, &case);
                tally.add(reached, collided, len, case.optimal_m);
            }
            Ok(tally.result(name, h.task, size))
        }
        Task::Mdp => Err(EvalError::Mismatch(
            "an MDP policy has no navigation model; use `solve`".into(),
        )),
    }
}

/// Drives one task-3 case with either kind of task-3 policy: (reached, collided, metres).
pub fn drive_case(policy: &Policy, case: &Case) -> (bool, bool, f64) {
    let size = case.map.rows().max(case.map.cols());
    if policy.header.task == Task::Task3Options {
        let d = drive_options(case, 4 * size * size, &mut |s| {
            policy.greedy_action(s).unwrap_or(FOLLOW_LEFT)
        });
        (d.reached, d.collided, d.length_m)
    } else {
        let r = rollout(policy, &case.map, case.start, case.goal, 4 * size * size);
        (r.reached, r.collided, r.length_m)
    }
}

/// Table of results, one row per policy.
pub fn results_table(rows: &[EvalResult]) -> String {
    let mut out = format!(
        "{:<28} {:<14} {:>5} {:>8} {:>8} {:>10} {:>10}\n",
        "policy", "task", "grid", "episodes", "success", "collision", "path ratio"
    );
    for r in rows {
        out.push_str(&format!(
            "{:<28} {:<14} {:>5} {:>8} {:>7.1}% {:>9.1}% {:>10.3}\n",
            r.policy,
            r.task,
            r.grid,
            r.episodes,
            100.0 * r.success_rate,
            100.0 * r.collision_rate,
            r.path_length_ratio
        ));
    }
    out
}
