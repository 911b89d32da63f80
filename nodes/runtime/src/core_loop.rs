//! The one loop that runs a node's core over DDS ([`pioneer_node::NodeCore`]): it waits
//! on the core's inputs (subscriptions, service requests, parameter updates) and its wake
//! time, calls the core, sends its outputs in their order (a request's response among
//! them, where the core put it; a service client's request, sent), and stops on
//! SIGINT/SIGTERM, or when the core has [`NodeCore::finished`], with the core's last outputs.
//! Faults of the graph are the runtime's ([`crate::Sub`] and [`crate::ServiceServer`] skip
//! and count a sample or request that does not decode, [`crate::Pub`] counts and drops a
//! publication whose send window stays full): only an error of the DDS stack itself, or a
//! core that cannot go on, ends the node (after the core's [`NodeCore::stop`] outputs).

use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};
use std::rc::Rc;
use std::time::{Duration, Instant};

use futures::stream::{self, LocalBoxStream, SelectAll};
use futures::{FutureExt, StreamExt, future, select};
use pioneer_node::{Log, NodeCore, Output, RequestId, Wake};

use msgs::RosMsg;

use crate::Logger;
use crate::node::{
    NodeRuntimeCore, Pending, RmwRequestId, ServiceClient, ServiceServer, Sub, WireError,
};

/// Arrivals [`CoreLoop`] takes at most before a wake that is already due (each with what
/// waits on the [`CoreLoop::input_first`] subscriptions ahead of it, at most this many of
/// each), and the most it takes of one such subscription at a time: a flood of inputs
/// cannot hold a wake or a shutdown off for good.
pub const DRAIN_MAX: usize = 64;

/// Why a node's loop ended before shutdown.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The DDS stack failed (not a fault of a peer: those are counted, not fatal).
    #[error(transparent)]
    Wire(#[from] WireError),
    /// The core cannot go on: its error, as the core gave it ([`LoopError::into_core`]).
    #[error("{0}")]
    Core(Box<dyn std::error::Error + Send + Sync>),
}

impl LoopError {
    /// A core's error (the core could not be made, or cannot go on): an error value, or
    /// a line.
    pub fn core(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> LoopError {
        LoopError::Core(e.into())
    }

    /// The core's own error, if it was one of type `E`; else the loop's error unchanged.
    pub fn into_core<E: std::error::Error + 'static>(self) -> Result<E, LoopError> {
        match self {
            LoopError::Core(e) => e.downcast::<E>().map(|e| *e).map_err(LoopError::Core),
            other => Err(other),
        }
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
    /// Of the k-th subscription taken first ([`CoreLoop::input_first`]): what waits on
    /// the ones wired before it is taken before it.
    first: Option<usize>,
}

impl<'a, I, O> Arrival<'a, I, O> {
    fn of(input: I) -> Arrival<'a, I, O> {
        Arrival {
            input,
            reply: None,
            first: None,
        }
    }
}

/// One endpoint's arrivals.
type Arrivals<'a, I, O> = LocalBoxStream<'a, Result<Arrival<'a, I, O>, WireError>>;

/// A deferred service's or a client's sender: shown each output in turn, it sends the one
/// that is a response of its service or a request of its client (`Some`, with how the
/// sending went).
type Responder<'a, O> = Box<dyn FnMut(&O) -> Option<Result<(), WireError>> + 'a>;

/// The messages waiting on one subscription taken first, one at a time.
type First<'a, I> = Box<dyn FnMut() -> Result<Option<I>, WireError> + 'a>;

/// The inputs of one core, wired to its node's endpoints; [`CoreLoop::run`] runs it.
pub struct CoreLoop<'a, C: NodeCore> {
    node: &'a NodeRuntimeCore,
    inputs: SelectAll<Arrivals<'a, C::Input, C::Output>>,
    /// The senders of the services whose responses may come later
    /// ([`CoreLoop::deferred_service`]) and of the clients' requests ([`CoreLoop::client`]).
    responders: Vec<Responder<'a, C::Output>>,
    /// The subscriptions whose waiting messages are taken before any other input
    /// ([`CoreLoop::input_first`]), in the order they were wired.
    firsts: Vec<First<'a, C::Input>>,
}

