//! The `sim` node as a [`NodeCore`] (issue 11): the physics loop of fixed steps paced to
//! `real_time_factor` (0 = unpaced), lockstep with the velocity controller and, with the
//! arm, with the executor, and the services, without DDS. The DDS binary
//! (`src/node/main.rs`) only makes the endpoints and runs [`SimNode`] in the runtime's one
//! loop.
//!
//! Per physics step of [`Params::step_dt_s`] (one step per [`NodeCore::on_wake`]; unpaced,
//! the runtime's loop takes the inputs that came meanwhile before each, as a loop that
//! polls between its steps; paced, an input and the step's time are taken as they come):
//! 1. [`World::step`]; when `/wheel_states` is due, new parameters are applied
//!    (`real_time_factor`, the one key applied while running) and the step's topics go out
//!    ([`Output`], `/bumper` first under lockstep: the executor then decides at each `/odom`
//!    on exactly the bumper readings up to it); otherwise only `/clock` and `/sonar/echo`
//!    when due;
//! 2. at each `/wheel_states`, the `/sim/reset` and `/sim/set_pose` calls waiting are served
//!    (reset first; the arm resets at its next tick);
//! 3. with `lockstep`, the sim waits ([`Phase::Answer`]) for the `/motor_cmd` answering the
//!    `/wheel_states` just published, as [`LockstepQueue`] says, up to
//!    `lockstep_timeout_s` of wall time, sending the period's topics again every
//!    [`RESEND`] and serving `/sim/set_pose` at once meanwhile; before the first answer
//!    ever, the start hold (`lockstep_start_timeout_s`) keeps sim time where it is;
//! 4. the arm's ticks now due ([`ARM_TICK_NS`], [`arm::ticker`]'s rules), each waiting
//!    with `arm_lockstep` for the command answering the last `/arm/joint_states`;
//! 5. the next step is due `wall_time_per_step_s` after the previous one (a schedule that
//!    restarts when it falls [`MAX_LAG`] behind, instead of bursting to catch up).

use std::collections::VecDeque;
use std::rc::Rc;
use std::time::{Duration, Instant};

use arm::ticker::ArmTicker;
use arm::{ArmParams, ArmSim};
use msgs::{
    Bool, Clock, Float64MultiArray, JointState, OccupancyGrid, Odometry, PointStamped,
    SetMapRequest, SetMapResponse, StringMsg, TfMessage, Time, TriggerRequest, TriggerResponse,
};
use pioneer_node::{Log, NodeCore, RequestId, Wake};

use crate::{Due, LockstepQueue, Params, StepEvents, World};

/// Arm step [ns of sim time]: `action_period_s / substeps` of the arm crate's episode
/// (0.05 s / 5); another step would make the executed policy act on other states than it
/// learned on.
pub const ARM_TICK_NS: i64 = 10_000_000;

/// Sleep only when this far ahead of schedule: finer sleeps cost more than they pace.
pub const MIN_SLEEP: Duration = Duration::from_millis(1);
/// Further behind than this (a stalled machine, lockstep waits), the schedule restarts
/// instead of bursting to catch up.
pub const MAX_LAG: Duration = Duration::from_millis(100);

/// While the sim waits for an answer, the period's topics go out again this often: a node
/// that joined after the first send (the start hold), or a best-effort `/sonar/echo` lost on
/// a busy machine, gets them. Every node downstream knows a period it has seen by its stamp
/// and answers it again instead of twice (odometry, sonar ranges, executor, controller).
pub const RESEND: Duration = Duration::from_millis(200);

/// Arm commands kept between two arm ticks without arm lockstep (the depth of the
/// subscription's QoS, keep last 10).
const ARM_COMMANDS_KEPT: usize = 10;

/// The odometry frame the sim pins to `map` (DESIGN.md: without localisation they coincide).
const ODOM_FRAME_ID: &str = "odom";

/// What comes into the sim.
#[derive(Clone, Debug)]
pub enum Input {
    /// A `/motor_cmd` ([e_am, e_ad] V, eq. 3.17–3.18).
    MotorCmd(Float64MultiArray),
    /// An `/arm/joint_velocity_cmd` (rad/s of the three joints).
    ArmCmd(Float64MultiArray),
    /// A `/sim/reset` call, answered at the next `/wheel_states`.
    Reset(RequestId, TriggerRequest),
    /// A `/sim/set_pose` call (nav_msgs/srv/SetMap: the pose, and a new arena if the map is
    /// not empty), answered at the next `/wheel_states`, or at once while the sim waits for
    /// the base's lockstep answer (not during the arm's wait).
    SetPose(RequestId, Box<SetMapRequest>),
    /// New parameters (`ros2 param set`, validated): `real_time_factor` is applied at the
    /// next `/wheel_states`.
    Params(Box<Params>),
}

