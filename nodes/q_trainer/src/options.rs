//! Learning over options (seed 002 §5.2.2): SMDP Q-learning of the wall-following side
//! chosen at each hit point by `grid_policy::navigator`, on random maps.

pub use grid_policy::navigator::N_DECISION_STATES;
use grid_policy::navigator::{NavOutcome, Navigator, decision_state, octile_cells};
use gridmap::{Cell, GridMap};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::tabular::{EpsilonSchedule, QTable, epsilon_greedy, max_among};

pub use grid_policy::navigator::N_OPTIONS;

/// A random test or training case: a map with `occupied_fraction` of its cells occupied
/// and a start and goal drawn uniformly among free cells connected by a path.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    pub map: GridMap,
    pub start: Cell,
    pub goal: Cell,
    /// Dijkstra length on the 8-connected grid [m].
    pub optimal_m: f64,
}

/// Draws a case; the map seed comes from `rng`, so a seeded `rng` gives a fixed sequence.
pub fn random_case(
    size: usize,
    cell_size_m: f64,
    occupied_fraction: f64,
    rng: &mut ChaCha8Rng,
) -> Case {
    loop {
        let map = GridMap::random(size, size, cell_size_m, occupied_fraction, rng.random());
        let free = map.free_cells();
        if free.len() < 2 {
            continue;
        }
        for _ in 0..20 {
            let start = free[rng.random_range(0..free.len())];
            let goal = free[rng.random_range(0..free.len())];
            if start == goal {
                continue;
            }
            if let Some((_, optimal_m)) = map.shortest_path_8(start, goal) {
                return Case {
                    map,
                    start,
                    goal,
                    optimal_m,
                };
            }
        }
    }
}

/// The result of driving a case.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Drive {
    pub reached: bool,
    pub collided: bool,
    pub length_m: f64,
    pub steps: usize,
    /// (decision state, option, metres driven from this decision to the next or the end,
    /// octile distance to the goal at the decision [m]).
    pub decisions: Vec<(usize, usize, f64, f64)>,
}

fn move_length_m(dm: i32, dn: i32, cell_size_m: f64) -> f64 {
    if dm != 0 && dn != 0 {
        std::f64::consts::SQRT_2 * cell_size_m
    } else {
        cell_size_m
    }
}

/// Drives the options navigator on a known map; `choose(state)` picks the option.
pub fn drive_options(
    case: &Case,
    max_steps: usize,
    choose: &mut dyn FnMut(usize) -> usize,
) -> Drive {
    let mut nav = Navigator::new();
    let mut d = Drive::default();
    let mut c = case.start;
    let cs = case.map.cell_size_m();
    while d.steps < max_steps {
        let map = &case.map;
        match nav.step(
            c,
            case.goal,
            &|dm, dn| map.is_occupied(c.offset(dm, dn)),
            choose,
        ) {
            NavOutcome::Reached => {
                d.reached = true;
                return d;
            }
            NavOutcome::Stuck(_) => return d,
            NavOutcome::Move { dm, dn, decision } => {
                if let Some((s, o)) = decision {
                    let h_m = octile_cells(case.goal.m - c.m, case.goal.n - c.n) * cs;
                    d.decisions.push((s, o, 0.0, h_m));
                }
                if !case.map.move_allowed(c, dm, dn) {
                    d.collided = true;
                    return d;
                }
                let l = move_length_m(dm, dn, cs);
                d.length_m += l;
                if let Some(last) = d.decisions.last_mut() {
                    last.2 += l;
                }
                c = c.offset(dm, dn);
                d.steps += 1;
            }
        }
    }
    d.reached = c == case.goal;
    d
}

/// Settings of options training.
#[derive(Clone, Debug, PartialEq)]
pub struct OptionsConfig {
    pub episodes: u64,
    /// Map sizes drawn in turn (square maps).
    pub sizes: Vec<usize>,
    pub cell_size_m: f64,
    pub occupied_fraction: f64,
    pub epsilon: EpsilonSchedule,
    /// Added cost [m] of an episode that does not reach the goal.
    pub failure_cost_m: f64,
    pub seed: u64,
    /// Worker threads (rounds of independent learners merged by visit-weighted mean).
    pub threads: usize,
}

/// Per-episode report of options training.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OptionsProgress {
    pub episode: u64,
    pub episode_return: f64,
    pub reached: bool,
    pub epsilon: f64,
    /// Option choices (and so Q-updates) in the episode.
    pub decisions: usize,
}

