//! The navigation node set in one process, on sim time: the `sim` (`SimNode`), `sonar`,
//! `odometry`, `velocity_controller` and `policy_executor` cores, and goal_sender's measurements, called
//! in the order the lockstep chain of the DDS processes imposes. Each node's parameters
//! come from the command line its process would get ([`NodeRun`], read by the runtime's own
//! [`node_runtime::configure`]), so the two runs start from the same values.
//!
//! One control period of the DDS chain, and here (the DDS nodes wait for each other so that
//! this order holds whatever the machine does):
//! 1. the sim steps its physics to the period's end t; a sonar firing on the way goes to
//!    the sonar driver, whose 16 ranges (stamped with the firing time) wait in the
//!    executor's buffer;
//! 2. at t the sim sends `/bumper`, `/wheel_states` and `/ground_truth/odom` (goal_sender
//!    measures on the truth and the bumper); odometry turns the wheel states into `/odom`
//!    stamped t, which reaches the controller and the executor;
//! 3. the executor decides at t (the node's own core, [`LockstepNode`]): the ranges stamped
//!    ≤ t, the bumper, a goal if it is idle and the client has one (goal_sender sends the
//!    next goal once a goal has ended, and the executor waits for it at this point of its
//!    next decision: here the core's goal source asks the client, [`Relay`]), the 50 ms
//!    check, `on_odom`; its answer stamped t goes to the controller;
//! 4. the controller answers `/odom` t on that command (its core's
//!    `velocity_controller::lockstep::CmdLockstep`), and the sim
//!    applies the answer due (its core's `LockstepQueue`) before it steps on.
//!
//! Not modelled: an actuation delay (`lockstep_delay_periods` > 0, refused: the DDS sim then
//! publishes d more periods before it waits, and goal_sender measures a goal's end there);
//! the wall-clock limits of goal_sender and of the nodes' waits (in an `executor_eval` run
//! the executor's `goal_timeout_s` on sim time always ends a goal first); and goal_sender's
//! latched status reader keeping only the newest status, which on a stalled machine could
//! miss a `recovering` that [`GoalClient`] counts.

use std::collections::VecDeque;
use std::time::Duration;

use gridmap::GridMap;
use msgs::{
    Float64MultiArray, Header, JointState, Odometry, Point, Pose, PoseStamped, Quaternion, Time,
};
use node_runtime::{NodeCore, NodeParams, TestWall, Wake, configure};
use policy_executor::Executor;
use policy_executor::lockstep_node::{
    At, GoalStep, Goals, LockstepInput, LockstepNode, LockstepOutput, LockstepTopics, NoOutput,
    Step as GoalsStep, Waits,
};
use policy_executor::node::Output as ExecOutput;
use policy_executor::report::{GoalResult, GoalStart, StatusEvent, Track};
use sim::World;
use sim::node_core::{Input as SimInput, Output as SimOutput, SimNode};
use velocity_controller::ControlTrigger;
use velocity_controller::node::{Input as CtrlInput, Output as CtrlOutput, VelNode};

use crate::nav::NodeRun;

