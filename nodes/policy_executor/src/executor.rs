//! The executor's state machine, without DDS: goal + odometry + sonar in, `/cmd_vel`,
//! `/executor/status` and `/executor/path` out. Time comes in as arguments (sim seconds
//! and wall seconds), so tests drive it in-process.
//!
//! The report's test loop (seed 002 §4.6.2, Figures 4.6 and 4.19) per cell:
//! `get_n_m` (cell of the pose) → `get_n_m_rel` (relative cell to the goal) → for task 3
//! `get_mat_pol` (sonar zones) → `get_pol` (greedy action of the policy) →
//! `get_n_m_next_policy` → `get_X_Y_next` (centre of the next cell) → `turn_to` +
//! `move_to_next` ([`crate::motion`]).

use grid_policy::navigator::{FOLLOW_LEFT, NavOutcome, Navigator};
use grid_policy::{Policy, Task};
use gridmap::{Cell, GridMap};
use sonar::SONAR_COUNT;

use crate::motion::{MotionConfig, MotionController};
use crate::params::Params;
use crate::sensing::{GridSnap, LocalMap, Pose2, echo_of, zones};

/// What `/executor/status` says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    Idle,
    Driving,
    /// Driving, held: the robot is stopped until what is missing comes back (the reason).
    Waiting(String),
    Reached,
    Failed(String),
}

