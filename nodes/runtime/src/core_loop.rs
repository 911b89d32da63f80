//! The one loop that runs a node's core over DDS ([`pioneer_node::NodeCore`]): it waits
//! on the core's inputs (subscriptions, service requests, parameter updates) and its wake
//! time, calls the core, sends its outputs in their order (a request's response among
//! them, where the core put it), and stops on SIGINT/SIGTERM with the core's last outputs.
//! Faults of the graph are the runtime's ([`crate::Sub`] and [`crate::ServiceServer`] skip
//! and count a sample or request that does not decode, [`crate::Pub`] counts and drops a
//! publication whose send window stays full): only an error of the DDS stack itself, or a
//! core that cannot go on, ends the node (after the core's [`NodeCore::stop`] outputs).

use futures::stream::{LocalBoxStream, SelectAll};
use futures::{FutureExt, StreamExt, future, select};
use pioneer_node::{Log, NodeCore, Output, Wake};

use msgs::RosMsg;

use crate::Logger;
use crate::node::{NodeRuntimeCore, ServiceServer, Sub, WireError};

/// Why a node's loop ended before shutdown.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The DDS stack failed (not a fault of a peer: those are counted, not fatal).
    #[error(transparent)]
    Wire(#[from] WireError),
    /// The core cannot go on (its message).
    #[error("{0}")]
    Core(String),
}

impl LoopError {
    /// A core's error (the core could not be made, or cannot go on).
    pub fn core(e: impl std::fmt::Display) -> LoopError {
        LoopError::Core(e.to_string())
    }
}

/// A request waiting for the core's answer: shown each output in turn, it sends the
/// first that is its response (`Some`, with how the sending went) and is done.
type Reply<'a, O> = Box<dyn FnMut(&O) -> Option<Result<(), WireError>> + 'a>;

/// One input as it arrived, and the response it waits for if it is a request.
struct Arrival<'a, I, O> {
    input: I,
    /// The service's name and its response's sender.
    reply: Option<(&'a str, Reply<'a, O>)>,
}

/// One endpoint's arrivals.
type Arrivals<'a, I, O> = LocalBoxStream<'a, Result<Arrival<'a, I, O>, WireError>>;

/// The inputs of one core, wired to its node's endpoints; [`CoreLoop::run`] runs it.
pub struct CoreLoop<'a, C: NodeCore> {
    node: &'a NodeRuntimeCore,
    inputs: SelectAll<Arrivals<'a, C::Input, C::Output>>,
}

impl<'a, C: NodeCore + 'a> CoreLoop<'a, C> {
    /// A loop of `node`'s with no inputs yet.
    pub fn new(node: &'a NodeRuntimeCore) -> CoreLoop<'a, C> {
        CoreLoop {
            node,
            inputs: SelectAll::new(),
        }
    }

    /// Each message of `sub`, as the input `wrap` makes of it.
    pub fn input<M: RosMsg + 'a>(
        &mut self,
        sub: &'a Sub<M>,
        wrap: impl Fn(M) -> C::Input + 'a,
    ) -> &mut Self {
        self.inputs.push(
            sub.stream()
                .map(move |m| {
                    m.map(|m| Arrival {
                        input: wrap(m),
                        reply: None,
                    })
                })
                .boxed_local(),
        );
        self
    }

    /// Each request of `server`, as the input `wrap` makes of it; its response is the
    /// first output `reply` gives one of, sent in its place among the outputs. A core
    /// that answers none is a defect of the core: logged, and the caller's request times
    /// out.
    pub fn service<Req: RosMsg + 'a, Resp: RosMsg + 'a>(
        &mut self,
        server: &'a ServiceServer<Req, Resp>,
        wrap: impl Fn(Req) -> C::Input + 'a,
        reply: fn(&C::Output) -> Option<Resp>,
    ) -> &mut Self {
        self.inputs.push(
            server
                .requests()
                .map(move |r| {
                    r.map(|pending| {
                        let (id, request) = pending.split();
                        let mut id = Some(id);
                        let respond: Reply<'a, C::Output> = Box::new(move |o| {
                            let resp = reply(o)?;
                            Some(id.take().map_or(Ok(()), |id| server.respond(id, resp)))
                        });
                        Arrival {
                            input: wrap(request),
                            reply: Some((server.name(), respond)),
                        }
                    })
                })
                .boxed_local(),
        );
        self
    }

    /// Each set of parameters `ros2 param set` gave the node (validated), as an input.
    pub fn param_updates<P: 'a>(
        &mut self,
        updates: async_channel::Receiver<P>,
        wrap: impl Fn(P) -> C::Input + 'a,
    ) -> &mut Self {
        self.inputs.push(
            updates
                .map(move |p| {
                    Ok(Arrival {
                        input: wrap(p),
                        reply: None,
                    })
                })
                .boxed_local(),
        );
        self
    }

    /// Runs `core` until shutdown: [`NodeCore::start`], then each input and wake in turn,
    /// then [`NodeCore::stop`] (also when the loop ends on an error: the motors, say, are
    /// not left at their last voltage), and logs `shutting down`. The core's log lines go
    /// to the node's log; `publish` sends every other output (its error ends the loop).
    pub async fn run(
        self,
        core: &mut C,
        mut publish: impl FnMut(C::Output) -> Result<(), WireError>,
    ) -> Result<(), LoopError> {
        let (clock, log) = (self.node.clock().clone(), self.node.logger().clone());
        let mut emit = |o: C::Output| match o.log() {
            Some(line) => {
                emit_log(&log, line.clone());
                Ok(())
            }
            None => publish(o),
        };
        let ended = self.turns(core, &mut emit).await;
        let stopped = core.stop(clock.now()).into_iter().try_for_each(&mut emit);
        ended?;
        stopped?;
        log.info("shutting down");
        Ok(())
    }

    /// The loop's turns, until shutdown or an error.
    async fn turns(
        mut self,
        core: &mut C,
        emit: &mut impl FnMut(C::Output) -> Result<(), WireError>,
    ) -> Result<(), LoopError> {
        let (clock, shutdown) = (self.node.clock().clone(), self.node.shutdown().clone());
        let log = self.node.logger().clone();
        let started = core.start(clock.now()).map_err(LoopError::core)?;
        started.into_iter().try_for_each(&mut *emit)?;
        loop {
            let wake = core.wake();
            let woken = async {
                match wake {
                    Some(Wake::At(t)) => clock.wait_until(t).await,
                    Some(Wake::Wall(at)) => {
                        smol::Timer::at(at).await;
                    }
                    None => future::pending::<()>().await,
                }
            };
            select! {
                a = self.inputs.select_next_some() => {
                    let a = a?;
                    let outs = core.on(a.input, clock.now()).map_err(LoopError::core)?;
                    let mut reply = a.reply;
                    for o in outs {
                        if let Some((_, respond)) = reply.as_mut()
                            && let Some(sent) = respond(&o)
                        {
                            sent?;
                            reply = None;
                            continue;
                        }
                        emit(o)?;
                    }
                    if let Some((service, _)) = reply {
                        log.error(format!("{service}: the node's core gave no response"));
                    }
                }
                () = woken.fuse() => {
                    let outs = core.on_wake(clock.now()).map_err(LoopError::core)?;
                    outs.into_iter().try_for_each(&mut *emit)?;
                }
                () = shutdown.wait().fuse() => return Ok(()),
            }
        }
    }
}

/// Logs a core's [`Log`] line on `log`.
pub fn emit_log(log: &Logger, line: Log) {
    match line {
        Log::Info(s) => log.info(s),
        Log::Warn(s) => log.warn(s),
    }
}
