//! The DDS side of a node: context on `ROS_DOMAIN_ID`, the ros2-client node with parameter
//! services and `/rosout`, typed publishers/subscriptions/services on resolved names, the
//! sim-time feed, and clean shutdown.

use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;

use futures::{FutureExt, StreamExt};
use msgs::{RosMsg, Time};
pub use ros2_client::service::RmwRequestId;
use ros2_client::{
    Context, MessageTypeName, Name, NodeName, NodeOptions, QosProfile, ReadError, ServiceMapping,
    ServiceTypeName, WriteError,
};

use serde::{Deserialize, Serialize};

use crate::args::{ArgsError, RosArgs};
use crate::clock::Clock;
use crate::faults::LoggedStreak;
use crate::latched::{Latched, Retention, Retirer};
use crate::log::{Level, Logger};
use crate::names::{self, NameError};
use crate::param_services::{ParamServices, Shared};
use crate::params::{NodeParams, ParamError, ParamTable};
use crate::qos;
use crate::security::{Security, SecurityEnv, SecurityError, security_from};
use pioneer_node::Streak;

use crate::shutdown::Shutdown;
use crate::type_description::{self, TypeRegistry};

/// Why a node could not start. Each is printed as one line before a non-zero exit.
#[derive(Debug, thiserror::Error)]
pub enum InitError {
    /// Bad `--ros-args`.
    #[error(transparent)]
    Args(#[from] ArgsError),
    /// Bad parameters.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// Bad `ROS_DOMAIN_ID`.
    #[error("ROS_DOMAIN_ID='{0}': expected an integer in 0..=232")]
    DomainId(String),
    /// Bad `ROS_AUTOMATIC_DISCOVERY_RANGE`.
    #[error("ROS_AUTOMATIC_DISCOVERY_RANGE={0}")]
    DiscoveryRange(String),
    /// Bad node name or namespace.
    #[error(transparent)]
    Name(#[from] NameError),
    /// DDS refused.
    #[error("DDS: {0}")]
    Dds(String),
    /// An endpoint every node has (`/rosout`, `/clock`, `~/get_type_description`) could
    /// not be made.
    #[error("DDS: {0}")]
    Wire(#[from] WireError),
    /// `ROS_SECURITY_STRATEGY=Enforce` and the enclave cannot be used (security.rs).
    #[error("SECURITY (ROS_SECURITY_STRATEGY=Enforce): {0}")]
    Security(#[from] SecurityError),
}

/// Why an endpoint operation failed: which endpoint, what was done, and DDS's reason.
/// Nodes pass it up with `?` (into their own errors, or into a `String` for the one line
/// a node prints before it stops); the texts are the ones the nodes have always printed.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// A topic or service name that does not resolve (namespace, remaps).
    #[error(transparent)]
    Resolve(#[from] NameError),
    /// A resolved name that DDS does not take.
    #[error("name {name}: {reason}")]
    BadName {
        /// The resolved name.
        name: String,
        /// ros2-client's reason.
        reason: String,
    },
    /// Creating a topic, publisher, subscription, service server or client.
    #[error("{what} {name}: {reason}")]
    Create {
        /// `topic`, `publisher`, `subscription`, `service` or `service client`.
        what: &'static str,
        /// The resolved name.
        name: String,
        /// DDS's reason.
        reason: String,
    },
    /// A write that failed for a reason other than a full send window (which is counted
    /// and logged, not an error: see [`Pub::publish`]).
    #[error("publish on {topic}: {reason}")]
    Publish {
        /// The resolved topic.
        topic: String,
        /// DDS's reason.
        reason: String,
    },
    /// A take error of the DDS stack itself (a sample that does not decode is skipped and
    /// counted, not an error: see [`Sub`]).
    #[error("{topic}: {reason}")]
    Take {
        /// The resolved topic.
        topic: String,
        /// DDS's reason.
        reason: String,
    },
    /// A service request or response that could not be sent or read (by a server or a client).
    #[error("{service}: {what}: {reason}")]
    Service {
        /// The resolved service name.
        service: String,
        /// `request` or `response`.
        what: &'static str,
        /// DDS's reason.
        reason: String,
    },
    /// A helper thread of the node could not be started.
    #[error("{what} thread: {reason}")]
    Thread {
        /// What the thread is for.
        what: &'static str,
        /// The OS's reason.
        reason: String,
    },
}

impl From<WireError> for String {
    fn from(e: WireError) -> String {
        e.to_string()
    }
}

/// The largest DDS domain id whose ports fit (the RTPS port mapping of 250 per domain
/// from 7400 runs past 65535 above it).
pub const MAX_DOMAIN_ID: u16 = 232;

/// Reads `ROS_DOMAIN_ID` (unset or empty = 0).
pub fn domain_id_from_env() -> Result<u16, InitError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => s
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= MAX_DOMAIN_ID)
            .ok_or(InitError::DomainId(s)),
    }
}

/// A typed publisher on a resolved topic.
pub struct Pub<M: RosMsg> {
    inner: PubInner<M>,
    topic: String,
    frame_prefix: Arc<str>,
    /// Publications refused because the reliable send window was full (faults.rs),
    /// reported on the node's log (none for `/rosout` itself).
    full: LoggedStreak,
}

enum PubInner<M: RosMsg> {
    /// Volatile: one DDS writer (boxed: with DDS Security a writer is twice a latched one).
    Plain(Box<ros2_client::Publisher<M>>),
    /// Transient local: late joiners get the newest samples only (see latched.rs).
    Latched(Latched<M>),
}

impl<M: RosMsg> Pub<M> {
    /// Publishes one message, every frame id in it prefixed with the node's `frame_prefix`
    /// (an empty frame id stays empty: it names no frame).
    ///
    /// A reliable send window that stays full past its blocking time (a matched reader that
    /// died without leaving acknowledges nothing more) is not an error: the sample is
    /// dropped, counted and logged once per streak, and while the streak lasts a publication
    /// does not wait at all, so the node's loop keeps its pace (faults.rs). Any other write
    /// error is returned.
    pub fn publish(&self, mut msg: M) -> Result<(), WireError> {
        if !self.frame_prefix.is_empty() {
            msg.visit_frame_ids(&mut |frame| prefix_frame(&self.frame_prefix, frame));
        }
        let sent = match &self.inner {
            PubInner::Plain(p) if self.full.streak.in_streak() => p
                .async_publish(msg)
                .now_or_never()
                .map_or(Err(WriteError::WouldBlock { data: () }), |r| {
                    r.map_err(WriteError::forget_data)
                }),
            PubInner::Plain(p) => p.publish(msg).map_err(WriteError::forget_data),
            PubInner::Latched(l) => l.publish(msg),
        };
        match sent {
            Ok(()) => {
                self.full.ok();
                Ok(())
            }
            Err(WriteError::WouldBlock { .. }) => {
                self.full.fault(|| {
                    "reliable send window full (a reader stopped acknowledging: gone without \
                     leaving?)"
                        .to_owned()
                });
                Ok(())
            }
            Err(e) => Err(WireError::Publish {
                topic: self.topic.clone(),
                reason: e.to_string(),
            }),
        }
    }