impl Status {
    /// The text on the wire: `idle`, `driving`, `waiting: <why>`, `reached`, `failed: <why>`.
    pub fn text(&self) -> String {
        match self {
            Status::Idle => "idle".into(),
            Status::Driving => "driving".into(),
            Status::Waiting(why) => format!("waiting: {why}"),
            Status::Reached => "reached".into(),
            Status::Failed(why) => format!("failed: {why}"),
        }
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

/// The policies the executor drives with, checked against its params.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub policies: Vec<Policy>,
    pub task: Task,
    /// The known map (obstacles only for goal checks and task 2; an empty arena otherwise).
    pub arena: GridMap,
}

/// Loads `params.map_file` (or the empty arena) and every policy file, refusing a policy
/// whose task, grid, cell size or (task 2) map does not match, with the reason.
pub fn load(params: &Params) -> Result<Loaded, String> {
    let (rows, cols) = (params.grid_rows as usize, params.grid_cols as usize);
    let arena = if params.map_file.is_empty() {
        GridMap::empty(rows, cols, params.cell_size_m)
    } else {
        let m = GridMap::load(std::path::Path::new(&params.map_file)).map_err(|e| e.to_string())?;
        if (m.rows(), m.cols()) != (rows, cols)
            || (m.cell_size_m() - params.cell_size_m).abs() > 1e-9
        {
            return Err(format!(
                "map_file {} is {}×{} cells of {} m, but grid_rows/grid_cols/cell_size_m say {rows}×{cols} of {} m",
                params.map_file,
                m.rows(),
                m.cols(),
                m.cell_size_m(),
                params.cell_size_m
            ));
        }
        m
    };
    let mut policies = Vec::new();
    for file in &params.policy_files {
        let p = Policy::load(std::path::Path::new(file)).map_err(|e| e.to_string())?;
        let task = p.header.task;
        let wanted = match params.task.as_str() {
            "task1" => matches!(task, Task::Task1),
            "task2" => matches!(task, Task::Task2),
            "task3" => matches!(task, Task::Task3 | Task::Task3Options),
            _ => matches!(
                task,
                Task::Task1 | Task::Task2 | Task::Task3 | Task::Task3Options
            ),
        };
        if !wanted {
            return Err(format!(
                "{file}: policy is for task {}, expected {}",
                task.name(),
                if params.task.is_empty() {
                    "a navigation task"
                } else {
                    params.task.as_str()
                }
            ));
        }
        let expect = grid_policy::Expectation {
            task: None,
            rows: Some(rows),
            cols: Some(cols),
            cell_size_m: Some(params.cell_size_m),
            map_identity: (task == Task::Task2).then(|| arena.identity()),
        };
        p.check(file, &expect).map_err(|e| e.to_string())?;
        if let Some(first) = policies.first().map(|q: &Policy| q.header.task)
            && first != task
        {
            return Err(format!(
                "{file}: policy is for task {}, the first policy file for {}",
                task.name(),
                first.name()
            ));
        }
        policies.push(p);
    }
    let task = policies
        .first()
        .map(|p| p.header.task)
        .ok_or_else(|| "no policy file given".to_string())?;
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
    /// Times of the last `/odom` (or the goal, before the first) [s sim, s wall].
    since_s: f64,
    since_wall_s: f64,
    /// Held, robot stopped, because `/odom` stopped (a lossy or cut link, a restarting node).
    waiting: bool,
}

/// The executor.
#[derive(Clone, Debug)]
pub struct Executor {
    params: Params,
    /// The node's `frame_prefix` (e.g. `robot1/`): goals come in its prefixed frames.
    frame_prefix: String,
    loaded: Result<Loaded, String>,
    arena: GridMap,
    /// Corrected pose: odometry increments turned by `yaw_correction_rad`, plus the
    /// sonar's position corrections ([`GridSnap`]).
    pose: Option<Pose2>,
    /// The last odometry pose (for its increments).
    odom_prev: Option<Pose2>,
    /// Sonar-measured heading drift added to the odometry heading [rad].
    yaw_correction_rad: f64,
    snap: GridSnap,
    /// Last commanded forward speed [m/s].
    last_v_mps: f64,
    last_odom: Option<(f64, f64)>,
    /// Last sim time seen and the wall time it changed at.
    clock_seen: Option<(f64, f64)>,
    readings: [f64; SONAR_COUNT],
    local: LocalMap,
    status: Status,
    drive: Option<Drive>,
    motion: MotionController,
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
    pub fn new(params: Params, loaded: Result<Loaded, String>) -> Executor {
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
        let snap = GridSnap {
            origin_m: arena.origin_m(),
            cell_size_m: arena.cell_size_m(),
            gain: params.grid_snap_gain,
            max_range_m: params.grid_snap_max_range_m,
            max_residual_m: params.grid_snap_max_residual_m,
        };
        Executor {
            motion: MotionController::new(motion_config(&params)),
            odom_prev: None,
            yaw_correction_rad: 0.0,
            snap,
            last_v_mps: 0.0,
            local: LocalMap::new(&arena),
            params,
            frame_prefix: String::new(),
            loaded,
            arena,
            pose: None,
            last_odom: None,
            clock_seen: None,
            readings: [f64::INFINITY; SONAR_COUNT],
            status,
            drive: None,
        }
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
        let robot = self.pose.and_then(|p| self.arena.cell_at(p.x_m, p.y_m));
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
        self.status = Status::Failed(why);
        Outputs {
            cmd_vel: Some((0.0, 0.0)),
            status: Some(self.status.clone()),
            path: None,
        }
    }

