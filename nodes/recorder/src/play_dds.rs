//! `recorder play`: publish a bag's messages raw, each topic with its recorded type and QoS,
//! on the original timing scaled by the rate, optionally publishing `/clock` from bag time.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use log::{info, warn};
use recorder::names;
use recorder::play::{PlaybackClock, Remaps};
use recorder::qos::{Durability, QosProfile, Reliability};
use recorder::reader::BagReader;
use ros2_client::Context;
use rustdds::no_key::DataWriter;
use rustdds::{QosPolicyBuilder, TopicKind};

use recorder::graph::{RawBeWriter, RawCdr, RawLeWriter, dds_qos};

/// How to play.
#[derive(Debug, Clone)]
pub struct PlayOptions {
    pub rate: f64,
    pub looped: bool,
    /// Publish `/clock` at this rate [Hz] from bag time.
    pub clock_hz: Option<f64>,
    pub remaps: Remaps,
    /// Wait before the first message, so subscribers can match.
    pub delay: Duration,
    /// Before the delay, wait up to this long until every topic has a matched subscriber.
    pub wait_for_subscribers: Option<Duration>,
}

/// How long the player stays in the graph after its last sample is acknowledged.
///
/// An acknowledgement says a subscriber's DDS stack holds the sample, not that the
/// application took it. A rustdds (0.15) reliable reader makes every untaken sample of a
/// writer untakeable once that writer leaves the graph (the reader forgets the writer's
/// reliably-received marker), so leaving at once loses the last samples to any rustdds
/// subscriber that has not polled in the meantime, our own `recorder record` among them.
const LEAVE_GRACE: Duration = Duration::from_millis(500);

struct TopicWriter {
    name: String,
    topic: rustdds::Topic,
    qos: rustdds::QosPolicies,
    reliable: bool,
    le: Option<DataWriter<RawCdr, RawLeWriter>>,
    be: Option<DataWriter<RawCdr, RawBeWriter>>,
}

impl TopicWriter {
    fn publish(&mut self, publisher: &rustdds::Publisher, payload: Vec<u8>) -> anyhow::Result<()> {
        let big_endian = payload.get(1) == Some(&0x00);
        let result = if big_endian {
            if self.be.is_none() {
                self.be =
                    Some(publisher.create_datawriter_no_key(&self.topic, Some(self.qos.clone()))?);
            }
            self.be
                .as_ref()
                .map(|w| w.write(RawCdr(payload), None).map_err(|e| format!("{e:?}")))
        } else {
            if self.le.is_none() {
                self.le =
                    Some(publisher.create_datawriter_no_key(&self.topic, Some(self.qos.clone()))?);
            }
            self.le
                .as_ref()
                .map(|w| w.write(RawCdr(payload), None).map_err(|e| format!("{e:?}")))
        };
        if let Some(Err(e)) = result {
            warn!("{}: publish failed: {e}", self.name);
        }
        Ok(())
    }

    fn wait_acked(&self, max_wait: Duration) {
        if !self.reliable {
            return;
        }
        if let Some(w) = &self.le {
            let _ = w.wait_for_acknowledgments(max_wait);
        }
        if let Some(w) = &self.be {
            let _ = w.wait_for_acknowledgments(max_wait);
        }
    }
}

/// The profile to offer for a topic recorded with `offers`: theirs if they agree on
/// reliability and durability (history is local, so it is ours: keep all), else rosbag2's
/// default of reliable, volatile.
fn playback_profile(offers: &[QosProfile]) -> QosProfile {
    match offers.first() {
        Some(first)
            if offers.iter().all(|o| {
                o.reliability == first.reliability && o.durability == first.durability
            }) =>
        {
            QosProfile::offered(first.reliability, first.durability)
        }
        _ => QosProfile::offered(Reliability::Reliable, Durability::Volatile),
    }
}

