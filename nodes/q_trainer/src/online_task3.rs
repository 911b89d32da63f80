//! `q_trainer train --task task3 --online`: task 3 over options (seed 002 §5.2.2), learnt by
//! driving the simulated P3-DX through DDS on random cluttered maps, in lockstep.
//!
//! **The episodes are the executor's.** The trainer runs `policy_executor`'s own lockstep
//! core ([`LockstepNode`], in the runtime's one loop) with an [`Executor`] that chooses the
//! wall-following side at each hit point ε-greedily ([`Explore`]) and records each choice
//! ([`OptionDecision`]): the sensed map, the localiser, the look-arounds, the recoveries and
//! the motion are the node's, so a learned choice and an executed one are the same motion.
//! Only the goals come from here ([`Episodes`], the core's [`Goals`] source): each episode
//! draws a case as the model does (`options::random_case`: a map with `occupied_fraction`
//! of its cells occupied, a start and a goal joined by a path), puts it into the sim with
//! `/sim/set_pose` (nav_msgs/srv/SetMap: the map and the start pose; the sim serves it at
//! the period it waits on), re-seeds odometry there with `/odometry/set_pose`, and gives
//! the goal to a fresh executor (nothing sensed on the last map is kept).
//!
//! **The learning is the model's.** At the end of an episode (reached, or failed: a
//! timeout, stuck, a policy with no way on) its decisions go to [`Task3Learner::learn`],
//! which is `options::learn_episode`: SMDP Q-learning, undiscounted, on the path length
//! shaped by the octile distance, α = 1/n^0.7, with the model's failure cost. What differs
//! from the model is what the executor saw and did: the map sensed by the sonar instead of
//! the true one, and a goal the robot did not reach in time counts as a failure.
//!
//! Every input of every decision is a function of sim time (lockstep at
//! `real_time_factor 0`), so the same seed gives the same policy file on a busy or an idle
//! machine.

use std::collections::VecDeque;
use std::time::Instant;

use grid_policy::navigator::{N_DECISION_STATES, N_OPTIONS, option_actions};
use grid_policy::{GridInfo, Policy, StateEncoding, Task, TrainingStats};
use gridmap::GridMap;
use msgs::{OccupancyGrid, PoseStamped, SetMapRequest};
use node_runtime::{CoreLoop, NodeRuntimeCore, RequestId, smol};
use policy_executor::lockstep_node::{
    At, GoalStep, Goals, LockstepInput, LockstepNode, LockstepOutput, Step, Waits, idle,
};
use policy_executor::lockstep_run::LockstepWires;
use policy_executor::{Executor, Explore, Loaded, OptionDecision, Pose2, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::online_dds::{
    OnlineError, SetPoseAnswer, SetPoseAsk, SetPoseCall, SetPoseClient, SetPoseService,
    set_pose_request,
};
use crate::options::{Case, Drive, OptionsProgress, learn_episode, random_case};
use crate::tabular::{EpsilonSchedule, QTable};

/// The training `mode` of a policy learnt here.
pub const ONLINE_MODE: &str = "online";

/// The model's cost [m] of an episode that does not reach its goal (`train --task task3
/// --state options`).
pub const FAILURE_COST_M: f64 = 100.0;

/// With `--init`, each (state, option) value counts as this many visits already, so that
/// α = 1/n^0.7 starts at 1/11^0.7 ≈ 0.19 instead of 1 (the file keeps no counts; at 1 the
/// first online outcome would replace the model's estimate from thousands of episodes).
pub const INIT_VISITS: u32 = 10;

/// Sim time [s] with the robot stopped between an episode's end and the next one's
/// set-up: longer than velocity_controller's `cmd_vel_timeout_s` (0.5 s) plus its ramp to
/// zero, so its integrators are empty when the robot is put down elsewhere (as
/// `online_dds`'s quiet time before a set-pose).
pub const QUIET_S: f64 = 1.0;

/// Sim time [s] the robot stands still at its new pose before the episode's executor
/// starts: the sonar node's median filter (`median_window` 3 at 25 Hz, params/sonar.yaml:
/// 0.12 s; up to 15 readings, 0.6 s) still holds readings of the last map for its first
/// firings at the new pose, which a fresh executor would map as obstacles.
pub const SETTLE_S: f64 = 0.8;

/// The stream of the case draws (the model's `train_options` streams are 0.. per thread;
/// `executor_eval` seeds its own per map): the training maps are not the evaluation's.
const CASE_STREAM: u64 = 0x7a5c_3001;

/// Why task 3 cannot be learnt online as asked.
#[derive(Debug, thiserror::Error)]
pub enum Task3Error {
    #[error(
        "--init policy is for {task} with {states} states × {actions} actions; task 3 online learns the options policy (task3-options, {want_states} × {want_actions})"
    )]
    InitFor {
        task: &'static str,
        states: usize,
        actions: usize,
        want_states: usize,
        want_actions: usize,
    },
    #[error(
        "--init policy is for a {rows}×{cols} grid of {cell_size_m} m; the online run draws {size}×{size} maps of {want_cell_size_m} m"
    )]
    InitGrid {
        rows: usize,
        cols: usize,
        cell_size_m: f64,
        size: usize,
        want_cell_size_m: f64,
    },
    #[error("the occupied fraction of the training maps must be in [0, 0.5] (got {0})")]
    Occupancy(f64),
    #[error(transparent)]
    Policy(#[from] grid_policy::PolicyError),
    #[error("executor parameters from {file}: {reason}")]
    ExecutorParams { file: String, reason: String },
}

