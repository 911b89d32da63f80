//! `q_trainer train`: learns a task's policy and packs it as a policy file.

use std::time::Instant;

use grid_policy::encoding::{task1_actions, task2_actions, task3_actions};
use grid_policy::navigator::option_actions;
use grid_policy::{GridInfo, Policy, PolicyError, StateEncoding, Task, TrainingStats};
use gridmap::{Cell, GridMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::detmodel::{
    DetTable, EpisodeStats, Starts, epsilon_episode, faithful_episode, greedy_path,
};
use crate::options::{N_OPTIONS, OptionsConfig, train_options};
use crate::tabular::EpsilonSchedule;
use crate::task3::{self, Task3Report};
use crate::tasks::{self, TaskError};

/// How Q is learnt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LearnMode {
    /// The report's loops: greedy on Q, α = 1, −∞ for blocked moves (Figures 4.5/4.14/4.17).
    SeedFaithful,
    /// Standard Q-learning with ε-greedy exploration and step size α.
    EpsilonGreedy,
}

impl LearnMode {
    pub fn name(self) -> &'static str {
        match self {
            LearnMode::SeedFaithful => "seed-faithful",
            LearnMode::EpsilonGreedy => "epsilon-greedy",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Task(#[from] TaskError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("{0}")]
    Config(String),
}

/// Everything `train` needs.
#[derive(Clone, Debug)]
pub struct TrainConfig {
    pub task: Task,
    pub mode: LearnMode,
    pub rows: usize,
    pub cols: usize,
    pub cell_size_m: f64,
    /// Task 2's map and goal.
    pub map: Option<GridMap>,
    pub goal: Option<Cell>,
    pub episodes: u64,
    pub step_max: u64,
    pub gamma: f64,
    pub alpha: f64,
    pub epsilon: EpsilonSchedule,
    pub seed: u64,
    pub threads: usize,
    /// Stop at the first convergence check that passes.
    pub stop_when_converged: bool,
    /// Task 3: back up the expectation over obstacle configurations (ε-greedy mode only;
    /// the seed-faithful mode always samples, as Figure 4.17).
    pub expected_obstacles: bool,
}

impl TrainConfig {
    /// The report's settings for a task: γ = 0.95, 10 × 10 cells of 0.5 m, seed-faithful.
    pub fn report_defaults(task: Task) -> TrainConfig {
        TrainConfig {
            task,
            mode: LearnMode::SeedFaithful,
            rows: 10,
            cols: 10,
            cell_size_m: 0.5,
            map: None,
            goal: None,
            episodes: match task {
                Task::Task3Options => 20_000,
                _ => 200_000,
            },
            step_max: 100,
            gamma: 0.95,
            alpha: 0.5,
            epsilon: EpsilonSchedule::Linear {
                start: 1.0,
                end: 0.05,
                episodes: 100_000,
            },
            seed: 1,
            threads: 2,
            stop_when_converged: false,
            expected_obstacles: false,
        }
    }
}

/// One point of the learning curve (means over a block of episodes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    pub episode: u64,
    pub mean_return: f64,
    pub success_rate: f64,
    pub epsilon: f64,
}

/// A trained policy with its learning curve.
#[derive(Clone, Debug)]
pub struct TrainOutcome {
    pub policy: Policy,
    pub curve: Vec<CurvePoint>,
    /// Episodes until the greedy policy first succeeded from every start.
    pub converged_at: Option<u64>,
    pub q_updates: u64,
    pub wall_time_s: f64,
}

/// The progress callback: `(episode, return, success_rate, epsilon)` — what the node
/// publishes on `/trainer/progress`.
pub type ProgressFn<'a> = dyn FnMut(u64, f64, f64, f64) + 'a;

struct Recorder<'a, 'b> {
    progress: &'a mut ProgressFn<'b>,
    block: u64,
    sum: f64,
    n: u64,
    window: std::collections::VecDeque<bool>,
    curve: Vec<CurvePoint>,
    episodes: u64,
    last_rate: f64,
}

impl Recorder<'_, '_> {
    fn push(&mut self, episode: u64, ret: f64, reached: bool, eps: f64) {
        if self.window.len() == 100 {
            self.window.pop_front();
        }
        self.window.push_back(reached);
        let rate = self.window.iter().filter(|&&b| b).count() as f64 / self.window.len() as f64;
        (self.progress)(episode, ret, rate, eps);
        self.episodes += 1;
        self.last_rate = rate;
        self.sum += ret;
        self.n += 1;
        if self.n == self.block {
            self.curve.push(CurvePoint {
                episode,
                mean_return: self.sum / self.n as f64,
                success_rate: rate,
                epsilon: eps,
            });
            self.sum = 0.0;
            self.n = 0;
        }
    }
}

/// Greedy success from every start state of a deterministic task.
pub fn det_converged<const N: usize>(q: &[[f64; N]], t: &DetTable<N>, max_steps: usize) -> bool {
    let starts: Vec<usize> = match &t.starts {
        Starts::Uniform(v) => v.iter().map(|&s| s as usize).collect(),
        Starts::Offsets { .. } => (0..t.n_states()).filter(|&s| !t.terminal[s]).collect(),
    };
    starts
        .iter()
        .all(|&s| greedy_path(q, t, s, max_steps).is_some())
}

/// Trains and returns the policy; `progress` is called once per episode.
pub fn train(cfg: &TrainConfig, progress: &mut ProgressFn<'_>) -> Result<TrainOutcome, TrainError> {
    if !(0.0..=1.0).contains(&cfg.gamma) {
        return Err(TrainError::Config(format!(
            "gamma {} is outside [0, 1]",
            cfg.gamma
        )));
    }
    let started = Instant::now();
    let block = (cfg.episodes / 500).max(1);
    let mut rec = Recorder {
        progress,
        block,
        sum: 0.0,
        n: 0,
        window: Default::default(),
        curve: Vec::new(),
        episodes: 0,
        last_rate: 0.0,
    };
    let grid = GridInfo {
        rows: cfg.rows,
        cols: cfg.cols,
        cell_size_m: cfg.cell_size_m,
    };
    let (policy_parts, converged_at, q_updates) = match cfg.task {
        Task::Task1 => {
            let t = tasks::task1(cfg.rows, cfg.cols)?;
            let (q, conv, upd) = train_det(cfg, &t, &mut rec);
            let enc = StateEncoding::RelativeCell {
                rows: cfg.rows,
                cols: cfg.cols,
            };
            ((enc, task1_actions(), None, None, flatten(&q)), conv, upd)
        }
        Task::Task2 => {
            let map = cfg
                .map
                .clone()
                .unwrap_or_else(|| GridMap::empty(cfg.rows, cfg.cols, cfg.cell_size_m));
            if (map.rows(), map.cols()) != (cfg.rows, cfg.cols) {
                return Err(TrainError::Config(format!(
                    "map is {}×{} but the grid is {}×{}",
                    map.rows(),
                    map.cols(),
                    cfg.rows,
                    cfg.cols
                )));
            }
            let goal = cfg.goal.unwrap_or(tasks::TASK2_GOAL);
            let t = tasks::task2(&map, goal)?;
            let (q, conv, upd) = train_det(cfg, &t, &mut rec);
            let enc = StateEncoding::AbsoluteCell {
                rows: cfg.rows,
                cols: cfg.cols,
            };
            (
                (
                    enc,
                    task2_actions(),
                    Some(goal),
                    Some(map.identity()),
                    flatten(&q),
                ),
                conv,
                upd,
            )
        }
        Task::Task3 => {
            let t = Task3Report::new(cfg.rows, cfg.cols)?;
            let (q, conv, upd) = train_task3(cfg, &t, &mut rec);
            let enc = StateEncoding::RelativeCellSonar4 {
                rows: cfg.rows,
                cols: cfg.cols,
            };
            ((enc, task3_actions(), None, None, flatten(&q)), conv, upd)
        }
        Task::Task3Options => {
            let ocfg = OptionsConfig {
                episodes: cfg.episodes,
                sizes: vec![10, 20],
                cell_size_m: cfg.cell_size_m,
                occupied_fraction: 0.2,
                epsilon: cfg.epsilon,
                failure_cost_m: 100.0,
                seed: cfg.seed,
                threads: cfg.threads,
            };
            let mut updates = 0;
            let q = train_options(&ocfg, &mut |p| {
                updates += p.decisions as u64;
                rec.push(p.episode, p.episode_return, p.reached, p.epsilon);
            });
            debug_assert_eq!(q.n_actions, N_OPTIONS);
            (
                (
                    StateEncoding::HitPointExtents,
                    option_actions(),
                    None,
                    None,
                    q.values,
                ),
                None,
                updates,
            )
        }
        Task::Mdp => {
            return Err(TrainError::Config(
                "use `q_trainer solve` for MDP spec files".into(),
            ));
        }
    };
    let wall_time_s = started.elapsed().as_secs_f64();
    let (enc, actions, goal, map_identity, q) = policy_parts;
    let success_rate = rec.last_rate;
    let stats = TrainingStats {
        method: if cfg.task == Task::Task3Options {
            "smdp-q-learning".into()
        } else {
            "q-learning".into()
        },
        mode: if cfg.task == Task::Task3Options {
            "epsilon-greedy".into()
        } else {
            cfg.mode.name().into()
        },
        episodes: rec.episodes,
        q_updates,
        seed: cfg.seed,
        wall_time_s,
        converged: converged_at.is_some(),
        success_rate,
    };
    let gamma = if cfg.task == Task::Task3Options {
        1.0
    } else {
        cfg.gamma
    };
    let policy = Policy::new(
        cfg.task,
        enc,
        grid,
        actions,
        goal,
        map_identity,
        gamma,
        stats,
        q,
    )?;
    Ok(TrainOutcome {
        policy,
        curve: rec.curve,
        converged_at,
        q_updates,
        wall_time_s,
    })
}

fn flatten<const N: usize>(q: &[[f64; N]]) -> Vec<f64> {
    q.iter().flat_map(|r| r.iter().copied()).collect()
}

fn check_every(n_states: usize) -> u64 {
    (n_states as u64 / 4).max(50)
}

fn train_det<const N: usize>(
    cfg: &TrainConfig,
    t: &DetTable<N>,
    rec: &mut Recorder<'_, '_>,
) -> (Vec<[f64; N]>, Option<u64>, u64) {
    let mut q = vec![[0.0; N]; t.n_states()];
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut updates = 0;
    let mut converged_at = None;
    let every = check_every(t.n_states());
    let budget = 4 * (cfg.rows + cfg.cols);
    for ep in 0..cfg.episodes {
        let start = t.draw_start(&mut rng);
        let eps = cfg.epsilon.at(ep);
        let st: EpisodeStats = match cfg.mode {
            LearnMode::SeedFaithful => faithful_episode(&mut q, t, start, cfg.gamma, cfg.step_max),
            LearnMode::EpsilonGreedy => epsilon_episode(
                &mut q,
                t,
                start,
                cfg.gamma,
                cfg.alpha,
                eps,
                cfg.step_max,
                &mut rng,
            ),
        };
        updates += st.updates;
        let eps_shown = if cfg.mode == LearnMode::SeedFaithful {
            0.0
        } else {
            eps
        };
        rec.push(ep, st.episode_return, st.reached, eps_shown);
        if converged_at.is_none() && (ep + 1) % every == 0 && det_converged(&q, t, budget) {
            converged_at = Some(ep + 1);
            if cfg.stop_when_converged {
                break;
            }
        }
    }
    (q, converged_at, updates)
}

/// Task 3 on `threads` workers: rounds of independent episodes from the same table, merged
/// entry by entry (−∞ if any worker found the move blocked, the changed value if one
/// worker changed it, the mean if several did) — deterministic for a seed and thread count.
fn train_task3(
    cfg: &TrainConfig,
    t: &Task3Report,
    rec: &mut Recorder<'_, '_>,
) -> (Vec<[f64; 4]>, Option<u64>, u64) {
    let threads = cfg.threads.max(1);
    let mut q = vec![[0.0; 4]; t.n_rel() * 16];
    let mut locals: Vec<Vec<[f64; 4]>> = vec![q.clone(); threads];
    let mut rngs: Vec<ChaCha8Rng> = (0..threads as u64)
        .map(|i| ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(i << 40)))
        .collect();
    // Rounds long enough that copying and merging the table (20 MB at 100 × 100) is
    // small beside the learning, short enough that the workers share what they learn.
    let round = (t.n_rel() as u64 * 4).clamp(2_000, 200_000);
    let mut done = 0;
    let mut updates = 0;
    let mut converged_at = None;
    let mut next_check = check_every(t.n_rel());
    while done < cfg.episodes {
        let this_round = round.min(cfg.episodes - done);
        let per = this_round.div_ceil(threads as u64);
        let learning = match cfg.mode {
            LearnMode::SeedFaithful => None,
            LearnMode::EpsilonGreedy => Some((cfg.alpha, cfg.epsilon.at(done))),
        };
        let backup = if cfg.expected_obstacles && cfg.mode == LearnMode::EpsilonGreedy {
            task3::Backup::Expected
        } else {
            task3::Backup::Sampled
        };
        let stats: Vec<Vec<EpisodeStats>> = std::thread::scope(|scope| {
            let q = &q;
            let handles: Vec<_> = locals
                .iter_mut()
                .zip(rngs.iter_mut())
                .map(|(local, rng)| {
                    scope.spawn(move || {
                        local.copy_from_slice(q);
                        (0..per)
                            .map(|_| {
                                task3::episode(
                                    local,
                                    t,
                                    cfg.gamma,
                                    cfg.step_max,
                                    learning,
                                    backup,
                                    rng,
                                )
                            })
                            .collect()
                    })
                })
                .collect();
            handles.into_iter().filter_map(|h| h.join().ok()).collect()
        });
        let results: Vec<(&[[f64; 4]], &Vec<EpisodeStats>)> =
            locals.iter().map(|l| &l[..]).zip(stats.iter()).collect();
        merge(&mut q, &results.iter().map(|r| r.0).collect::<Vec<_>>());
        for (k, r) in results.iter().enumerate() {
            for (i, st) in r.1.iter().enumerate() {
                updates += st.updates;
                let ep = done + (k as u64) * per + i as u64;
                rec.push(
                    ep,
                    st.episode_return,
                    st.reached,
                    learning.map_or(0.0, |l| l.1),
                );
            }
        }
        done += per * threads as u64;
        if converged_at.is_none() && done >= next_check {
            next_check = done + check_every(t.n_rel());
            if task3::converged(&q, t) {
                converged_at = Some(done);
                if cfg.stop_when_converged {
                    break;
                }
            }
        }
    }
    (q, converged_at, updates)
}

fn merge(q: &mut [[f64; 4]], workers: &[&[[f64; 4]]]) {
    for (s, row) in q.iter_mut().enumerate() {
        for a in 0..4 {
            let old = row[a];
            let mut sum = 0.0;
            let mut changed = 0;
            let mut blocked = false;
            for w in workers {
                let v = w[s][a];
                if v == f64::NEG_INFINITY {
                    blocked = true;
                } else if v.to_bits() != old.to_bits() {
                    sum += v;
                    changed += 1;
                }
            }
            row[a] = if blocked {
                f64::NEG_INFINITY
            } else if changed > 0 {
                sum / f64::from(changed)
            } else {
                old
            };
        }
    }
}