    /// Publications dropped so far because the send window was full.
    pub fn dropped_full(&self) -> u64 {
        self.full.streak.total()
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// This publisher without fault reports (the logger's own `/rosout`).
    pub(crate) fn quiet(mut self) -> Pub<M> {
        self.full.log = None;
        self
    }
}

/// The error of creating the `what` (topic, publisher, …) of the resolved `name`.
fn create(what: &'static str, name: &str, reason: String) -> WireError {
    WireError::Create {
        what,
        name: name.to_owned(),
        reason,
    }
}

/// Puts `prefix` in front of a non-empty `frame`.
fn prefix_frame(prefix: &str, frame: &mut String) {
    if !frame.is_empty() {
        frame.insert_str(0, prefix);
    }
}

/// The logger name rcl gives node `name` in namespace `ns`: the namespace without its
/// leading `/`, each `/` turned into `.`, then `.name` (`/robot1/sim` → `robot1.sim`);
/// the bare name at the root (rcl's `rcl_create_node_logger_name`).
pub fn logger_name(ns: &str, name: &str) -> String {
    match ns.trim_start_matches('/') {
        "" => name.to_owned(),
        rest => format!("{}.{name}", rest.trim_end_matches('/').replace('/', ".")),
    }
}

/// A typed subscription on a resolved topic.
///
/// A sample that does not decode (wrong CDR under our type name, cut short, an absurd
/// sequence length) is dropped, counted and logged once per streak, and the next one is
/// read (faults.rs): one hostile or broken peer does not end the node. Only errors of the
/// DDS stack itself (a poisoned lock, an internal error) are returned.
pub struct Sub<M: RosMsg> {
    inner: ros2_client::Subscription<M>,
    topic: String,
    /// Samples that did not decode.
    bad: LoggedStreak,
}

impl<M: RosMsg> Sub<M> {
    /// Counts a sample that did not decode (`Ok`), or passes on an error of the stack.
    fn skip(&self, e: ReadError) -> Result<(), WireError> {
        self.bad
            .undecodable("sample", e)
            .map_err(|e| WireError::Take {
                topic: self.topic.clone(),
                reason: e.to_string(),
            })
    }

    /// A sample that decoded.
    fn good<T>(&self, m: T) -> T {
        self.bad.ok();
        m
    }

    /// Takes one waiting message that decodes, if any (samples that do not decode are
    /// skipped, see [`Sub`]).
    pub fn try_recv(&self) -> Result<Option<M>, WireError> {
        loop {
            match self.inner.take() {
                Ok(m) => return Ok(m.map(|(m, _)| self.good(m))),
                Err(e) => self.skip(e)?,
            }
        }
    }

    /// Waits for the next message that decodes.
    pub async fn recv(&self) -> Result<M, WireError> {
        loop {
            match self.inner.async_take().await {
                Ok((m, _)) => return Ok(self.good(m)),
                Err(e) => self.skip(e)?,
            }
        }
    }

    /// Waits for the next message that decodes and its source (publish) timestamp.
    pub async fn recv_with_time(&self) -> Result<(M, Option<Time>), WireError> {
        loop {
            match self.inner.async_take().await {
                Ok((m, info)) => {
                    let t = info
                        .source_timestamp()
                        .map(|t| Time::from_nanos(t.to_nanos()));
                    return Ok((self.good(m), t));
                }
                Err(e) => self.skip(e)?,
            }
        }
    }

