//! The DDS side of `q_trainer train --online` (tasks 1 and 2): drives the running sim with
//! the executor's own motion layer and feeds what happened to [`OnlineLearner`].
//!
//! One move: the state from the cell the robot is in; the action chosen by Q; the leg to
//! that cell's centre driven by `policy_executor::motion::MotionController` (the executor's
//! §3.3.1 `turn_to` + `move_to_next`, one command per `/odom`, braking at the centre) until
//! it arrives or `/bumper` reports a contact. The pose it drives on (and the cell a move
//! reached) is the executor's: `/odom` fused with the `/sonar/range_NN` ring by the
//! executor's scan match against the known arena (`policy_executor::localiser::RingFusion`),
//! fed in the executor's lockstep order. An episode starts with `/sim/set_pose` (robot at rest at a random free cell's centre) and
//! `/odometry/set_pose` (the estimate there too, so `/odom` is in the map frame as the
//! executor assumes).
//!
//! **On the node contract.** The learner is a [`NodeCore`], [`OnlineNode`], run by the
//! runtime's one loop: its inputs are `/odom`, the ring, `/bumper` and the two set-pose
//! answers (each with the id of its request), its outputs the commands, the answers, the
//! set-pose requests, the progress and its log lines. The episodes are written as what
//! they are, a sequence (place the robot, drive a leg, come to rest, learn): one coroutine
//! ([`learn`]) that waits on the core's inputs and on wall-clock limits, which the core
//! runs on after each input and at the instant a wait asks for ([`NodeCore::wake`]). Its
//! unit tests drive it with a wall clock that moves only when they move it.
//!
//! **Lockstep** (learn.sh: the sim `lockstep`, velocity_controller `control_trigger:
//! lockstep`, `real_time_factor 0`): every `/odom` stamped t read is answered once on
//! `/cmd_vel_stamped` stamped t (the controller applies it to the period after t, and the
//! sim holds at t until then), so what the learner sees and does is a function of sim time
//! only, as the executor's lockstep core (`policy_executor::lockstep_node`). A set-pose is
//! called while the period it is read at is not answered yet, so the sim applies it at that
//! period. (The first version let the controller answer each `/odom` at once on the last
//! plain `/cmd_vel`: the learner's commands then reached the robot as late as the learner
//! ran behind the sim, braking late into border cells: grazes that depended on the load.)

use std::cell::{Cell as Slot, RefCell};
use std::collections::VecDeque;
use std::pin::Pin;
use std::rc::Rc;
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use gridmap::Cell;
use msgs::{
    Bool, Header, OccupancyGrid, Odometry, PoseWithCovarianceStamped, Range, SetMapRequest,
    SetMapResponse, Time, Twist, TwistStamped,
};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{
    CoreLoop, Log, NodeCore, NodeRuntimeCore, Pub, RequestId, ServiceClient, Sub, Wake, WallClock,
    WireError, qos, smol,
};
use policy_executor::localiser::{LocaliserConfig, RingFusion};
use policy_executor::lockstep::RangeBuffer;
use policy_executor::motion::{MotionConfig, MotionController};
use policy_executor::sensing::Pose2;

use crate::online::{EpisodeStart, OnlineLearner};

/// A service reply not there after this long [wall] is asked for again (a request can be
/// lost while the service is still being discovered).
pub const CALL_RETRY: Duration = Duration::from_secs(2);
/// Calls before giving up on a service.
pub const CALL_ATTEMPTS: u32 = 30;
/// No `/odom` for this long [wall]: the run stops with the reason.
const ODOM_SILENT: Duration = Duration::from_secs(20);
/// A leg not finished after this much sim time counts as blocked [s].
const LEG_TIMEOUT_S: f64 = 30.0;
/// An info line every this many episodes.
const LOG_EVERY: u64 = 25;
/// After a set-pose, `/odom` must show the pose to within this [m] (and 10× this in rad).
const SETTLED_M: f64 = 0.01;
/// Sim time [s] without a fresh command before a set-pose: longer than velocity_controller's
/// `cmd_vel_timeout_s` (0.5 s, params/velocity_controller.yaml) plus its reference ramp
/// from top speed (0.35 m/s at 1.5 m/s², 0.23 s), so the controller has found the command
/// stale, braked its reference to zero and emptied its integrators (0 V on the motors).
/// In lockstep the learner says so with one zero command stamped this far ahead: the
/// controller answers the periods up to that stamp at once, on the command in force, which
/// ages past its timeout (`Drive::quiet`).
/// Without it the PI state of the leg before — wound up while the bumper held the robot
/// against a wall — drove the robot, put back at rest at a cell centre, 5–7 cm along its
/// heading in the next half second: into the wall it had just touched, a graze of the next
/// (legal) move (18 of the first 237 moves on 3 × 3, seed 1; README "Online learning").
const QUIET_BEFORE_SET_POSE_S: f64 = 1.0;
/// Longest wait [wall] for the ring's readings of a period (the sim holds meanwhile); past
/// it the period is decided on what came, with one warning.
const SONAR_WAIT: Duration = Duration::from_secs(20);
/// Sim time [s] after a set-pose before ring readings are matched again: the sonar's median
/// of 3 still holds echoes from the old pose for its next two firings (40 ms apart).
const RANGES_AFTER_SET_POSE_S: f64 = 0.12;
/// At rest: `/odom`'s twist below this [m/s] (and 5× this in rad/s).
const AT_REST_MPS: f64 = 0.005;
/// Longest wait for the robot to come to rest after an arrival [s sim].
const REST_TIMEOUT_S: f64 = 5.0;

/// How a leg ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Leg {
    /// At the target, at rest.
    Arrived,
    /// At the target, but a contact while it braked to rest (it rolled on into a wall).
    ArrivedTouching,
    /// A contact on the way (or the leg timed out): a blocked move.
    Contact,
}

/// A `/sim/set_pose` or `/odometry/set_pose` client (nav_msgs/srv/SetMap).
pub type SetPoseClient = ServiceClient<SetMapRequest, SetMapResponse>;

/// Counters of an online run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MoveCounts {
    /// Legs driven (arrived or bumped).
    pub moves: u64,
    /// Legs that ended in a contact.
    pub bumps: u64,
    /// Of those, legs of a legal move (to a free cell of the arena, no obstacle corner cut):
    /// a graze, a motion error, not a move the policy must learn to avoid.
    pub grazes: u64,
}

/// One episode's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeResult {
    pub episode_return: f64,
    pub reached: bool,
    pub moves: u64,
}

/// The topics and services the learner uses.
pub struct OnlineWires {
    odom: Sub<Odometry>,
    bumper: Sub<Bool>,
    /// `/sonar/range_NN`, transducer by transducer.
    ranges: Vec<Sub<Range>>,
    cmd_vel: Pub<Twist>,
    /// Lockstep: one per `/odom` read, stamped with it.
    cmd_vel_stamped: Pub<TwistStamped>,
    sim_set_pose: SetPoseClient,
    odom_set_pose: SetPoseClient,
}