impl<'a, C: NodeCore + 'a> CoreLoop<'a, C> {
    /// A loop of `node`'s with no inputs yet.
    pub fn new(node: &'a NodeRuntimeCore) -> CoreLoop<'a, C> {
        CoreLoop {
            node,
            inputs: SelectAll::new(),
            responders: Vec::new(),
            firsts: Vec::new(),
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
                .map(move |m| m.map(|m| Arrival::of(wrap(m))))
                .boxed_local(),
        );
        self
    }

    /// Each message of `sub`, as the input `wrap` makes of it, as [`CoreLoop::input`]; and
    /// before an input of any other kind is given to the core, every message already
    /// waiting on `sub` is given first. For a peer that publishes on `sub` before it
    /// publishes on another topic in the same step (the sim's arm target and contact
    /// before the joint states of the same tick): an input of that step is then never
    /// seen before what came ahead of it, whichever of their streams is polled first.
    /// Several such subscriptions are taken first in the order they were wired: what
    /// waits on the earlier ones is also taken before a message of a later one.
    pub fn input_first<M: RosMsg + 'a>(
        &mut self,
        sub: &'a Sub<M>,
        wrap: impl Fn(M) -> C::Input + 'a,
    ) -> &mut Self {
        let wrap = Rc::new(wrap);
        let each = Rc::clone(&wrap);
        let k = self.firsts.len();
        self.inputs.push(
            sub.stream()
                .map(move |m| {
                    m.map(|m| Arrival {
                        first: Some(k),
                        ..Arrival::of(each(m))
                    })
                })
                .boxed_local(),
        );
        self.firsts
            .push(Box::new(move || Ok(sub.try_recv()?.map(|m| wrap(m)))));
        self
    }

    /// A service client of the core's: each output `request` gives a request of, with the
    /// core's own [`RequestId`] for it, is sent on `client` (not published); each response
    /// that came, looked for every `poll` of wall time (ros2-client wakes no one for a
    /// client's responses), is the input `wrap` makes of it with the id of the request it
    /// answers (`poll` at least 1 ms). So a core that asks again after a time-out can tell
    /// a late answer to an earlier request from the answer to its latest. A response that
    /// does not decode is the client's to count; one to a request this loop did not send
    /// (another node's, or from before a restart) is passed over.
    pub fn client<Req: RosMsg + 'a, Resp: RosMsg + 'a>(
        &mut self,
        client: &'a ServiceClient<Req, Resp>,
        wrap: impl Fn(RequestId, Resp) -> C::Input + 'a,
        request: fn(&C::Output) -> Option<(RequestId, Req)>,
        poll: Duration,
    ) -> &mut Self {
        let sent: Rc<RefCell<BTreeMap<RmwRequestId, RequestId>>> = Rc::default();
        let ids = Rc::clone(&sent);
        self.responders.push(Box::new(move |o| {
            let (key, r) = request(o)?;
            Some(client.send(r).map(|id| {
                ids.borrow_mut().insert(id, key);
            }))
        }));
        let poll = poll.max(Duration::from_millis(1));
        let responses = smol::Timer::interval(poll).flat_map(move |_| {
            let mut came = Vec::new();
            loop {
                match client.try_response() {
                    Ok(Some((id, r))) => {
                        if let Some(key) = sent.borrow_mut().remove(&id) {
                            came.push(Ok(Arrival::of(wrap(key, r))));
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        came.push(Err(e));
                        break;
                    }
                }
            }
            stream::iter(came)
        });
        self.inputs.push(responses.boxed_local());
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
        self.requests(server, move |id, request| {
            let mut id = Some(id);
            let respond: Reply<'a, C::Output> = Box::new(move |o| {
                let resp = reply(o)?;
                Some(id.take().map_or(Ok(()), |id| server.respond(id, resp)))
            });
            Arrival {
                reply: Some((server.name(), respond)),
                ..Arrival::of(wrap(request))
            }
        });
        self
    }

    /// Each request of `server`, as the input `wrap` makes of it with the request's
    /// [`RequestId`]; its response is the output, of this or any later call of the core,
    /// that `reply` gives one of with that id (a core that serves requests at a point of
    /// its own schedule, as the sim at its next control period). A response for an id
    /// that waits for none is a defect of the core: logged, not sent.
    pub fn deferred_service<Req: RosMsg + 'a, Resp: RosMsg + 'a>(
        &mut self,
        server: &'a ServiceServer<Req, Resp>,
        wrap: impl Fn(RequestId, Req) -> C::Input + 'a,
        reply: fn(&C::Output) -> Option<(RequestId, Resp)>,
    ) -> &mut Self {
        let waiting: Rc<RefCell<HashMap<RequestId, Pending<()>>>> = Rc::default();
        let mut next = 0u64;
        let taken = Rc::clone(&waiting);
        self.requests(server, move |id, request| {
            let key = RequestId(next);
            next += 1;
            taken.borrow_mut().insert(key, id);
            Arrival::of(wrap(key, request))
        });
        let log = self.node.logger().clone();
        self.responders.push(Box::new(move |o| {
            let (key, resp) = reply(o)?;
            Some(match waiting.borrow_mut().remove(&key) {
                Some(id) => server.respond(id, resp),
                None => {
                    log.error(format!(
                        "{}: the node's core answered request {} twice or never had it",
                        server.name(),
                        key.0
                    ));
                    Ok(())
                }
            })
        }));
        self
    }

    /// Each request of `server` as `arrive` makes an arrival of it and what answers it.
    fn requests<Req: RosMsg + 'a, Resp: RosMsg + 'a>(
        &mut self,
        server: &'a ServiceServer<Req, Resp>,
        mut arrive: impl FnMut(Pending<()>, Req) -> Arrival<'a, C::Input, C::Output> + 'a,
    ) {
        self.inputs.push(
            server
                .requests()
                .map(move |r| {
                    r.map(|pending| {
                        let (id, request) = pending.split();
                        arrive(id, request)
                    })
                })
                .boxed_local(),
        );
    }

    /// Each set of parameters `ros2 param set` gave the node (validated), as an input.
    pub fn param_updates<P: 'a>(
        &mut self,
        updates: async_channel::Receiver<P>,
        wrap: impl Fn(P) -> C::Input + 'a,
    ) -> &mut Self {
        self.inputs
            .push(updates.map(move |p| Ok(Arrival::of(wrap(p)))).boxed_local());
        self
    }

    /// Runs `core` until shutdown: [`NodeCore::start`], then each input and wake in turn,
    /// then [`NodeCore::stop`] (also when the loop ends on an error: the motors, say, are
    /// not left at their last voltage), and logs `shutting down`. The core's log lines go
    /// to the node's log; `publish` sends every other output (its error ends the loop).
    pub async fn run(
        mut self,
        core: &mut C,
        mut publish: impl FnMut(C::Output) -> Result<(), WireError>,
    ) -> Result<(), LoopError> {
        let (clock, log) = (self.node.clock().clone(), self.node.logger().clone());
        let mut responders = std::mem::take(&mut self.responders);
        let mut emit = |o: C::Output| {
            for respond in &mut responders {
                if let Some(sent) = respond(&o) {
                    return sent;
                }
            }
            match o.log() {
                Some(line) => {
                    emit_log(&log, line.clone());
                    Ok(())
                }
                None => publish(o),
            }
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
        let mut firsts = std::mem::take(&mut self.firsts);
        // A wake the core still asks for, still due, right after it was woken for it would
        // turn this loop without a pause: a defect of the core, logged once, and that wake
        // is not given again (the core's next other wake, or its inputs, go on).
        let mut spent: Option<Wake> = None;
        loop {
            if core.finished() {
                return Ok(());
            }
            let wake = core.wake().filter(|w| Some(*w) != spent);
            if due(wake, &clock) {
                // A wake already due (a sim stepping unpaced): first the inputs that came
                // meanwhile, as a loop that polls between its steps takes them (at most
                // DRAIN_MAX, so that a flood of inputs cannot hold the wake off for good);
                // then the wake, if it is still due.
                for _ in 0..DRAIN_MAX {
                    let Some(Some(a)) = self.inputs.next().now_or_never() else {
                        break;
                    };
                    arrived(core, a?, &mut firsts, &clock, &log, emit)?;
                    if core.finished() {
                        return Ok(());
                    }
                }
                if shutdown.is_requested() {
                    return Ok(());
                }
                let again = core.wake().filter(|w| Some(*w) != spent);
                if due(again, &clock) {
                    let outs = core.on_wake(clock.now()).map_err(LoopError::core)?;
                    outs.into_iter().try_for_each(&mut *emit)?;
                    if let Some(w) = core.wake()
                        && Some(w) == again
                        && due(Some(w), &clock)
                    {
                        log.error(format!(
                            "the node's core asked again for the wake it was just given ({w:?}): not woken for it again"
                        ));
                        spent = Some(w);
                    }
                }
                continue;
            }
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
                a = self.inputs.select_next_some() => arrived(core, a?, &mut firsts, &clock, &log, emit)?,
                () = woken.fuse() => {
                    let outs = core.on_wake(clock.now()).map_err(LoopError::core)?;
                    outs.into_iter().try_for_each(&mut *emit)?;
                }
                () = shutdown.wait().fuse() => return Ok(()),
            }
        }
    }
}