    /// A stream of the messages that decode (and errors of the stack).
    pub fn stream(&self) -> impl futures::stream::FusedStream<Item = Result<M, WireError>> + '_ {
        self.inner.async_stream().filter_map(move |r| {
            futures::future::ready(match r {
                Ok((m, _)) => Some(Ok(self.good(m))),
                Err(e) => self.skip(e).err().map(Err),
            })
        })
    }

    /// Samples dropped so far because they did not decode.
    pub fn undecodable(&self) -> u64 {
        self.bad.streak.total()
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// A message as ros2-client's service API wants it (`ros2_client::Message`); the CDR is
/// that of the wrapped type.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(transparent)]
pub struct Wire<M>(pub M);

impl<M: RosMsg> ros2_client::Message for Wire<M> {}

/// A service server with typed request and response.
///
/// A request that does not decode is dropped, counted and logged once per streak, as a
/// subscription's sample (faults.rs): the caller's call times out, the node goes on.
pub struct ServiceServer<Req: RosMsg, Resp: RosMsg> {
    inner: ros2_client::Server<Wire<Req>, Wire<Resp>>,
    name: String,
    /// Requests that did not decode.
    bad: LoggedStreak,
}

impl<Req: RosMsg, Resp: RosMsg> ServiceServer<Req, Resp> {
    /// Answers every waiting request with `handler`; returns how many were answered.
    pub fn serve_pending(&self, mut handler: impl FnMut(Req) -> Resp) -> Result<usize, WireError> {
        let mut n = 0;
        loop {
            match self.inner.receive_request() {
                Ok(Some((id, Wire(req)))) => {
                    self.bad.ok();
                    self.inner
                        .send_response(id, Wire(handler(req)))
                        .map_err(|e| self.failed("response", format!("{e:?}")))?;
                    n += 1;
                }
                Ok(None) => return Ok(n),
                Err(e) => self.skip(e)?,
            }
        }
    }

    /// Counts a request that did not decode (`Ok`), or passes on an error of the stack.
    fn skip(&self, e: ReadError) -> Result<(), WireError> {
        self.bad
            .undecodable("request", e)
            .map_err(|e| self.failed("request", format!("{e:?}")))
    }

    fn failed(&self, what: &'static str, reason: String) -> WireError {
        WireError::Service {
            service: self.name.clone(),
            what,
            reason,
        }
    }

    /// The requests as they arrive; answer each with [`ServiceServer::respond`]. Make the
    /// stream once, outside the node's loop: it registers with the DDS reader once, not on
    /// every turn of the loop.
    pub fn requests(
        &self,
    ) -> impl futures::stream::FusedStream<Item = Result<Pending<Req>, WireError>> + '_ {
        self.inner.receive_request_stream().filter_map(move |r| {
            futures::future::ready(match r {
                Ok((id, Wire(request))) => {
                    self.bad.ok();
                    Some(Ok(Pending { id, request }))
                }
                Err(e) => self.skip(e).err().map(Err),
            })
        })
    }

    /// Sends the response to a request from [`ServiceServer::requests`].
    /// (A [`Pending::split`] request is answered with its request-less half.)
    pub fn respond<R>(&self, pending: Pending<R>, response: Resp) -> Result<(), WireError> {
        self.inner
            .send_response(pending.id, Wire(response))
            .map_err(|e| self.failed("response", format!("{e:?}")))
    }

    /// The resolved service name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// A service client with typed request and response.
///
/// A response that does not decode (wrong CDR from a server under our type name, cut
/// short) is dropped, counted and logged once per streak, as a subscription's sample: a
/// call then waits on for a good one (the caller's own limit ends it), and the node goes
/// on. Only an error of the DDS stack itself is an `Err`.
pub struct ServiceClient<Req: RosMsg, Resp: RosMsg> {
    inner: ros2_client::Client<Wire<Req>, Wire<Resp>>,
    name: String,
    /// Responses that did not decode.
    bad: LoggedStreak,
}

impl<Req: RosMsg, Resp: RosMsg> ServiceClient<Req, Resp> {
    /// Sends `request` without waiting for its response (see [`ServiceClient::try_response`]);
    /// the request's id, which its response carries.
    pub fn send(&self, request: Req) -> Result<RmwRequestId, WireError> {
        self.inner
            .send_request(Wire(request))
            .map_err(|e| self.failed("request", format!("{e:?}")))
    }

    /// The next response that came and decodes, to any request this client sent, if any,
    /// with the id of the request it answers.
    pub fn try_response(&self) -> Result<Option<(RmwRequestId, Resp)>, WireError> {
        loop {
            match self.inner.receive_response() {
                Ok(r) => {
                    return Ok(r.map(|(id, Wire(resp))| {
                        self.bad.ok();
                        (id, resp)
                    }));
                }
                Err(e) => self.skip(e)?,
            }
        }
    }

    /// Sends `request` and waits for its response (responses to this client's other
    /// requests are passed over). Waits as long as no good response comes: bound it
    /// with a timer.
    pub async fn call(&self, request: Req) -> Result<Resp, WireError> {
        let id = self
            .inner
            .async_send_request(Wire(request))
            .await
            .map_err(|e| self.failed("request", format!("{e:?}")))?;
        loop {
            match self.inner.async_receive_response(id).await {
                Ok(Wire(resp)) => {
                    self.bad.ok();
                    return Ok(resp);
                }
                Err(e) => self.skip(e)?,
            }
        }
    }

    /// Responses dropped so far because they did not decode.
    pub fn undecodable(&self) -> u64 {
        self.bad.streak.total()
    }

    /// The resolved service name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Counts a response that did not decode (`Ok`), or passes on an error of the stack.
    fn skip(&self, e: ReadError) -> Result<(), WireError> {
        self.bad
            .undecodable("response", e)
            .map_err(|e| self.failed("response", format!("{e:?}")))
    }

    fn failed(&self, what: &'static str, reason: String) -> WireError {
        WireError::Service {
            service: self.name.clone(),
            what,
            reason,
        }
    }
}

/// A service request taken from [`ServiceServer::requests`], waiting for its response.
pub struct Pending<Req> {
    id: ros2_client::service::RmwRequestId,
    /// The request.
    pub request: Req,
}

impl<Req> Pending<Req> {
    /// The request taken out, and what answers it ([`ServiceServer::respond`]).
    pub fn split(self) -> (Pending<()>, Req) {
        (
            Pending {
                id: self.id,
                request: (),
            },
            self.request,
        )
    }
}

/// Which peers discovery reaches: ROS 2 Jazzy's `ROS_AUTOMATIC_DISCOVERY_RANGE`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// `SUBNET` (the default, also unset, empty or `SYSTEM_DEFAULT`): every interface.
    Subnet,
    /// `LOCALHOST`: this machine only; the participant advertises and uses loopback only.
    Localhost,
}

/// Reads the discovery range from `ROS_AUTOMATIC_DISCOVERY_RANGE` and the deprecated
/// `ROS_LOCALHOST_ONLY` (`1` means LOCALHOST and wins, as in rcl). `OFF` is refused: ros2-client
/// cannot keep a participant from discovering others on the same host.
pub fn discovery_range_from(
    range: Option<&str>,
    localhost_only: Option<&str>,
) -> Result<DiscoveryRange, InitError> {
    if localhost_only.map(str::trim) == Some("1") {
        return Ok(DiscoveryRange::Localhost);
    }
    match range.map(str::trim).unwrap_or("") {
        "" | "SUBNET" | "SYSTEM_DEFAULT" => Ok(DiscoveryRange::Subnet),
        "LOCALHOST" => Ok(DiscoveryRange::Localhost),
        "OFF" => Err(InitError::DiscoveryRange(
            "OFF is not supported here (use LOCALHOST or a ROS_DOMAIN_ID of its own)".into(),
        )),
        other => Err(InitError::DiscoveryRange(format!(
            "'{other}': expected SUBNET, LOCALHOST or SYSTEM_DEFAULT"
        ))),
    }
}

/// [`discovery_range_from`] on this process's environment.
pub fn discovery_range_from_env() -> Result<DiscoveryRange, InitError> {
    let range = std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").ok();
    let localhost_only = std::env::var("ROS_LOCALHOST_ONLY").ok();
    discovery_range_from(range.as_deref(), localhost_only.as_deref())
}

/// An unsecured DDS context on `domain_id` with discovery limited to `range` (for tools that
/// are not nodes; a node's context is made by [`new_secured_context`] from its security
/// set-up).
pub fn new_context(domain_id: u16, range: DiscoveryRange) -> Result<Context, InitError> {
    new_secured_context(domain_id, range, None)
}

/// A DDS context on `domain_id` with discovery limited to `range`, secured with the SROS2
/// enclave directory `enclave` when given (security.rs: rustdds's builtin authentication,
/// access control and cryptography read its six files under their SROS2 names).
///
/// LOCALHOST advertises only 127.0.0.1: rustdds answers every reliable sample with an
/// ACKNACK to each unicast address its writer advertised, so on a host with one network
/// interface the default range sends every ACKNACK twice (once to the interface address,
/// once to loopback). Same-host peers then find each other through rustdds's unicast
/// SPDP announcements to the localhost ports, as Fast DDS does through its localhost
/// initial peers.
pub fn new_secured_context(
    domain_id: u16,
    range: DiscoveryRange,
    enclave: Option<&std::path::Path>,
) -> Result<Context, InitError> {
    let mut builder = rustdds::DomainParticipantBuilder::new(domain_id);
    if range == DiscoveryRange::Localhost {
        builder = builder.with_only_networks([std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST)]);
    }
    if let Some(dir) = enclave {
        // SROS2 keys are not password-protected (`openssl req -nodes`), and rustdds reads
        // no encrypted key.
        builder = builder.builtin_security(
            rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                dir,
                String::new(),
            ),
        );
    }
    let participant = builder.build().map_err(|e| match enclave {
        Some(dir) => InitError::Dds(format!(
            "SECURITY: participant with enclave files in {} refused: {e}",
            dir.display()
        )),
        None => InitError::Dds(format!("{e:?}")),
    })?;
    Context::from_domain_participant(participant).map_err(|e| InitError::Dds(format!("{e:?}")))
}