/// Why an in-process run could not be made or could not go on.
#[derive(Debug, thiserror::Error)]
pub enum InProcError {
    #[error("no {0} in the node set")]
    MissingNode(&'static str),
    #[error("{node}: {reason}")]
    Node { node: &'static str, reason: String },
    #[error("{0}: the in-process runner runs the lockstep chain only (set lockstep)")]
    NotLockstep(&'static str),
    #[error("sim: lockstep_delay_periods {0}: the in-process runner runs strict lockstep only (0)")]
    Delay(u32),
    #[error("odometry at {time_s:.3} s (sim): {reason}")]
    Odometry { time_s: f64, reason: String },
    #[error("no /motor_cmd answers the period of {time_s:.3} s")]
    NoAnswer { time_s: f64 },
    #[error("interrupted")]
    Interrupted,
}

impl InProcError {
    /// True for an error of the set-up (a node's parameters or policy), the same on every
    /// case; false for one of the run.
    pub fn is_setup(&self) -> bool {
        matches!(
            self,
            InProcError::MissingNode(_)
                | InProcError::Node { .. }
                | InProcError::NotLockstep(_)
                | InProcError::Delay(_)
        )
    }
}

/// What a case gave: goal_sender's results, and what it measured over the whole run.
#[derive(Debug)]
pub struct CaseRun {
    pub results: Vec<GoalResult>,
    /// Ground truth over the run (path for the plot, collisions and where).
    pub track: Track,
    /// Sim time at the end [s].
    pub sim_time_s: f64,
    /// Control periods run.
    pub periods: u64,
}

/// The parameters node `node` gets from its command line in `nodes`, and its
/// `frame_prefix`.
fn configured<P: NodeParams>(
    nodes: &[NodeRun],
    node: &'static str,
) -> Result<(P, String), InProcError> {
    let run = nodes
        .iter()
        .find(|n| n.node == node)
        .ok_or(InProcError::MissingNode(node))?;
    let (_, _, _, table, p) =
        configure::<P>(node, run.argv.clone()).map_err(|e| node_err(node, e))?;
    let prefix = table.frame_prefix().map_err(|e| node_err(node, e))?;
    Ok((p, prefix))
}

/// The parameters node `node` gets from its command line in `nodes`.
fn params_of<P: NodeParams>(nodes: &[NodeRun], node: &'static str) -> Result<P, InProcError> {
    configured(nodes, node).map(|(p, _)| p)
}

fn node_err(node: &'static str, reason: impl std::fmt::Display) -> InProcError {
    InProcError::Node {
        node,
        reason: reason.to_string(),
    }
}

/// The goal side of a run, told what goal_sender would see: the ground truth and the
/// bumper of each period, and the executor's outputs (its statuses); asked for goals where
/// the executor takes them.
pub trait Client {
    /// `/ground_truth/odom` and `/bumper` of the period ending at `t_s` [s sim].
    fn on_period(&mut self, t_s: f64, truth: &Odometry, bumper: bool);
    /// One `/executor/status` (its text), in the order they come.
    fn on_status(&mut self, status: &str);
    /// At step 3 of a decision at `now_s`: the next goal to send, if any (asked again
    /// until `None`; an executor that is idle waits here for it).
    fn next_goal(&mut self, now_s: f64) -> Option<(f64, f64)>;
    /// True when the run is over (asked after the goals, before the decision).
    fn finished(&self) -> bool;
}

/// After [`Chain::period`]: the chain goes on, or the client is finished (the period
/// was not answered).
#[derive(Debug, PartialEq, Eq)]
pub enum Step {
    Running,
    Finished,
}

/// The five loop nodes' cores, joined as the lockstep chain joins their processes.
pub struct Chain {
    /// The sim node's core, in lockstep on a wall clock that stands still
    /// ([`SimNode::in_process`]).
    pub sim: SimNode,
    sonar: sonar::node::SonarNode,
    odom: odometry::node::OdomNode,
    ctrl: VelNode,
    /// The executor node's lockstep core, its goals from the client ([`Relay`]), on a wall
    /// clock that moves only past a wait for an input that will not come.
    exec: LockstepNode<Relay>,
    wall: TestWall,
    /// Control periods run.
    pub periods: u64,
}

/// What the in-process client gives the executor's core at step 3 of a decision.
#[derive(Clone, Debug)]
pub enum RelayIn {
    /// A goal.
    Goal(PoseStamped),
    /// No more goals at this decision; whether the run is over.
    Done { finished: bool },
}

/// The executor core's goal source in process: at step 3 of a decision it waits (the
/// chain's wall clock stands still) until the chain has asked the client for its goals
/// and said it is done, as the node's waits for `/goal_pose` while goal_sender answers.
#[derive(Debug, Default)]
pub struct Relay {
    queued: VecDeque<PoseStamped>,
    done: Option<bool>,
}

/// Longer than any wait of the chain: a decision at step 3 waits for the client, not for
/// the clock (which stands still).
const RELAY_WAIT: Duration = Duration::from_secs(3600);

impl Goals for Relay {
    type Input = RelayIn;
    type Output = NoOutput;
    type Error = std::convert::Infallible;

    fn on_input(&mut self, input: RelayIn) {
        match input {
            RelayIn::Goal(g) => self.queued.push_back(g),
            RelayIn::Done { finished } => self.done = Some(finished),
        }
    }

    fn at_decision(&mut self, mut at: At<'_, NoOutput>) -> Result<GoalStep, Self::Error> {
        while let Some(g) = self.queued.pop_front() {
            at.goal(&g);
        }
        Ok(match self.done.take() {
            Some(true) => GoalStep::Go(GoalsStep::Stop),
            Some(false) => GoalStep::Go(GoalsStep::Decide),
            None => GoalStep::WaitUntil(at.wall + RELAY_WAIT),
        })
    }
}

impl Chain {
    /// The chain of the nodes' parameters, the sim on `world` (made from `sim_p`) and the
    /// executor `exec` (made from `exec_p`). Every node must be in lockstep.
    pub fn new(
        world: World,
        sonar_p: sonar::Params,
        odom_p: odometry::Params,
        ctrl_p: velocity_controller::Params,
        exec_p: &policy_executor::Params,
        exec: Executor,
    ) -> Result<Chain, InProcError> {
        let sim_p = world.params();
        if !sim_p.lockstep {
            return Err(InProcError::NotLockstep("sim"));
        }
        if sim_p.lockstep_delay_periods != 0 {
            // With a delay the DDS sim publishes d more periods before it waits, and
            // goal_sender measures a goal's end there: not modelled here.
            return Err(InProcError::Delay(sim_p.lockstep_delay_periods));
        }
        if ctrl_p.control_trigger != ControlTrigger::Lockstep {
            return Err(InProcError::NotLockstep("velocity_controller"));
        }
        if !exec_p.lockstep {
            return Err(InProcError::NotLockstep("policy_executor"));
        }
        let map_frame = exec_p.map_frame_id.clone();
        let wall = TestWall::new();
        let exec = LockstepNode::new(
            exec,
            Relay::default(),
            exec_p.lockstep_sonar_rate_hz,
            Waits::of(exec_p),
            &map_frame,
            LockstepTopics {
                odom: "/odom".into(),
                bumper: "/bumper".into(),
            },
            wall.clock(),
        );
        Ok(Chain {
            sim: SimNode::in_process(world, map_frame.clone()),
            sonar: sonar::node::SonarNode::new(sonar_p).map_err(|e| node_err("sonar", e))?,
            // No frame prefix: it only names the frame a `~/set_pose` call must give, and
            // nothing calls that here.
            odom: odometry::node::OdomNode::new(odom_p, "").map_err(|e| node_err("odometry", e))?,
            ctrl: VelNode::new(ctrl_p, "/cmd_vel")
                .map_err(|e| node_err("velocity_controller", e))?,
            exec,
            wall,
            periods: 0,
        })
    }

    /// The executor (its pose, its sensed map).
    pub fn exec(&self) -> &Executor {
        self.exec.exec()
    }

    /// The chain of the loop nodes in `nodes` ([`crate::nav::NavRun::loop_nodes`]), each
    /// with the parameters its command line gives (the sim's map from its `map_file`).
    pub fn from_nodes(nodes: &[NodeRun]) -> Result<Chain, InProcError> {
        let sim_p: sim::Params = params_of(nodes, "sim")?;
        let (exec_p, prefix) = configured::<policy_executor::Params>(nodes, "policy_executor")?;
        let world = World::from_params(sim_p).map_err(|e| node_err("sim", e))?;
        let loaded = policy_executor::load(&exec_p).map_err(|e| node_err("policy_executor", e))?;
        // As the node: goals come in the prefixed map frame (goal_sender sends `map`).
        let exec = Executor::new(exec_p.clone(), Ok(loaded)).with_frame_prefix(&prefix);
        Chain::new(
            world,
            params_of(nodes, "sonar")?,
            params_of(nodes, "odometry")?,
            params_of(nodes, "velocity_controller")?,
            &exec_p,
            exec,
        )
    }

    /// One control period: the physics to its end t, the messages at t, the executor's
    /// decision at t (goals from `client`), the controller's answer applied.
    pub fn period(&mut self, client: &mut dyn Client) -> Result<Step, InProcError> {
        if self.sim.waits_for_answer() {
            return Err(InProcError::NoAnswer {
                time_s: self.sim.world().time_s(),
            });
        }
        // The sim's core steps once per wake; it publishes the period at its last step
        // and then waits for the answer.
        let (mut bumper, mut wheels) = (None, None);
        while wheels.is_none() {
            // The sim runs on its own time: the node clock's `now` it is given is not read.
            let before = Time::from_nanos(self.sim.world().time_ns());
            let outs = self.sim.on_wake(before).map_err(|e| node_err("sim", e))?;
            let now = Time::from_nanos(self.sim.world().time_ns());
            for o in outs {
                match o {
                    SimOutput::Echo(echo) => self.sonar_fired(echo, now),
                    SimOutput::Bumper(b) => bumper = Some(b.data),
                    SimOutput::WheelStates(w) => wheels = Some(w),
                    // goal_sender measures on the truth at the period (below); the sim's
                    // warnings (a refused command) are its own: it goes on.
                    _ => {}
                }
            }
        }
        let (Some(wheels), Some(bumper)) = (wheels, bumper) else {
            unreachable!("the sim sends /bumper with every /wheel_states")
        };
        let now = wheels.header.stamp;
        self.periods += 1;
        let t_s = now.to_secs_f64();
        client.on_period(t_s, &sim::ground_truth_msg(self.sim.world()), bumper);
        let o = self.odometry(wheels, now)?;
        self.controller(CtrlInput::Odom(Box::new(o.clone())), now)?;
        // The period's `/bumper` is in before its `/odom`, as the node's wiring takes it.
        let mut outs = self.executor(LockstepInput::Bumper(bumper), now);
        outs.extend(self.executor(LockstepInput::Odom(Box::new(o)), now));
        // A wait for an input that will not come (a firing the sonar refused) ends at its
        // limit, as over DDS: the clock is moved there.
        while !self.exec.waits_for_goals()
            && let Some(Wake::Wall(until)) = self.exec.wake()
        {
            self.wall
                .pass(until.saturating_duration_since(self.wall.now()));
            let more = self.exec.on_wake(now);
            outs.extend(more.unwrap_or_else(|e| match e {}));
        }
        let mut answer = shown(client, outs);
        if self.exec.waits_for_goals() {
            while let Some(goal) = client.next_goal(t_s) {
                let out = self.executor(
                    LockstepInput::Goals(RelayIn::Goal(goal_msg(goal, now))),
                    now,
                );
                answer = answer.or(shown(client, out));
            }
            let finished = client.finished();
            let out = self.executor(LockstepInput::Goals(RelayIn::Done { finished }), now);
            if finished {
                return Ok(Step::Finished);
            }
            answer = answer.or(shown(client, out));
        }
        if let Some(a) = answer {
            self.controller(CtrlInput::CmdStamped(a), now)?;
        }
        if self.sim.waits_for_answer() {
            return Err(InProcError::NoAnswer { time_s: t_s });
        }
        Ok(Step::Running)
    }

    /// One input of the executor's core, its outputs.
    fn executor(
        &mut self,
        input: LockstepInput<RelayIn>,
        now: Time,
    ) -> Vec<LockstepOutput<NoOutput>> {
        self.exec.on(input, now).unwrap_or_else(|e| match e {})
    }

    /// sim → `/sonar/echo` → the sonar node → `/sonar/range_NN` → the executor's buffer.
    fn sonar_fired(&mut self, echo: Float64MultiArray, now: Time) {
        let echo = sonar::node::Input::Echo(echo);
        // A refused echo is a warning of the sonar node (a `Log` output), and no ranges;
        // the node goes on. (Its only error is of new parameters, which none are here.)
        let Ok(out) = self.sonar.on(echo, now) else {
            return;
        };
        for o in out {
            if let sonar::node::Output::Range(i, m) = o {
                // The core only keeps a range (no decision waits at a firing).
                let _ = self.executor(LockstepInput::Range(i, m), now);
            }
        }
    }

    /// An input of the velocity controller node; its `/motor_cmd`s go to the sim's queue
    /// (its warnings, of refused commands, are the node's: it goes on).
    fn controller(&mut self, input: CtrlInput, now: Time) -> Result<(), InProcError> {
        let out = self
            .ctrl
            .on(input, now)
            .map_err(|e| node_err("velocity_controller", e))?;
        for o in out {
            if let CtrlOutput::MotorCmd(m) = o {
                // The sim applies the answer due (a refused one leaves the previous
                // command in force, with a warning of the sim's) and steps on.
                self.sim
                    .on(SimInput::MotorCmd(m), now)
                    .map_err(|e| node_err("sim", e))?;
            }
        }
        Ok(())
    }

    /// sim → `/wheel_states` → the odometry node → its `/odom`. A refused wheel state
    /// ends the run: the DDS chain would wait on that period for good.
    fn odometry(&mut self, wheels: JointState, now: Time) -> Result<Odometry, InProcError> {
        use odometry::node::{Input, Output};
        let refused = |reason: String| InProcError::Odometry {
            time_s: now.to_secs_f64(),
            reason,
        };
        let wheels = Input::WheelStates(wheels);
        let mut why = "no /odom".to_owned();
        for o in self
            .odom
            .on(wheels, now)
            .map_err(|e| refused(e.to_string()))?
        {
            match o {
                Output::Odom(o) => return Ok(*o),
                Output::Log(l) => why = l.text().to_owned(),
                _ => {}
            }
        }
        Err(refused(why))
    }
}

/// Shows `client` the executor's statuses among `outs`; the period's answer, if one is
/// there.
fn shown(
    client: &mut dyn Client,
    outs: Vec<LockstepOutput<NoOutput>>,
) -> Option<msgs::TwistStamped> {
    let mut answer = None;
    for o in outs {
        match o {
            LockstepOutput::Exec(ExecOutput::Status(s)) => client.on_status(&s.data),
            LockstepOutput::Answer(a) => answer = Some(a),
            _ => {}
        }
    }
    answer
}

/// A goal sent: where it started, its `recovering` statuses, and its final status once it
/// came.
struct GoalOut {
    start: GoalStart,
    recoveries: u32,
    ended: Option<String>,
}

/// goal_sender: sends the goals one after the other and measures each on the ground
/// truth ([`Track`]).
pub struct GoalClient<'a> {
    goals: &'a [(f64, f64)],
    map: &'a GridMap,
    next: usize,
    /// The goal out, if any.
    current: Option<GoalOut>,
    timeout_s: f64,
    pub track: Option<Track>,
    pub results: Vec<GoalResult>,
}

impl<'a> GoalClient<'a> {
    /// `goals` on `map` (for the grid optimum), each given up on after `timeout_s` [s sim].
    pub fn new(goals: &'a [(f64, f64)], map: &'a GridMap, timeout_s: f64) -> GoalClient<'a> {
        GoalClient {
            goals,
            map,
            next: 0,
            current: None,
            timeout_s,
            track: None,
            results: Vec::new(),
        }
    }
}

impl Client for GoalClient<'_> {
    fn on_period(&mut self, t_s: f64, truth: &Odometry, bumper: bool) {
        let p = truth.pose.pose.position;
        match self.track.as_mut() {
            Some(tr) => {
                tr.on_truth(t_s, p.x, p.y);
                tr.on_bumper(bumper);
            }
            // goal_sender starts at the first ground truth it sees.
            None => self.track = Some(Track::new((p.x, p.y), t_s)),
        }
    }