/// True if `wake` has come (on the node clock or the wall clock).
fn due(wake: Option<Wake>, clock: &crate::Clock) -> bool {
    match wake {
        Some(Wake::At(t)) => t <= clock.now(),
        Some(Wake::Wall(at)) => at <= Instant::now(),
        None => false,
    }
}

/// Gives the core what waits on the subscriptions taken first that are wired before `a`'s
/// (all of them for an input of another kind; at most [`DRAIN_MAX`] of each), then `a`,
/// and sends their outputs. A core that finishes meanwhile is not given `a` (a request
/// among them is logged as not answered).
fn arrived<'a, C: NodeCore>(
    core: &mut C,
    a: Arrival<'a, C::Input, C::Output>,
    firsts: &mut [First<'a, C::Input>],
    clock: &crate::Clock,
    log: &Logger,
    emit: &mut impl FnMut(C::Output) -> Result<(), WireError>,
) -> Result<(), LoopError> {
    let ahead = a.first.unwrap_or(firsts.len());
    for first in firsts.iter_mut().take(ahead) {
        for _ in 0..DRAIN_MAX {
            let Some(input) = first()? else {
                break;
            };
            take(core, Arrival::of(input), clock.now(), log, emit)?;
            if core.finished() {
                if let Some((service, _)) = a.reply {
                    log.error(format!(
                        "{service}: the node's core finished before this request"
                    ));
                }
                return Ok(());
            }
        }
    }
    take(core, a, clock.now(), log, emit)
}