/// Plays the bag once (or until `stop` with `looped`); returns the number of messages sent.
pub fn play(
    ctx: &Context,
    bag: &BagReader,
    options: &PlayOptions,
    stop: &AtomicBool,
) -> anyhow::Result<u64> {
    let scans = bag.scan().context("reading the bag")?;
    let bag_start_ns = scans
        .iter()
        .filter_map(|s| s.first_log_ns)
        .min()
        .unwrap_or(0);
    let clock = PlaybackClock::new(bag_start_ns, options.rate)?;
    let meta_types: BTreeMap<String, String> = bag
        .metadata
        .iter()
        .flat_map(|m| m.topics_with_message_count.iter())
        .map(|t| {
            (
                t.topic_metadata.name.clone(),
                t.topic_metadata.type_name.clone(),
            )
        })
        .collect();
    let dp = ctx.domain_participant();
    let publisher = dp
        .create_publisher(&QosPolicyBuilder::new().build())
        .context("creating the DDS publisher")?;
    let mut writers: BTreeMap<String, TopicWriter> = BTreeMap::new();
    for scan in &scans {
        for ch in scan.channels.values() {
            if writers.contains_key(&ch.topic) {
                continue;
            }
            let type_name = if ch.type_name.is_empty() {
                meta_types.get(&ch.topic).cloned().unwrap_or_default()
            } else {
                ch.type_name.clone()
            };
            let Some(dds_type) = names::dds_type_from_ros(&type_name) else {
                warn!("{}: type '{type_name}' unknown, not playing it", ch.topic);
                continue;
            };
            let profile = playback_profile(&ch.offered_qos);
            let qos = dds_qos(&profile, None);
            let out_name = options.remaps.apply(&ch.topic);
            let topic = dp
                .create_topic(
                    names::dds_topic_from_ros(&out_name),
                    dds_type,
                    &qos,
                    TopicKind::NoKey,
                )
                .with_context(|| format!("creating DDS topic {out_name}"))?;
            info!("playing {} as {out_name} [{type_name}]", ch.topic);
            writers.insert(
                ch.topic.clone(),
                TopicWriter {
                    name: out_name,
                    topic,
                    qos,
                    reliable: profile.is_reliable(),
                    le: None,
                    be: None,
                },
            );
        }
    }
    // Writers exist before the delay, so subscribers match during it.
    for w in writers.values_mut() {
        w.le = Some(publisher.create_datawriter_no_key(&w.topic, Some(w.qos.clone()))?);
    }
    let clock_writer = match options.clock_hz {
        Some(hz) if hz > 0.0 && hz.is_finite() => {
            let qos = dds_qos(
                &QosProfile {
                    history: recorder::qos::History::KeepLast,
                    depth: 1,
                    ..QosProfile::offered(Reliability::BestEffort, Durability::Volatile)
                },
                None,
            );
            let topic = dp.create_topic(
                names::dds_topic_from_ros(&options.remaps.apply("/clock")),
                "rosgraph_msgs::msg::dds_::Clock_".to_string(),
                &qos,
                TopicKind::NoKey,
            )?;
            let w: DataWriter<RawCdr, RawLeWriter> =
                publisher.create_datawriter_no_key(&topic, Some(qos))?;
            Some((w, Duration::from_secs_f64(1.0 / hz)))
        }
        _ => None,
    };
    if let Some(max_wait) = options.wait_for_subscribers {
        let end = Instant::now() + max_wait;
        loop {
            // A discovered remote reader on the topic (rustdds 0.15 has no matched-count API;
            // matching follows discovery at once, and `delay` covers the reliable handshake).
            let readers: Vec<String> = dp
                .discovered_readers()
                .iter()
                .map(|r| r.subscription_topic_data.topic_name().clone())
                .collect();
            let waiting: Vec<&str> = writers
                .values()
                .filter(|w| !readers.contains(&names::dds_topic_from_ros(&w.name)))
                .map(|w| w.name.as_str())
                .collect();
            if waiting.is_empty() || stop.load(Ordering::SeqCst) {
                break;
            }
            if Instant::now() >= end {
                warn!(
                    "no subscriber after {max_wait:?} on: {}",
                    waiting.join(", ")
                );
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    sleep_unless_stopped(options.delay, stop);
    let mut sent = 0u64;
    let mut worst_late = Duration::ZERO;
    'outer: loop {
        let start = Instant::now();
        let mut next_clock = start;
        for msg in bag.messages() {
            let msg = msg.context("reading a message")?;
            let due = start + clock.due_after(msg.log_time_ns);
            loop {
                if stop.load(Ordering::SeqCst) {
                    break 'outer;
                }
                let now = Instant::now();
                if let Some((w, period)) = &clock_writer
                    && now >= next_clock
                {
                    publish_clock(w, clock.bag_time_at(now - start));
                    next_clock += *period;
                }
                if now >= due {
                    break;
                }
                let wake = match &clock_writer {
                    Some(_) => due.min(next_clock),
                    None => due,
                };
                std::thread::sleep(
                    wake.saturating_duration_since(now)
                        .min(Duration::from_millis(50)),
                );
            }
            worst_late = worst_late.max(Instant::now().saturating_duration_since(due));
            if let Some(w) = writers.get_mut(&msg.topic) {
                w.publish(&publisher, msg.data)?;
                sent += 1;
            }
        }
        if !options.looped {
            break;
        }
    }
    for w in writers.values() {
        w.wait_acked(Duration::from_secs(2));
    }
    if writers.values().any(|w| w.reliable) {
        sleep_unless_stopped(LEAVE_GRACE, stop);
    }
    info!(
        "played {sent} messages, at most {:.1} ms after their due time",
        worst_late.as_secs_f64() * 1e3
    );
    Ok(sent)
}

fn publish_clock(w: &DataWriter<RawCdr, RawLeWriter>, bag_time_ns: u64) {
    let clock = msgs::Clock {
        clock: msgs::Time {
            sec: i32::try_from(bag_time_ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (bag_time_ns % 1_000_000_000) as u32,
        },
    };
    if let Err(e) = w.write(RawCdr(msgs::to_cdr(&clock)), None) {
        warn!("/clock: publish failed: {e:?}");
    }
}

fn sleep_unless_stopped(total: Duration, stop: &AtomicBool) {
    let end = Instant::now() + total;
    while !stop.load(Ordering::SeqCst) {
        let now = Instant::now();
        if now >= end {
            break;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(50)));
    }
}