/// The context of a process on `domain_id`: the discovery range and DDS Security from the
/// environment (`ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_SECURITY_*`, security.rs), `enclave`
/// the `--enclave` argument if any. Returns how it is secured, for the node to log.
pub fn context_from_env(
    domain_id: u16,
    enclave: Option<&str>,
) -> Result<(Context, Security), InitError> {
    let range = discovery_range_from_env()?;
    let security = security_from(&SecurityEnv::from_env(), enclave)?;
    let dir = match &security {
        Security::Enclave { dir, .. } => Some(dir.as_path()),
        Security::Off { .. } => None,
    };
    Ok((new_secured_context(domain_id, range, dir)?, security))
}

/// How long a node's DDS participant outlives the node at shutdown [s]: dropping the
/// ros2-client node publishes, reliably, the `ros_discovery_info` without it (how rclpy's
/// graph learns that the node left), and the participant's dispose after it goes once,
/// best effort. Dropped at once, a lost packet of the former was never sent again and peers
/// kept the node for rustdds's 50 s participant lease (`sigint_stops_the_node_cleanly_and_it_
/// leaves_the_graph`, twice in full runs under load); meanwhile the writer's 0.1 s heartbeats
/// have the reader ask for what it missed.
const LEAVE_LINGER_S: f64 = 0.3;