    /// An `/executor/status`, by goal_sender's rules ([`StatusEvent`]).
    fn on_status(&mut self, text: &str) {
        let Some(g) = self.current.as_mut() else {
            return;
        };
        if g.ended.is_some() {
            return;
        }
        match StatusEvent::of(text) {
            StatusEvent::Recovering => g.recoveries += 1,
            StatusEvent::Ended => g.ended = Some(text.to_owned()),
            StatusEvent::Driving | StatusEvent::Other => {}
        }
    }

    /// An ended goal (or one past the client's own limit) is measured now, the truth up to
    /// this period being in, and the next goal is sent if there is one.
    fn next_goal(&mut self, now_s: f64) -> Option<(f64, f64)> {
        let track = self.track.as_ref()?;
        if let Some(g) = &self.current {
            let status = match &g.ended {
                Some(s) => s.clone(),
                None if now_s - g.start.sent_s() > self.timeout_s => "timeout".to_string(),
                None => return None,
            };
            self.results
                .push(track.result(&g.start, status, g.recoveries));
            self.current = None;
        }
        let &goal = self.goals.get(self.next)?;
        self.current = Some(GoalOut {
            start: track.start_goal(self.next, goal, self.map),
            recoveries: 0,
            ended: None,
        });
        self.next += 1;
        Some(goal)
    }

