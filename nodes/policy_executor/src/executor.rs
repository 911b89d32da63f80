//! The executor's state machine, without DDS: goal + odometry + sonar in, `/cmd_vel`,
//! `/executor/status` and `/executor/path` out. Time comes in as arguments (sim seconds
//! and wall seconds), so tests drive it in-process.
//!
//! The report's test loop (seed 002 §4.6.2, Figures 4.6 and 4.19) per cell:
//! `get_n_m` (cell of the pose) → `get_n_m_rel` (relative cell to the goal) → for task 3
//! `get_mat_pol` (sonar zones) → `get_pol` (greedy action of the policy) →
//! `get_n_m_next_policy` → `get_X_Y_next` (centre of the next cell) → `turn_to` +
//! `move_to_next` ([`crate::motion`]).

use std::sync::Arc;

use grid_policy::navigator::{FOLLOW_LEFT, N_OPTIONS, NavOutcome, Navigator, octile_cells};
use grid_policy::{Policy, SonarZones, Task};
use gridmap::{Cell, GridMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sonar::SONAR_COUNT;

use crate::localiser::{Localiser, LocaliserConfig, RangeMap, RingFusion};
use crate::motion::{MotionConfig, MotionController};
use crate::occupancy::{BeamModel, OccupancyGrid};
use crate::params::Params;
use crate::sensing::{Pose2, echo_of, wrap_rad, zones};

/// What `/executor/status` says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    Idle,
    Driving,
    /// Driving, held: the robot is stopped until what is missing comes back (the reason).
    Waiting(String),
    /// Backing off after a contact, or looking again at a goal that looked occupied.
    Recovering(String),
    Reached,
    Failed(String),
}

impl Status {
    /// The text on the wire: `idle`, `driving`, `waiting: <why>`, `recovering: <what>`,
    /// `reached`, `failed: <why>`.
    pub fn text(&self) -> String {
        match self {
            Status::Idle => "idle".into(),
            Status::Driving => "driving".into(),
            Status::Waiting(why) => format!("waiting: {why}"),
            Status::Recovering(what) => format!("recovering: {what}"),
            Status::Reached => "reached".into(),
            Status::Failed(why) => format!("failed: {why}"),
        }
    }

    /// The status a wire text says ([`Status::text`] read back); `None` for a text that
    /// is no status.
    pub fn from_text(text: &str) -> Option<Status> {
        Some(match text {
            "idle" => Status::Idle,
            "driving" => Status::Driving,
            "reached" => Status::Reached,
            _ => {
                let (kind, rest) = text.split_once(": ")?;
                let rest = rest.to_owned();
                match kind {
                    "waiting" => Status::Waiting(rest),
                    "recovering" => Status::Recovering(rest),
                    "failed" => Status::Failed(rest),
                    _ => return None,
                }
            }
        })
    }
}

/// What the wrapper must publish after an input.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    /// `/cmd_vel` (v [m/s], ω [rad/s]).
    pub cmd_vel: Option<(f64, f64)>,
    /// A new `/executor/status`.
    pub status: Option<Status>,
    /// A new `/executor/path`: cell centres visited, then planned, map frame [m].
    pub path: Option<Vec<(f64, f64)>>,
}

/// What became of a `/sonar/range_NN` reading ([`Executor::on_range_at`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RangeUse {
    /// In the sensed map, and in the scan match when its ring closes.
    Taken,
    /// Taken before the first odometry: kept for the scan only.
    NoPose,
    /// Stamped `age_s` [s] before the newest `/odom`, older than the localiser's history
    /// ([`Localiser::HISTORY_S`]): left out of the sensed map and the scan match (a driver
    /// that does not stamp, or stamps on another clock than the odometry's).
    TooOld { age_s: f64 },
    /// A transducer index beyond the ring: ignored.
    NotOfTheRing,
}

/// The policies the executor drives with, checked against its params.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub policies: Vec<Policy>,
    pub task: Task,
    /// The known map (obstacles only for goal checks and task 2; an empty arena otherwise).
    pub arena: GridMap,
}

/// Why the executor cannot drive with its `map_file` and `policy_files` (each message names
/// the file). Shared (`Arc`) so that an executor refusing every goal can be cloned.
#[derive(Clone, Debug, thiserror::Error)]
pub enum LoadError {
    #[error(transparent)]
    Map(Arc<gridmap::MapError>),
    #[error(
        "map_file {file} is {rows}×{cols} cells of {cell_size_m} m, but grid_rows/grid_cols/cell_size_m say {want_rows}×{want_cols} of {want_cell_size_m} m"
    )]
    MapSize {
        file: String,
        rows: usize,
        cols: usize,
        cell_size_m: f64,
        want_rows: usize,
        want_cols: usize,
        want_cell_size_m: f64,
    },
    #[error(transparent)]
    Policy(Arc<grid_policy::PolicyError>),
    #[error("{file}: policy is for task {task}, expected {expected}")]
    WrongTask {
        file: String,
        task: &'static str,
        expected: &'static str,
    },
    #[error("{file}: policy is for task {task}, the first policy file for {first}")]
    MixedTasks {
        file: String,
        task: &'static str,
        first: &'static str,
    },
    #[error("no policy file given")]
    NoPolicy,
}

impl From<grid_policy::PolicyError> for LoadError {
    fn from(e: grid_policy::PolicyError) -> LoadError {
        LoadError::Policy(Arc::new(e))
    }
}