/// What goes out of the sim.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// `/clock`.
    Clock(Clock),
    /// `/wheel_states`: encoder angles and rates.
    WheelStates(JointState),
    /// `/sonar/echo`: the 16 round trips [s] and the firing time.
    Echo(Float64MultiArray),
    /// `/ground_truth/odom`.
    GroundTruth(Box<Odometry>),
    /// `/bumper`.
    Bumper(Bool),
    /// `/map` (latched): the arena, at start and after a `/sim/set_pose` with a map.
    Map(Box<OccupancyGrid>),
    /// `/tf_static`: `map → odom`, at start.
    TfStatic(TfMessage),
    /// The response to a `/sim/reset`.
    Reset(RequestId, TriggerResponse),
    /// The response to a `/sim/set_pose`.
    SetPose(RequestId, SetMapResponse),
    /// `/arm/target` (latched): the object's centroid, at start and after each arm reset.
    ArmTarget(PointStamped),
    /// `/arm/contact`.
    ArmContact(StringMsg),
    /// `/arm/joint_states`.
    ArmJointStates(JointState),
    /// A log line.
    Log(Log),
}

pioneer_node::log_variant!(Output);

impl Output {
    /// The `/sim/reset` response, for the service wiring.
    pub fn reset_response(&self) -> Option<(RequestId, TriggerResponse)> {
        match self {
            Output::Reset(id, r) => Some((*id, r.clone())),
            _ => None,
        }
    }

    /// The `/sim/set_pose` response, for the service wiring.
    pub fn set_pose_response(&self) -> Option<(RequestId, SetMapResponse)> {
        match self {
            Output::SetPose(id, r) => Some((*id, *r)),
            _ => None,
        }
    }
}

/// The sim's arm settings (the `arm_*` keys of `params/sim.yaml`).
#[derive(Clone, Debug, PartialEq)]
pub struct ArmConfig {
    /// The arm's parameters ([`ArmParams::from_file_or_defaults`]).
    pub params: ArmParams,
    /// Arm parameters file (ROS 2 params, section `arm`); `""` = built-in defaults.
    pub params_file: String,
    /// Wait for the answer to each `/arm/joint_states` before stepping the arm.
    pub lockstep: bool,
    /// Longest wall-clock wait for that answer; then one warning and the arm steps on.
    pub lockstep_timeout: Duration,
    /// A command older than this [s of sim time] stops the arm; 0 = never.
    pub command_timeout_s: f64,
}

impl ArmConfig {
    /// The arm of the sim's parameters (`arm_enabled`, `arm_params_file`, `arm_lockstep`,
    /// `arm_command_timeout_s`, and `lockstep_timeout_s` for the wait); `None` when
    /// `arm_enabled` is false. A bad file is an error, for the node to stop with.
    pub fn of(p: &Params) -> Result<Option<ArmConfig>, ArmStartError> {
        if !p.arm_enabled {
            return Ok(None);
        }
        Ok(Some(ArmConfig {
            params: ArmParams::from_file_or_defaults(&p.arm_params_file)
                .map_err(ArmStartError::ParamsFile)?,
            params_file: p.arm_params_file.clone(),
            lockstep: p.arm_lockstep,
            lockstep_timeout: Duration::from_secs_f64(p.lockstep_timeout_s),
            command_timeout_s: p.arm_command_timeout_s,
        }))
    }
}

/// Why the sim's arm cannot start (one line, naming the key or the file).
#[derive(Debug, thiserror::Error)]
pub enum ArmStartError {
    #[error("parameter 'arm_params_file': {0}")]
    ParamsFile(arm::ArmError),
    #[error("arm: {0}")]
    Arm(arm::ArmError),
}

/// The wall clock the sim paces and waits on (a test's own clock in the unit tests).
pub use pioneer_node::WallClock;

/// Where the sim is in its loop.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// The next physics step is due at this wall instant (`None`: now).
    Step(Option<Instant>),
    /// Lockstep: waiting since `began` for the answers to the period just published; its
    /// topics last went out at `resent`.
    Answer { began: Instant, resent: Instant },
    /// The first answer ever had no stamp: its copies, which cannot be told from the next
    /// period's answer, are dropped until `until`; then the wait goes on.
    Drain {
        until: Instant,
        began: Instant,
        resent: Instant,
    },
    /// The arm's ticks now due; `waiting`: the tick stamped `.0` waits since `.1` for its
    /// lockstep answer.
    Arm { waiting: Option<(Time, Instant)> },
}

/// Keeps step k at `start + k · wall_per_step` (nothing when unpaced).
#[derive(Clone, Debug)]
struct Pacer {
    per_step: Option<Duration>,
    start: Instant,
    steps: u32,
}

impl Pacer {
    fn new(wall_per_step_s: Option<f64>, now: Instant) -> Pacer {
        Pacer {
            per_step: wall_per_step_s.map(Duration::from_secs_f64),
            start: now,
            steps: 0,
        }
    }

