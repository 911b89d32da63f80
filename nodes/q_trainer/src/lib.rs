//! q_trainer: the learning half of seed 002 (chapter 4) and the lecture's solvers (seed
//! 000), as a pure library; `main.rs` is the command line.
//!
//! | module | owns |
//! | --- | --- |
//! | `model` | the `Model` trait every solver is generic over; the explicit `FiniteMdp` |
//! | `spec` | DESIGN.md's MDP spec file (gridworld and explicit forms) and its errors |
//! | `tabular` | Q-table, greedy / ε-greedy (NaN-safe, ties to the lowest index), schedules |
//! | `solvers` | value / policy iteration, random-policy evaluation, Q-learning, SARSA, rollout, MCTS |
//! | `detmodel` | deterministic task tables, the report's seed-faithful loop, ε-greedy loop |
//! | `tasks`, `task3` | the report's tasks 1–3 as models (eq. 4.4–4.6, Figures 4.5/4.14/4.17) |
//! | `options` | SMDP Q-learning over the options navigator of `grid_policy` (§5.2.2) |
//! | `train`, `evaluate` | `q_trainer train` / `evaluate`: policy files, convergence, figures |
//! | `plot`, `report`, `cli` | PNGs, `solve` output, the binary's glue |
//! | `arm_task` | `train --task arm` / `evaluate` of arm policies, via the `arm` crate |
//! | `node_params` | the node's ROS parameters (`params/q_trainer.yaml`) |
//! | `convergence` | a task-1/2 greedy policy rolled out on the real arena, every start × goal |
//! | `episode_log` | `train --episode-log`: a CSV row per episode, read back by `q_trainer curves` |
//! | `online`, `online_dds` | `train --online`: tasks 1–2 learnt by driving the sim through DDS |
//! | `online_arm` | `train --task arm --online`: the arm learnt through the sim's `/arm/*` topics |
//! | `online_task3` | `train --task task3 --online`: the options learnt by driving the executor's loop on random maps put into the sim |

pub mod arm_task;
pub mod cli;
pub mod convergence;
pub mod detmodel;
pub mod episode_log;
pub mod evaluate;
pub mod model;
pub mod node_params;
pub mod online;
pub mod online_arm;
pub mod online_dds;
pub mod online_task3;
pub mod options;
pub mod plot;
pub mod report;
pub mod solvers;
pub mod spec;
pub mod tabular;
pub mod task3;
pub mod tasks;
pub mod train;