    /// A goal in the map frame (`frame` `map`, `odom` — identical at start — or empty).
    pub fn on_goal(&mut self, x_m: f64, y_m: f64, frame: &str, now_s: f64, wall_s: f64) -> Outputs {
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
            self.status = Status::Driving;
            return Outputs {
                status: Some(Status::Driving),
                ..Outputs::default()
            };
        }
        self.drive = Some(Drive {
            goal,
            policy,
            target: None,
            leg_move: (0, 0),
            steps: 0,
            visited: Vec::new(),
            navigator: Navigator::new(),
            since_s: now_s,
            since_wall_s: wall_s,
            waiting: false,
        });
        self.status = Status::Driving;
        let mut out = Outputs {
            status: Some(Status::Driving),
            ..Outputs::default()
        };
        if let Some(pose) = self.pose {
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
        let next = match self.decide(cell, pose, true) {
            Ok(n) => n,
            Err(why) => return self.fail(why),
        };
        let Some(next) = next else {
            // The navigator says the goal is here (cannot differ from `cell == goal`).
            return self.fail(format!("policy stopped at cell {cell} short of the goal"));
        };
        if !self.arena.contains(next) {
            return self.fail(format!("policy leads off the map: from {cell} to {next}"));
        }
        // Task 3 knows the map only by sonar: a goal cell seen occupied is not entered.
        let goal = self.drive.as_ref().map(|d| d.goal);
        if Some(next) == goal
            && matches!(self.task(), Some(Task::Task3 | Task::Task3Options))
            && self.local.occupied(next)
        {
            let (x, y) = self.arena.centre_of(next);
            return self.fail(format!(
                "goal ({x:.3}, {y:.3}) m is in an obstacle (cell {next}, seen by the sonar)"
            ));
        }
        let mv = (next.m - cell.m, next.n - cell.n);
        // Look one decision ahead: brake at the next centre only if the robot turns there.
        // With sonar (task 3) only into a cell already seen free: an obstacle found there
        // on arrival would be met at full speed.
        let sonar_task = matches!(self.task(), Some(Task::Task3 | Task::Task3Options));
        let straight_on = matches!(self.decide(next, pose, false), Ok(Some(after))
            if (after.m - next.m, after.n - next.n) == mv
                && (!sonar_task || self.local.known_free(after)));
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
        let step = self.motion.step(pose);
        out.cmd_vel = Some((step.v_mps, step.w_radps));
        out
    }

    /// The next cell from `cell` by the policy (`None`: at the goal). `commit` advances the
    /// options navigator's memory; a look-ahead works on a copy.
    fn decide(&mut self, cell: Cell, pose: Pose2, commit: bool) -> Result<Option<Cell>, String> {
        let Ok(loaded) = &self.loaded else {
            return Err("no policy".into());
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
        let no_action = |state: usize| {
            format!("policy has no admissible action in state {state} at cell {cell} (goal {goal})")
        };
        let moved = |m: Option<(i32, i32)>, state: usize| {
            m.map(|(dm, dn)| Some(cell.offset(dm, dn)))
                .ok_or_else(|| no_action(state))
        };
        match loaded.task {
            Task::Task1 => {
                let s = enc.relative(cell, goal).ok_or_else(|| {
                    format!("goal {goal} is beyond the policy's grid from {cell}")
                })?;
                moved(policy.greedy_move(s), s)
            }
            Task::Task2 => {
                let s = enc
                    .absolute(cell)
                    .ok_or_else(|| format!("cell {cell} is outside the policy's grid"))?;
                moved(policy.greedy_move(s), s)
            }
            Task::Task3 => {
                // §4.8.2 get_mat_pol: zones from range and angle + heading.
                let echoes: Vec<_> = (0..SONAR_COUNT)
                    .map(|i| echo_of(i, self.readings[i]))
                    .collect();
                let z = zones(
                    &echoes,
                    pose.yaw_rad,
                    self.params.obstacle_range_m,
                    self.params.zone_mode == "nearest",
                );
                let s = enc.relative_sonar(cell, goal, z).ok_or_else(|| {
                    format!("goal {goal} is beyond the policy's grid from {cell}")
                })?;
                moved(policy.greedy_move(s), s)
            }
            Task::Task3Options => {
                let local = &self.local;
                let sensor = |dm: i32, dn: i32| {
                    let c = cell.offset(dm, dn);
                    c != cell && c != goal && local.occupied(c)
                };
                let mut choose = |s: usize| policy.greedy_action(s).unwrap_or(FOLLOW_LEFT);
                let mut scratch = d.navigator;
                let nav = if commit {
                    &mut d.navigator
                } else {
                    &mut scratch
                };
                match nav.step(cell, goal, &sensor, &mut choose) {
                    NavOutcome::Move { dm, dn, .. } => Ok(Some(cell.offset(dm, dn))),
                    NavOutcome::Reached => Ok(None),
                    NavOutcome::Stuck(why) => Err(format!("stuck at cell {cell}: {why}")),
                }
            }
            Task::Mdp => Err("an MDP policy cannot drive the robot".into()),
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
                let s = match l.task {
                    Task::Task1 => enc.relative(c, d.goal),
                    _ => enc.absolute(c),
                };
                let Some((dm, dn)) = s.and_then(|s| p.greedy_move(s)) else {
                    break;
                };
                c = c.offset(dm, dn);
                cells.push(c);
            }
        }
        Some(cells.iter().map(|&c| self.arena.centre_of(c)).collect())
    }

