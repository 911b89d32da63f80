//! policy_executor: drives the P3-DX to goals with a policy learnt by `q_trainer`, as the
//! report's testing stage does (seed 002 §4.6.2, §4.7.2, §4.8.2), through the motion
//! controller of §3.3.1. Pure logic here; `main.rs` wires it to its topics.
//!
//! | module | owns |
//! | --- | --- |
//! | `params` | the node's parameters and their checks |
//! | `sensing` | sonar zones of §4.8.2 (`get_mat_pol`), echoes about the robot centre |
//! | `occupancy` | the sensed map: log-odds occupancy grid, sonar beam model |
//! | `localiser` | odometry fused with the sonar ring by scan matching against the map |
//! | `motion` | §3.3.1 outer loop: `turn_to` then `move_to_next` → (v_d, ω_d) |
//! | `executor` | policy loading and checks, the per-cell decision loop, status, recovery, failures |
//! | `follow` | does the robot follow `/cmd_vel`? (a dead velocity_controller, issue 15) |
//! | `testing` | (tests, feature `testing`) policies built by hand for the executor's tests and `pioneer_graph`'s |
//! | `lockstep` | lockstep inputs: the sonar ranges a decision at sim time t uses, the sim-time check |
//! | `node` | the node without lockstep as a `NodeCore` (`ExecutorNode`), and the messages of the executor's outputs (`outputs_of`) |
//! | `lockstep_node` | the node with `lockstep: true` as a `NodeCore` (`LockstepNode`): each decision's waits for the ranges, the first bumper and the goals, and its answer; its goal sources (`Goals`: the node's `/goal_pose`, `GoalTopic`; an online learner's episodes) |
//! | `lockstep_run` | `LockstepNode`'s endpoints and their wiring into the runtime's loop (the node's, and `q_trainer train --task task3 --online`'s) |
//! | `report` | per-goal figures, the results table and the trajectory PNG (clients) |
//! | `arm_node` | arm mode as a `NodeCore` (`ArmModeNode`): the `arm::episodes` state machine with the wall-clock limits of a run through DDS |
//! | `arm_mode` | the arm's episodes through DDS (`task: arm`), for the greedy policy or a learner ([`arm_mode::Decider`]): `ArmModeNode`'s endpoints and loop |

pub mod arm_mode;
pub mod arm_node;
pub mod executor;
pub mod follow;
pub mod goal_sender;
pub mod localiser;
pub mod lockstep;
pub mod lockstep_node;
pub mod lockstep_run;
pub mod motion;
pub mod node;
pub mod occupancy;
pub mod params;
pub mod report;
pub mod sensing;
#[cfg(any(test, feature = "testing"))]
pub mod testing;

pub use executor::{
    Executor, Explore, LoadError, Loaded, OptionDecision, Outputs, RangeUse, Status, load,
};
pub use params::{ArmGoal, ExpectedTask, Params, ZoneMode};
pub use sensing::Pose2;

#[cfg(test)]
mod tests;