    /// After a physics step at `now`: when the next one is due (`None`: at once).
    fn after_step(&mut self, now: Instant) -> Option<Instant> {
        let per_step = self.per_step?;
        self.steps += 1;
        let due = self.start + per_step * self.steps;
        if due > now + MIN_SLEEP {
            return Some(due);
        }
        if now > due + MAX_LAG {
            self.start = now;
            self.steps = 0;
        }
        None
    }
}

/// Where a period's `/bumper` goes among its topics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bumper {
    /// Before `/wheel_states` (lockstep, and the start hold's resends).
    First,
    /// After `/ground_truth/odom` (without lockstep).
    Last,
    /// Not at all (a lockstep resend after the start).
    Not,
}

/// Motor commands in lockstep ([`LockstepQueue`] decides which answer is due).
#[derive(Debug)]
struct BaseLockstep {
    enabled: bool,
    timeout: Duration,
    queue: LockstepQueue<Float64MultiArray>,
    ever_answered: bool,
    /// Stamp of the newest stamped answer received ([`velocity_controller::answered_stamp`]):
    /// an answer stamped at or before it is the same answer sent again, dropped.
    newest_answer: Option<Time>,
    missed_in_a_row: u64,
    /// Start hold (`lockstep_start_timeout_s`): its length, and when it began.
    start_hold: Duration,
    hold_began: Option<Instant>,
    /// The hold was logged (once).
    hold_logged: bool,
}

impl BaseLockstep {
    fn new(p: &Params) -> BaseLockstep {
        BaseLockstep {
            enabled: p.lockstep,
            timeout: Duration::from_secs_f64(p.lockstep_timeout_s),
            queue: LockstepQueue::new(p.lockstep_delay_periods),
            ever_answered: false,
            newest_answer: None,
            missed_in_a_row: 0,
            start_hold: Duration::from_secs_f64(if p.lockstep {
                p.lockstep_start_timeout_s
            } else {
                0.0
            }),
            hold_began: None,
            hold_logged: false,
        }
    }

    /// Queues an answer, unless it is one already received sent again. The start hold sends
    /// its period several times, and every node of the chain answers each copy that reaches
    /// it after its first answer (a node that joined late must get one): those repeats may
    /// come at any time later, on a busy machine after the next period went out, and
    /// counted there they would shift every later period by one. The controller stamps each
    /// answer with the period it answers, so a repeat is known exactly.
    fn receive(&mut self, m: Float64MultiArray) {
        if let Some(t) = velocity_controller::answered_stamp(&m) {
            if self.newest_answer.is_some_and(|n| t <= n) {
                return;
            }
            self.newest_answer = Some(t);
        }
        self.queue.receive(m);
    }

    /// A start hold may still come or last: one is set and no answer came yet.
    fn may_hold(&self) -> bool {
        !self.ever_answered && !self.start_hold.is_zero()
    }

    /// The start hold lasts at `now`: [`BaseLockstep::may_hold`], and less than
    /// `lockstep_start_timeout_s` since it began (at the first wait).
    fn holding(&self, now: Instant) -> bool {
        self.may_hold()
            && self
                .hold_began
                .is_some_and(|b| now.saturating_duration_since(b) < self.start_hold)
    }
}

/// The arm, its schedule and its lockstep state.
struct ArmPart {
    ticker: ArmTicker,
    config: ArmConfig,
    /// Commands that came since the last tick (without lockstep), put in force at the next
    /// in order; the newest [`ARM_COMMANDS_KEPT`], as the DDS reader (keep last 10) kept
    /// them for the old loop.
    commands: VecDeque<Float64MultiArray>,
    answers: LockstepQueue<Float64MultiArray>,
    refused_in_a_row: u32,
    missed_in_a_row: u32,
    ever_answered: bool,
}

impl ArmPart {
    /// One line for the sim's start-up log.
    fn describe(&self) -> String {
        let p = self.ticker.sim().params();
        format!(
            "arm ({}): reach {:.2} m, object {} (seed {}), {} Hz{}, command timeout {} s",
            if self.config.params_file.is_empty() {
                "built-in parameters"
            } else {
                self.config.params_file.as_str()
            },
            p.reach_m(),
            if p.object_randomise {
                format!(
                    "random at {:.2}..{:.2} m",
                    p.object_distance_min_m, p.object_distance_max_m
                )
            } else {
                format!("fixed at {:.2} m", p.object_distance_m)
            },
            p.object_seed,
            1_000_000_000 / ARM_TICK_NS,
            if self.config.lockstep {
                ", lockstep with the executor"
            } else {
                ""
            },
            self.config.command_timeout_s
        )
    }

    /// Puts one command in force, or refuses it (non-finite or not 3 values) with one
    /// warning per streak; the previous command then stays.
    fn apply(&mut self, msg: &Float64MultiArray, stamp: Time, out: &mut Vec<Output>) {
        match self.ticker.apply(msg, stamp) {
            Ok(()) => self.refused_in_a_row = 0,
            Err(e) => {
                if self.refused_in_a_row == 0 {
                    out.push(warn(e.to_string()));
                }
                self.refused_in_a_row += 1;
            }
        }
    }