/// Why the policy gives no next cell from the robot's cell (the drive fails with it).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub(crate) enum DecideError {
    /// The policy files were refused at start-up.
    #[error("no policy")]
    NoPolicy,
    /// Tasks 1–3: the table has no admissible action (all −∞) for the state.
    #[error("policy has no admissible action in state {state} at cell {cell} (goal {goal})")]
    NoAction {
        state: usize,
        cell: Cell,
        goal: Cell,
    },
    /// Task 2: the robot's cell is not on the policy's grid.
    #[error("cell {cell} is outside the policy's grid")]
    CellOffGrid { cell: Cell },
    /// Tasks 1 and 3: the goal, relative to the robot's cell, is beyond the policy's grid.
    #[error("goal {goal} is beyond the policy's grid from {cell}")]
    GoalOffGrid { goal: Cell, cell: Cell },
    /// Options task: the navigator finds no way on (its reason).
    #[error("stuck at cell {cell}: {why}")]
    Stuck { cell: Cell, why: &'static str },
    /// An MDP policy has no moves between cells.
    #[error("an MDP policy cannot drive the robot")]
    MdpPolicy,
}

/// Loads `params.map_file` (or the empty arena) and every policy file, refusing a policy
/// whose task, grid, cell size or (task 2) map does not match, with the reason.
pub fn load(params: &Params) -> Result<Loaded, LoadError> {
    let (rows, cols) = (params.grid_rows as usize, params.grid_cols as usize);
    let arena = if params.map_file.is_empty() {
        GridMap::empty(rows, cols, params.cell_size_m)
    } else {
        let m = GridMap::load(std::path::Path::new(&params.map_file))
            .map_err(|e| LoadError::Map(Arc::new(e)))?;
        if (m.rows(), m.cols()) != (rows, cols)
            || (m.cell_size_m() - params.cell_size_m).abs() > 1e-9
        {
            return Err(LoadError::MapSize {
                file: params.map_file.clone(),
                rows: m.rows(),
                cols: m.cols(),
                cell_size_m: m.cell_size_m(),
                want_rows: rows,
                want_cols: cols,
                want_cell_size_m: params.cell_size_m,
            });
        }
        m
    };
    let mut policies = Vec::new();
    for file in &params.policy_files {
        let p = Policy::load(std::path::Path::new(file))?;
        let task = p.header.task;
        if !params.task.accepts(task) {
            return Err(LoadError::WrongTask {
                file: file.clone(),
                task: task.name(),
                expected: match params.task {
                    crate::params::ExpectedTask::Any => "a navigation task",
                    t => t.as_str(),
                },
            });
        }
        let expect = grid_policy::Expectation {
            task: None,
            rows: Some(rows),
            cols: Some(cols),
            cell_size_m: Some(params.cell_size_m),
            map_identity: (task == Task::Task2).then(|| arena.identity()),
        };
        p.check(file, &expect)?;
        if let Some(first) = policies.first().map(|q: &Policy| q.header.task)
            && first != task
        {
            return Err(LoadError::MixedTasks {
                file: file.clone(),
                task: task.name(),
                first: first.name(),
            });
        }
        policies.push(p);
    }
    let task = policies
        .first()
        .map(|p| p.header.task)
        .ok_or(LoadError::NoPolicy)?;
    Ok(Loaded {
        policies,
        task,
        arena,
    })
}

/// One goal being driven to.
#[derive(Clone, Debug)]
struct Drive {
    goal: Cell,
    /// Index into the policies (task 2: the one for this goal).
    policy: usize,
    /// Cell whose centre the current leg ends at; `None` until the first `/odom`.
    target: Option<Cell>,
    /// The move (Δm, Δn) of the current leg (to see whether the next goes straight on).
    leg_move: (i32, i32),
    steps: u64,
    visited: Vec<Cell>,
    navigator: Navigator,
    /// When the goal came [s sim].
    started_s: f64,
    /// Times of the last `/odom` (or the goal, before the first) [s sim, s wall].
    since_s: f64,
    since_wall_s: f64,
    /// Held, robot stopped, because `/odom` stopped (a lossy or cut link, a restarting node).
    waiting: bool,
    /// Contacts recovered from on this goal.
    recoveries: u32,
    /// The goal cell looked occupied once and was looked at again.
    goal_relooked: bool,
    /// The last cell the robot stood still at to let the sonar look around.
    looked_at: Option<Cell>,
}

/// A recovery behaviour under way (like Nav2's back-up / wait / re-plan).
#[derive(Clone, Debug, PartialEq)]
enum Recovery {
    /// Reverse straight from `from` until `backoff_distance_m` away (or time is up).
    BackOff {
        from: (f64, f64),
        /// Signed forward speed [m/s]: away from the contact.
        v_mps: f64,
        until_s: f64,
    },
    /// Stand still so the sonar refreshes the map and the pose, then re-plan.
    Settle { until_s: f64 },
    /// Face the goal cell `cell` from where the robot is and let the sonar look again.
    Relook { cell: Cell, until_s: f64 },
    /// Not a recovery: stand still at a centre until the sonar has seen the neighbours.
    Look { until_s: f64 },
}

/// One option chosen by the options navigator at a hit point (task 3, seed 002 §5.2.2), as
/// the SMDP learner needs it (`q_trainer`'s `options::learn_episode`): the decision state,
/// the side chosen, the path driven from it to the next decision or the end, and the
/// octile distance to the goal at the decision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OptionDecision {
    pub state: usize,
    pub option: usize,
    /// Cell moves committed after this decision [m]: √2 × cell size for a diagonal, the
    /// cell size otherwise (the model's measure, `options::drive_options`).
    pub length_m: f64,
    /// Octile distance from the decision's cell to the goal [m].
    pub to_goal_m: f64,
}

/// ε-greedy choice of the options at hit points, for an online learner that drives with
/// the executor (`q_trainer train --task task3 --online`); an executor node never explores.
#[derive(Clone, Debug)]
pub struct Explore {
    /// Probability of a uniformly drawn option instead of the greedy one.
    pub epsilon: f64,
    rng: ChaCha8Rng,
}

