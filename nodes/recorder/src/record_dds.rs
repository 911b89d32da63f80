//! `recorder record`: subscribe raw CDR on the selected topics, with the QoS their
//! publishers offer, and write every sample into a [`BagWriter`].

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use log::{info, warn};
use recorder::graph::{
    Offer, RawAdapter, RawCdr, RawReader, graph_topics, raw_reader, timestamp_ns,
};
use recorder::qos::QosProfile;
use recorder::{BagMetadata, BagWriter, TopicId, TopicSpec};
use regex::Regex;
use ros2_client::Context;
use rustdds::discovery::DiscoveredWriterData;
use rustdds::no_key::SimpleDataReader;
use rustdds::{QosPolicyBuilder, RTPSEntity};

/// Which topics to record.
#[derive(Debug, Clone)]
pub struct TopicSelection {
    /// Every topic in the graph (`-a`), including ones that appear later.
    pub all: bool,
    /// Named topics (absolute names).
    pub topics: Vec<String>,
    /// Topics matching this are never recorded.
    pub exclude: Option<Regex>,
}

impl TopicSelection {
    fn wants(&self, topic: &str) -> bool {
        if self.exclude.as_ref().is_some_and(|re| re.is_match(topic)) {
            return false;
        }
        self.all || self.topics.iter().any(|t| t == topic)
    }
}

/// Timing of the record loop.
#[derive(Debug, Clone, Copy)]
pub struct RecordTiming {
    /// How often the graph is searched for new topics.
    pub discovery_period: Duration,
    /// How often the open chunk is closed and pushed to disk (bounds what a crash loses).
    pub flush_period: Duration,
    /// Samples per topic DDS may hold for us before evicting the oldest (see `dds_qos`).
    pub cache_samples: i32,
    /// Bytes per topic that DDS may hold for us (the sample limit is this over the largest
    /// of the topic's first [`SIZE_PROBE`] samples, at most `cache_samples`).
    pub cache_bytes: u64,
}

/// Samples each topic's DDS cache starts with, before its sample size is known (rcl's
/// `/rosout` keeps 1000 for a late joiner).
const INITIAL_CACHE_SAMPLES: i32 = 1000;

/// The topic's sample size is the largest of its first this many samples.
const SIZE_PROBE: u64 = 32;

/// How many samples a topic's DDS cache may hold: `bytes` over the largest sample seen
/// (at least one byte), between the initial limit and `cap`.
fn cache_limit(bytes: u64, largest: usize, cap: i32) -> i32 {
    let n = bytes / (largest.max(1) as u64);
    let n = i32::try_from(n).unwrap_or(i32::MAX);
    n.clamp(INITIAL_CACHE_SAMPLES.min(cap), cap)
}

struct Subscribed {
    reader: SimpleDataReader<RawCdr, RawAdapter>,
    id: TopicId,
    name: String,
    /// Sizing the DDS cache by bytes: the DDS topic, type and QoS the reader was made with.
    dds_topic: String,
    dds_type: String,
    request: QosProfile,
    /// Samples taken so far (up to [`SIZE_PROBE`]) and the largest payload among them.
    probed: u64,
    largest: usize,
    /// Takes that failed, counted and logged once per streak.
    takes: node_runtime::Streak,
}

impl Subscribed {
    /// Counts a taken payload of `len` bytes; after the [`SIZE_PROBE`]th, raises the topic's
    /// DDS cache to `timing`'s bytes over the largest (rustdds raises a topic cache's limits
    /// when the topic is made again with larger ones; it never lowers them).
    fn probe(&mut self, dp: &rustdds::DomainParticipant, len: usize, timing: RecordTiming) {
        if self.probed >= SIZE_PROBE {
            return;
        }
        self.probed += 1;
        self.largest = self.largest.max(len);
        if self.probed < SIZE_PROBE {
            return;
        }
        let n = cache_limit(timing.cache_bytes, self.largest, timing.cache_samples);
        let qos = recorder::graph::dds_qos(&self.request, Some(n));
        match dp.create_topic(
            self.dds_topic.clone(),
            self.dds_type.clone(),
            &qos,
            rustdds::TopicKind::NoKey,
        ) {
            Ok(_) => info!(
                "{}: DDS cache {n} samples (largest of the first {SIZE_PROBE}: {} bytes)",
                self.name, self.largest
            ),
            Err(e) => warn!(
                "{}: DDS cache stays at {INITIAL_CACHE_SAMPLES}: {e}",
                self.name
            ),
        }
    }
}

/// Longest time spent draining readers after a stop request.
const STOP_DRAIN: Duration = Duration::from_millis(500);

/// Samples taken from one reader per round, so one busy topic cannot starve the others.
const TAKE_BATCH: usize = 512;