    fn finished(&self) -> bool {
        self.current.is_none() && self.next == self.goals.len()
    }
}

fn goal_msg((x, y): (f64, f64), stamp: Time) -> PoseStamped {
    PoseStamped {
        header: Header::new(stamp, "map"),
        pose: Pose {
            position: Point { x, y, z: 0.0 },
            orientation: Quaternion::from_yaw(0.0),
        },
    }
}

/// Runs the five loop nodes of `nodes` (see [`crate::nav::NavRun::loop_nodes`]) through
/// the goal sequence `goals` on `map` (the map the sim's `map_file` holds, for the grid
/// optimum), as goal_sender would with a per-goal limit of `client_timeout_s` [s sim].
/// `each_period` sees the chain after every period (a trace, a Ctrl-C check: `false` stops
/// the run).
pub fn run_case(
    nodes: &[NodeRun],
    map: &GridMap,
    goals: &[(f64, f64)],
    client_timeout_s: f64,
    each_period: &mut dyn FnMut(&Chain) -> bool,
) -> Result<CaseRun, InProcError> {
    let mut chain = Chain::from_nodes(nodes)?;
    let mut client = GoalClient::new(goals, map, client_timeout_s);
    // Every goal ends: the client gives one up after `client_timeout_s` of sim time.
    while chain.period(&mut client)? == Step::Running {
        if !each_period(&chain) {
            return Err(InProcError::Interrupted);
        }
    }
    Ok(CaseRun {
        results: client.results,
        track: client.track.unwrap_or_default(),
        sim_time_s: chain.sim.world().time_s(),
        periods: chain.periods,
    })
}