/// SMDP Q-learning, undiscounted, on the path length shaped by the potential
/// Φ = −(octile distance to the goal) (Ng, Harada & Russell 1999: the optimal policy is
/// unchanged, but a decision's cost becomes its detour, not the whole remaining distance):
/// c'_i = c_i − (h_i − h_{i+1}), Q(s_i, o_i) ← Q + α_n(−c'_i + max_o Q(s_{i+1}, o) − Q),
/// the last target −c'_k (reached, h = 0 at the goal) or −c'_k − failure cost;
/// α_n = 1 / n(s, o)^0.7.
pub fn learn_episode(q: &mut QTable, counts: &mut [u32], drive: &Drive, failure_cost_m: f64) {
    let k = drive.decisions.len();
    for i in 0..k {
        let (s, o, c, h) = drive.decisions[i];
        let target = if i + 1 < k {
            let (s_next, _, _, h_next) = drive.decisions[i + 1];
            -(c - (h - h_next)) + max_among(q.row(s_next), |_| true)
        } else if drive.reached {
            -(c - h)
        } else {
            -c - failure_cost_m
        };
        let n = &mut counts[s * N_OPTIONS + o];
        *n = n.saturating_add(1);
        let alpha = 1.0 / f64::from(*n).powf(0.7);
        let old = q.get(s, o);
        q.set(s, o, old + alpha * (target - old));
    }
}

fn run_worker(
    cfg: &OptionsConfig,
    mut q: QTable,
    mut total_counts: Vec<u32>,
    first_episode: u64,
    episodes: u64,
    rng: &mut ChaCha8Rng,
) -> (QTable, Vec<u32>, Vec<OptionsProgress>) {
    let mut counts = vec![0u32; N_DECISION_STATES * N_OPTIONS];
    let mut log = Vec::with_capacity(episodes as usize);
    for e in first_episode..first_episode + episodes {
        let size = cfg.sizes[(e as usize) % cfg.sizes.len().max(1)];
        let case = random_case(size, cfg.cell_size_m, cfg.occupied_fraction, rng);
        let eps = cfg.epsilon.at(e);
        let mut choice_rng = ChaCha8Rng::seed_from_u64(rng.random());
        let qref = &q;
        let drive = drive_options(&case, 4 * size * size, &mut |s| {
            epsilon_greedy(qref.row(s), |_| true, eps, &mut choice_rng).unwrap_or(0)
        });
        learn_episode(&mut q, &mut total_counts, &drive, cfg.failure_cost_m);
        for (s, o, _, _) in &drive.decisions {
            counts[s * N_OPTIONS + o] += 1;
        }
        let ret = -drive.length_m
            - if drive.reached {
                0.0
            } else {
                cfg.failure_cost_m
            };
        log.push(OptionsProgress {
            episode: e,
            episode_return: ret,
            reached: drive.reached,
            epsilon: eps,
            decisions: drive.decisions.len(),
        });
    }
    (q, counts, log)
}

/// Trains the options Q-table; `progress` sees every episode, in episode order.
pub fn train_options(cfg: &OptionsConfig, progress: &mut dyn FnMut(OptionsProgress)) -> QTable {
    let threads = cfg.threads.max(1);
    let mut q = QTable::new(N_DECISION_STATES, N_OPTIONS, 0.0);
    let mut total = vec![0u32; N_DECISION_STATES * N_OPTIONS];
    let round_len = 500u64;
    let mut rngs: Vec<ChaCha8Rng> = (0..threads as u64)
        .map(|t| ChaCha8Rng::seed_from_u64(cfg.seed ^ (t << 32)))
        .collect();
    let mut done = 0;
    while done < cfg.episodes {
        let this_round = round_len.min(cfg.episodes - done);
        let per = this_round.div_ceil(threads as u64);
        let results: Vec<(QTable, Vec<u32>, Vec<OptionsProgress>)> = std::thread::scope(|scope| {
            let handles: Vec<_> = rngs
                .iter_mut()
                .enumerate()
                .map(|(t, rng)| {
                    let first = done + t as u64 * per;
                    let n = per.min((done + this_round).saturating_sub(first));
                    let q0 = q.clone();
                    let c0 = total.clone();
                    scope.spawn(move || run_worker(cfg, q0, c0, first, n, rng))
                })
                .collect();
            handles.into_iter().filter_map(|h| h.join().ok()).collect()
        });
        // Visit-weighted mean of the workers' tables (unvisited entries keep the old value).
        for (i, seen) in total.iter_mut().enumerate() {
            let n: u32 = results.iter().map(|r| r.1[i]).sum();
            if n > 0 {
                q.values[i] = results
                    .iter()
                    .map(|r| f64::from(r.1[i]) * r.0.values[i])
                    .sum::<f64>()
                    / f64::from(n);
                *seen = seen.saturating_add(n);
            }
        }
        for r in &results {
            for p in &r.2 {
                progress(*p);
            }
        }
        done += this_round;
    }
    q
}

/// Decision state of a case's start (for tests and the executor's logs).
pub fn start_state(case: &Case) -> usize {
    decision_state(case.start, case.goal, &|dm, dn| {
        case.map.is_occupied(case.start.offset(dm, dn))
    })
}