/// Records until `stop` is set, then drains what has arrived and closes the bag.
pub fn record(
    ctx: &Context,
    selection: &TopicSelection,
    mut bag: BagWriter,
    stop: &AtomicBool,
    timing: RecordTiming,
) -> anyhow::Result<BagMetadata> {
    let dp = ctx.domain_participant();
    let own = dp.guid();
    let subscriber = dp
        .create_subscriber(&QosPolicyBuilder::new().build())
        .context("creating the DDS subscriber")?;
    let mut subs: Vec<Subscribed> = Vec::new();
    let mut known: BTreeSet<String> = BTreeSet::new();
    for t in &selection.topics {
        info!("waiting for a publisher on {t}");
    }
    let mut last_discovery: Option<Instant> = None;
    let mut last_flush = Instant::now();
    let mut stop_seen: Option<Instant> = None;
    loop {
        let stopping = stop.load(Ordering::SeqCst);
        if !stopping && last_discovery.is_none_or(|t| t.elapsed() >= timing.discovery_period) {
            last_discovery = Some(Instant::now());
            let writers = dp.discovered_writers();
            for (topic, offers) in new_topics(&writers, own, selection, &known) {
                known.insert(topic.clone());
                match subscribe(
                    &dp,
                    &subscriber,
                    &mut bag,
                    &topic,
                    &offers,
                    INITIAL_CACHE_SAMPLES.min(timing.cache_samples),
                ) {
                    Ok(s) => subs.push(s),
                    Err(e) => warn!("not recording {topic}: {e:#}"),
                }
            }
        }
        let mut taken = 0usize;
        for s in &mut subs {
            for _ in 0..TAKE_BATCH {
                match s.reader.try_take_one() {
                    Ok(Some(sample)) => {
                        if let Some(line) = s.takes.ok() {
                            info!("{line}");
                        }
                        let log_ns = timestamp_ns(sample.receive_instant);
                        let publish_ns = sample.source_timestamp().map_or(log_ns, timestamp_ns);
                        bag.write(s.id, log_ns, publish_ns, &sample.sample.0)
                            .with_context(|| format!("writing a message of {}", s.name))?;
                        s.probe(&dp, sample.sample.0.len(), timing);
                        taken += 1;
                    }
                    Ok(None) => break,
                    Err(e) => {
                        if let Some(line) = s.takes.fault(|| format!("{e:?}")) {
                            warn!("{line}");
                        }
                        break;
                    }
                }
            }
        }
        // Drain what already arrived, but a publisher that never pauses must not keep a
        // stopped recorder alive: half a second of draining at most.
        if stopping && stop_seen.is_none() {
            stop_seen = Some(Instant::now());
        }
        if stop_seen.is_some_and(|t| taken == 0 || t.elapsed() >= STOP_DRAIN) {
            break;
        }
        if last_flush.elapsed() >= timing.flush_period {
            bag.flush().context("flushing the bag")?;
            last_flush = Instant::now();
        }
        if taken == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let n = bag.message_count();
    let metadata = bag.close().context("closing the bag")?;
    info!("recorded {n} messages on {} topics", subs.len());
    Ok(metadata)
}

/// Selected topics not subscribed yet, each with the QoS of every writer offering it.
fn new_topics(
    writers: &[DiscoveredWriterData],
    own: rustdds::GUID,
    selection: &TopicSelection,
    known: &BTreeSet<String>,
) -> BTreeMap<String, Vec<Offer>> {
    graph_topics(writers, own)
        .into_iter()
        .filter(|(topic, _)| !known.contains(topic) && selection.wants(topic))
        .collect()
}

fn subscribe(
    dp: &rustdds::DomainParticipant,
    subscriber: &rustdds::Subscriber,
    bag: &mut BagWriter,
    topic: &str,
    offers: &[Offer],
    cache_samples: i32,
) -> anyhow::Result<Subscribed> {
    let RawReader {
        reader,
        ros_type,
        request,
    } = raw_reader(dp, subscriber, topic, offers, None, Some(cache_samples))?;
    let dds_type = offers.first().map(|o| o.0.clone()).unwrap_or_default();
    let profiles: Vec<QosProfile> = offers.iter().map(|o| o.1).collect();
    let type_hash = offers.iter().find_map(|o| o.2.clone()).unwrap_or_default();
    let added = bag.add_topic(TopicSpec {
        name: topic.to_string(),
        type_name: ros_type.clone(),
        offered_qos: profiles,
        type_hash,
    })?;
    if added.schema_missing {
        warn!(
            "no message definition known for type {ros_type} (topic {topic}): recording it \
             without a schema; readers need the type from elsewhere to decode it"
        );
    }
    info!(
        "recording {topic} [{ros_type}] {}",
        if request.is_reliable() {
            "reliable"
        } else {
            "best effort"
        }
    );
    Ok(Subscribed {
        reader,
        id: added.id,
        name: topic.to_string(),
        dds_topic: recorder::names::dds_topic_from_ros(topic),
        dds_type,
        request,
        probed: 0,
        largest: 0,
        takes: node_runtime::Streak::new(format!("take on {topic}")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cache_limit_is_the_bytes_over_the_largest_sample_within_its_bounds() {
        // 4 MiB of 700-byte samples; a cap of 20 000 samples.
        assert_eq!(cache_limit(4 << 20, 700, 20_000), 5991);
        // Small samples: the cap holds.
        assert_eq!(cache_limit(4 << 20, 8, 20_000), 20_000);
        // Huge samples: never below the initial limit (nor above the cap).
        assert_eq!(cache_limit(4 << 20, 1 << 30, 20_000), 1000);
        assert_eq!(cache_limit(4 << 20, 1 << 30, 10), 10);
        // An empty payload counts as one byte; a budget beyond i32 saturates at the cap.
        assert_eq!(cache_limit(u64::MAX, 0, i32::MAX), i32::MAX);
    }
}