impl OnlineWires {
    /// The learner's endpoints.
    pub fn new(node: &mut NodeRuntimeCore) -> Result<OnlineWires, WireError> {
        Ok(OnlineWires {
            ranges: policy_executor::lockstep_run::ring_subscriptions(node)?,
            odom: node.subscription("odom", qos::reliable(10))?,
            bumper: node.subscription("bumper", qos::reliable(10))?,
            cmd_vel: node.publisher("cmd_vel", qos::reliable(10))?,
            cmd_vel_stamped: node.publisher("cmd_vel_stamped", qos::reliable(10))?,
            sim_set_pose: node.service_client("sim/set_pose", "nav_msgs", "SetMap")?,
            odom_set_pose: node.service_client("odometry/set_pose", "nav_msgs", "SetMap")?,
        })
    }
}

/// A set-pose service of an episode's set-up (nav_msgs/srv/SetMap).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetPoseService {
    /// `/sim/set_pose`: the robot (and for task 3 the map).
    Sim,
    /// `/odometry/set_pose`: the estimate.
    Odometry,
}

impl SetPoseService {
    /// The service's name, for the lines that say it refused or did not answer.
    pub fn name(self) -> &'static str {
        match self {
            SetPoseService::Sim => "/sim/set_pose",
            SetPoseService::Odometry => "/odometry/set_pose",
        }
    }
}

/// What comes into the online learner's core ([`OnlineNode`]).
#[derive(Clone, Debug)]
pub enum OnlineInput {
    /// An `/odom` (boxed: its covariances make it the largest input).
    Odom(Box<Odometry>),
    /// A `/sonar/range_NN` of transducer `.0`.
    Range(usize, Range),
    /// A `/bumper`.
    Bumper(bool),
    /// A set-pose response to the request of its id.
    SetPose(SetPoseAnswer),
}

/// What goes out of it.
#[derive(Clone, Debug, PartialEq)]
pub enum OnlineOutput {
    /// `/cmd_vel`.
    CmdVel(Twist),
    /// `/cmd_vel_stamped`: a period's answer.
    Answer(TwistStamped),
    /// A set-pose request (sent on its service's client).
    SetPose(Box<SetPoseAsk>),
    /// An episode ended: its index, its return and the success over the last 100.
    Progress {
        episode: u64,
        episode_return: f64,
        success_rate: f64,
    },
    Log(Log),
}

impl node_runtime::Output for OnlineOutput {
    fn log(&self) -> Option<&Log> {
        match self {
            OnlineOutput::Log(l) => Some(l),
            _ => None,
        }
    }
}

impl OnlineOutput {
    /// The request if it is one of `service`'s.
    pub fn set_pose_to(&self, service: SetPoseService) -> Option<(RequestId, SetMapRequest)> {
        match self {
            OnlineOutput::SetPose(a) => a.to(service),
            _ => None,
        }
    }
}

/// A set-pose request of an episode's set-up (sent on its service's client).
#[derive(Clone, Debug, PartialEq)]
pub struct SetPoseAsk {
    pub service: SetPoseService,
    pub id: RequestId,
    pub request: SetMapRequest,
}

impl node_runtime::Output for SetPoseAsk {
    fn log(&self) -> Option<&Log> {
        None
    }
}

impl SetPoseAsk {
    /// The request if it is `service`'s.
    pub fn to(&self, service: SetPoseService) -> Option<(RequestId, SetMapRequest)> {
        (self.service == service).then(|| (self.id, self.request.clone()))
    }
}

/// A set-pose response, with the id of the request it answers.
#[derive(Clone, Debug, PartialEq)]
pub struct SetPoseAnswer {
    pub service: SetPoseService,
    pub id: RequestId,
    pub response: SetMapResponse,
}

/// A set-pose call under way (both learners' set-ups): the same request asked again every
/// [`CALL_RETRY`] (a request can be lost while the service is still being discovered), up
/// to [`CALL_ATTEMPTS`] times, each attempt with its own id; the first answer to any of
/// its attempts is the call's.
#[derive(Debug)]
pub struct SetPoseCall {
    service: SetPoseService,
    request: SetMapRequest,
    /// The pose asked for, for the line of a refusal.
    pose: Pose2,
    /// Its attempts' ids.
    ids: Vec<RequestId>,
    /// The end of the latest attempt's wait [wall].
    until: Instant,
}

impl SetPoseCall {
    /// `request` (for `pose`) to `service`, its first attempt `id` sent at `now`.
    pub fn new(
        service: SetPoseService,
        request: SetMapRequest,
        pose: Pose2,
        id: RequestId,
        now: Instant,
    ) -> (SetPoseCall, SetPoseAsk) {
        let mut call = SetPoseCall {
            service,
            request,
            pose,
            ids: Vec::new(),
            until: now,
        };
        let ask = call.attempt(id, now);
        (call, ask)
    }

    /// The next attempt, `id`, sent at `now`: the request to send.
    pub fn attempt(&mut self, id: RequestId, now: Instant) -> SetPoseAsk {
        self.ids.push(id);
        self.until = now + CALL_RETRY;
        SetPoseAsk {
            service: self.service,
            id,
            request: self.request.clone(),
        }
    }

    /// The service called.
    pub fn service(&self) -> SetPoseService {
        self.service
    }

    /// The end of the latest attempt's wait [wall].
    pub fn until(&self) -> Instant {
        self.until
    }

    /// What `answers` say of the call: `None` if none of them is its; else done, or
    /// refused.
    pub fn answered(&self, answers: &[SetPoseAnswer]) -> Option<Result<(), OnlineError>> {
        let a = answers
            .iter()
            .find(|a| a.service == self.service && self.ids.contains(&a.id))?;
        Some(if a.response.success {
            Ok(())
        } else {
            Err(OnlineError::Refused {
                what: self.service.name(),
                x_m: self.pose.x_m,
                y_m: self.pose.y_m,
                yaw_rad: self.pose.yaw_rad,
            })
        })
    }

    /// No answer within the latest attempt's wait: `Ok` if it may be asked again, else
    /// why the call failed.
    pub fn unanswered(&self) -> Result<(), OnlineError> {
        if self.ids.len() < CALL_ATTEMPTS as usize {
            Ok(())
        } else {
            Err(OnlineError::NoReply {
                what: self.service.name(),
                attempts: CALL_ATTEMPTS,
            })
        }
    }
}

/// The inputs the learner's run has been given, sorted, and the outputs it gave: shared by
/// the core (which fills it and empties it) and its run (which reads and writes it).
struct Io {
    wall: WallClock,
    odoms: RefCell<VecDeque<Odometry>>,
    bumpers: RefCell<Vec<bool>>,
    /// The ring's readings by firing, until a period takes them.
    ranges: RefCell<RangeBuffer>,
    answers: RefCell<Vec<SetPoseAnswer>>,
    out: RefCell<Vec<OnlineOutput>>,
    /// The earliest wall instant a wait under way wants to be looked at again.
    wake: Slot<Option<Instant>>,
    next_id: Slot<u64>,
}