    fn missed(&mut self, stamp: Time, out: &mut Vec<Output>) {
        self.missed_in_a_row += 1;
        if self.missed_in_a_row > 1 {
            return;
        }
        let (t, at) = (
            self.config.lockstep_timeout.as_secs_f64(),
            stamp.to_secs_f64(),
        );
        out.push(if self.ever_answered {
            warn(format!(
                "arm lockstep: no /arm/joint_velocity_cmd within {t:.3} s (wall) at sim time {at:.3} s: stepping on without it"
            ))
        } else {
            info(format!(
                "arm lockstep: waiting up to {t:.3} s (wall) per arm tick for a /arm/joint_velocity_cmd (no executor yet)"
            ))
        });
    }
}

/// The sim node's core: the world, its schedule and the requests waiting for a period.
pub struct SimNode {
    world: World,
    dt_s: f64,
    wall: WallClock,
    pacer: Pacer,
    base: BaseLockstep,
    arm: Option<ArmPart>,
    phase: Phase,
    /// The events of the last step with a `/wheel_states` (what a lockstep wait resends).
    period: StepEvents,
    /// New parameters, oldest first: one set is applied per `/wheel_states`.
    pending_params: VecDeque<Box<Params>>,
    resets: Vec<RequestId>,
    set_poses: Vec<(RequestId, Box<SetMapRequest>)>,
    /// The last `/sim/set_pose` applied and its sim time [ns]: the same request again at
    /// the same sim time (a caller's retry after a lost reply) is answered, not applied
    /// twice (each placement fires the sonar, whose noise draws the run depends on).
    last_set_pose: Option<(i64, Box<SetMapRequest>)>,
    /// The map frame as published (with the node's `frame_prefix`): `/sim/set_pose` poses
    /// are given in it.
    map_frame: String,
    /// Never paced, whatever `real_time_factor` new parameters bring ([`SimNode::in_process`]).
    unpaced: bool,
}

impl SimNode {
    /// The sim of `world` (made from the node's parameters), with its arm if `arm` is set,
    /// taking `/sim/set_pose` poses in `map_frame`, on the machine's wall clock.
    pub fn new(
        world: World,
        arm: Option<ArmConfig>,
        map_frame: String,
    ) -> Result<SimNode, ArmStartError> {
        SimNode::with_wall_clock(world, arm, map_frame, pioneer_node::system_wall_clock())
    }

    /// As [`SimNode::new`], on the wall clock `wall`.
    pub fn with_wall_clock(
        world: World,
        arm: Option<ArmConfig>,
        map_frame: String,
        wall: WallClock,
    ) -> Result<SimNode, ArmStartError> {
        let p = world.params().clone();
        let arm = arm
            .map(|config| -> Result<ArmPart, ArmStartError> {
                let seed = config.params.object_seed;
                let sim = ArmSim::new(config.params.clone(), seed).map_err(ArmStartError::Arm)?;
                Ok(ArmPart {
                    ticker: ArmTicker::new(
                        sim,
                        ARM_TICK_NS,
                        config.command_timeout_s,
                        world.time_ns(),
                    ),
                    config,
                    commands: VecDeque::new(),
                    answers: LockstepQueue::new(0),
                    refused_in_a_row: 0,
                    missed_in_a_row: 0,
                    ever_answered: false,
                })
            })
            .transpose()?;
        Ok(SimNode {
            dt_s: p.step_dt_s(),
            pacer: Pacer::new(p.wall_time_per_step_s(), wall()),
            base: BaseLockstep::new(&p),
            arm,
            phase: Phase::Step(None),
            period: StepEvents::default(),
            pending_params: VecDeque::new(),
            resets: Vec::new(),
            set_poses: Vec::new(),
            last_set_pose: None,
            map_frame,
            unpaced: false,
            world,
            wall,
        })
    }

    /// The sim of `world` for an in-process runner on sim time: unpaced whatever its
    /// `real_time_factor`, on a wall clock that stands still (so no lockstep wait ever
    /// times out or resends: the runner answers each period before it wakes the sim
    /// again), without the arm.
    pub fn in_process(world: World, map_frame: String) -> SimNode {
        let frozen = Instant::now();
        let mut sim = SimNode::with_wall_clock(world, None, map_frame, Rc::new(move || frozen))
            .unwrap_or_else(|_| unreachable!("no arm, no arm error"));
        sim.pacer = Pacer::new(None, frozen);
        sim.unpaced = true;
        sim
    }

    /// The world as it is now.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, to change it from outside the node (a test pushing the robot, as a
    /// kidnapping would).
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// True while the sim waits for the lockstep answer to the period it published.
    pub fn waits_for_answer(&self) -> bool {
        matches!(self.phase, Phase::Answer { .. } | Phase::Drain { .. })
    }

