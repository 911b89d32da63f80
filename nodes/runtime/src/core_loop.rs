//! The one loop that runs a node's core over DDS ([`pioneer_node::NodeCore`]): it waits
//! on the core's inputs (subscriptions, service requests, parameter updates) and its wake
//! time, calls the core, answers the request, publishes the outputs in order, and stops
//! on SIGINT/SIGTERM with the core's last outputs. Faults of the graph are the runtime's
//! ([`crate::Sub`] skips and counts a sample that does not decode, [`crate::Pub`] counts
//! and drops a publication whose send window stays full): only an error of the DDS stack
//! itself, or a core that cannot go on, ends the node.

use futures::stream::{LocalBoxStream, SelectAll};
use futures::{FutureExt, StreamExt, future, select};
use pioneer_node::{Log, NodeCore, Wake};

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

/// A service response waiting for the core's answer: it takes the first output the
/// service's `reply` accepts and sends it.
type Reply<'a, O> = Box<dyn FnOnce(&mut Vec<O>) -> Result<(), WireError> + 'a>;

/// One input as it arrived, and the response it waits for if it is a request.
struct Arrival<'a, I, O> {
    input: I,
    reply: Option<Reply<'a, O>>,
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
    /// first output `reply` gives one of, which is taken out of the outputs. A core that answers none is a defect of the core: logged, and
    /// the caller's request times out.
    pub fn service<Req: RosMsg + 'a, Resp: RosMsg + 'a>(
        &mut self,
        server: &'a ServiceServer<Req, Resp>,
        wrap: impl Fn(Req) -> C::Input + 'a,
        reply: fn(&C::Output) -> Option<Resp>,
    ) -> &mut Self {
        let log = self.node.logger().clone();
        self.inputs.push(
            server
                .requests()
                .map(move |r| {
                    r.map(|pending| {
                        let log = log.clone();
                        let (id, request) = pending.split();
                        let respond: Reply<'a, C::Output> =
                            Box::new(move |outs| match take_first(outs, reply) {
                                Some(resp) => server.respond(id, resp),
                                None => {
                                    log.error(format!(
                                        "{}: the node's core gave no response",
                                        server.name()
                                    ));
                                    Ok(())
                                }
                            });
                        Arrival {
                            input: wrap(request),
                            reply: Some(respond),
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
    /// then [`NodeCore::stop`]. `emit` sends one output (publishes it, or logs a
    /// [`Log`] with [`emit_log`]); its error ends the loop.
    pub async fn run(
        mut self,
        core: &mut C,
        mut emit: impl FnMut(C::Output) -> Result<(), WireError>,
    ) -> Result<(), LoopError> {
        let (clock, shutdown) = (self.node.clock().clone(), self.node.shutdown().clone());
        let mut send = |outs: Vec<C::Output>| outs.into_iter().try_for_each(&mut emit);
        send(core.start(clock.now()).map_err(LoopError::core)?)?;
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
                    let mut outs = core.on(a.input, clock.now()).map_err(LoopError::core)?;
                    if let Some(reply) = a.reply {
                        reply(&mut outs)?;
                    }
                    send(outs)?;
                }
                () = woken.fuse() => send(core.on_wake(clock.now()).map_err(LoopError::core)?)?,
                () = shutdown.wait().fuse() => break,
            }
        }
        send(core.stop(clock.now()))?;
        Ok(())
    }
}

/// Logs a core's [`Log`] line on `log`.
pub fn emit_log(log: &Logger, line: Log) {
    match line {
        Log::Info(s) => log.info(s),
        Log::Warn(s) => log.warn(s),
    }
}

/// Takes the first of `outs` that `pick` gives a response of out of them, keeping the
/// others' order.
fn take_first<O, R>(outs: &mut Vec<O>, pick: fn(&O) -> Option<R>) -> Option<R> {
    let (i, r) = outs
        .iter()
        .enumerate()
        .find_map(|(i, o)| pick(o).map(|r| (i, r)))?;
    outs.remove(i);
    Some(r)
}

#[cfg(test)]
mod tests {
    use super::take_first;

    #[test]
    fn take_first_takes_the_first_accepted_and_keeps_the_rest_in_order() {
        let pick = |o: &i32| (o % 2 == 0).then_some(o * 10);
        let mut outs = vec![1, 2, 3, 4];
        assert_eq!(take_first(&mut outs, pick), Some(20));
        assert_eq!(outs, vec![1, 3, 4]);
        let mut odd = vec![1, 3];
        assert_eq!(take_first(&mut odd, pick), None);
        assert_eq!(odd, vec![1, 3]);
    }
}