/// Gives the core one input that arrived and sends its outputs, the request's response
/// (if it is a request answered at once) in its place among them.
fn take<'a, C: NodeCore>(
    core: &mut C,
    a: Arrival<'a, C::Input, C::Output>,
    now: msgs::Time,
    log: &Logger,
    emit: &mut impl FnMut(C::Output) -> Result<(), WireError>,
) -> Result<(), LoopError> {
    let outs = core.on(a.input, now).map_err(LoopError::core)?;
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
    Ok(())
}

/// Logs a core's [`Log`] line on `log`.
pub fn emit_log(log: &Logger, line: Log) {
    match line {
        Log::Debug(s) => log.debug(s),
        Log::Info(s) => log.info(s),
        Log::Warn(s) => log.warn(s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, thiserror::Error)]
    #[error("no reply from {0}")]
    struct NoReply(&'static str);

    #[derive(Debug, thiserror::Error)]
    #[error("other")]
    struct Other;

    #[test]
    fn a_cores_error_comes_back_typed_and_any_other_keeps_its_line() {
        let e = LoopError::core(NoReply("/sim/set_pose"));
        assert_eq!(e.to_string(), "no reply from /sim/set_pose");
        assert_eq!(
            e.into_core::<NoReply>().ok(),
            Some(NoReply("/sim/set_pose"))
        );
        let not = LoopError::core(NoReply("/odometry/set_pose"))
            .into_core::<Other>()
            .expect_err("not an Other");
        assert_eq!(not.to_string(), "no reply from /odometry/set_pose");
        let line = LoopError::core("lockstep without a publisher");
        assert_eq!(line.to_string(), "lockstep without a publisher");
        assert!(line.into_core::<NoReply>().is_err());
    }
}