    /// Runs the loop from where it is as far as it can go without waiting (for the
    /// pacing, a lockstep answer or the arm's), with at most one physics step if
    /// `may_step` (a wake; an input only ends a wait, so that the inputs that came with it
    /// are taken before the next step).
    fn advance(&mut self, may_step: bool, out: &mut Vec<Output>) {
        let mut stepped = !may_step;
        loop {
            let now = (self.wall)();
            match self.phase {
                Phase::Step(Some(at)) if at > now => return,
                Phase::Step(_) if stepped => return,
                Phase::Step(_) => {
                    stepped = true;
                    self.step(now, out);
                }
                Phase::Answer { began, resent } => {
                    if !self.await_answers(now, began, resent, out) {
                        return;
                    }
                }
                Phase::Drain { until, .. } if until > now => return,
                Phase::Drain { began, resent, .. } => {
                    self.phase = Phase::Answer { began, resent };
                }
                Phase::Arm { waiting } => {
                    if !self.arm_ticks(now, waiting, out) {
                        return;
                    }
                }
            }
        }
    }

    /// One physics step and what it makes due (steps 1–3 of the module's list).
    fn step(&mut self, now: Instant, out: &mut Vec<Output>) {
        let events = self.world.step(self.dt_s);
        if events.wheel_states_due {
            if self.base.enabled {
                self.base.queue.publishing();
            }
            // Once per control period, not per physics step: a new pacing from here on.
            if let Some(p) = self.pending_params.pop_front() {
                let per_step = if self.unpaced {
                    None
                } else {
                    p.wall_time_per_step_s()
                };
                self.pacer = Pacer::new(per_step, now);
                out.push(info(format!(
                    "real_time_factor {} from sim time {:.3} s",
                    p.real_time_factor,
                    self.world.time_s()
                )));
            }
        }
        let bumper = if self.base.enabled {
            Bumper::First
        } else {
            Bumper::Last
        };
        self.publish_step(events, bumper, out);
        if events.wheel_states_due {
            self.serve_resets(out);
            self.serve_set_poses(out);
            self.period = events;
            if self.base.enabled {
                self.phase = Phase::Answer {
                    began: now,
                    resent: now,
                };
                return;
            }
        }
        self.phase = Phase::Arm { waiting: None };
    }

    /// What the step made due. `/wheel_states` goes first: the loop's round trip (odometry
    /// → controller → `/motor_cmd`) starts with it, and every publication queues behind the
    /// previous one. `/bumper` goes where `bumper` says (before it under lockstep).
    fn publish_step(&self, events: StepEvents, bumper: Bumper, out: &mut Vec<Output>) {
        let w = &self.world;
        if events.wheel_states_due && bumper == Bumper::First {
            out.push(Output::Bumper(crate::bumper_msg(w)));
        }
        if events.wheel_states_due {
            out.push(Output::WheelStates(crate::wheel_states_msg(w)));
        }
        if events.clock_due {
            out.push(Output::Clock(crate::clock_msg(w)));
        }
        if events.wheel_states_due {
            out.push(Output::GroundTruth(Box::new(crate::ground_truth_msg(w))));
            if bumper == Bumper::Last {
                out.push(Output::Bumper(crate::bumper_msg(w)));
            }
        }
        if events.sonar_fired {
            out.push(Output::Echo(crate::echo_msg(w)));
        }
    }

    /// While the sim waits for the answer to the period just published: that period's
    /// topics again, `/bumper` only if `with_bumper` (the start hold). Not `/bumper` after
    /// the start: it is reliable, matched by then (the executor waits for the held period's),
    /// and an executor would take a contact reading sent again as a new contact.
    fn resend(&self, with_bumper: bool, out: &mut Vec<Output>) {
        let bumper = if with_bumper {
            Bumper::First
        } else {
            Bumper::Not
        };
        self.publish_step(self.period, bumper, out);
    }

    /// Puts a `/motor_cmd` in force; a malformed or non-finite one is refused with a
    /// warning (the previous command stays).
    fn apply_motor_command(&mut self, msg: &Float64MultiArray, out: &mut Vec<Output>) {
        let result = crate::motor_command_from_msg(msg)
            .and_then(|(am, ad)| self.world.set_motor_command(am, ad));
        if let Err(e) = result {
            out.push(warn(e.to_string()));
        }
    }