/// The node's context; on drop it waits [`LEAVE_LINGER_S`] before letting it go. The
/// node's fields drop in order, the ros2-client node (which leaves the graph) before this.
struct LingeringContext(Context);

impl Drop for LingeringContext {
    fn drop(&mut self) {
        std::thread::sleep(std::time::Duration::from_secs_f64(LEAVE_LINGER_S));
    }
}

/// The parts of a running node that do not depend on its parameter type.
pub struct NodeRuntimeCore {
    node: Arc<Mutex<ros2_client::Node>>,
    /// Drops superseded latched writers; started with the first latched publisher.
    retirer: Option<(Retirer, std::thread::JoinHandle<()>)>,
    /// After `node` (fields drop in order).
    context: LingeringContext,
    name: String,
    namespace: String,
    remaps: Vec<crate::args::Remap>,
    clock: Clock,
    logger: Logger,
    shutdown: Shutdown,
    frame_prefix: Arc<str>,
    types: Arc<TypeRegistry>,
}

impl NodeRuntimeCore {
    /// Resolves a topic or service name with namespace and remaps.
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        names::resolve(name, &self.namespace, &self.name, &self.remaps)
    }

    /// `name` resolved, and as ros2-client's [`Name`]; public for the nodes that make
    /// ros2-client endpoints of their own (a service client).
    pub fn ros_name(&self, name: &str) -> Result<(String, Name), WireError> {
        let resolved = self.resolve(name)?;
        match Name::parse(&resolved) {
            Ok(ros) => Ok((resolved, ros)),
            Err(e) => Err(WireError::BadName {
                name: resolved,
                reason: format!("{e:?}"),
            }),
        }
    }

    /// A publisher of `M` on `name` (resolved) with `qos`. A transient-local one gives late
    /// joiners the newest sample only, as rclcpp does, or with a lifespan in `qos` none
    /// older than that (latched.rs says how and why).
    pub fn publisher<M: RosMsg>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Pub<M>, WireError> {
        let (resolved, ros) = self.ros_name(name)?;
        let info = M::INFO;
        self.types.register(info);
        let topic = self
            .ros_node()
            .create_topic(&ros, MessageTypeName::new(info.package, info.name), &qos)
            .map_err(|e| create("topic", &resolved, format!("{e:?}")))?;
        let inner = if qos.durability == ros2_client::qos::Durability::TransientLocal {
            let retirer = match &self.retirer {
                Some((r, _)) => r.clone(),
                None => self.retirer.insert(Retirer::start()?).0.clone(),
            };
            let retention = qos.lifespan.map_or(Retention::NEWEST, Retention::lifespan);
            PubInner::Latched(
                Latched::new(
                    Arc::clone(&self.node),
                    self.context.0.clone(),
                    topic,
                    qos,
                    retention,
                    retirer,
                )
                .map_err(|e| create("publisher", &resolved, e.to_string()))?,
            )
        } else {
            PubInner::Plain(Box::new(
                self.ros_node()
                    .create_publisher::<M>(&topic, Some(qos))
                    .map_err(|e| create("publisher", &resolved, format!("{e:?}")))?,
            ))
        };
        Ok(Pub {
            inner,
            full: LoggedStreak {
                streak: Streak::new(format!("publish on {resolved}")),
                log: Some(self.logger.clone()),
            },
            topic: resolved,
            frame_prefix: Arc::clone(&self.frame_prefix),
        })
    }

    /// A subscription of `M` on `name` (resolved) with `qos`.
    pub fn subscription<M: RosMsg>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Sub<M>, WireError> {
        let (resolved, ros) = self.ros_name(name)?;
        let info = M::INFO;
        self.types.register(info);
        let mut node = self.ros_node();
        let topic = node
            .create_topic(&ros, MessageTypeName::new(info.package, info.name), &qos)
            .map_err(|e| create("topic", &resolved, format!("{e:?}")))?;
        let inner = node
            .create_subscription::<M>(&topic, Some(qos))
            .map_err(|e| create("subscription", &resolved, format!("{e:?}")))?;
        Ok(Sub {
            inner,
            bad: LoggedStreak {
                streak: Streak::new(resolved.clone()),
                log: Some(self.logger.clone()),
            },
            topic: resolved,
        })
    }

    /// A service server `name` of type `package/srv/type_name`.
    pub fn service_server<Req: RosMsg, Resp: RosMsg>(
        &mut self,
        name: &str,
        package: &str,
        type_name: &str,
    ) -> Result<ServiceServer<Req, Resp>, WireError> {
        let (resolved, ros) = self.ros_name(name)?;
        let inner = self
            .ros_node()
            .create_server::<Wire<Req>, Wire<Resp>>(
                ServiceMapping::Enhanced,
                &ros,
                &ServiceTypeName::new(package, type_name),
                qos::services(),
                qos::services(),
            )
            .map_err(|e| create("service", &resolved, format!("{e:?}")))?;
        Ok(ServiceServer {
            inner,
            bad: LoggedStreak {
                streak: Streak::new(resolved.clone()),
                log: Some(self.logger.clone()),
            },
            name: resolved,
        })
    }

    /// A service client of `name` of type `package/srv/type_name`.
    pub fn service_client<Req: RosMsg, Resp: RosMsg>(
        &mut self,
        name: &str,
        package: &str,
        type_name: &str,
    ) -> Result<ServiceClient<Req, Resp>, WireError> {
        let (resolved, ros) = self.ros_name(name)?;
        let inner = self
            .ros_node()
            .create_client::<Wire<Req>, Wire<Resp>>(
                ServiceMapping::Enhanced,
                &ros,
                &ServiceTypeName::new(package, type_name),
                qos::services(),
                qos::services(),
            )
            .map_err(|e| create("service client", &resolved, format!("{e:?}")))?;
        Ok(ServiceClient {
            inner,
            bad: LoggedStreak {
                streak: Streak::new(resolved.clone()),
                log: Some(self.logger.clone()),
            },
            name: resolved,
        })
    }

    /// The node's clock (sim time when `use_sim_time` is true).
    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    /// The node's logger.
    pub fn logger(&self) -> &Logger {
        &self.logger
    }

    /// The `frame_prefix` parameter (empty by default): every [`Pub`] of this node puts it
    /// in front of each frame id it publishes. A node comparing a received frame id with
    /// its own frames compares with [`NodeRuntimeCore::frame`] of them.
    pub fn frame_prefix(&self) -> &str {
        &self.frame_prefix
    }

    /// `id` as this node publishes it: with the `frame_prefix` in front.
    pub fn frame(&self, id: &str) -> String {
        let mut frame = id.to_owned();
        prefix_frame(&self.frame_prefix, &mut frame);
        frame
    }

    /// The node's stop flag (set by SIGINT/SIGTERM).
    pub fn shutdown(&self) -> &Shutdown {
        &self.shutdown
    }

    /// Node name (after `__node` remapping).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Namespace (after `__ns` remapping), `/` at the root.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// Fully qualified node name.
    pub fn fqn(&self) -> String {
        fqn(&self.namespace, &self.name)
    }

    /// DDS domain.
    pub fn domain_id(&self) -> u16 {
        self.context.0.domain_id()
    }

    /// The underlying ros2-client context (for raw DDS use, e.g. the recorder).
    pub fn context(&self) -> &Context {
        &self.context.0
    }

    /// The underlying ros2-client node (shared with the latched publishers, which make
    /// writers on it).
    pub fn ros_node(&self) -> std::sync::MutexGuard<'_, ros2_client::Node> {
        // A panic while holding the lock leaves the node usable: take it back.
        self.node
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl Drop for NodeRuntimeCore {
    /// Drops the superseded latched writers and pending expiries now, so that nothing of the
    /// node's DDS side outlives the node in the retirer thread.
    fn drop(&mut self) {
        if let Some((retirer, thread)) = self.retirer.take() {
            retirer.stop();
            let _ = thread.join();
        }
    }
}