/// Why an online task-3 run stopped without a policy.
#[derive(Debug, thiserror::Error)]
pub enum Task3RunError {
    #[error(transparent)]
    Wire(#[from] node_runtime::WireError),
    /// The executor's loop ended on an error of the DDS stack.
    #[error(transparent)]
    Loop(#[from] node_runtime::LoopError),
    #[error(transparent)]
    Learner(#[from] Task3Error),
    /// An episode could not be put into the sim or odometry.
    #[error(transparent)]
    SetUp(#[from] OnlineError),
    /// Shutdown came before the last episode.
    #[error("stopped after {done} of {episodes} episodes, no policy written")]
    Stopped { done: u64, episodes: u64 },
}

/// What an online task-3 run learns on.
#[derive(Clone, Debug, PartialEq)]
pub struct Task3Config {
    pub episodes: u64,
    /// Side of the square maps [cells] (the executor's grid).
    pub size: usize,
    pub cell_size_m: f64,
    pub occupied_fraction: f64,
    pub epsilon: EpsilonSchedule,
    pub seed: u64,
}

/// One episode to drive: the case and how the executor explores on it.
#[derive(Clone, Debug)]
pub struct EpisodePlan {
    pub episode: u64,
    pub case: Case,
    pub epsilon: f64,
    /// Seed of the executor's exploration stream in this episode.
    pub explore_seed: u64,
}

/// The learner's pure core: cases drawn, episodes learnt from the executor's decisions.
#[derive(Clone, Debug)]
pub struct Task3Learner {
    cfg: Task3Config,
    q: QTable,
    counts: Vec<u32>,
    rng: ChaCha8Rng,
    done: u64,
    decisions: u64,
    last100: VecDeque<bool>,
}

impl Task3Learner {
    /// From zero, or from `init`'s values (an options policy of the run's grid).
    pub fn new(cfg: Task3Config, init: Option<&Policy>) -> Result<Task3Learner, Task3Error> {
        if !(0.0..=0.5).contains(&cfg.occupied_fraction) {
            return Err(Task3Error::Occupancy(cfg.occupied_fraction));
        }
        let mut q = QTable::new(N_DECISION_STATES, N_OPTIONS, 0.0);
        let mut counts = vec![0u32; N_DECISION_STATES * N_OPTIONS];
        if let Some(p) = init {
            let h = &p.header;
            if h.task != Task::Task3Options
                || p.n_states() != N_DECISION_STATES
                || p.n_actions() != N_OPTIONS
            {
                return Err(Task3Error::InitFor {
                    task: h.task.name(),
                    states: p.n_states(),
                    actions: p.n_actions(),
                    want_states: N_DECISION_STATES,
                    want_actions: N_OPTIONS,
                });
            }
            if (h.grid.rows, h.grid.cols) != (cfg.size, cfg.size)
                || (h.grid.cell_size_m - cfg.cell_size_m).abs() > 1e-9
            {
                return Err(Task3Error::InitGrid {
                    rows: h.grid.rows,
                    cols: h.grid.cols,
                    cell_size_m: h.grid.cell_size_m,
                    size: cfg.size,
                    want_cell_size_m: cfg.cell_size_m,
                });
            }
            q.values = p.q().to_vec();
            counts.fill(INIT_VISITS);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(CASE_STREAM);
        Ok(Task3Learner {
            cfg,
            q,
            counts,
            rng,
            done: 0,
            decisions: 0,
            last100: VecDeque::with_capacity(100),
        })
    }

    pub fn config(&self) -> &Task3Config {
        &self.cfg
    }

    /// Episodes learnt.
    pub fn episodes_done(&self) -> u64 {
        self.done
    }

    /// Option decisions learnt from.
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// The next episode's case, ε and exploration seed.
    pub fn plan(&mut self) -> EpisodePlan {
        let case = random_case(
            self.cfg.size,
            self.cfg.cell_size_m,
            self.cfg.occupied_fraction,
            &mut self.rng,
        );
        EpisodePlan {
            episode: self.done,
            case,
            epsilon: self.cfg.epsilon.at(self.done),
            explore_seed: self.rng.random(),
        }
    }

    /// Learns one episode from the executor's `decisions` (`options::learn_episode`) and
    /// reports it as the model's training does (return: −path length, − the failure cost).
    /// `path_m` is the whole path the executor committed to [m].
    pub fn learn(
        &mut self,
        plan: &EpisodePlan,
        decisions: &[OptionDecision],
        path_m: f64,
        reached: bool,
    ) -> OptionsProgress {
        let drive = Drive {
            reached,
            collided: false,
            length_m: path_m,
            steps: 0,
            decisions: decisions
                .iter()
                .map(|d| (d.state, d.option, d.length_m, d.to_goal_m))
                .collect(),
        };
        learn_episode(&mut self.q, &mut self.counts, &drive, FAILURE_COST_M);
        self.done += 1;
        self.decisions += decisions.len() as u64;
        if self.last100.len() == 100 {
            self.last100.pop_front();
        }
        self.last100.push_back(reached);
        OptionsProgress {
            episode: plan.episode,
            episode_return: -drive.length_m - if reached { 0.0 } else { FAILURE_COST_M },
            reached,
            epsilon: plan.epsilon,
            decisions: decisions.len(),
        }
    }

    /// Success over the last 100 episodes (0…1).
    pub fn success_rate(&self) -> f64 {
        if self.last100.is_empty() {
            0.0
        } else {
            self.last100.iter().filter(|r| **r).count() as f64 / self.last100.len() as f64
        }
    }

    /// The policy of the values so far (greedy options at every decision state).
    pub fn policy(&self, wall_time_s: f64) -> Result<Policy, Task3Error> {
        let stats = TrainingStats {
            method: "smdp-q-learning".into(),
            mode: ONLINE_MODE.into(),
            episodes: self.done,
            q_updates: self.decisions,
            seed: self.cfg.seed,
            wall_time_s,
            converged: false,
            success_rate: self.success_rate(),
        };
        Ok(Policy::new(
            Task::Task3Options,
            StateEncoding::HitPointExtents,
            GridInfo {
                rows: self.cfg.size,
                cols: self.cfg.size,
                cell_size_m: self.cfg.cell_size_m,
            },
            option_actions(),
            None,
            None,
            1.0,
            stats,
            self.q.values.clone(),
        )?)
    }
}

/// Where an episode is.
#[derive(Debug)]
enum Phase {
    /// The next case is to be put into the sim.
    SetUp,
    /// The case is being put into the sim, then into odometry: the call under way.
    Placing(EpisodePlan, Box<SetPoseCall>),
    /// The case is in the sim; the robot stands still until this sim time [s] (the
    /// periods answered with a stop, no decision), then a fresh executor gets the goal.
    Settling(EpisodePlan, f64),
    Driving(EpisodePlan),
    /// The robot stands still until this sim time [s].
    Quiet(f64),
    Done,
}

/// The episodes as the executor loop's goal source.
pub struct Episodes<'a> {
    learner: Task3Learner,
    executor_params: policy_executor::Params,
    map_frame: String,
    odom_frame: String,
    /// The node's frame prefix, the executor's too (goals come in the prefixed map frame).
    frame_prefix: String,
    phase: Phase,
    /// Set-pose responses not yet looked at.
    answers: Vec<SetPoseAnswer>,
    /// The id of the next set-pose request.
    next_id: u64,
    progress: &'a mut dyn FnMut(&OptionsProgress, &Task3Learner),
    started: Instant,
    /// Goals that ended with each status word (reached, failed: …).
    pub outcomes: Vec<(bool, String)>,
}

/// The frames of the set-up.
pub struct SetUp {
    pub map_frame: String,
    pub odom_frame: String,
    pub frame_prefix: String,
}

impl<'a> Episodes<'a> {
    /// `executor_params` are the executor's (its grid is the maps' size).
    pub fn new(
        learner: Task3Learner,
        executor_params: policy_executor::Params,
        setup: SetUp,
        progress: &'a mut dyn FnMut(&OptionsProgress, &Task3Learner),
    ) -> Episodes<'a> {
        Episodes {
            learner,
            executor_params,
            map_frame: setup.map_frame,
            odom_frame: setup.odom_frame,
            frame_prefix: setup.frame_prefix,
            phase: Phase::SetUp,
            answers: Vec::new(),
            next_id: 0,
            progress,
            started: Instant::now(),
            outcomes: Vec::new(),
        }
    }

    pub fn into_learner(self) -> Task3Learner {
        self.learner
    }

    /// An executor with the current values and no goal (before the first episode).
    pub fn idle_executor(&self) -> Result<Executor, Task3Error> {
        let policy = self.learner.policy(0.0)?;
        let c = &self.learner.cfg;
        let loaded = Loaded {
            policies: vec![policy],
            task: Task::Task3Options,
            arena: GridMap::empty(c.size, c.size, c.cell_size_m),
        };
        Ok(Executor::new(self.executor_params.clone(), Ok(loaded))
            .with_frame_prefix(&self.frame_prefix))
    }

    /// A fresh executor for `plan`, with the current values and its exploration.
    fn executor(&self, plan: &EpisodePlan) -> Result<Executor, Task3Error> {
        let policy = self.learner.policy(self.started.elapsed().as_secs_f64())?;
        let c = &self.learner.cfg;
        let loaded = Loaded {
            policies: vec![policy],
            task: Task::Task3Options,
            arena: GridMap::empty(c.size, c.size, c.cell_size_m),
        };
        Ok(Executor::new(self.executor_params.clone(), Ok(loaded))
            .with_frame_prefix(&self.frame_prefix)
            .with_exploration(Explore::new(plan.epsilon, plan.explore_seed)))
    }

    /// The first call of `plan`'s set-up: its map and start into the sim.
    fn sim_call(&mut self, plan: &EpisodePlan, at: &mut At<'_, SetPoseAsk>) -> Box<SetPoseCall> {
        let pose = start_pose(plan);
        let mut req: SetMapRequest = set_pose_request(&self.map_frame, pose);
        req.map = map_msg(&plan.case.map, &self.map_frame);
        self.call(SetPoseService::Sim, req, pose, at)
    }

    /// The second: odometry re-seeded at the start.
    fn odom_call(&mut self, plan: &EpisodePlan, at: &mut At<'_, SetPoseAsk>) -> Box<SetPoseCall> {
        let pose = start_pose(plan);
        let req = set_pose_request(&self.odom_frame, pose);
        self.call(SetPoseService::Odometry, req, pose, at)
    }

    /// Sends `request` to `service` (its first attempt).
    fn call(
        &mut self,
        service: SetPoseService,
        request: SetMapRequest,
        pose: Pose2,
        at: &mut At<'_, SetPoseAsk>,
    ) -> Box<SetPoseCall> {
        let (call, ask) = SetPoseCall::new(service, request, pose, self.new_id(), at.wall);
        at.send(ask);
        Box::new(call)
    }

    /// The id of the next set-pose request.
    fn new_id(&mut self) -> RequestId {
        let id = RequestId(self.next_id);
        self.next_id += 1;
        id
    }
}

/// Where `plan`'s robot starts: its start cell's centre, facing +x.
fn start_pose(plan: &EpisodePlan) -> Pose2 {
    let (x_m, y_m) = plan.case.map.centre_of(plan.case.start);
    Pose2 {
        x_m,
        y_m,
        yaw_rad: 0.0,
    }
}

/// `map` as the OccupancyGrid a `/sim/set_pose` carries (as the sim publishes `/map`).
pub fn map_msg(map: &GridMap, frame: &str) -> OccupancyGrid {
    gridmap::ros::arena_grid(map, msgs::Time::default(), frame)
}

impl Goals for Episodes<'_> {
    type Input = SetPoseAnswer;
    type Output = SetPoseAsk;
    type Error = Task3RunError;

    fn on_input(&mut self, a: SetPoseAnswer) {
        self.answers.push(a);
    }

    fn at_decision(&mut self, mut at: At<'_, SetPoseAsk>) -> Result<GoalStep, Task3RunError> {
        loop {
            match std::mem::replace(&mut self.phase, Phase::Done) {
                Phase::Done => return Ok(GoalStep::Go(Step::Stop)),
                Phase::Driving(plan) => {
                    if !idle(at.exec.status()) {
                        self.phase = Phase::Driving(plan);
                        return Ok(GoalStep::Go(Step::Decide));
                    }
                    let reached = *at.exec.status() == Status::Reached;
                    self.outcomes.push((reached, at.exec.status().text()));
                    let p = self.learner.learn(
                        &plan,
                        at.exec.option_decisions(),
                        at.exec.option_path_m(),
                        reached,
                    );
                    (self.progress)(&p, &self.learner);
                    if self.learner.done >= self.learner.cfg.episodes {
                        self.phase = Phase::Done;
                        return Ok(GoalStep::Go(Step::Stop));
                    }
                    self.phase = Phase::Quiet(at.t_s + QUIET_S);
                    return Ok(GoalStep::Go(Step::Decide));
                }
                Phase::Quiet(until_s) => {
                    if at.t_s < until_s {
                        self.phase = Phase::Quiet(until_s);
                        return Ok(GoalStep::Go(Step::Decide));
                    }
                    self.phase = Phase::SetUp;
                }
                // The sim stands still at t (the period is not answered) while the case is
                // put in.
                Phase::SetUp => {
                    let plan = self.learner.plan();
                    let call = self.sim_call(&plan, &mut at);
                    let until = call.until();
                    self.phase = Phase::Placing(plan, call);
                    return Ok(GoalStep::WaitUntil(until));
                }
                Phase::Placing(plan, mut call) => {
                    let answered = call.answered(&std::mem::take(&mut self.answers));
                    match answered {
                        Some(Err(refused)) => return Err(refused.into()),
                        Some(Ok(())) if call.service() == SetPoseService::Sim => {
                            let next = self.odom_call(&plan, &mut at);
                            let until = next.until();
                            self.phase = Phase::Placing(plan, next);
                            return Ok(GoalStep::WaitUntil(until));
                        }
                        Some(Ok(())) => {
                            self.phase = Phase::Settling(plan, at.t_s + SETTLE_S);
                            return Ok(GoalStep::Go(Step::Hold));
                        }
                        None if at.wall < call.until() => {}
                        // Lost while the service is still being discovered: asked again.
                        None => {
                            call.unanswered()?;
                            at.send(call.attempt(self.new_id(), at.wall));
                        }
                    }
                    let until = call.until();
                    self.phase = Phase::Placing(plan, call);
                    return Ok(GoalStep::WaitUntil(until));
                }
                Phase::Settling(plan, until_s) => {
                    if at.t_s < until_s {
                        self.phase = Phase::Settling(plan, until_s);
                        return Ok(GoalStep::Go(Step::Hold));
                    }
                    // Every range from here on was measured at the new pose, every filter
                    // window refilled there: the executor starts with nothing sensed.
                    *at.exec = self.executor(&plan)?;
                    let (x, y) = plan.case.map.centre_of(plan.case.goal);
                    let mut g = PoseStamped::default();
                    g.header.frame_id = self.map_frame.clone();
                    g.pose.position.x = x;
                    g.pose.position.y = y;
                    at.goal(&g);
                    self.phase = Phase::Driving(plan);
                    return Ok(GoalStep::Go(Step::Decide));
                }
            }
        }
    }
}

/// The executor's parameters for the online run: `file` (params/policy_executor.yaml) with
/// what launchers give policy_executor in lockstep (`lockstep`, `lockstep_goal_wait_s` 30 s,
/// common.sh's `lockstep_args`), the grid of `size` cells, and `goal_timeout_s`: a goal not
/// reached in that much sim time ends its episode as a failure.
pub fn executor_params(
    file: &std::path::Path,
    size: usize,
    goal_timeout_s: f64,
) -> Result<policy_executor::Params, Task3Error> {
    let refused = |reason: String| Task3Error::ExecutorParams {
        file: file.display().to_string(),
        reason,
    };
    if !file.is_file() {
        return Err(refused(
            "no such file (run from the repository root, as learn.sh does)".into(),
        ));
    }
    let mut argv = vec![
        "policy_executor".to_string(),
        "--ros-args".to_string(),
        "--params-file".to_string(),
        file.display().to_string(),
    ];
    for kv in [
        "use_sim_time:=true".to_string(),
        "lockstep:=true".to_string(),
        "lockstep_goal_wait_s:=30.0".to_string(),
        format!("grid_rows:={size}"),
        format!("grid_cols:={size}"),
        format!("goal_timeout_s:={goal_timeout_s:?}"),
    ] {
        argv.extend(["-p".to_string(), kv]);
    }
    node_runtime::configure::<policy_executor::Params>("policy_executor", argv)
        .map(|(.., p)| p)
        .map_err(|e| refused(e.to_string()))
}

/// The figures of an online task-3 run.
#[derive(Clone, Debug, PartialEq)]
pub struct Task3Summary {
    pub episodes: u64,
    pub decisions: u64,
    /// Goals reached over the last 100 episodes (with exploration).
    pub success_rate: f64,
    pub wall_time_s: f64,
    /// Sim time at the end [s].
    pub sim_time_s: f64,
    /// Each episode's end: reached, and the executor's status text.
    pub outcomes: Vec<(bool, String)>,
}

/// The trainer's endpoints: the executor's topics, and the two set-pose clients.
pub struct Task3Wires {
    lockstep: LockstepWires,
    sim_set_pose: SetPoseClient,
    odom_set_pose: SetPoseClient,
}

impl Task3Wires {
    /// The executor's subscriptions and publishers (as policy_executor's, lockstep), and
    /// clients of `/sim/set_pose` and `/odometry/set_pose`.
    pub fn new(node: &mut NodeRuntimeCore) -> Result<Task3Wires, node_runtime::WireError> {
        Ok(Task3Wires {
            lockstep: LockstepWires::new(node)?,
            sim_set_pose: node.service_client("sim/set_pose", "nav_msgs", "SetMap")?,
            odom_set_pose: node.service_client("odometry/set_pose", "nav_msgs", "SetMap")?,
        })
    }
}

/// How often the set-pose responses are looked for [wall].
const SET_POSE_POLL: std::time::Duration = std::time::Duration::from_millis(5);

/// Learns `learner`'s episodes through `w` on `node` (sim, sonar, odometry and
/// velocity_controller running in lockstep): the executor's lockstep core
/// ([`LockstepNode`]) with `executor_params`, its goals from [`Episodes`], in the
/// runtime's one loop; calls `progress` after each episode. Returns the policy and the
/// figures.
pub fn train_online(
    node: &NodeRuntimeCore,
    w: &Task3Wires,
    learner: Task3Learner,
    executor_params: policy_executor::Params,
    progress: &mut dyn FnMut(&OptionsProgress, &Task3Learner),
) -> Result<(Policy, Task3Summary), Task3RunError> {
    let started = Instant::now();
    let episodes = Episodes::new(
        learner,
        executor_params.clone(),
        SetUp {
            map_frame: node.frame(&executor_params.map_frame_id),
            odom_frame: node.frame("odom"),
            frame_prefix: node.frame_prefix().to_owned(),
        },
        progress,
    );
    let exec = episodes.idle_executor()?;
    let mut core = LockstepNode::new(
        exec,
        episodes,
        executor_params.lockstep_sonar_rate_hz,
        Waits::of(&executor_params),
        &executor_params.map_frame_id,
        w.lockstep.topics(),
        node_runtime::system_wall_clock(),
    );
    let mut wiring = CoreLoop::new(node);
    w.lockstep.wire(&mut wiring);
    wiring
        .client(
            &w.sim_set_pose,
            |id, response| {
                LockstepInput::Goals(SetPoseAnswer {
                    service: SetPoseService::Sim,
                    id,
                    response,
                })
            },
            |o: &LockstepOutput<SetPoseAsk>| match o {
                LockstepOutput::Goals(a) => a.to(SetPoseService::Sim),
                _ => None,
            },
            SET_POSE_POLL,
        )
        .client(
            &w.odom_set_pose,
            |id, response| {
                LockstepInput::Goals(SetPoseAnswer {
                    service: SetPoseService::Odometry,
                    id,
                    response,
                })
            },
            |o: &LockstepOutput<SetPoseAsk>| match o {
                LockstepOutput::Goals(a) => a.to(SetPoseService::Odometry),
                _ => None,
            },
            SET_POSE_POLL,
        );
    smol::block_on(wiring.run(&mut core, |o| w.lockstep.publish(o))).map_err(|e| {
        e.into_core::<Task3RunError>()
            .unwrap_or_else(Task3RunError::Loop)
    })?;
    let (_, mut episodes) = core.into_parts();
    let outcomes = std::mem::take(&mut episodes.outcomes);
    let learner = episodes.into_learner();
    let wall_time_s = started.elapsed().as_secs_f64();
    if learner.episodes_done() < learner.config().episodes {
        return Err(Task3RunError::Stopped {
            done: learner.episodes_done(),
            episodes: learner.config().episodes,
        });
    }
    let policy = learner.policy(wall_time_s)?;
    let summary = Task3Summary {
        episodes: learner.episodes_done(),
        decisions: learner.decisions(),
        success_rate: learner.success_rate(),
        wall_time_s,
        sim_time_s: node.clock().now().to_secs_f64(),
        outcomes,
    };
    Ok((policy, summary))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(seed: u64) -> Task3Config {
        Task3Config {
            episodes: 10,
            size: 10,
            cell_size_m: 0.5,
            occupied_fraction: 0.2,
            epsilon: EpsilonSchedule::Constant(0.05),
            seed,
        }
    }

    fn decision(state: usize, option: usize, length_m: f64, to_goal_m: f64) -> OptionDecision {
        OptionDecision {
            state,
            option,
            length_m,
            to_goal_m,
        }
    }

    #[test]
    fn the_same_seed_draws_the_same_cases_and_exploration_seeds() {
        let (mut a, mut b, mut c) = (
            Task3Learner::new(cfg(1), None).unwrap(),
            Task3Learner::new(cfg(1), None).unwrap(),
            Task3Learner::new(cfg(2), None).unwrap(),
        );
        for _ in 0..3 {
            let (pa, pb, pc) = (a.plan(), b.plan(), c.plan());
            assert_eq!(pa.case, pb.case);
            assert_eq!(pa.explore_seed, pb.explore_seed);
            assert_ne!(pa.case.map, pc.case.map);
            assert!(pa.case.map.is_free(pa.case.start) && pa.case.map.is_free(pa.case.goal));
            assert_eq!((pa.case.map.rows(), pa.case.map.cell_size_m()), (10, 0.5));
        }
    }

    #[test]
    fn from_init_the_first_update_moves_a_value_by_one_eleventh_to_the_power_0_7() {
        let mut model = Task3Learner::new(cfg(1), None).unwrap();
        model.q.set(7, 1, -3.0);
        let init = model.policy(0.0).unwrap();
        let mut l = Task3Learner::new(cfg(1), Some(&init)).unwrap();
        assert_eq!(l.q.get(7, 1), -3.0);
        let plan = l.plan();
        // One decision, reached: target −(c − h) = −(2.0 − 1.5) = −0.5 (options::learn_episode).
        let p = l.learn(&plan, &[decision(7, 1, 2.0, 1.5)], 2.5, true);
        let alpha = 1.0 / 11f64.powf(0.7);
        assert!((l.q.get(7, 1) - (-3.0 + alpha * (-0.5 + 3.0))).abs() < 1e-12);
        assert_eq!((p.episode_return, p.reached, p.decisions), (-2.5, true, 1));
        // Not reached: the failure cost comes on top of the path.
        let plan = l.plan();
        let p = l.learn(&plan, &[], 4.0, false);
        assert_eq!(p.episode_return, -4.0 - FAILURE_COST_M);
        assert_eq!((l.episodes_done(), l.decisions()), (2, 1));
        assert_eq!(l.success_rate(), 0.5);
        let written = l.policy(1.0).unwrap();
        assert_eq!(written.header.training.mode, ONLINE_MODE);
        assert_eq!(written.header.training.q_updates, 1);
    }

    #[test]
    fn an_init_of_another_task_or_grid_and_a_bad_occupancy_are_refused() {
        let small = Task3Learner::new(Task3Config { size: 5, ..cfg(1) }, None)
            .unwrap()
            .policy(0.0)
            .unwrap();
        let e = Task3Learner::new(cfg(1), Some(&small))
            .unwrap_err()
            .to_string();
        assert!(e.contains("5×5 grid") && e.contains("10×10 maps"), "{e}");
        let e = Task3Learner::new(
            Task3Config {
                occupied_fraction: f64::NAN,
                ..cfg(1)
            },
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("occupied fraction of the training maps"), "{e}");
    }
}