    /// Applies the answers now due (step 3); true when the sim may step on. A missing
    /// answer is given up on after `lockstep_timeout_s` (wall) with one line per streak
    /// (before the first answer ever, one note that the sim waits for a controller).
    fn await_answers(
        &mut self,
        now: Instant,
        began: Instant,
        mut resent: Instant,
        out: &mut Vec<Output>,
    ) -> bool {
        loop {
            match self.base.queue.next_due() {
                Due::Ready => {
                    self.phase = Phase::Arm { waiting: None };
                    return true;
                }
                Due::Apply(m) => {
                    self.apply_motor_command(&m, out);
                    let held = !self.base.ever_answered && self.base.hold_began.is_some();
                    self.answered(out);
                    if held && velocity_controller::answered_stamp(&m).is_none() {
                        // An answer without a stamp (not our controller): its repeats
                        // cannot be told from the next period's answer; those sent within
                        // moments of the first one are dropped here at least.
                        self.phase = Phase::Drain {
                            until: now + RESEND / 2,
                            began,
                            resent,
                        };
                        return false;
                    }
                }
                Due::Wait => {
                    // The hold begins at the first wait, if there is one to hold.
                    if self.base.may_hold() {
                        self.base.hold_began.get_or_insert(now);
                    }
                    let holding = self.base.holding(now);
                    if holding && !self.base.hold_logged {
                        self.base.hold_logged = true;
                        out.push(info(format!(
                            "lockstep: holding sim time at {:.3} s until the loop answers (up to {:.1} s wall)",
                            self.world.time_s(),
                            self.base.start_hold.as_secs_f64()
                        )));
                    }
                    if !holding && now.saturating_duration_since(began) >= self.base.timeout {
                        self.base.queue.give_up();
                        self.missed(out);
                        self.phase = Phase::Arm { waiting: None };
                        return true;
                    }
                    if now.saturating_duration_since(resent) >= RESEND {
                        self.resend(holding, out);
                        resent = now;
                    }
                    self.phase = Phase::Answer { began, resent };
                    return false;
                }
            }
        }
    }

    fn answered(&mut self, out: &mut Vec<Output>) {
        let t = self.world.time_s();
        if !self.base.ever_answered {
            out.push(info(format!(
                "lockstep: velocity controller answered at sim time {t:.3} s"
            )));
        } else if self.base.missed_in_a_row > 0 {
            out.push(info(format!(
                "lockstep: answers back after {} missed control periods",
                self.base.missed_in_a_row
            )));
        }
        self.base.ever_answered = true;
        self.base.missed_in_a_row = 0;
    }

    fn missed(&mut self, out: &mut Vec<Output>) {
        self.base.missed_in_a_row += 1;
        if self.base.missed_in_a_row > 1 {
            return;
        }
        let (t, at) = (self.base.timeout.as_secs_f64(), self.world.time_s());
        out.push(if self.base.ever_answered {
            warn(format!(
                "lockstep: no /motor_cmd within {t:.3} s (wall) of /wheel_states at sim time {at:.3} s: stepping on without it"
            ))
        } else {
            info(format!(
                "lockstep: waiting up to {t:.3} s (wall) per control period for a /motor_cmd (no velocity_controller yet)"
            ))
        });
    }

    /// Runs every arm tick now due (step 4); true when they are done and the next step
    /// is scheduled, false while a tick waits for its lockstep answer.
    fn arm_ticks(
        &mut self,
        now: Instant,
        mut waiting: Option<(Time, Instant)>,
        out: &mut Vec<Output>,
    ) -> bool {
        let now_ns = self.world.time_ns();
        if let Some(arm) = self.arm.as_mut() {
            loop {
                let stamp = match waiting {
                    Some((stamp, _)) => stamp,
                    None => match arm.ticker.due(now_ns) {
                        Some(stamp) => {
                            for m in std::mem::take(&mut arm.commands) {
                                arm.apply(&m, stamp, out);
                            }
                            stamp
                        }
                        None => break,
                    },
                };
                if arm.config.lockstep && !arm_answered(arm, stamp, now, waiting, out) {
                    let began = waiting.map_or(now, |(_, b)| b);
                    self.phase = Phase::Arm {
                        waiting: Some((stamp, began)),
                    };
                    return false;
                }
                waiting = None;
                finish_arm_tick(arm, stamp, out);
            }
        }
        self.phase = Phase::Step(self.pacer.after_step((self.wall)()));
        true
    }

    /// Answers the `/sim/reset` calls waiting (step 2): the robot back at its start (of
    /// the parameters, or of the last `/sim/set_pose` with a map); the arm resets at its
    /// next tick.
    fn serve_resets(&mut self, out: &mut Vec<Output>) {
        for id in std::mem::take(&mut self.resets) {
            self.world.reset();
            let p = self.world.pose();
            let message = format!(
                "robot back at ({}, {}) yaw {} at sim time {:.3} s; encoders keep their counts",
                p.x_m,
                p.y_m,
                p.yaw_rad,
                self.world.time_s()
            );
            out.push(info(format!("/sim/reset: {message}")));
            out.push(Output::Reset(
                id,
                TriggerResponse {
                    success: true,
                    message,
                },
            ));
            if let Some(arm) = self.arm.as_mut() {
                arm.ticker.request_reset();
            }
        }
    }

