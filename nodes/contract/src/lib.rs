//! The node contract (issue 11; copper-rs's tasks, dora's `run(node, events)`): what a
//! node does is a [`NodeCore`], a value that turns each input (a message of a subscribed
//! topic, a service request, new parameters), at the node clock's `now`, into its outputs
//! (messages for topics, service responses, log lines). It knows nothing of DDS; the wall
//! clock it may read (a limit on how long to wait for a peer, a check every 50 ms of wall
//! time) is its only input besides `now` and the inputs. One generic loop runs every core over DDS (`node_runtime::CoreLoop`: it takes,
//! decodes, calls [`NodeCore::on`], responds, publishes, and handles take and publish
//! faults once); the in-process runner on sim time (`pioneer_graph::inproc`) calls the
//! same [`NodeCore::on`] with the same messages, so a node behaves alike both ways.

use std::rc::Rc;
use std::time::Instant;

use msgs::Time;

mod streak;

pub use streak::{QUIET, Streak};

/// A node's behaviour, apart from its topics.
///
/// Every call returns the outputs in the order they go out (a request's response among
/// them). An `Err` means the node cannot go on (e.g. new parameters its core cannot be
/// built from): the loop logs it as one line and ends the node. A refused input is not an
/// error: it is a [`Log::Warn`] output, as often as the core's own rule says (once per
/// streak with [`Streak`], once per kind of error, or each time), and the node goes on.
pub trait NodeCore {
    /// What comes in.
    type Input;
    /// What goes out.
    type Output: Output;
    /// Why the node cannot go on (kept typed to the loop's caller: `LoopError::Core`).
    type Error: std::error::Error + Send + Sync + 'static;

    /// Outputs once the loop starts, before any input (e.g. a latched `/tf_static`).
    fn start(&mut self, _now: Time) -> Result<Vec<Self::Output>, Self::Error> {
        Ok(Vec::new())
    }

    /// One input, taken at `now` (the node clock: sim time under `use_sim_time`).
    fn on(&mut self, input: Self::Input, now: Time) -> Result<Vec<Self::Output>, Self::Error>;

    /// When the core next wants to be called without an input ([`NodeCore::on_wake`]): a
    /// control timer on the node clock, or a wall-clock limit on a wait. Asked again after
    /// every call.
    fn wake(&self) -> Option<Wake> {
        None
    }

    /// The time [`NodeCore::wake`] asked for has come; `now` is the node clock.
    fn on_wake(&mut self, _now: Time) -> Result<Vec<Self::Output>, Self::Error> {
        Ok(Vec::new())
    }

    /// Outputs as the node stops, on shutdown, on an error or when it has
    /// [`NodeCore::finished`] (e.g. the motors left unpowered).
    fn stop(&mut self, _now: Time) -> Vec<Self::Output> {
        Vec::new()
    }

    /// The core's work is done (a run of a given number of episodes has had them all):
    /// the loop stops it and ends. Asked after every call; most nodes run until shutdown.
    fn finished(&self) -> bool {
        false
    }
}

/// The wall clock a core reads for its waits and pacing: `Instant::now` in a node, a
/// test's own clock (one that moves only when the test moves it) in its unit tests.
pub type WallClock = Rc<dyn Fn() -> Instant>;

/// The real wall clock, for a core run by a node.
pub fn system_wall_clock() -> WallClock {
    Rc::new(Instant::now)
}

/// A wall clock for a core's unit tests: it moves only when the test moves it, so a test
/// of a 15 s limit takes no time and never depends on the machine's load.
#[derive(Clone)]
pub struct TestWall(Rc<std::cell::Cell<Instant>>);

impl TestWall {
    /// A clock standing at the real now.
    pub fn new() -> TestWall {
        TestWall(Rc::new(std::cell::Cell::new(Instant::now())))
    }

    /// This clock, for the core ([`WallClock`]).
    pub fn clock(&self) -> WallClock {
        let t = Rc::clone(&self.0);
        Rc::new(move || t.get())
    }

    /// Moves the clock on by `d`.
    pub fn pass(&self, d: std::time::Duration) {
        self.0.set(self.0.get() + d);
    }

    /// Where the clock stands.
    pub fn now(&self) -> Instant {
        self.0.get()
    }
}

impl Default for TestWall {
    fn default() -> TestWall {
        TestWall::new()
    }
}

/// An output of a core: some are log lines, which the loop logs itself.
pub trait Output {
    /// This output's log line, if it is one.
    fn log(&self) -> Option<&Log>;
}

/// Implements [`Output`] for an output enum whose log lines are its `Log(Log)` variant:
/// `pioneer_node::log_variant!(Output);`.
#[macro_export]
macro_rules! log_variant {
    ($t:ty) => {
        impl $crate::Output for $t {
            fn log(&self) -> Option<&$crate::Log> {
                match self {
                    Self::Log(l) => Some(l),
                    _ => None,
                }
            }
        }
    };
}

/// A service request waiting for its response, for a core that answers it later than the
/// call that brought it (the sim serves `/sim/reset` at its next control period): the
/// request's input carries it, and so does the response's output. The loop numbers the
/// requests of each service.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct RequestId(pub u64);

/// When a core wants [`NodeCore::on_wake`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wake {
    /// At this node-clock time (sim time under `use_sim_time`).
    At(Time),
    /// At this wall-clock instant (a limit on how long to wait for a peer).
    Wall(Instant),
}

/// A line for the node's log (stderr and `/rosout`), as an output of a core.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Log {
    /// A detail for `--log-level debug` (the executor's pose estimate every 0.1 s).
    Debug(String),
    /// Something the user may want to know (a reset done, parameters applied).
    Info(String),
    /// An input refused, a peer late: the node goes on.
    Warn(String),
}

impl Log {
    /// The line's text.
    pub fn text(&self) -> &str {
        match self {
            Log::Debug(s) | Log::Info(s) | Log::Warn(s) => s,
        }
    }
}