    /// A new odometry pose: one control step while driving.
    pub fn on_odom(&mut self, odom: Pose2, now_s: f64, wall_s: f64) -> Outputs {
        let out = self.on_odom_inner(odom, now_s, wall_s);
        if let Some((v, _)) = out.cmd_vel {
            self.last_v_mps = v;
        }
        out
    }

    /// The pose the executor drives on: odometry corrected by the sonar ([`GridSnap`]).
    pub fn pose(&self) -> Option<Pose2> {
        self.pose
    }

    fn on_odom_inner(&mut self, odom: Pose2, now_s: f64, wall_s: f64) -> Outputs {
        let pose = match (self.pose, self.odom_prev) {
            (Some(p), Some(prev)) => {
                // The odometry increment, turned by the heading correction.
                let (s, c) = self.yaw_correction_rad.sin_cos();
                let (dx, dy) = (odom.x_m - prev.x_m, odom.y_m - prev.y_m);
                Pose2 {
                    x_m: p.x_m + c * dx - s * dy,
                    y_m: p.y_m + s * dx + c * dy,
                    yaw_rad: odom.yaw_rad + self.yaw_correction_rad,
                }
            }
            _ => odom,
        };
        self.odom_prev = Some(odom);
        self.pose = Some(pose);
        self.last_odom = Some((now_s, wall_s));
        self.note_clock(now_s, wall_s);
        let Some(d) = &mut self.drive else {
            return Outputs::default();
        };
        d.since_s = now_s;
        d.since_wall_s = wall_s;
        if std::mem::take(&mut d.waiting) {
            let mut out = self.drive_on(pose);
            out.status = Some(Status::Driving);
            return out;
        }
        self.drive_on(pose)
    }