fn fqn(ns: &str, name: &str) -> String {
    if ns == "/" {
        format!("/{name}")
    } else {
        format!("{ns}/{name}")
    }
}

/// A running node with parameters `P`.
pub struct NodeRuntime<P: NodeParams> {
    core: NodeRuntimeCore,
    shared: Arc<Shared<P>>,
    updates: async_channel::Receiver<P>,
    own_args: Vec<String>,
    use_sim_time: bool,
    /// The parameter services' thread; joined on drop, before the DDS participant goes.
    param_thread: Option<std::thread::JoinHandle<()>>,
    /// SIGINT/SIGTERM to this node's shutdown, unhooked with the node.
    _signals: crate::shutdown::SignalHooks,
}

impl<P: NodeParams> Drop for NodeRuntime<P> {
    /// Stops the parameter services and waits for them, so their DDS writers leave while
    /// the participant's event loop still runs. (Dropped after it, each writer's removal
    /// finds the loop gone and rustdds logs `Cannot remove Writer … Disconnected`.)
    fn drop(&mut self) {
        self.core.shutdown.request();
        if let Some(t) = self.param_thread.take() {
            let _ = t.join();
        }
    }
}

impl<P: NodeParams> std::ops::Deref for NodeRuntime<P> {
    type Target = NodeRuntimeCore;
    fn deref(&self) -> &NodeRuntimeCore {
        &self.core
    }
}

