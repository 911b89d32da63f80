//! `viz` node: a Foxglove WebSocket server (the official `foxglove` crate) that forwards
//! every topic of the DDS graph as raw CDR with its `ros2msg` schema, and publishes
//! `/viz/markers` (sonar cones, the planned path, the policy's greedy actions). Channel
//! bookkeeping and marker building are in the crate's core; this file wires DDS and server.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use anyhow::{Context as _, anyhow};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, RawChannel, Schema, WebSocketServer};
use msgs::{MarkerArray, RosMsg, to_cdr};
use node_runtime::{NodeRuntime, qos};
use recorder::graph::{Offer, RawReader, graph_topics, raw_reader, timestamp_ns};
use recorder::qos::{QosProfile, Reliability, request_for_offers};
use rustdds::{QosPolicyBuilder, RTPSEntity};
use viz::{
    ChannelSchema, Channels, MESSAGE_ENCODING, MarkerState, RateLimit, SCHEMA_ENCODING, VizParams,
};

/// Samples per topic DDS holds for the bridge before dropping the oldest.
const CACHE_SAMPLES: i32 = 64;
/// Samples taken from one reader per round, so a busy topic cannot starve the others.
const TAKE_BATCH: usize = 256;

/// The last sample of each latched (transient local) channel, sent to a client when it
/// subscribes, as a late DDS subscriber would get it.
#[derive(Default)]
struct Latched(Mutex<LastSamples>);

/// Channel id → the channel and its last payload.
type LastSamples = HashMap<u64, (Arc<RawChannel>, Vec<u8>)>;

impl Latched {
    fn lock(&self) -> std::sync::MutexGuard<'_, LastSamples> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl ServerListener for Latched {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let id = u64::from(channel.id());
        if let Some((ch, payload)) = self.lock().get(&id) {
            ch.log_to_sink(payload, client.sink_id());
        }
    }
}

struct Forwarded {
    raw: RawReader,
    channel: Arc<RawChannel>,
    latched: bool,
    limit: RateLimit,
    /// Takes that failed, counted and logged once per streak.
    takes: node_runtime::Streak,
}

fn channel(topic: &str, schema: &ChannelSchema) -> anyhow::Result<Arc<RawChannel>> {
    ChannelBuilder::new(topic)
        .message_encoding(MESSAGE_ENCODING)
        .schema(Schema::new(
            schema.name.clone(),
            SCHEMA_ENCODING,
            schema.text.clone().into_bytes(),
        ))
        .build_raw()
        .map_err(|e| anyhow!("advertising {topic}: {e}"))
}

/// The QoS the bridge asks of a topic's writers: a latched (transient local) topic as
/// offered, so a late joiner gets its sample; any other best effort, so the bridge never
/// holds up a reliable writer of the loop with acknowledgements it does not need.
fn request(offers: &[Offer]) -> QosProfile {
    let profiles: Vec<QosProfile> = offers.iter().map(|o| o.1).collect();
    let mut q = request_for_offers(&profiles);
    if !q.is_transient_local() {
        q.reliability = Reliability::BestEffort;
    }
    q
}