    /// The next command of the drive on a fresh pose.
    fn drive_on(&mut self, pose: Pose2) -> Outputs {
        let Some(d) = &self.drive else {
            return Outputs::default();
        };
        let Some(target) = d.target else {
            return self.begin(pose);
        };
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

    /// A `/sonar/range_NN` reading [m] from transducer `index` (±inf: nothing in range).
    pub fn on_range(&mut self, index: usize, range_m: f64) {
        if index >= SONAR_COUNT {
            return;
        }
        let r = if range_m.is_nan() {
            f64::INFINITY
        } else {
            range_m
        };
        self.readings[index] = r;
        let Some(pose) = self.pose else {
            return;
        };
        self.local.add(pose, index, r, self.params.mapping_range_m);
        if self.snap.gain <= 0.0 {
            return;
        }
        // The (median-filtered) range is ≈ RANGE_LAG_S old: bring it up to the pose by
        // the motion along the beam since.
        let beam = pose.yaw_rad + sonar::P3DX_RING[index].yaw_rad;
        let r_now = r - self.last_v_mps * (beam - pose.yaw_rad).cos() * Self::RANGE_LAG_S;
        // Only an echo from a face: the beam's axis must end in a believed obstacle (a
        // corner off the axis gives a longer range and would pull the pose off the face,
        // towards the obstacle).
        let t = sonar::P3DX_RING[index];
        let (s, c) = pose.yaw_rad.sin_cos();
        let end = r_now + 0.03;
        let axis_end = self.arena.cell_at(
            pose.x_m + c * t.x_m - s * t.y_m + end * beam.cos(),
            pose.y_m + s * t.x_m + c * t.y_m + end * beam.sin(),
        );
        if !axis_end.is_none_or(|cell| self.local.occupied(cell)) {
            return;
        }
        if let Some(res) = self.snap.residual(pose, index, r_now, None) {
            let dx = self.snap.gain * res.residual_m;
            if let Some(p) = &mut self.pose {
                if res.axis == 0 {
                    p.x_m += dx;
                } else {
                    p.y_m += dx;
                }
            }
        }
        self.correct_heading(index);
    }

    /// Heading drift from a pair of side transducers looking the same way (0 and 15 to
    /// the left, 7 and 8 to the right, 0.226 m apart) at one straight face along a map
    /// axis: a heading θ off that axis makes their ranges differ by 0.226 · tan θ.
    fn correct_heading(&mut self, index: usize) {
        let (front, rear) = match index {
            0 | 15 => (0, 15),
            7 | 8 => (7, 8),
            _ => return,
        };
        let Some(pose) = self.pose else {
            return;
        };
        let (rf, rr) = (self.readings[front], self.readings[rear]);
        if !(rf.is_finite() && rr.is_finite()) || rf.max(rr) > self.snap.max_range_m {
            return;
        }
        // Only while turned to an axis, not turning, and with both axis ends in believed
        // obstacles on the same cell edge.
        let axis_err = crate::sensing::wrap_rad(
            pose.yaw_rad
                - (pose.yaw_rad / std::f64::consts::FRAC_PI_2).round()
                    * std::f64::consts::FRAC_PI_2,
        );
        if axis_err.abs() > 0.15 || self.motion.phase() == crate::motion::MotionPhase::Turn {
            return;
        }
        let (rf_t, rr_t) = (sonar::P3DX_RING[front], sonar::P3DX_RING[rear]);
        let base_m = rf_t.x_m - rr_t.x_m;
        let tan_d = (rf - rr) / base_m;
        if tan_d.abs() > 0.2 {
            return;
        }
        let ends_on_face = [(front, rf), (rear, rr)].iter().all(|&(i, r)| {
            let t = sonar::P3DX_RING[i];
            let beam = pose.yaw_rad + t.yaw_rad;
            let (s, c) = pose.yaw_rad.sin_cos();
            let end = r + 0.03;
            self.arena
                .cell_at(
                    pose.x_m + c * t.x_m - s * t.y_m + end * beam.cos(),
                    pose.y_m + s * t.x_m + c * t.y_m + end * beam.sin(),
                )
                .is_none_or(|cell| self.local.occupied(cell))
        });
        if !ends_on_face {
            return;
        }
        // A face along the axis, true heading θ from the axis: to the left the front
        // transducer is nearer by base · tan θ (rf − rr = −base · tan θ), to the right
        // farther (rf − rr = base · tan θ).
        let side = if front == 0 { -1.0 } else { 1.0 };
        let measured_err = side * tan_d.atan();
        let correction = self.snap.gain * (measured_err - axis_err);
        self.yaw_correction_rad += correction;
        if let Some(p) = &mut self.pose {
            p.yaw_rad += correction;
        }
    }

    /// `/bumper`: a collision while driving fails the goal.
    pub fn on_bumper(&mut self, pressed: bool) -> Outputs {
        if pressed && self.drive.is_some() {
            let at = self
                .pose
                .map(|p| format!(" at ({:.3}, {:.3}) m", p.x_m, p.y_m))
                .unwrap_or_default();
            return self.fail(format!("bumper hit{at}"));
        }
        Outputs::default()
    }

    fn note_clock(&mut self, now_s: f64, wall_s: f64) {
        match self.clock_seen {
            Some((t, _)) if t == now_s => {}
            _ => self.clock_seen = Some((now_s, wall_s)),
        }
    }

    const MIN_WALL_AGE_S: f64 = 0.5;
    /// Age of a `/sonar/range_NN` reading when it arrives [s]: half the 3-sample median
    /// window at 25 Hz plus transport.
    const RANGE_LAG_S: f64 = 0.05;

    /// Periodic check (call on a wall-clock timer): lost odometry while driving. After
    /// `odom_timeout_s` (sim) or `odom_timeout_wall_s` the robot is stopped and the drive
    /// held (`waiting: lost odometry …`); it goes on with the next `/odom`. Only after
    /// `odom_give_up_wall_s` without one is the goal `failed: lost odometry …`.
    pub fn on_timer(&mut self, now_s: f64, wall_s: f64) -> Outputs {
        self.note_clock(now_s, wall_s);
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