impl Io {
    fn new(wall: WallClock) -> Io {
        let exec = policy_executor::Params::default();
        Io {
            wall,
            odoms: RefCell::default(),
            bumpers: RefCell::default(),
            ranges: RefCell::new(RangeBuffer::new(
                sonar::SONAR_COUNT,
                1.0 / exec.lockstep_sonar_rate_hz,
            )),
            answers: RefCell::default(),
            out: RefCell::default(),
            wake: Slot::new(None),
            next_id: Slot::new(0),
        }
    }

    fn take(&self, input: OnlineInput) {
        match input {
            OnlineInput::Odom(o) => {
                // A copy of the `/odom` queued last (the sim sends its period again every
                // 0.2 s while it waits, e.g. on a set-pose call) is not kept: the queue
                // stays short however long a wait lasts.
                let mut q = self.odoms.borrow_mut();
                if q.back().map(|b| b.header.stamp) != Some(o.header.stamp) {
                    q.push_back(*o);
                }
            }
            OnlineInput::Range(i, r) => {
                self.ranges
                    .borrow_mut()
                    .insert(i, r.header.stamp.to_nanos(), f64::from(r.range));
            }
            OnlineInput::Bumper(b) => self.bumpers.borrow_mut().push(b),
            OnlineInput::SetPose(a) => self.answers.borrow_mut().push(a),
        }
    }

    fn send(&self, o: OnlineOutput) {
        self.out.borrow_mut().push(o);
    }

    fn log(&self, line: Log) {
        self.send(OnlineOutput::Log(line));
    }

    fn now(&self) -> Instant {
        (self.wall)()
    }

    /// The id of the next set-pose request.
    fn new_id(&self) -> RequestId {
        let id = RequestId(self.next_id.get());
        self.next_id.set(id.0 + 1);
        id
    }

    /// Waits until `ready()` (true) or the wall clock's `deadline` (false). The core looks
    /// again after each input, and at the earliest deadline waited for.
    fn until<'a>(
        &'a self,
        deadline: Instant,
        mut ready: impl FnMut() -> bool + 'a,
    ) -> impl std::future::Future<Output = bool> + 'a {
        std::future::poll_fn(move |_| {
            if ready() {
                return Poll::Ready(true);
            }
            if self.now() >= deadline {
                return Poll::Ready(false);
            }
            let w = self.wake.get().map_or(deadline, |w| w.min(deadline));
            self.wake.set(Some(w));
            Poll::Pending
        })
    }
}

/// Frames of the learner's messages, as resolved.
#[derive(Clone, Debug)]
pub struct OnlineFrames {
    /// The sim's set-pose frame (`map`).
    pub map: String,
    /// Odometry's set-pose frame (`odom`; the two coincide, DESIGN.md).
    pub odom: String,
    /// The frame of `/cmd_vel_stamped` (the executor's: `base_link`).
    pub base: String,
    /// The `/odom` topic, for the line that says it went silent.
    pub odom_topic: String,
}

/// The learner's drive: what it keeps between the messages of its episodes.
struct Drive {
    io: Rc<Io>,
    /// The stamp of the last `/odom` read and not answered yet.
    unanswered: Slot<Option<Time>>,
    /// The newest stamp a command was sent for (a later `/odom` only is answered).
    answered_to: Slot<Option<Time>>,
    /// The command in force (v [m/s], ω [rad/s]): the last one sent.
    last_cmd: Slot<(f64, f64)>,
    /// The pose driven on: `/odom` fused with the ring on the known `arena`, as the
    /// executor localises.
    fusion: RefCell<RingFusion>,
    arena: gridmap::GridMap,
    /// Readings stamped before this [ns] are not matched (the last set-pose's).
    ranges_from_ns: Slot<i64>,
    /// The last `/odom` as odometry gave it.
    last_odom: Slot<Pose2>,
    sonar_late_told: Slot<bool>,
    frames: OnlineFrames,
}

/// A set-pose request for `pose` in `frame`, with an empty map.
pub fn set_pose_request(frame: &str, pose: Pose2) -> SetMapRequest {
    let mut req = SetMapRequest {
        initial_pose: PoseWithCovarianceStamped::default(),
        ..SetMapRequest::default()
    };
    req.initial_pose.header.frame_id = frame.to_owned();
    let p = &mut req.initial_pose.pose.pose;
    p.position.x = pose.x_m;
    p.position.y = pose.y_m;
    p.orientation = msgs::Quaternion::from_yaw(pose.yaw_rad);
    req
}