impl Explore {
    /// ε-greedy with its own seeded stream.
    pub fn new(epsilon: f64, seed: u64) -> Explore {
        Explore {
            epsilon,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The option to take where the greedy one is `greedy` (as `q_trainer`'s tabular
    /// `epsilon_greedy`: one draw, and a second for the option when exploring).
    fn choose(&mut self, greedy: usize) -> usize {
        if self.epsilon > 0.0 && self.rng.random::<f64>() < self.epsilon {
            self.rng.random_range(0..N_OPTIONS)
        } else {
            greedy
        }
    }
}

/// The sensed map and the known arena as the localiser's map.
struct MapView<'a> {
    arena: &'a GridMap,
    sensed: &'a OccupancyGrid,
}

impl RangeMap for MapView<'_> {
    fn occupied_at(&self, x_m: f64, y_m: f64) -> bool {
        self.arena
            .cell_at(x_m, y_m)
            .is_none_or(|c| self.arena.is_occupied(c) || self.sensed.occupied(c))
    }
    fn cell_size_m(&self) -> f64 {
        self.arena.cell_size_m()
    }
    fn uniform_box(&self, x_m: f64, y_m: f64) -> Option<[f64; 4]> {
        // The sensed map's cells are the arena's.
        crate::localiser::cell_box(self.arena, x_m, y_m)
    }
}

/// The executor.
#[derive(Clone, Debug)]
pub struct Executor {
    params: Params,
    /// The node's `frame_prefix` (e.g. `robot1/`): goals come in its prefixed frames.
    frame_prefix: String,
    loaded: Result<Loaded, LoadError>,
    arena: GridMap,
    /// Odometry fused with the sonar ring ([`RingFusion`]: the localiser, the latest
    /// readings and their stamps).
    localiser: RingFusion,
    recovery: Option<Recovery>,
    /// Sign of the last non-zero forward command (+1 forward, −1 reverse): the way the
    /// robot moves, or last moved, and so the side a contact is on. A stop command does not
    /// change it: a robot still rolling back after a back-off, or standing where reversing
    /// took it, that touches something, touched it behind.
    moving_dir: f64,
    last_odom: Option<(f64, f64)>,
    /// Last sim time seen [s].
    now_s: f64,
    /// Last sim time seen and the wall time it changed at.
    clock_seen: Option<(f64, f64)>,
    /// The sensed map (log-odds, [`OccupancyGrid`]).
    local: OccupancyGrid,
    status: Status,
    drive: Option<Drive>,
    motion: MotionController,
    /// Options task: exploration at hit points (none: greedy, the node's way).
    explore: Option<Explore>,
    /// Options task: the decisions of the current (or last) goal.
    option_decisions: Vec<OptionDecision>,
    /// Options task: the cell moves committed for the current goal [m] (as
    /// [`OptionDecision::length_m`], from the start, before any decision too).
    option_path_m: f64,
    /// Options task: the last look-ahead step chose a side (with exploration the committed
    /// step there may take the other one).
    lookahead_chose: bool,
}

/// The motion controller's settings among the executor's parameters.
pub(crate) fn motion_config(p: &Params) -> MotionConfig {
    MotionConfig {
        max_linear_mps: p.max_linear_mps,
        max_angular_radps: p.max_angular_radps,
        heading_gain_per_s: p.heading_gain_per_s,
        heading_tolerance_rad: p.heading_tolerance_rad,
        position_tolerance_m: p.position_tolerance_m,
        deceleration_mps2: p.deceleration_mps2,
    }
}

impl Executor {
    /// An executor with the outcome of [`load`]: with an error it refuses every goal with
    /// that reason (and says so on `/executor/status` from the start).
    pub fn new(params: Params, loaded: Result<Loaded, LoadError>) -> Executor {
        let arena = match &loaded {
            Ok(l) => l.arena.clone(),
            Err(_) => GridMap::empty(
                params.grid_rows as usize,
                params.grid_cols as usize,
                params.cell_size_m,
            ),
        };
        let status = match &loaded {
            Ok(_) => Status::Idle,
            Err(e) => Status::Failed(format!("policy refused: {e}")),
        };
        let localiser = RingFusion::new(LocaliserConfig::of(&params));
        Executor {
            motion: {
                let mut m = MotionController::new(motion_config(&params));
                m.set_slow_clearance_m(params.slow_clearance_m);
                m
            },
            localiser,
            recovery: None,
            moving_dir: 1.0,
            local: OccupancyGrid::new(&arena, BeamModel::new(params.mapping_range_m)),
            params,
            frame_prefix: String::new(),
            loaded,
            arena,
            last_odom: None,
            now_s: 0.0,
            clock_seen: None,
            status,
            drive: None,
            explore: None,
            option_decisions: Vec::new(),
            option_path_m: 0.0,
            lookahead_chose: false,
        }
    }

    /// Chooses the options at hit points ε-greedily with `explore` (an online learner's
    /// executor; the node never does).
    pub fn with_exploration(mut self, explore: Explore) -> Executor {
        self.explore = Some(explore);
        self
    }

    /// Options task: the decisions of the current goal, or of the last one once it was
    /// reached or failed (empty for the other tasks).
    pub fn option_decisions(&self) -> &[OptionDecision] {
        &self.option_decisions
    }

    /// Options task: the cell moves committed for the current (or last) goal [m].
    pub fn option_path_m(&self) -> f64 {
        self.option_path_m
    }

    /// Takes goals in `prefix` + the map frame (or + `odom`) instead of the bare names, for
    /// a node run with `frame_prefix` (several robots in one graph).
    pub fn with_frame_prefix(mut self, prefix: &str) -> Executor {
        prefix.clone_into(&mut self.frame_prefix);
        self
    }

    pub fn status(&self) -> &Status {
        &self.status
    }

    pub fn arena(&self) -> &GridMap {
        &self.arena
    }

    /// The task being executed, if the policy was accepted.
    pub fn task(&self) -> Option<Task> {
        self.loaded.as_ref().ok().map(|l| l.task)
    }