fn main() {
    let mut node = NodeRuntime::<VizParams>::from_env("viz");
    if let Err(e) = run(&mut node) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

fn run(node: &mut NodeRuntime<VizParams>) -> anyhow::Result<()> {
    let p = node.params();
    let policy = if p.policy_file.is_empty() {
        None
    } else {
        Some(
            grid_policy::Policy::load(std::path::Path::new(&p.policy_file))
                .map_err(|e| anyhow!("parameter 'policy_file': {e}"))?,
        )
    };
    let markers_pub = node.publisher::<MarkerArray>("viz/markers", qos::reliable(1))?;
    let markers_topic = markers_pub.topic().to_owned();
    let port = u16::try_from(p.port).map_err(|_| anyhow!("parameter 'port': {}", p.port))?;
    let latched = Arc::new(Latched::default());
    let server = WebSocketServer::new()
        .name("viz")
        .bind(p.address.clone(), port)
        .listener(latched.clone())
        .start_blocking()
        .map_err(|e| anyhow!("Foxglove server on {}:{port}: {e}", p.address))?;
    let log = node.logger().clone();
    log.info(format!(
        "Foxglove WebSocket server on ws://{}:{} (open Foxglove, Open connection → Foxglove WebSocket)",
        p.address,
        server.port()
    ));
    let own_markers = channel(
        &markers_topic,
        &viz::schema_for(MarkerArray::INFO.full_name().as_str())
            .context("no MarkerArray schema")?,
    )?;

    let dp = node.context().domain_participant();
    let subscriber = dp
        .create_subscriber(&QosPolicyBuilder::new().build())
        .map_err(|e| anyhow!("creating the DDS subscriber: {e}"))?;
    let mut book = Channels::new();
    let mut forwarded: BTreeMap<String, Forwarded> = BTreeMap::new();
    let mut state = MarkerState::new(policy, &p.map_frame_id);
    let discovery = Duration::from_secs_f64(p.discovery_period);
    let markers_period = Duration::from_secs_f64(p.markers_period);
    let (mut last_discovery, mut last_markers): (Option<Instant>, Instant) = (None, Instant::now());
    let shutdown = node.shutdown().clone();
    let started = Instant::now();
    while !shutdown.is_requested() {
        if last_discovery.is_none_or(|t| t.elapsed() >= discovery) {
            last_discovery = Some(Instant::now());
            let offers = graph_topics(&dp.discovered_writers(), dp.guid());
            let graph: BTreeMap<String, String> = offers
                .iter()
                .filter_map(|(t, o)| {
                    let ty = recorder::names::ros_type_from_dds(&o.first()?.0)?;
                    Some((t.clone(), ty))
                })
                .collect();
            let changes = book.update(&graph);
            for topic in changes.close {
                if let Some(f) = forwarded.remove(&topic) {
                    latched.lock().remove(&u64::from(f.channel.id()));
                    f.channel.close();
                    log.info(format!("unadvertised {topic}: no publisher left"));
                }
            }
            for (topic, ty) in changes.skipped {
                log.info(format!("not forwarding {topic}: no schema known for {ty}"));
            }
            for (topic, ty, schema) in changes.advertise {
                let offered = &offers[&topic];
                let made = raw_reader(
                    &dp,
                    &subscriber,
                    &topic,
                    offered,
                    Some(request(offered)),
                    Some(CACHE_SAMPLES),
                )
                .map_err(anyhow::Error::from)
                .and_then(|raw| Ok((channel(&topic, &schema)?, raw)));
                match made {
                    Ok((channel, raw)) => {
                        let latched = raw.request.is_transient_local();
                        log.info(format!("forwarding {topic} [{ty}]"));
                        let takes = node_runtime::Streak::new(format!("take on {topic}"));
                        forwarded.insert(
                            topic,
                            Forwarded {
                                raw,
                                channel,
                                latched,
                                limit: RateLimit::new(p.max_rate_hz),
                                takes,
                            },
                        );
                    }
                    Err(e) => log.warn(format!("not forwarding {topic}: {e}")),
                }
            }
        }
        let mut taken = 0usize;
        for (topic, f) in forwarded.iter_mut() {
            for _ in 0..TAKE_BATCH {
                match f.raw.reader.try_take_one() {
                    Ok(Some(sample)) => {
                        taken += 1;
                        if let Some(line) = f.takes.ok() {
                            log.info(line);
                        }
                        // A latched sample always passes: it is what a late client gets.
                        if !f.latched && !f.limit.admit(started.elapsed().as_secs_f64()) {
                            continue;
                        }
                        let payload = &sample.sample.0;
                        let log_ns = timestamp_ns(sample.receive_instant);
                        let publish_ns = sample.source_timestamp().map_or(log_ns, timestamp_ns);
                        f.channel.log_with_meta(
                            payload,
                            foxglove::PartialMetadata {
                                log_time: Some(publish_ns),
                            },
                        );
                        state.observe(topic, &f.raw.ros_type, payload);
                        if f.latched {
                            latched.lock().insert(
                                u64::from(f.channel.id()),
                                (f.channel.clone(), payload.clone()),
                            );
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        if let Some(line) = f.takes.fault(|| format!("{e:?}")) {
                            log.warn(line);
                        }
                        break;
                    }
                }
            }
        }
        if last_markers.elapsed() >= markers_period {
            last_markers = Instant::now();
            let m = state.markers(node.clock().now());
            if !m.markers.is_empty() {
                own_markers.log(&to_cdr(&m));
                markers_pub.publish(m)?;
            }
        }
        if taken == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    log.info("shutting down");
    server.stop().wait_blocking();
    Ok(())
}