    /// Answers the `/sim/set_pose` calls waiting: the robot at rest at the pose (in a new
    /// arena if the request carries a map, which then goes out on `/map`), or
    /// `success: false` with the reason as a warning (SetMap's response has no message
    /// field).
    fn serve_set_poses(&mut self, out: &mut Vec<Output>) {
        let mut new_map = false;
        for (id, req) in std::mem::take(&mut self.set_poses) {
            let success = self.set_pose(&req, &mut new_map, out);
            out.push(Output::SetPose(id, SetMapResponse { success }));
        }
        if new_map {
            out.push(Output::Map(Box::new(gridmap::ros::arena_grid(
                self.world.map(),
                Time::from_nanos(self.world.time_ns()),
                &self.world.params().map_frame_id,
            ))));
        }
    }

    fn set_pose(&mut self, req: &SetMapRequest, new_map: &mut bool, out: &mut Vec<Output>) -> bool {
        let now_ns = self.world.time_ns();
        if self
            .last_set_pose
            .as_ref()
            .is_some_and(|(t, last)| *t == now_ns && **last == *req)
        {
            out.push(info(format!(
                "/sim/set_pose: the same request again at sim time {:.3} s: answered, already applied",
                self.world.time_s()
            )));
            return true;
        }
        let world = &mut self.world;
        let result = odometry::pose_of_set_pose(req, &self.map_frame)
            .map_err(|e| e.to_string())
            .and_then(|pose| {
                match crate::map_of_set_pose(&req.map, &self.map_frame)
                    .map_err(|e| e.to_string())?
                {
                    None => world.set_pose(pose),
                    Some(map) => world.set_map_and_pose(map, pose),
                }
                .map(|()| pose)
                .map_err(|e| e.to_string())
            });
        match result {
            Ok(pose) => {
                self.last_set_pose = Some((now_ns, Box::new(req.clone())));
                let with_map = !req.map.data.is_empty();
                *new_map |= with_map;
                let w = &self.world;
                out.push(info(format!(
                    "/sim/set_pose: robot at rest at ({:.3}, {:.3}) yaw {:.3} at sim time {:.3} s{}; encoders keep their counts",
                    pose.x_m,
                    pose.y_m,
                    pose.yaw_rad,
                    w.time_s(),
                    if with_map {
                        format!(
                            ", in a new {}×{} arena ({} free cells)",
                            w.map().rows(),
                            w.map().cols(),
                            w.map().free_cells().len()
                        )
                    } else {
                        String::new()
                    }
                )));
                true
            }
            Err(why) => {
                out.push(warn(format!("/sim/set_pose refused: {why}")));
                false
            }
        }
    }
}

/// Applies the lockstep answers due for the arm tick `stamp`; false while the due one has
/// not come and the wait (since `waiting`'s instant, else `now`) is shorter than the
/// timeout. A given-up answer is logged once per streak.
fn arm_answered(
    arm: &mut ArmPart,
    stamp: Time,
    now: Instant,
    waiting: Option<(Time, Instant)>,
    out: &mut Vec<Output>,
) -> bool {
    loop {
        match arm.answers.next_due() {
            Due::Ready => return true,
            Due::Apply(m) => {
                arm.apply(&m, stamp, out);
                if !arm.ever_answered || arm.missed_in_a_row > 0 {
                    out.push(info(format!(
                        "arm lockstep: executor answering at sim time {:.3} s",
                        stamp.to_secs_f64()
                    )));
                }
                arm.ever_answered = true;
                arm.missed_in_a_row = 0;
            }
            Due::Wait => {
                let began = waiting.map_or(now, |(_, b)| b);
                if now.saturating_duration_since(began) < arm.config.lockstep_timeout {
                    return false;
                }
                arm.answers.give_up();
                arm.missed(stamp, out);
                return true;
            }
        }
    }
}

/// Ends the arm tick `stamp`: the stale-command stop, then reset or step, and the tick's
/// topics (the target after a reset, `/arm/contact`, `/arm/joint_states`).
fn finish_arm_tick(arm: &mut ArmPart, stamp: Time, out: &mut Vec<Output>) {
    let t = arm.ticker.finish(stamp);
    if let Some(age_s) = t.stopped_after_s {
        out.push(warn(format!(
            "no /arm/joint_velocity_cmd for {age_s:.3} s (arm_command_timeout_s {}): arm stopped",
            arm.config.command_timeout_s
        )));
    }
    if let Some(target) = t.target {
        out.push(Output::ArmTarget(target));
        let o = arm.ticker.sim().object().centroid_m();
        out.push(info(format!(
            "arm reset at sim time {:.3} s: object at ({:.3}, {:.3}) m",
            stamp.to_secs_f64(),
            o.x,
            o.y
        )));
    }
    out.push(Output::ArmContact(t.contact));
    if arm.config.lockstep {
        arm.answers.publishing();
    }
    out.push(Output::ArmJointStates(t.joint_states));
}