    /// The sonar map as ASCII rows (`#` believed occupied, `R` robot), top first, for logs.
    pub fn belief_ascii(&self) -> Vec<String> {
        let robot = self.pose().and_then(|p| self.arena.cell_at(p.x_m, p.y_m));
        (0..self.arena.rows() as i32)
            .map(|m| {
                (0..self.arena.cols() as i32)
                    .map(|n| {
                        let c = Cell::new(m, n);
                        if Some(c) == robot {
                            'R'
                        } else if self.local.occupied(c) {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// The sonar belief over the arena's cells as `/executor/sensed_map` (100 believed
    /// occupied, 0 seen free, −1 unknown).
    pub fn sensed_map(&self, stamp: msgs::Time, frame_id: &str) -> msgs::OccupancyGrid {
        gridmap::ros::occupancy_grid(&self.arena, stamp, frame_id, |c| {
            self.local.occupancy_value(c)
        })
    }

    /// Cells the sonar map believes occupied.
    pub fn sensed_obstacles(&self) -> Vec<Cell> {
        self.local.occupied_cells()
    }

    fn fail(&mut self, why: String) -> Outputs {
        self.drive = None;
        self.recovery = None;
        self.status = Status::Failed(why);
        Outputs {
            cmd_vel: Some((0.0, 0.0)),
            status: Some(self.status.clone()),
            path: None,
        }
    }

    /// A goal in the map frame (`frame` `map`, `odom` — identical at start — or empty).
    pub fn on_goal(&mut self, x_m: f64, y_m: f64, frame: &str, now_s: f64, wall_s: f64) -> Outputs {
        self.now_s = self.now_s.max(now_s);
        let loaded = match &self.loaded {
            Ok(l) => l,
            Err(e) => {
                let why = format!("policy refused: {e}");
                return self.fail(why);
            }
        };
        let own = |id: &str| {
            frame
                .strip_prefix(self.frame_prefix.as_str())
                .is_some_and(|rest| rest == id)
        };
        if !(frame.is_empty() || own(&self.params.map_frame_id) || own("odom")) {
            return self.fail(format!(
                "goal frame `{frame}` is not `{}{}`",
                self.frame_prefix, self.params.map_frame_id
            ));
        }
        let Some(goal) = self.arena.cell_at(x_m, y_m) else {
            let (x0, x1, y0, y1) = self.arena.bounds_m();
            return self.fail(format!(
                "goal ({x_m:.3}, {y_m:.3}) m is off the map (x {x0}…{x1}, y {y0}…{y1} m)"
            ));
        };
        if self.arena.is_occupied(goal) {
            return self.fail(format!(
                "goal ({x_m:.3}, {y_m:.3}) m is in an obstacle (cell {goal})"
            ));
        }
        let policy = if loaded.task == Task::Task2 {
            match loaded
                .policies
                .iter()
                .position(|p| p.header.goal == Some(goal))
            {
                Some(i) => i,
                None => {
                    let trained: Vec<String> = loaded
                        .policies
                        .iter()
                        .filter_map(|p| p.header.goal.map(|g| g.to_string()))
                        .collect();
                    return self.fail(format!(
                        "no task-2 policy for goal cell {goal} (trained for {})",
                        trained.join(", ")
                    ));
                }
            }
        } else {
            0
        };
        if let Some(d) = &mut self.drive {
            if d.goal == goal {
                // The same goal again (a re-sent message): keep driving.
                return Outputs::default();
            }
            // A new goal replaces the old; the current leg ends at its cell centre first.
            d.goal = goal;
            d.policy = policy;
            d.steps = 0;
            d.navigator = Navigator::new();
            d.recoveries = 0;
            d.goal_relooked = false;
            d.looked_at = None;
            self.option_decisions.clear();
            self.option_path_m = 0.0;
            self.status = Status::Driving;
            return Outputs {
                status: Some(Status::Driving),
                ..Outputs::default()
            };
        }
        self.option_decisions.clear();
        self.option_path_m = 0.0;
        self.drive = Some(Drive {
            goal,
            policy,
            target: None,
            leg_move: (0, 0),
            steps: 0,
            visited: Vec::new(),
            navigator: Navigator::new(),
            started_s: now_s,
            since_s: now_s,
            since_wall_s: wall_s,
            waiting: false,
            recoveries: 0,
            goal_relooked: false,
            looked_at: None,
        });
        self.status = Status::Driving;
        let mut out = Outputs {
            status: Some(Status::Driving),
            ..Outputs::default()
        };
        if let Some(pose) = self.pose() {
            let more = self.begin(pose);
            merge(&mut out, more);
        }
        out
    }

    /// The first leg of a goal: to the centre of the robot's own cell, unless it is
    /// already there (the report's robot starts on a centre; ours may start on a corner).
    fn begin(&mut self, pose: Pose2) -> Outputs {
        let Some(cell) = self.arena.cell_at(pose.x_m, pose.y_m) else {
            return self.fail(format!(
                "the robot at ({:.3}, {:.3}) m is off the map",
                pose.x_m, pose.y_m
            ));
        };
        let centre = self.arena.centre_of(cell);
        if (centre.0 - pose.x_m).hypot(centre.1 - pose.y_m) > 2.0 * self.params.position_tolerance_m
        {
            if let Some(d) = &mut self.drive {
                d.target = Some(cell);
                d.leg_move = (0, 0);
            }
            self.motion.start_leg(pose, centre, true);
            return Outputs {
                path: self.path(),
                ..Outputs::default()
            };
        }
        self.arrive(pose, cell)
    }

    /// At a cell centre: count the step, stop at the goal, or decide and start the next leg.
    fn arrive(&mut self, pose: Pose2, cell: Cell) -> Outputs {
        let limit = self.params.step_limit as u64;
        let Some(d) = &mut self.drive else {
            return Outputs::default();
        };
        if d.visited.last() != Some(&cell) {
            d.visited.push(cell);
        }
        if cell == d.goal {
            self.drive = None;
            self.status = Status::Reached;
            return Outputs {
                cmd_vel: Some((0.0, 0.0)),
                status: Some(Status::Reached),
                path: None,
            };
        }
        if d.steps >= limit {
            let goal = d.goal;
            return self.fail(format!(
                "step limit of {limit} cells reached at cell {cell} without getting to {goal}"
            ));
        }
        // Task 3: look before deciding where a neighbour is not known yet (stand still
        // for `look_s`, once per cell), so no move goes past a cell the sonar has not seen.
        if self
            .drive
            .as_ref()
            .is_some_and(|d| d.looked_at != Some(cell))
            && self.needs_look(cell)
        {
            if let Some(d) = &mut self.drive {
                d.looked_at = Some(cell);
                d.target = Some(cell);
            }
            self.recovery = Some(Recovery::Look {
                until_s: self.now_s + self.params.look_s,
            });
            return Outputs {
                cmd_vel: Some((0.0, 0.0)),
                ..Outputs::default()
            };
        }
        // Strict first (an unknown neighbour counts as occupied); if that leaves no way,
        // as sensed (unknown = free).
        let strict = self.decide(cell, pose, false, true).is_ok();
        let next = match self.decide(cell, pose, true, strict) {
            Ok(n) => n,
            Err(why) => return self.fail(why.to_string()),
        };
        let Some(next) = next else {
            // The navigator says the goal is here (cannot differ from `cell == goal`).
            return self.fail(format!("policy stopped at cell {cell} short of the goal"));
        };
        if !self.arena.contains(next) {
            return self.fail(format!("policy leads off the map: from {cell} to {next}"));
        }
        // Task 3 knows the map only by sonar: a goal cell seen occupied is looked at
        // again (forgotten, faced from next door, sensed afresh) before it is refused.
        let (goal, relooked) = self
            .drive
            .as_ref()
            .map_or((None, true), |d| (Some(d.goal), d.goal_relooked));
        if Some(next) == goal
            && matches!(self.task(), Some(Task::Task3 | Task::Task3Options))
            && self.local.occupied(next)
        {
            let (x, y) = self.arena.centre_of(next);
            if relooked {
                return self.fail(format!(
                    "goal ({x:.3}, {y:.3}) m is in an obstacle (cell {next}, seen by the sonar twice)"
                ));
            }
            if let Some(d) = &mut self.drive {
                d.goal_relooked = true;
                d.target = Some(cell);
            }
            self.local.forget(next);
            self.recovery = Some(Recovery::Relook {
                cell: next,
                until_s: self.now_s + self.params.relook_s,
            });
            self.status =
                Status::Recovering(format!("goal cell {next} looks occupied, looking again"));
            return Outputs {
                cmd_vel: Some((0.0, 0.0)),
                status: Some(self.status.clone()),
                path: None,
            };
        }
        let mv = (next.m - cell.m, next.n - cell.n);
        // Look one decision ahead: brake at the next centre only if the robot turns there.
        // With sonar (task 3) only into a cell already seen free: an obstacle found there
        // on arrival would be met at full speed.
        let sonar_task = matches!(self.task(), Some(Task::Task3 | Task::Task3Options));
        let straight_on = matches!(self.decide(next, pose, false, true), Ok(Some(after))
            if (after.m - next.m, after.n - next.n) == mv
                && (!sonar_task || (self.local.known_free(after) && !self.needs_look(next))))
            // Exploring, a side chosen at `next` may be the other one: brake there.
            && !(self.explore.is_some() && self.lookahead_chose);
        if let Some(d) = &mut self.drive {
            d.steps += 1;
            d.target = Some(next);
            d.leg_move = mv;
        }
        let centre = self.arena.centre_of(next);
        self.motion.start_leg(pose, centre, !straight_on);
        let mut out = Outputs {
            path: self.path(),
            ..Outputs::default()
        };
        self.motion.set_clearance_m(self.front_clearance_m());
        let step = self.motion.step(pose);
        out.cmd_vel = Some((step.v_mps, step.w_radps));
        out
    }

    /// The next cell from `cell` by the policy (`None`: at the goal). `commit` advances the
    /// options navigator's memory; a look-ahead works on a copy.
    /// Options task: whether a neighbour of `cell` is neither believed occupied nor seen
    /// free yet (the robot looks before deciding there).
    fn needs_look(&self, cell: Cell) -> bool {
        matches!(self.task(), Some(Task::Task3Options))
            && (-1..=1)
                .flat_map(|dm| (-1..=1).map(move |dn| cell.offset(dm, dn)))
                .any(|c| c != cell && !self.local.occupied(c) && !self.local.known_free(c))
    }

    /// `strict`: a neighbour not yet seen free counts as occupied.
    fn decide(
        &mut self,
        cell: Cell,
        pose: Pose2,
        commit: bool,
        strict: bool,
    ) -> Result<Option<Cell>, DecideError> {
        let Ok(loaded) = &self.loaded else {
            return Err(DecideError::NoPolicy);
        };
        let Some(d) = &mut self.drive else {
            return Ok(None);
        };
        let goal = d.goal;
        if cell == goal {
            return Ok(None);
        }
        let policy = &loaded.policies[d.policy.min(loaded.policies.len() - 1)];
        let enc = &policy.header.state_encoding;
        let moved = |m: Option<(i32, i32)>, state: usize| {
            m.map(|(dm, dn)| Some(cell.offset(dm, dn)))
                .ok_or(DecideError::NoAction { state, cell, goal })
        };
        match loaded.task {
            Task::Task1 | Task::Task2 | Task::Task3 => {
                // Task 3: §4.8.2 get_mat_pol, the zones from range and angle + heading.
                let sonar_zones = || {
                    let echoes: Vec<_> = (0..SONAR_COUNT)
                        .map(|i| echo_of(i, self.localiser.readings()[i]))
                        .collect();
                    zones(
                        &echoes,
                        pose.yaw_rad,
                        self.params.obstacle_range_m,
                        self.params.zone_mode == crate::params::ZoneMode::Nearest,
                    )
                };
                let s = enc
                    .state(loaded.task, cell, Some(goal), sonar_zones)
                    .ok_or(match loaded.task {
                        Task::Task2 => DecideError::CellOffGrid { cell },
                        _ => DecideError::GoalOffGrid { goal, cell },
                    })?;
                moved(policy.greedy_move(s), s)
            }
            Task::Task3Options => {
                let local = &self.local;
                // Never past an occupied or unknown cell: a neighbour not yet seen free
                // counts as occupied (so no diagonal cuts a corner there).
                let sensor = |dm: i32, dn: i32| {
                    let c = cell.offset(dm, dn);
                    let near = strict && dm.abs() <= 1 && dn.abs() <= 1;
                    c != cell && c != goal && (local.occupied(c) || (near && !local.known_free(c)))
                };
                // A look-ahead is greedy: only the committed step draws from the explorer.
                let mut explore = if commit { self.explore.as_mut() } else { None };
                let mut choose = |s: usize| {
                    let greedy = policy.greedy_action(s).unwrap_or(FOLLOW_LEFT);
                    explore.as_mut().map_or(greedy, |e| e.choose(greedy))
                };
                let mut scratch = d.navigator;
                let nav = if commit {
                    &mut d.navigator
                } else {
                    &mut scratch
                };
                match nav.step(cell, goal, &sensor, &mut choose) {
                    NavOutcome::Move { dm, dn, decision } => {
                        if !commit {
                            self.lookahead_chose = decision.is_some();
                        }
                        if commit {
                            let cs = self.arena.cell_size_m();
                            if let Some((state, option)) = decision {
                                self.option_decisions.push(OptionDecision {
                                    state,
                                    option,
                                    length_m: 0.0,
                                    to_goal_m: octile_cells(goal.m - cell.m, goal.n - cell.n) * cs,
                                });
                            }
                            let move_m = if dm != 0 && dn != 0 {
                                std::f64::consts::SQRT_2 * cs
                            } else {
                                cs
                            };
                            self.option_path_m += move_m;
                            if let Some(last) = self.option_decisions.last_mut() {
                                last.length_m += move_m;
                            }
                        }
                        Ok(Some(cell.offset(dm, dn)))
                    }
                    NavOutcome::Reached => Ok(None),
                    NavOutcome::Stuck(why) => Err(DecideError::Stuck { cell, why }),
                }
            }
            Task::Mdp => Err(DecideError::MdpPolicy),
        }
    }

    /// Visited cell centres, then the target, then (tasks 1, 2) the greedy roll-out on.
    fn path(&self) -> Option<Vec<(f64, f64)>> {
        let d = self.drive.as_ref()?;
        let mut cells = d.visited.clone();
        if let Some(t) = d.target
            && cells.last() != Some(&t)
        {
            cells.push(t);
        }
        if let (Ok(l), Some(mut c)) = (&self.loaded, d.target)
            && matches!(l.task, Task::Task1 | Task::Task2)
        {
            let p = &l.policies[d.policy.min(l.policies.len() - 1)];
            let enc = &p.header.state_encoding;
            for _ in 0..self.params.step_limit {
                if c == d.goal {
                    break;
                }
                // Tasks 1 and 2 only (above): no zones asked.
                let s = enc.state(l.task, c, Some(d.goal), SonarZones::default);
                let Some((dm, dn)) = s.and_then(|s| p.greedy_move(s)) else {
                    break;
                };
                c = c.offset(dm, dn);
                cells.push(c);
            }
        }
        Some(cells.iter().map(|&c| self.arena.centre_of(c)).collect())
    }

    /// A new odometry pose, taken now (sim time `now_s`): one control step while driving.
    pub fn on_odom(&mut self, odom: Pose2, now_s: f64, wall_s: f64) -> Outputs {
        self.on_odom_at(odom, now_s, now_s, wall_s)
    }

    /// A new odometry pose stamped `stamp_s` [s] (the `/odom` header's, the clock the
    /// ranges' stamps are on), taken at sim time `now_s`: one control step while driving.
    pub fn on_odom_at(&mut self, odom: Pose2, stamp_s: f64, now_s: f64, wall_s: f64) -> Outputs {
        let out = self.on_odom_inner(odom, stamp_s, now_s, wall_s);
        if let Some((v, _)) = out.cmd_vel {
            self.note_command(v);
        }
        out
    }

    /// Keeps the forward command `v_mps` just sent, and the way it moves the robot.
    fn note_command(&mut self, v_mps: f64) {
        if v_mps != 0.0 {
            self.moving_dir = v_mps.signum();
        }
    }

    /// The pose the executor drives on: odometry fused with the sonar ([`Localiser`]).
    pub fn pose(&self) -> Option<Pose2> {
        self.localiser.pose()
    }

    /// The localiser (for its last match in logs and tests).
    pub fn localiser(&self) -> &Localiser {
        self.localiser.localiser()
    }

    /// The sensed map.
    pub fn occupancy(&self) -> &OccupancyGrid {
        &self.local
    }

    fn on_odom_inner(&mut self, odom: Pose2, stamp_s: f64, now_s: f64, wall_s: f64) -> Outputs {
        let pose = self.localiser.predict(odom, stamp_s);
        self.now_s = now_s;
        self.last_odom = Some((now_s, wall_s));
        self.note_clock(now_s, wall_s);
        let Some(d) = &mut self.drive else {
            return Outputs::default();
        };
        d.since_s = now_s;
        d.since_wall_s = wall_s;
        let limit_s = self.params.goal_timeout_s;
        if limit_s > 0.0 && now_s - d.started_s > limit_s {
            let goal = d.goal;
            return self.fail(format!(
                "timeout: goal cell {goal} not reached in {limit_s} s of sim time"
            ));
        }
        if std::mem::take(&mut d.waiting) {
            let mut out = self.drive_on(pose, now_s);
            let resumed = if self.recovery.is_some() {
                Status::Recovering("odometry is back: recovery goes on".into())
            } else {
                Status::Driving
            };
            out.status.get_or_insert(resumed);
            return out;
        }
        self.drive_on(pose, now_s)
    }

    /// The next command of the drive (or of its recovery) on a fresh pose.
    fn drive_on(&mut self, pose: Pose2, now_s: f64) -> Outputs {
        if self.recovery.is_some() {
            return self.recover(pose, now_s);
        }
        let Some(d) = &self.drive else {
            return Outputs::default();
        };
        let Some(target) = d.target else {
            return self.begin(pose);
        };
        self.motion.set_clearance_m(self.front_clearance_m());
        let step = self.motion.step(pose);
        if step.arrived {
            let cell = self
                .arena
                .cell_at(pose.x_m, pose.y_m)
                .filter(|c| *c == target)
                .unwrap_or(target);
            let mut out = self.arrive(pose, cell);
            if out.cmd_vel.is_none() {
                out.cmd_vel = Some((0.0, 0.0));
            }
            return out;
        }
        Outputs {
            cmd_vel: Some((step.v_mps, step.w_radps)),
            ..Outputs::default()
        }
    }

    /// One control step of the recovery under way.
    fn recover(&mut self, pose: Pose2, now_s: f64) -> Outputs {
        let Some(r) = self.recovery.clone() else {
            return Outputs::default();
        };
        let stop = Outputs {
            cmd_vel: Some((0.0, 0.0)),
            ..Outputs::default()
        };
        match r {
            Recovery::BackOff {
                from,
                v_mps,
                until_s,
            } => {
                let gone = (pose.x_m - from.0).hypot(pose.y_m - from.1);
                if gone >= self.params.backoff_distance_m || now_s >= until_s {
                    self.recovery = Some(Recovery::Settle {
                        until_s: now_s + self.params.settle_s,
                    });
                    return stop;
                }
                Outputs {
                    cmd_vel: Some((v_mps, 0.0)),
                    ..Outputs::default()
                }
            }
            Recovery::Settle { until_s } => {
                if now_s < until_s {
                    return stop;
                }
                // Re-plan from here: a fresh navigator on the updated map, first to the
                // centre of the cell the robot is in.
                self.recovery = None;
                if let Some(d) = &mut self.drive {
                    d.navigator = Navigator::new();
                    d.target = None;
                }
                self.status = Status::Driving;
                let mut out = self.begin(pose);
                if out.status.is_none() {
                    out.status = Some(self.status.clone());
                }
                out
            }
            Recovery::Look { until_s } => {
                if now_s < until_s {
                    return stop;
                }
                self.recovery = None;
                let Some(here) = self.drive.as_ref().and_then(|d| d.target) else {
                    return stop;
                };
                let mut out = self.arrive(pose, here);
                if out.cmd_vel.is_none() {
                    out.cmd_vel = Some((0.0, 0.0));
                }
                out
            }
            Recovery::Relook { cell, until_s } => {
                let (x, y) = self.arena.centre_of(cell);
                let err = wrap_rad((y - pose.y_m).atan2(x - pose.x_m) - pose.yaw_rad);
                if now_s < until_s {
                    let w = (self.params.heading_gain_per_s * err).clamp(
                        -self.params.max_angular_radps,
                        self.params.max_angular_radps,
                    );
                    let w = if err.abs() <= self.params.heading_tolerance_rad {
                        0.0
                    } else {
                        w
                    };
                    return Outputs {
                        cmd_vel: Some((0.0, w)),
                        ..Outputs::default()
                    };
                }
                self.recovery = None;
                self.status = Status::Driving;
                let here = self
                    .drive
                    .as_ref()
                    .and_then(|d| d.target)
                    .or_else(|| self.arena.cell_at(pose.x_m, pose.y_m));
                let Some(here) = here else {
                    return self.fail(format!(
                        "the robot at ({:.3}, {:.3}) m is off the map",
                        pose.x_m, pose.y_m
                    ));
                };
                let mut out = self.arrive(pose, here);
                if out.status.is_none() {
                    out.status = Some(self.status.clone());
                }
                if out.cmd_vel.is_none() {
                    out.cmd_vel = Some((0.0, 0.0));
                }
                out
            }
        }
    }

    /// Free space ahead [m]: the nearest latest reading of the four front transducers
    /// (±10°, ±30°; `inf` if none sees anything). The motion controller slows down by it.
    pub(crate) fn front_clearance_m(&self) -> f64 {
        self.localiser.readings()[2..=5]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }

    /// A `/sonar/range_NN` reading [m] from transducer `index` (±inf: nothing in range),
    /// taken at the newest odometry's time.
    pub fn on_range(&mut self, index: usize, range_m: f64) -> RangeUse {
        let now = self.localiser.localiser().newest_stamp_s().unwrap_or(0.0);
        self.on_range_at(index, range_m, now)
    }

    /// A `/sonar/range_NN` reading [m] from transducer `index` (±inf: nothing in range)
    /// stamped `stamp_s` [s, the clock of the `/odom` stamps]: it marks the sensed map
    /// from, and is matched at, the pose the robot had then. The last transducer of the
    /// ring closes a scan: the localiser matches it.
    pub fn on_range_at(&mut self, index: usize, range_m: f64, stamp_s: f64) -> RangeUse {
        if index >= SONAR_COUNT {
            return RangeUse::NotOfTheRing;
        }
        let pose = match self.localiser.place(index, range_m, stamp_s) {
            Ok(pose) => pose,
            Err(Some(age_s)) => return RangeUse::TooOld { age_s },
            Err(None) => return RangeUse::NoPose,
        };
        self.local
            .add(pose, index, self.localiser.readings()[index]);
        if index == SONAR_COUNT - 1 {
            let view = MapView {
                arena: &self.arena,
                sensed: &self.local,
            };
            // Standing still after a contact the pose may be off by more than drift.
            let relocalise = matches!(self.recovery, Some(Recovery::Settle { .. }));
            self.localiser.close_scan(&view, relocalise);
        }
        RangeUse::Taken
    }

    /// `/bumper`: a contact while driving starts a recovery (back off, mark the cell hit,
    /// settle, re-plan); after `recovery_limit` contacts on one goal it fails.
    pub fn on_bumper(&mut self, pressed: bool) -> Outputs {
        if !pressed || self.drive.is_none() {
            return Outputs::default();
        }
        if matches!(self.recovery, Some(Recovery::BackOff { .. })) {
            // Still the same contact (or one while reversing): keep backing off.
            return Outputs::default();
        }
        let Some(pose) = self.pose() else {
            return Outputs::default();
        };
        let at = format!("({:.3}, {:.3}) m", pose.x_m, pose.y_m);
        let recoveries = self.drive.as_ref().map_or(0, |d| d.recoveries);
        if recoveries >= self.params.recovery_limit as u32 {
            return self.fail(format!(
                "bumper hit at {at}, after {recoveries} recoveries on this goal: no way found"
            ));
        }
        // The cell hit: the one just beyond the disc in the direction of motion (forward,
        // or backward when reversing or after a reverse), unless that is the robot's own
        // cell or the goal. The last command alone would not do: after a back-off it is a
        // stop, and a contact behind taken for one ahead backs the robot into it again.
        let dir = self.moving_dir;
        let reach = 0.5 * self.arena.cell_size_m() + 0.05;
        let hit = self.arena.cell_at(
            pose.x_m + dir * reach * pose.yaw_rad.cos(),
            pose.y_m + dir * reach * pose.yaw_rad.sin(),
        );
        let own = self.arena.cell_at(pose.x_m, pose.y_m);
        let goal = self.drive.as_ref().map(|d| d.goal);
        let what = match hit {
            Some(c) if Some(c) != own && Some(c) != goal => {
                self.local.mark_occupied(c);
                format!("contact at {at}, cell {c} marked occupied, backing off")
            }
            _ => format!("contact at {at}, backing off"),
        };
        if let Some(d) = &mut self.drive {
            d.recoveries += 1;
        }
        let v_mps = -dir * self.params.backoff_speed_mps;
        self.note_command(v_mps);
        self.recovery = Some(Recovery::BackOff {
            from: (pose.x_m, pose.y_m),
            v_mps,
            until_s: self.now_s + Self::BACKOFF_MAX_S,
        });
        self.status = Status::Recovering(what);
        Outputs {
            cmd_vel: Some((v_mps, 0.0)),
            status: Some(self.status.clone()),
            path: None,
        }
    }

    fn note_clock(&mut self, now_s: f64, wall_s: f64) {
        match self.clock_seen {
            Some((t, _)) if t == now_s => {}
            _ => self.clock_seen = Some((now_s, wall_s)),
        }
    }

    const MIN_WALL_AGE_S: f64 = 0.5;
    /// Longest back-off [s] (a contact behind too: stop backing, settle, re-plan).
    const BACKOFF_MAX_S: f64 = 3.0;

    /// Periodic check (call on a wall-clock timer): lost odometry while driving. After
    /// `odom_timeout_s` (sim) or `odom_timeout_wall_s` the robot is stopped and the drive
    /// held (`waiting: lost odometry …`); it goes on with the next `/odom`. Only after
    /// `odom_give_up_wall_s` without one is the goal `failed: lost odometry …`.
    pub fn on_timer(&mut self, now_s: f64, wall_s: f64) -> Outputs {
        self.note_clock(now_s, wall_s);
        self.now_s = self.now_s.max(now_s);
        let Some(d) = &self.drive else {
            return Outputs::default();
        };
        let sim_age = now_s - d.since_s;
        let wall_age = wall_s - d.since_wall_s;
        // The sim-time limit needs half a wall second too: a busy machine delays a message
        // by a fraction of a second, which at a high real-time factor is sim seconds.
        let lost = (sim_age > self.params.odom_timeout_s && wall_age > Self::MIN_WALL_AGE_S)
            || wall_age > self.params.odom_timeout_wall_s;
        if !lost {
            return Outputs::default();
        }
        let clock_stopped = self
            .clock_seen
            .is_some_and(|(_, w)| wall_s - w > self.params.odom_timeout_wall_s / 2.0);
        let what = if self.last_odom.is_none() {
            "no /odom received yet"
        } else {
            "/odom stopped"
        };
        let hint = if clock_stopped {
            "; /clock stopped too: is sim running?"
        } else {
            ""
        };
        let why =
            format!("lost odometry: {what} for {sim_age:.2} s sim / {wall_age:.2} s wall{hint}");
        if wall_age > self.params.odom_give_up_wall_s {
            return self.fail(why);
        }
        if d.waiting {
            return Outputs::default();
        }
        if let Some(d) = &mut self.drive {
            d.waiting = true;
        }
        Outputs {
            cmd_vel: Some((0.0, 0.0)),
            status: Some(Status::Waiting(format!(
                "{why}; stopped until it comes back (gives up after {:.0} s)",
                self.params.odom_give_up_wall_s
            ))),
            ..Outputs::default()
        }
    }
}

fn merge(into: &mut Outputs, more: Outputs) {
    if more.cmd_vel.is_some() {
        into.cmd_vel = more.cmd_vel;
    }
    if more.status.is_some() {
        into.status = more.status;
    }
    if more.path.is_some() {
        into.path = more.path;
    }
}