impl<P: NodeParams> std::ops::DerefMut for NodeRuntime<P> {
    fn deref_mut(&mut self) -> &mut NodeRuntimeCore {
        &mut self.core
    }
}

/// Parses arguments and parameters without touching DDS: the part of start-up that can
/// fail on user input. Returns the args, the node name, namespace and the parameter table.
pub fn configure<P: NodeParams>(
    default_name: &str,
    argv: Vec<String>,
) -> Result<(RosArgs, String, String, ParamTable, P), InitError> {
    let args = RosArgs::parse(argv)?;
    let name = args
        .node_name
        .clone()
        .unwrap_or_else(|| default_name.to_owned());
    NodeName::new("/", &name).map_err(|e| NameError {
        name: name.clone(),
        reason: leak_reason(e),
    })?;
    let namespace = names::normalise_namespace(args.namespace.as_deref().unwrap_or("/"))?;
    let mut table = ParamTable::defaults::<P>();
    table.load(&fqn(&namespace, &name), &args.params_files, &args.params)?;
    table.frame_prefix()?;
    let params = table.to_params::<P>()?;
    Ok((args, name, namespace, table, params))
}

fn leak_reason(e: ros2_client::names::NameError) -> &'static str {
    match e {
        ros2_client::names::NameError::Empty => "empty",
        _ => "node names use letters, digits and '_', not starting with a digit",
    }
}

impl<P: NodeParams> NodeRuntime<P> {
    /// Starts the node `default_name` from the process's command line and environment.
    /// On any start-up error prints one line `NAME: error: …` and exits with status 2.
    pub fn from_env(default_name: &str) -> NodeRuntime<P> {
        match Self::init(default_name, std::env::args().collect()) {
            Ok(n) => n,
            Err(e) => {
                eprintln!("{default_name}: error: {e}");
                std::process::exit(2);
            }
        }
    }

    /// Starts the node from `argv` (program name first) on `ROS_DOMAIN_ID`.
    pub fn init(default_name: &str, argv: Vec<String>) -> Result<NodeRuntime<P>, InitError> {
        Self::init_on_domain(default_name, argv, domain_id_from_env()?)
    }

    /// Starts the node from `argv` (program name first) on DDS domain `domain_id`, whatever
    /// the environment says (several nodes of one test process, each test on its own
    /// domain).
    pub fn init_on_domain(
        default_name: &str,
        argv: Vec<String>,
        domain_id: u16,
    ) -> Result<NodeRuntime<P>, InitError> {
        if domain_id > MAX_DOMAIN_ID {
            return Err(InitError::DomainId(domain_id.to_string()));
        }
        let (args, name, namespace, table, params) = configure::<P>(default_name, argv)?;
        let use_sim_time = table.use_sim_time();
        let frame_prefix: Arc<str> = table.frame_prefix()?.into();

        let (context, security) = context_from_env(domain_id, args.enclave.as_deref())?;
        let node_fqn = fqn(&namespace, &name);
        let (tx, updates) = async_channel::unbounded::<P>();
        let shared = Arc::new(Shared {
            table: Mutex::new(table),
            params: RwLock::new(params),
            updates: tx,
            fqn: node_fqn.clone(),
        });

        // No ros2-client Spinner: see param_services.rs for why the runtime serves
        // parameters itself.
        // ros2-client's own /rosout writer has depth 1 and keeps expired records; the
        // runtime publishes /rosout itself with rcl's QoS (below).
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let node_name = NodeName::new(&namespace, &name)
            .map_err(|e| InitError::Dds(format!("node name {node_fqn}: {e:?}")))?;
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| InitError::Dds(format!("{e:?}")))?;
        let services = ParamServices::create(&mut node, &node_fqn)
            .map_err(|e| InitError::Dds(e.to_string()))?;

        let clock = if use_sim_time {
            Clock::sim()
        } else {
            Clock::wall()
        };
        let min_level = args
            .log_level
            .as_deref()
            .and_then(Level::parse)
            .unwrap_or(Level::Info);
        let logger = Logger::new(
            &logger_name(&namespace, &name),
            min_level,
            clock.clone(),
            None,
        );
        let shutdown = Shutdown::new();
        let signals = shutdown
            .install_signal_handlers()
            .map_err(|e| InitError::Dds(format!("signal handlers: {e}")))?;
        let param_thread = {
            let (shared, shutdown, clock, log) = (
                Arc::clone(&shared),
                shutdown.clone(),
                clock.clone(),
                logger.clone(),
            );
            std::thread::Builder::new()
                .name("parameters".into())
                .spawn(move || smol::block_on(services.serve(shared, shutdown, clock, log)))
                .map_err(|e| InitError::Dds(format!("parameter services thread: {e}")))?
        };