/// Why an online run could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum OnlineError {
    #[error(transparent)]
    Wire(#[from] WireError),
    #[error("no {topic} from the sim within {secs} s: is the sim running on this ROS_DOMAIN_ID?")]
    NoMap { topic: String, secs: u64 },
    #[error("{topic} is not a grid of square cells")]
    NotSquareCells { topic: String },
    #[error(
        "the sim's /map ({rows}×{cols}) is not the task's map (--map, {map_rows}×{map_cols}): start the sim with the same map"
    )]
    WrongMap {
        rows: usize,
        cols: usize,
        map_rows: usize,
        map_cols: usize,
    },
    #[error("{what} refused ({x_m:.3}, {y_m:.3}) yaw {yaw_rad:.3} (the node's log says why)")]
    Refused {
        what: &'static str,
        x_m: f64,
        y_m: f64,
        yaw_rad: f64,
    },
    #[error("no reply from {what} after {attempts} calls: are the sim and odometry running?")]
    NoReply { what: &'static str, attempts: u32 },
    #[error("no {topic} for {secs} s: did odometry or the sim stop?")]
    OdomSilent { topic: String, secs: u64 },
    #[error("the robot's cell {0} is not a state of the grid")]
    NotAState(Cell),
    /// The learner refused its configuration or its table.
    #[error(transparent)]
    Learner(#[from] crate::online::LearnerError),
    #[error("interrupted")]
    Interrupted,
    /// The learner's loop ended on an error of the DDS stack.
    #[error(transparent)]
    Loop(node_runtime::LoopError),
}

/// The sim's arena from its latched `/map`, waiting up to `timeout` [wall].
pub async fn arena_from_map(
    node: &mut NodeRuntimeCore,
    timeout: Duration,
) -> Result<gridmap::GridMap, OnlineError> {
    let map = node.subscription::<OccupancyGrid>("map", qos::transient_local(1))?;
    let shutdown = node.shutdown().clone();
    let msg = select! {
        m = map.recv().fuse() => m?,
        _ = FutureExt::fuse(smol::Timer::after(timeout)) => {
            return Err(OnlineError::NoMap { topic: map.topic().to_owned(), secs: timeout.as_secs() });
        }
        () = shutdown.wait().fuse() => return Err(OnlineError::Interrupted),
    };
    gridmap::ros::grid_of(&msg).ok_or_else(|| OnlineError::NotSquareCells {
        topic: map.topic().to_owned(),
    })
}

impl Drive {
    fn new(io: Rc<Io>, arena: gridmap::GridMap, frames: OnlineFrames) -> Drive {
        let exec = policy_executor::Params::default();
        Drive {
            io,
            unanswered: Slot::new(None),
            answered_to: Slot::new(None),
            last_cmd: Slot::new((0.0, 0.0)),
            fusion: RefCell::new(RingFusion::new(LocaliserConfig::of(&exec))),
            arena,
            ranges_from_ns: Slot::new(i64::MIN),
            last_odom: Slot::new(Pose2 {
                x_m: 0.0,
                y_m: 0.0,
                yaw_rad: 0.0,
            }),
            sonar_late_told: Slot::new(false),
            frames,
        }
    }

    fn stop(&self) {
        self.command(0.0, 0.0);
    }

    /// Sends (v [m/s], ω [rad/s]) on `/cmd_vel` (for whoever watches) and, stamped with the
    /// `/odom` read last if it is not answered yet, on `/cmd_vel_stamped`.
    fn command(&self, v_mps: f64, w_radps: f64) {
        self.io
            .send(OnlineOutput::CmdVel(Twist::planar(v_mps, w_radps)));
        self.last_cmd.set((v_mps, w_radps));
        if let Some(t) = self.unanswered.take() {
            self.answer(t, v_mps, w_radps);
        }
    }

    /// `/cmd_vel_stamped` stamped `t` (nothing for a period already answered: the sim's
    /// start hold sends its first period again until it is answered).
    fn answer(&self, t: Time, v_mps: f64, w_radps: f64) {
        if self.answered_to.get().is_some_and(|a| t <= a) {
            return;
        }
        self.answered_to.set(Some(t));
        let header = Header::new(t, self.frames.base.clone());
        self.io.send(OnlineOutput::Answer(TwistStamped {
            header,
            twist: Twist::planar(v_mps, w_radps),
        }));
    }

    /// Zero volts with empty integrators from the `/odom` read last on, for
    /// [`QUIET_BEFORE_SET_POSE_S`] of sim time: one zero command stamped that far ahead
    /// (the controller answers every period up to it on the zero in force, which goes
    /// stale). Returns once an `/odom` past it is read (not answered yet).
    async fn quiet(&self) -> Result<(), OnlineError> {
        self.io.send(OnlineOutput::CmdVel(Twist::planar(0.0, 0.0)));
        self.last_cmd.set((0.0, 0.0));
        if self.unanswered.get().is_none() {
            self.next_odom().await?;
        }
        let Some(from) = self.unanswered.take() else {
            unreachable!("an /odom was just read")
        };
        let until =
            Time::from_nanos(from.to_nanos() + (QUIET_BEFORE_SET_POSE_S * 1e9).round() as i64);
        self.answer(until, 0.0, 0.0);
        loop {
            self.next_odom().await?;
            match self.unanswered.get() {
                Some(t) if t > until => return Ok(()),
                // Answered by the controller on the command stamped `until`.
                _ => self.unanswered.set(None),
            }
        }
    }

    /// Calls `service` for `pose` (in `frame`): a [`SetPoseCall`], asked again until
    /// answered.
    async fn call(
        &self,
        service: SetPoseService,
        frame: &str,
        pose: Pose2,
    ) -> Result<(), OnlineError> {
        let io = &self.io;
        // Late answers to an earlier call's attempts are not this call's.
        io.answers.borrow_mut().clear();
        let (mut call, mut ask) = SetPoseCall::new(
            service,
            set_pose_request(frame, pose),
            pose,
            io.new_id(),
            io.now(),
        );
        loop {
            io.send(OnlineOutput::SetPose(Box::new(ask)));
            let c = &call;
            io.until(c.until(), || c.answered(&io.answers.borrow()).is_some())
                .await;
            let answered = call.answered(&io.answers.borrow());
            if let Some(r) = answered {
                io.answers.borrow_mut().clear();
                return r;
            }
            call.unanswered()?;
            ask = call.attempt(io.new_id(), io.now());
        }
    }

    async fn next_odom(&self) -> Result<(Pose2, f64), OnlineError> {
        self.next_odom_twist().await.map(|(p, t, _)| (p, t))
    }

    /// The next `/odom`: pose, stamp [s] and twist (v [m/s], ω [rad/s]).
    async fn next_odom_twist(&self) -> Result<(Pose2, f64, (f64, f64)), OnlineError> {
        // A period read and not answered (a loop that only waited) gets the command in force.
        if let Some(t) = self.unanswered.take() {
            let (v, w) = self.last_cmd.get();
            self.answer(t, v, w);
        }
        let io = &self.io;
        if !io
            .until(io.now() + ODOM_SILENT, || !io.odoms.borrow().is_empty())
            .await
        {
            return Err(OnlineError::OdomSilent {
                topic: self.frames.odom_topic.clone(),
                secs: ODOM_SILENT.as_secs(),
            });
        }
        let Some(m) = io.odoms.borrow_mut().pop_front() else {
            unreachable!("an /odom is waiting")
        };
        let p = &m.pose.pose;
        let stamp_s = m.header.stamp.to_nanos() as f64 * 1e-9;
        self.unanswered.set(Some(m.header.stamp));
        let tw = &m.twist.twist;
        let odom = Pose2 {
            x_m: p.position.x,
            y_m: p.position.y,
            yaw_rad: p.orientation.yaw(),
        };
        self.last_odom.set(odom);
        let pose = self.fuse(odom, m.header.stamp).await;
        Ok((pose, stamp_s, (tw.linear.x, tw.angular.z)))
    }

    /// The executor's lockstep order at the `/odom` stamped `t`: every ring reading stamped
    /// up to t (waiting for the whole latest firing at or before t, which the sim published
    /// before this period), oldest firing first, then the odometry; the fused pose.
    async fn fuse(&self, odom: Pose2, t: Time) -> Pose2 {
        let t_ns = t.to_nanos();
        let io = &self.io;
        let whole = io
            .until(io.now() + SONAR_WAIT, || {
                io.ranges.borrow().complete_for(t_ns)
            })
            .await;
        if !whole && !self.sonar_late_told.replace(true) {
            io.log(Log::Warn(format!(
                "the sonar ring's readings for sim time {:.3} s did not all come within {} s: going on without them (told once)",
                t.to_secs_f64(),
                SONAR_WAIT.as_secs()
            )));
        }
        let taken = io.ranges.borrow_mut().take_up_to(t_ns);
        let mut fusion = self.fusion.borrow_mut();
        for (i, stamp_ns, r) in taken {
            if stamp_ns >= self.ranges_from_ns.get() {
                fusion.on_range_at(&self.arena, i, r, stamp_ns as f64 * 1e-9);
            }
        }
        fusion.predict(odom, t.to_secs_f64())
    }

    /// After an arrival: zero commands until `/odom` shows the robot at rest, and the pose
    /// there (and whether it touched anything on the way). The motion layer's arrival fires
    /// within `position_tolerance_m` while the robot still rolls (its PI loop lags the
    /// braking reference by ~0.2 s); a next leg started at once turned in place while it
    /// rolled on 5–8 cm along the old heading — into the wall beyond a border cell, a graze
    /// of a legal move. At rest, the next leg's turn is a turn in place.
    async fn come_to_rest(&self, t0: f64) -> Result<(Pose2, bool), OnlineError> {
        loop {
            self.stop();
            let (p, t, (v, w)) = self.next_odom_twist().await?;
            if self.bumped() {
                return Ok((p, true));
            }
            if (v.abs() < AT_REST_MPS && w.abs() < 5.0 * AT_REST_MPS) || t - t0 > REST_TIMEOUT_S {
                return Ok((p, false));
            }
        }
    }

    /// True if a `/bumper` reading received says "in contact" (all of them are taken).
    fn bumped(&self) -> bool {
        let any = self.io.bumpers.borrow().iter().any(|&b| b);
        self.io.bumpers.borrow_mut().clear();
        any
    }

    /// Robot and estimate at rest at `pose`, the velocity controller at rest too
    /// ([`QUIET_BEFORE_SET_POSE_S`]); returns once `/odom` shows the pose.
    async fn place(&self, pose: Pose2) -> Result<Pose2, OnlineError> {
        self.stop();
        // The `/odom` after the quiet is left unanswered: the sim holds at its period and
        // applies the set-pose there.
        self.quiet().await?;
        self.call(SetPoseService::Sim, &self.frames.map, pose)
            .await?;
        self.call(SetPoseService::Odometry, &self.frames.odom, pose)
            .await?;
        // The estimate starts again at odometry's new pose; the old pose's echoes left out.
        let at = self.unanswered.get().map_or(0, Time::to_nanos);
        self.ranges_from_ns
            .set(at + (RANGES_AFTER_SET_POSE_S * 1e9).round() as i64);
        self.fusion.borrow_mut().restart();
        self.stop();
        loop {
            self.next_odom().await?;
            let p = self.last_odom.get();
            let yaw_err = policy_executor::sensing::wrap_rad(p.yaw_rad - pose.yaw_rad);
            if (p.x_m - pose.x_m).hypot(p.y_m - pose.y_m) < SETTLED_M
                && yaw_err.abs() < 10.0 * SETTLED_M
            {
                // Contacts from before the set-pose are not this episode's.
                self.bumped();
                return Ok(p);
            }
        }
    }

    /// Drives one leg to `target_m`; the pose at the end and how it ended.
    async fn drive(
        &self,
        motion: &mut MotionController,
        pose: Pose2,
        target_m: (f64, f64),
    ) -> Result<(Pose2, Leg), OnlineError> {
        motion.start_leg(pose, target_m, true);
        let mut start_s = None;
        loop {
            let (p, t) = self.next_odom().await?;
            let t0 = *start_s.get_or_insert(t);
            if self.bumped() {
                self.stop();
                return Ok((p, Leg::Contact));
            }
            let step = motion.step(p);
            if step.arrived {
                let (p, touched) = self.come_to_rest(t).await?;
                return Ok((
                    p,
                    if touched {
                        Leg::ArrivedTouching
                    } else {
                        Leg::Arrived
                    },
                ));
            }
            if t - t0 > LEG_TIMEOUT_S {
                self.stop();
                self.io.log(Log::Warn(format!(
                    "a leg to ({:.2}, {:.2}) took over {LEG_TIMEOUT_S} s of sim time: counted as blocked",
                    target_m.0, target_m.1
                )));
                return Ok((p, Leg::Contact));
            }
            self.command(step.v_mps, step.w_radps);
        }
    }

    /// One episode of the report's loop (Figures 4.5 / 4.14) on the robot: from the start's
    /// cell, greedy on Q; a completed move is backed up with its reward, a contact with
    /// [`crate::online::BUMP_REWARD`] and the robot is put back at the cell it left (as the
    /// model's blocked move leaves it).
    async fn episode(
        &self,
        learner: &mut OnlineLearner,
        motion: &mut MotionController,
        ep: EpisodeStart,
        counts: &mut MoveCounts,
    ) -> Result<EpisodeResult, OnlineError> {
        let arena = learner.arena().clone();
        let at = |c: Cell, yaw_rad: f64| {
            let (x_m, y_m) = arena.centre_of(c);
            Pose2 { x_m, y_m, yaw_rad }
        };
        let mut pose = self.place(at(ep.start, ep.yaw_rad)).await?;
        let mut cell = ep.start;
        let mut result = EpisodeResult {
            episode_return: 0.0,
            reached: false,
            moves: 0,
        };
        while result.moves < learner.step_max() {
            let Some(s) = learner.state(cell, ep.goal) else {
                return Err(OnlineError::NotAState(cell));
            };
            let a = learner.choose(s);
            let target = learner.target(cell, a);
            let (end, leg) = self.drive(motion, pose, arena.centre_of(target)).await?;
            counts.moves += 1;
            if leg == Leg::ArrivedTouching {
                // The move reached its cell; the robot rolled on into the wall beyond it
                // while braking. A motion error, not the move's outcome: the move is backed
                // up as arrived, and the robot put back at rest at the cell's centre.
                counts.bumps += 1;
                counts.grazes += 1;
                self.io.log(Log::Info(format!(
                    "graze: a legal move {cell} → {target} (goal {}) arrived, then touched while braking at ({:.3}, {:.3}) yaw {:.3}",
                    ep.goal, end.x_m, end.y_m, end.yaw_rad
                )));
            }
            if leg == Leg::Contact {
                counts.bumps += 1;
                let act = (target.m - cell.m, target.n - cell.n);
                if arena.contains(target) && arena.move_allowed(cell, act.0, act.1) {
                    counts.grazes += 1;
                    self.io.log(Log::Info(format!(
                        "graze: a legal move {cell} → {target} (goal {}) ended in a contact at ({:.3}, {:.3}) yaw {:.3}, leg started at ({:.3}, {:.3}) yaw {:.3}",
                        ep.goal, end.x_m, end.y_m, end.yaw_rad, pose.x_m, pose.y_m, pose.yaw_rad
                    )));
                }
                result.episode_return += learner.learn_bump(s, a, cell, ep.goal);
                pose = self.place(at(cell, end.yaw_rad)).await?;
                continue;
            }
            result.moves += 1;
            // The cell the robot is in by odometry: usually the target.
            let reached = arena.cell_at(end.x_m, end.y_m).unwrap_or(target);
            let (r, done) = learner.learn_move(s, a, cell, reached, ep.goal);
            result.episode_return += r;
            pose = end;
            cell = reached;
            if leg == Leg::ArrivedTouching && !done {
                pose = self.place(at(cell, end.yaw_rad)).await?;
            }
            if done {
                result.reached = true;
                break;
            }
        }
        self.stop();
        Ok(result)
    }
}

/// The executor's motion controller with the executor's default gains and limits (the
/// same motion an executed action gets; `params/policy_executor.yaml` keeps the defaults).
pub fn executor_motion() -> MotionController {
    let p = policy_executor::Params::default();
    MotionController::new(MotionConfig {
        max_linear_mps: p.max_linear_mps,
        max_angular_radps: p.max_angular_radps,
        heading_gain_per_s: p.heading_gain_per_s,
        heading_tolerance_rad: p.heading_tolerance_rad,
        position_tolerance_m: p.position_tolerance_m,
        deceleration_mps2: p.deceleration_mps2,
    })
}

/// Wall seconds since `t`.
pub fn since_s(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// What `train --online` was asked for.
#[derive(Clone, Debug)]
pub struct OnlineRun {
    pub task: grid_policy::Task,
    /// Task 2: the goal, and the map the policy is for (the sim's `/map` must be it).
    pub goal: Option<Cell>,
    pub expected_map: Option<gridmap::GridMap>,
    /// `None`: until converged (at most [`MAX_EPISODES_UNTIL_CONVERGED`]).
    pub episodes: Option<u64>,
    pub until_converged: bool,
    pub gamma: f64,
    pub step_max: Option<u64>,
    pub seed: u64,
    pub init: Option<grid_policy::Policy>,
    /// The update's step size (`--alpha` a constant, else α = 1/n(s,a)).
    pub step_size: crate::online::StepSize,
    /// `--planning N`: Dyna-Q planning updates after each move (0: none).
    pub planning: u32,
}

/// The episode budget of a run without `--episodes`.
pub const MAX_EPISODES_UNTIL_CONVERGED: u64 = 20_000;

/// What an online run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OnlineSummary {
    pub episodes: u64,
    pub counts: MoveCounts,
    pub wall_time_s: f64,
    /// (episodes, moves, wall seconds) when the greedy policy first passed the arena check
    /// ([`crate::convergence`]: every start × goal pair reached on the sim's arena).
    pub converged_at: Option<(u64, u64, f64)>,
    /// Success over the last 100 episodes.
    pub success_rate: f64,
    /// Not converged: the first start × goal pair on which the greedy policy still fails.
    pub not_converged: Option<String>,
}

/// An online run set up on the graph: the arena read from the sim, the wires made.
pub struct OnlineSession {
    learner: OnlineLearner,
    wires: OnlineWires,
    frames: OnlineFrames,
    run: OnlineRun,
}

/// Reads the sim's arena, checks it against the task and makes the learner and its wires.
pub fn prepare(node: &mut NodeRuntimeCore, run: OnlineRun) -> Result<OnlineSession, OnlineError> {
    let arena = smol::block_on(arena_from_map(node, Duration::from_secs(60)))?;
    if let Some(m) = &run.expected_map
        && m.identity() != arena.identity()
    {
        return Err(OnlineError::WrongMap {
            rows: arena.rows(),
            cols: arena.cols(),
            map_rows: m.rows(),
            map_cols: m.cols(),
        });
    }
    let step_max = run
        .step_max
        .unwrap_or(4 * arena.rows().max(arena.cols()) as u64);
    let cfg = crate::online::OnlineConfig {
        task: run.task,
        goal: run.goal,
        arena,
        gamma: run.gamma,
        step_max,
        seed: run.seed,
        step_size: run.step_size,
        planning: run.planning,
    };
    let learner = OnlineLearner::new(cfg, run.init.as_ref()).map_err(OnlineError::Learner)?;
    let wires = OnlineWires::new(node)?;
    let frames = OnlineFrames {
        map: node.frame("map"),
        odom: node.frame("odom"),
        base: node.frame("base_link"),
        odom_topic: wires.odom.topic().to_owned(),
    };
    Ok(OnlineSession {
        learner,
        wires,
        frames,
        run,
    })
}

/// The learner's episodes, start to end: the report's loop, one episode after the other,
/// until the budget or convergence; the policy and the figures. A coroutine over the
/// core's inputs ([`Io`]): it waits where the episode waits for the robot (the next
/// `/odom`, the ring's firing, a set-pose answer), and [`OnlineNode`] runs it on.
async fn learn(
    drive: Drive,
    mut learner: OnlineLearner,
    run: OnlineRun,
) -> Result<(grid_policy::Policy, OnlineSummary), OnlineError> {
    let mut motion = executor_motion();
    let started = drive.io.now();
    let mut summary = OnlineSummary::default();
    let mut window = std::collections::VecDeque::with_capacity(100);
    let budget = run.episodes.unwrap_or(MAX_EPISODES_UNTIL_CONVERGED);
    let stop_at_convergence = run.until_converged || run.episodes.is_none();
    let mut failing = learner.arena_check().failure.map(|f| f.pair());
    for ep_index in 0..budget {
        let ep = learner.draw_episode_at(failing);
        let r = drive
            .episode(&mut learner, &mut motion, ep, &mut summary.counts)
            .await?;
        summary.episodes = ep_index + 1;
        if window.len() == 100 {
            window.pop_front();
        }
        window.push_back(r.reached);
        summary.success_rate = window.iter().filter(|&&b| b).count() as f64 / window.len() as f64;
        drive.io.send(OnlineOutput::Progress {
            episode: ep_index,
            episode_return: r.episode_return,
            success_rate: summary.success_rate,
        });
        // The arena check after every episode (a few thousand grid steps even on
        // 10 × 10), so the figures say the very episode it converged at.
        let check = learner.arena_check();
        failing = check.failure.as_ref().map(|f| f.pair());
        if (ep_index + 1) % LOG_EVERY == 0 {
            let c = &summary.counts;
            drive.io.log(Log::Info(format!(
                    "episode {}: {} moves so far ({} ended in a contact: {} off the arena or into an obstacle, {} grazes of a legal move), last-100 success {:.0} %, {:.1} s; arena check: {}",
                    ep_index + 1,
                    c.moves,
                    c.bumps,
                    c.bumps - c.grazes,
                    c.grazes,
                    100.0 * summary.success_rate,
                    drive.io.now().duration_since(started).as_secs_f64(),
                    check.failure.as_ref().map_or_else(
                        || format!("all {} pairs pass", check.pairs),
                        |f| format!("fails {f}")
                    ),
                )));
        }
        if summary.converged_at.is_none() {
            match check.failure {
                None => {
                    let at = (
                        ep_index + 1,
                        summary.counts.moves,
                        drive.io.now().duration_since(started).as_secs_f64(),
                    );
                    summary.converged_at = Some(at);
                    summary.not_converged = None;
                    drive.io.log(Log::Info(format!(
                            "converged: the greedy policy reaches the goal on the arena for all {} start × goal pairs after {} episodes, {} moves, {:.1} s",
                            check.pairs, at.0, at.1, at.2
                        )));
                    if stop_at_convergence {
                        break;
                    }
                }
                Some(f) => summary.not_converged = Some(f.to_string()),
            }
        }
    }
    drive.stop();
    summary.wall_time_s = drive.io.now().duration_since(started).as_secs_f64();
    // What the file holds is judged, not a table seen earlier in the run (α = 1
    // updates after a first convergence can undo it).
    summary.not_converged = learner.arena_check().failure.map(|f| f.to_string());
    let stats = grid_policy::TrainingStats {
        method: match run.planning {
            0 => format!("q-learning {}", run.step_size.describe()),
            n => {
                format!("dyna-q, {n} expected planning updates per move, aliased positions pooled")
            }
        },
        // The report's greedy loop and rewards; with planning, learnt through a
        // model of the moves as well.
        mode: match run.planning {
            0 => "seed-faithful-online",
            _ => "dyna-q-online",
        }
        .into(),
        episodes: summary.episodes,
        q_updates: summary.counts.moves,
        seed: run.seed,
        wall_time_s: summary.wall_time_s,
        converged: summary.not_converged.is_none(),
        success_rate: summary.success_rate,
    };
    let policy = learner.policy(stats).map_err(OnlineError::Learner)?;
    Ok((policy, summary))
}

/// What an online run gives: the policy and the figures.
type Learnt = (grid_policy::Policy, OnlineSummary);

/// The episodes' coroutine ([`learn`]) under way.
type Run = Pin<Box<dyn std::future::Future<Output = Result<Learnt, OnlineError>>>>;

/// The online learner of tasks 1 and 2 as a [`NodeCore`]: its inputs (`/odom`, the ring,
/// `/bumper`, the set-pose answers) go to the episodes' coroutine ([`learn`]), which it
/// runs on after each input and at the wall-clock instant its wait asks for (an `/odom`
/// silent for 20 s, a firing incomplete for 20 s, a set-pose asked again after 2 s); its
/// outputs are the coroutine's (commands, answers, requests, progress, log lines). The
/// core is finished when the run is: [`OnlineNode::into_result`].
pub struct OnlineNode {
    io: Rc<Io>,
    run: Option<Run>,
    /// How the run ended.
    ended: Option<Result<Learnt, OnlineError>>,
}

impl OnlineNode {
    /// The run of `learner` as `run` asks (its budget, its stop at convergence), its
    /// messages in `frames`, its waits on `wall`.
    pub fn new(
        learner: OnlineLearner,
        run: OnlineRun,
        frames: OnlineFrames,
        wall: WallClock,
    ) -> OnlineNode {
        let io = Rc::new(Io::new(wall));
        let drive = Drive::new(Rc::clone(&io), learner.arena().clone(), frames);
        OnlineNode {
            io,
            run: Some(Box::pin(learn(drive, learner, run))),
            ended: None,
        }
    }

    /// How the run ended: the policy and the figures, or why it could not go on (`None`
    /// if it was stopped first).
    pub fn into_result(self) -> Option<Result<Learnt, OnlineError>> {
        self.ended
    }

    /// Runs the coroutine on as far as its inputs allow; its outputs so far (also those
    /// of a run that just failed: its last log lines go out before the loop ends).
    fn go_on(&mut self) -> Vec<OnlineOutput> {
        self.io.wake.set(None);
        if let Some(run) = self.run.as_mut() {
            let mut cx = Context::from_waker(Waker::noop());
            if let Poll::Ready(r) = run.as_mut().poll(&mut cx) {
                self.run = None;
                self.ended = Some(r);
            }
        }
        std::mem::take(&mut *self.io.out.borrow_mut())
    }
}

/// The run's failures are its result ([`OnlineNode::into_result`]), not the loop's.
impl NodeCore for OnlineNode {
    type Input = OnlineInput;
    type Output = OnlineOutput;
    type Error = std::convert::Infallible;

    fn start(&mut self, _now: Time) -> Result<Vec<OnlineOutput>, Self::Error> {
        Ok(self.go_on())
    }

    fn on(&mut self, input: OnlineInput, _now: Time) -> Result<Vec<OnlineOutput>, Self::Error> {
        self.io.take(input);
        Ok(self.go_on())
    }

    fn wake(&self) -> Option<Wake> {
        self.io.wake.get().map(Wake::Wall)
    }

    fn on_wake(&mut self, _now: Time) -> Result<Vec<OnlineOutput>, Self::Error> {
        Ok(self.go_on())
    }

    /// The robot is left standing.
    fn stop(&mut self, _now: Time) -> Vec<OnlineOutput> {
        vec![OnlineOutput::CmdVel(Twist::planar(0.0, 0.0))]
    }

    fn finished(&self) -> bool {
        self.run.is_none()
    }
}

/// How often the set-pose responses are looked for [wall].
const SET_POSE_POLL: Duration = Duration::from_millis(5);

impl OnlineSession {
    /// Learns until the episode budget or convergence on `node`'s loop ([`OnlineNode`]);
    /// returns the policy (the offline trainer's file format) and the run's figures.
    /// `progress` gets `(episode, return, success_rate, 0)` after every episode
    /// (seed-faithful: no ε).
    pub fn run(
        self,
        node: &NodeRuntimeCore,
        progress: &mut dyn FnMut(u64, f64, f64, f64),
    ) -> Result<(grid_policy::Policy, OnlineSummary), OnlineError> {
        let OnlineSession {
            learner,
            wires,
            frames,
            run,
        } = self;
        let mut core = OnlineNode::new(learner, run, frames, node_runtime::system_wall_clock());
        let mut wiring = CoreLoop::new(node);
        // A period's `/bumper` is published before its wheel states: read before its `/odom`.
        wiring
            .input_first(&wires.bumper, |b| OnlineInput::Bumper(b.data))
            .input(&wires.odom, |o| OnlineInput::Odom(Box::new(o)));
        for (i, r) in wires.ranges.iter().enumerate() {
            wiring.input(r, move |m| OnlineInput::Range(i, m));
        }
        wiring
            .client(
                &wires.sim_set_pose,
                |id, response| {
                    OnlineInput::SetPose(SetPoseAnswer {
                        service: SetPoseService::Sim,
                        id,
                        response,
                    })
                },
                |o: &OnlineOutput| o.set_pose_to(SetPoseService::Sim),
                SET_POSE_POLL,
            )
            .client(
                &wires.odom_set_pose,
                |id, response| {
                    OnlineInput::SetPose(SetPoseAnswer {
                        service: SetPoseService::Odometry,
                        id,
                        response,
                    })
                },
                |o: &OnlineOutput| o.set_pose_to(SetPoseService::Odometry),
                SET_POSE_POLL,
            );
        smol::block_on(wiring.run(&mut core, |o| match o {
            OnlineOutput::CmdVel(t) => wires.cmd_vel.publish(t),
            OnlineOutput::Answer(a) => wires.cmd_vel_stamped.publish(a),
            OnlineOutput::Progress {
                episode,
                episode_return,
                success_rate,
            } => {
                progress(episode, episode_return, success_rate, 0.0);
                Ok(())
            }
            // Sent by the clients' wiring, logged by the loop.
            OnlineOutput::SetPose(..) | OnlineOutput::Log(_) => Ok(()),
        }))
        .map_err(OnlineError::Loop)?;
        core.into_result().unwrap_or(Err(OnlineError::Interrupted))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use node_runtime::TestWall;

    const MS: i64 = 1_000_000;

    /// A task-1 run on the empty 3 × 3 arena of 0.5 m cells, seed 1, waits on `wall`.
    fn core(wall: &TestWall) -> OnlineNode {
        let arena = gridmap::GridMap::empty(3, 3, 0.5);
        let cfg = crate::online::OnlineConfig {
            task: grid_policy::Task::Task1,
            arena: arena.clone(),
            goal: None,
            gamma: 0.9,
            step_max: 12,
            seed: 1,
            step_size: crate::online::StepSize::SampleAverage,
            planning: 0,
        };
        let learner = OnlineLearner::new(cfg, None).expect("a learner");
        let run = OnlineRun {
            task: grid_policy::Task::Task1,
            goal: None,
            expected_map: None,
            episodes: Some(1),
            until_converged: false,
            gamma: 0.9,
            step_max: Some(12),
            seed: 1,
            init: None,
            step_size: crate::online::StepSize::SampleAverage,
            planning: 0,
        };
        let frames = OnlineFrames {
            map: "map".into(),
            odom: "odom".into(),
            base: "base_link".into(),
            odom_topic: "/odom".into(),
        };
        OnlineNode::new(learner, run, frames, wall.clock())
    }

    fn odom(t_ns: i64) -> OnlineInput {
        OnlineInput::Odom(Box::new(Odometry {
            header: Header::new(Time::from_nanos(t_ns), "odom"),
            child_frame_id: "base_link".into(),
            ..Odometry::default()
        }))
    }

    fn firing(c: &mut OnlineNode, stamp_ns: i64) {
        for i in 0..sonar::SONAR_COUNT {
            let r = Range {
                header: Header::new(Time::from_nanos(stamp_ns), format!("sonar_{i:02}")),
                range: 3.0,
                max_range: 5.0,
                ..Range::default()
            };
            c.on(OnlineInput::Range(i, r), Time::default())
                .expect("a range");
        }
    }

    fn requests(out: &[OnlineOutput]) -> Vec<(SetPoseService, RequestId)> {
        out.iter()
            .filter_map(|o| match o {
                OnlineOutput::SetPose(a) => Some((a.service, a.id)),
                _ => None,
            })
            .collect()
    }

    fn answer(service: SetPoseService, id: u64, success: bool) -> OnlineInput {
        OnlineInput::SetPose(SetPoseAnswer {
            service,
            id: RequestId(id),
            response: SetMapResponse { success },
        })
    }

    #[test]
    fn an_odom_silent_for_twenty_seconds_of_wall_time_ends_the_run_with_the_reason() {
        let wall = TestWall::new();
        let mut c = core(&wall);
        let out = c.start(Time::default()).expect("start");
        assert!(out.contains(&OnlineOutput::CmdVel(Twist::planar(0.0, 0.0))));
        assert_eq!(c.wake(), Some(Wake::Wall(wall.now() + ODOM_SILENT)));
        wall.pass(ODOM_SILENT - Duration::from_millis(1));
        assert!(c.on_wake(Time::default()).expect("not yet").is_empty());
        wall.pass(Duration::from_millis(1));
        let out = c.on_wake(Time::default()).expect("the run's end");
        assert!(out.is_empty(), "{out:?}");
        assert!(c.finished(), "a failed run is over");
        let e = ended_with(c);
        assert_eq!(
            e.to_string(),
            "no /odom for 20 s: did odometry or the sim stop?"
        );
    }

    #[test]
    fn a_set_pose_is_asked_again_with_a_new_id_an_earlier_attempts_answer_will_do_a_refusal_ends() {
        let wall = TestWall::new();
        let mut c = core(&wall);
        c.start(Time::default()).expect("start");
        // The quiet: the first period is answered by a zero stamped 1 s ahead.
        let out = c.on(odom(10 * MS), Time::default()).expect("odom");
        let stamped: Vec<i64> = out
            .iter()
            .filter_map(|o| match o {
                OnlineOutput::Answer(a) => Some(a.header.stamp.to_nanos()),
                _ => None,
            })
            .collect();
        assert_eq!(stamped, vec![1010 * MS]);
        // A period past it, its firing whole: the sim's set-pose is asked for.
        firing(&mut c, 1000 * MS);
        let out = c.on(odom(1020 * MS), Time::default()).expect("odom");
        assert_eq!(requests(&out), vec![(SetPoseService::Sim, RequestId(0))]);
        assert!(
            !out.iter().any(|o| matches!(o, OnlineOutput::Answer(_))),
            "the period of the set-pose stays unanswered: {out:?}"
        );
        assert_eq!(c.wake(), Some(Wake::Wall(wall.now() + CALL_RETRY)));
        wall.pass(CALL_RETRY);
        let out = c.on_wake(Time::default()).expect("retry");
        assert_eq!(requests(&out), vec![(SetPoseService::Sim, RequestId(1))]);
        // An answer of another service, or of no attempt of this call, is not this call's.
        let out = c
            .on(answer(SetPoseService::Odometry, 1, true), Time::default())
            .expect("not this call's");
        assert!(requests(&out).is_empty());
        let out = c
            .on(answer(SetPoseService::Sim, 0, true), Time::default())
            .expect("the first attempt's answer");
        assert_eq!(
            requests(&out),
            vec![(SetPoseService::Odometry, RequestId(2))]
        );
        c.on(answer(SetPoseService::Odometry, 2, false), Time::default())
            .expect("the run's end");
        assert!(c.finished(), "a failed run is over");
        let e = ended_with(c);
        let line = e.to_string();
        assert!(
            line.starts_with("/odometry/set_pose refused (")
                && line.ends_with("(the node's log says why)"),
            "{line}"
        );
        assert!(
            matches!(
                e,
                OnlineError::Refused {
                    what: "/odometry/set_pose",
                    ..
                }
            ),
            "{e:?}"
        );
    }

    /// The error a run ended with.
    fn ended_with(c: OnlineNode) -> OnlineError {
        match c.into_result() {
            Some(Err(e)) => e,
            Some(Ok(_)) => panic!("the run gave a policy"),
            None => panic!("the run has not ended"),
        }
    }
}