fn info(s: String) -> Output {
    Output::Log(Log::Info(s))
}

fn warn(s: String) -> Output {
    Output::Log(Log::Warn(s))
}

impl NodeCore for SimNode {
    type Input = Input;
    type Output = Output;
    type Error = std::convert::Infallible;

    /// `map → odom` on `/tf_static`, the arena on `/map`, the arm's first `/arm/target`,
    /// and the start-up lines.
    fn start(&mut self, _now: Time) -> Result<Vec<Output>, Self::Error> {
        let w = &self.world;
        let now = Time::from_nanos(w.time_ns());
        let mut out = vec![
            Output::TfStatic(crate::map_to_odom(w, ODOM_FRAME_ID)),
            Output::Map(Box::new(gridmap::ros::arena_grid(
                w.map(),
                now,
                &w.params().map_frame_id,
            ))),
        ];
        if let Some(arm) = &self.arm {
            out.push(Output::ArmTarget(arm.ticker.sim().target_msg(now)));
            out.push(info(arm.describe()));
        }
        let p = w.params();
        out.push(info(format!(
            "started: {} Hz physics, real_time_factor {}{}, {} m x {} m arena",
            p.physics_rate_hz,
            p.real_time_factor,
            if p.lockstep {
                format!(", lockstep (delay {} periods)", p.lockstep_delay_periods)
            } else {
                String::new()
            },
            w.map().cols() as f64 * w.map().cell_size_m(),
            w.map().rows() as f64 * w.map().cell_size_m(),
        )));
        Ok(out)
    }

    /// A command is queued for lockstep (and may end a wait), else put in force (the
    /// base's at once, the arm's at its next tick); a request waits for the next
    /// `/wheel_states` (a `/sim/set_pose` is served at once while the sim waits for the base's
    /// lockstep answer); parameters wait for the next `/wheel_states`.
    fn on(&mut self, input: Input, _now: Time) -> Result<Vec<Output>, Self::Error> {
        let mut out = Vec::new();
        match input {
            Input::MotorCmd(m) => match self.phase {
                Phase::Drain { .. } => {}
                _ if self.base.enabled => self.base.receive(m),
                _ => self.apply_motor_command(&m, &mut out),
            },
            Input::ArmCmd(m) => {
                if let Some(arm) = self.arm.as_mut() {
                    if arm.config.lockstep {
                        arm.answers.receive(m);
                        // Each command that comes restarts the wait's limit.
                        if let Phase::Arm {
                            waiting: Some((stamp, _)),
                        } = self.phase
                        {
                            self.phase = Phase::Arm {
                                waiting: Some((stamp, (self.wall)())),
                            };
                        }
                    } else {
                        if arm.commands.len() == ARM_COMMANDS_KEPT {
                            arm.commands.pop_front();
                        }
                        arm.commands.push_back(m);
                    }
                }
            }
            Input::Reset(id, _) => self.resets.push(id),
            Input::SetPose(id, req) => {
                self.set_poses.push((id, req));
                // A node that answers only once the robot is where it asked (an online
                // learner starting an episode) gets its pose at the period waited on.
                if matches!(self.phase, Phase::Answer { .. }) {
                    self.serve_set_poses(&mut out);
                }
            }
            Input::Params(p) => self.pending_params.push_back(p),
        }
        if matches!(
            self.phase,
            Phase::Answer { .. } | Phase::Arm { waiting: Some(_) }
        ) {
            self.advance(false, &mut out);
        }
        Ok(out)
    }

    /// On the wall clock: the next step's time, or the end of a wait (its limit, or the
    /// next resend).
    fn wake(&self) -> Option<Wake> {
        let at = match self.phase {
            Phase::Step(at) => at.unwrap_or_else(|| (self.wall)()),
            Phase::Answer { began, resent } => {
                let limit = if self.base.holding((self.wall)()) {
                    self.base.hold_began.unwrap_or(began) + self.base.start_hold
                } else {
                    began + self.base.timeout
                };
                limit.min(resent + RESEND)
            }
            Phase::Drain { until, .. } => until,
            Phase::Arm {
                waiting: Some((_, began)),
            } => {
                began
                    + self
                        .arm
                        .as_ref()
                        .map_or(Duration::ZERO, |a| a.config.lockstep_timeout)
            }
            Phase::Arm { waiting: None } => (self.wall)(),
        };
        Some(Wake::Wall(at))
    }

    fn on_wake(&mut self, _now: Time) -> Result<Vec<Output>, Self::Error> {
        let mut out = Vec::new();
        self.advance(true, &mut out);
        Ok(out)
    }

    /// The sim time it stopped at.
    fn stop(&mut self, _now: Time) -> Vec<Output> {
        vec![info(format!(
            "stopped at sim time {:.3} s",
            self.world.time_s()
        ))]
    }
}

#[cfg(test)]
#[path = "node_core_tests.rs"]
mod tests;