        let mut core = NodeRuntimeCore {
            node: Arc::new(Mutex::new(node)),
            retirer: None,
            context: LingeringContext(context),
            name,
            namespace,
            remaps: args.remaps.clone(),
            clock,
            logger,
            shutdown,
            frame_prefix,
            types: Arc::default(),
        };
        let rosout = core
            .publisher::<msgs::Log>("/rosout", qos::rosout())?
            .quiet();
        core.logger.attach_rosout(rosout);
        match &security {
            Security::Enclave { enclave, dir } => core.logger.info(format!(
                "SECURITY: enclave {enclave} ({}): authenticated, access-controlled, encrypted",
                dir.display()
            )),
            Security::Off { warning: Some(w) } => core.logger.warn(w),
            Security::Off { warning: None } => {}
        }
        if use_sim_time {
            core.start_sim_time_feed()?;
        }
        core.start_type_description_service()?;
        Ok(NodeRuntime {
            core,
            shared,
            updates,
            own_args: args.own,
            use_sim_time,
            param_thread: Some(param_thread),
            _signals: signals,
        })
    }

    /// The current parameters (after any accepted `set_parameters`).
    pub fn params(&self) -> P {
        self.shared
            .params
            .read()
            .map(|p| p.clone())
            .unwrap_or_default()
    }

    /// Parameter sets accepted at run time, each as the whole new parameter struct.
    pub fn param_updates(&self) -> async_channel::Receiver<P> {
        self.updates.clone()
    }

    /// The non-ROS arguments, program name first.
    pub fn own_args(&self) -> &[String] {
        &self.own_args
    }

    /// Whether the node runs on sim time.
    pub fn use_sim_time(&self) -> bool {
        self.use_sim_time
    }
}

impl NodeRuntimeCore {
    /// Serves `~/get_type_description` on a thread of its own (see type_description.rs).
    fn start_type_description_service(&mut self) -> Result<(), WireError> {
        let server = self.service_server(
            "~/get_type_description",
            "type_description_interfaces",
            "GetTypeDescription",
        )?;
        let (types, shutdown, logger) = (
            Arc::clone(&self.types),
            self.shutdown.clone(),
            self.logger.clone(),
        );
        std::thread::Builder::new()
            .name("type_description".into())
            .spawn(move || smol::block_on(type_description::serve(server, types, shutdown, logger)))
            .map_err(|e| WireError::Thread {
                what: "type description service",
                reason: e.to_string(),
            })?;
        Ok(())
    }

    /// Subscribes `/clock` and makes the node's clock read it (lazily: see clock.rs).
    fn start_sim_time_feed(&mut self) -> Result<(), WireError> {
        let sub = Arc::new(
            self.subscription::<msgs::Clock>("/clock", qos::clock())?
                .inner,
        );
        self.clock.attach(sub);
        Ok(())
    }

    /// Waits (blocking) for the first `/clock` on a sim-time node; logs while waiting.
    /// Returns false if shutdown was requested first.
    pub fn wait_for_clock(&self) -> bool {
        if !self.clock.is_sim() {
            return true;
        }
        let mut warned = false;
        while !self
            .clock
            .wait_for_first_blocking(Duration::from_millis(200))
        {
            if self.shutdown.is_requested() {
                return false;
            }
            if !warned {
                self.logger.info("use_sim_time is true: waiting for /clock");
                warned = true;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logger_names_follow_rcl() {
        assert_eq!(logger_name("/", "sim"), "sim");
        assert_eq!(logger_name("/robot1", "sim"), "robot1.sim");
        assert_eq!(logger_name("/a/b", "c"), "a.b.c");
    }

    #[test]
    fn empty_frame_ids_stay_empty() {
        let mut f = String::new();
        prefix_frame("robot1/", &mut f);
        assert_eq!(f, "");
        let mut f = "odom".to_owned();
        prefix_frame("robot1/", &mut f);
        assert_eq!(f, "robot1/odom");
    }

    #[test]
    fn discovery_range_follows_rcl_s_variables() {
        let r = |range, only| discovery_range_from(range, only).map_err(|e| e.to_string());
        assert_eq!(r(None, None), Ok(DiscoveryRange::Subnet));
        assert_eq!(r(Some(""), None), Ok(DiscoveryRange::Subnet));
        assert_eq!(r(Some("SYSTEM_DEFAULT"), None), Ok(DiscoveryRange::Subnet));
        assert_eq!(r(Some("SUBNET"), Some("0")), Ok(DiscoveryRange::Subnet));
        assert_eq!(r(Some("LOCALHOST"), None), Ok(DiscoveryRange::Localhost));
        // The deprecated ROS_LOCALHOST_ONLY=1 still means localhost, whatever the range says.
        assert_eq!(r(Some("SUBNET"), Some("1")), Ok(DiscoveryRange::Localhost));
        let off = r(Some("OFF"), None).unwrap_err();
        assert!(
            off.starts_with("ROS_AUTOMATIC_DISCOVERY_RANGE=OFF is not supported"),
            "{off}"
        );
        let bad = r(Some("localhost"), None).unwrap_err();
        assert_eq!(
            bad,
            "ROS_AUTOMATIC_DISCOVERY_RANGE='localhost': expected SUBNET, LOCALHOST or SYSTEM_DEFAULT"
        );
    }
}
