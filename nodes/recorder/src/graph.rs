//! The DDS graph as raw CDR, shared by `record`, `play` and the `viz` bridge: raw payload
//! adapters for rustdds readers and writers, QoS conversion between discovered writers and
//! rosbag2 profiles, and the topics the graph offers ([`graph_topics`], [`raw_reader`]).
//! Nothing here opens a participant: callers hand in theirs.
//!
//! Raw payloads: rustdds hands a `DeserializerAdapter` the serialized body (after the 4-byte
//! encapsulation header) and its representation identifier. [`RawAdapter`] keeps the bytes,
//! putting the header back in front, so the bag holds the complete payload as rosbag2 stores
//! it. For playback, [`RawLeWriter`]/[`RawBeWriter`] hand rustdds the body of a recorded
//! payload and name its representation, and rustdds writes the header again.

use std::convert::Infallible;

use std::collections::BTreeMap;

use crate::names;
use crate::qos::{self as bagqos, QosProfile, RmwTime, request_for_offers};
use rustdds::bytes::Bytes;
use rustdds::discovery::DiscoveredWriterData;
use rustdds::no_key::{
    Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter, SimpleDataReader,
};
use rustdds::policy::{Durability, History, Lifespan, Liveliness, Reliability, ResourceLimits};
use rustdds::{
    Duration as DdsDuration, GUID, QosPolicies, QosPolicyBuilder, RepresentationIdentifier,
    TopicKind,
};

/// A complete CDR payload: encapsulation header (representation id + 2 option bytes) + body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

/// Keeps received samples as raw bytes.
pub struct RawAdapter;

/// The (stateless) decoder of [`RawAdapter`].
#[derive(Clone, Copy)]
pub struct RawDecoder;

const RAW_ENCODINGS: [RepresentationIdentifier; 2] = [
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
];

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = Infallible;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &RAW_ENCODINGS
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = Infallible;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, Infallible> {
        let mut payload = Vec::with_capacity(4 + input_bytes.len());
        payload.extend_from_slice(&encoding.to_bytes());
        // rustdds does not pass the options bytes on; 0 is what ROS 2 publishers send.
        payload.extend_from_slice(&[0, 0]);
        payload.extend_from_slice(input_bytes);
        Ok(RawCdr(payload))
    }
}

/// Writes recorded little-endian payloads.
pub struct RawLeWriter;
/// Writes recorded big-endian payloads.
pub struct RawBeWriter;

fn body(value: &RawCdr) -> Bytes {
    Bytes::copy_from_slice(value.0.get(4..).unwrap_or(&[]))
}

impl SerializerAdapter<RawCdr> for RawLeWriter {
    type Error = Infallible;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawCdr) -> Result<Bytes, Infallible> {
        Ok(body(value))
    }
}

impl SerializerAdapter<RawCdr> for RawBeWriter {
    type Error = Infallible;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_BE
    }
    fn to_bytes(value: &RawCdr) -> Result<Bytes, Infallible> {
        Ok(body(value))
    }
}

/// Nanoseconds since the Unix epoch of a DDS timestamp.
pub fn timestamp_ns(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let secs = ticks >> 32;
    let frac = ticks & 0xffff_ffff;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

fn rmw_time(d: DdsDuration) -> RmwTime {
    if d == DdsDuration::INFINITE {
        RmwTime::INFINITE
    } else {
        RmwTime::from_nanos(Some(d.to_nanoseconds()))
    }
}

fn dds_duration(t: RmwTime) -> DdsDuration {
    match t.to_nanos() {
        Some(ns) => DdsDuration::from_nanos(ns),
        None => DdsDuration::INFINITE,
    }
}

/// The offered profile of a discovered writer, as rosbag2 records it (history unknown).
pub fn offered_profile(w: &rustdds::discovery::DiscoveredWriterData) -> QosProfile {
    let p = &w.publication_topic_data;
    let reliability = match p.reliability {
        Some(Reliability::Reliable { .. }) => bagqos::Reliability::Reliable,
        // DDS default for writers is reliable; an absent policy means the default.
        None => bagqos::Reliability::Reliable,
        Some(Reliability::BestEffort) => bagqos::Reliability::BestEffort,
    };
    let durability = match p.durability {
        Some(Durability::TransientLocal) => bagqos::Durability::TransientLocal,
        Some(Durability::Volatile) | None => bagqos::Durability::Volatile,
        Some(Durability::Transient) | Some(Durability::Persistent) => {
            bagqos::Durability::TransientLocal
        }
    };
    let (liveliness, lease) = match p.liveliness {
        Some(Liveliness::Automatic { lease_duration })
        | Some(Liveliness::ManualByParticipant { lease_duration }) => {
            (bagqos::Liveliness::Automatic, rmw_time(lease_duration))
        }
        Some(Liveliness::ManualByTopic { lease_duration }) => {
            (bagqos::Liveliness::ManualByTopic, rmw_time(lease_duration))
        }
        None => (bagqos::Liveliness::Automatic, RmwTime::INFINITE),
    };
    QosProfile {
        deadline: p.deadline.map_or(RmwTime::INFINITE, |d| rmw_time(d.0)),
        lifespan: p
            .lifespan
            .map_or(RmwTime::INFINITE, |l| rmw_time(l.duration)),
        liveliness,
        liveliness_lease_duration: lease,
        ..QosProfile::offered(reliability, durability)
    }
}

/// DDS QoS for a reader or writer with `profile`'s reliability and durability, keeping all
/// samples (a recorder must not drop, a player must not overwrite unsent samples).
///
/// `cache_samples` bounds rustdds's per-topic sample cache. It matters for readers: rustdds
/// evicts the oldest samples beyond it whether or not they were taken (default 64), so it
/// is the backlog a recorder can fall behind by before losing data.
pub fn dds_qos(profile: &QosProfile, cache_samples: Option<i32>) -> QosPolicies {
    let reliability = if profile.is_reliable() {
        Reliability::Reliable {
            max_blocking_time: DdsDuration::from_millis(100),
        }
    } else {
        Reliability::BestEffort
    };
    let durability = if profile.is_transient_local() {
        Durability::TransientLocal
    } else {
        Durability::Volatile
    };
    let history = match profile.history {
        bagqos::History::KeepLast if profile.depth > 0 => History::KeepLast {
            depth: i32::try_from(profile.depth).unwrap_or(i32::MAX),
        },
        _ => History::KeepAll,
    };
    let mut b = QosPolicyBuilder::new()
        .reliability(reliability)
        .durability(durability)
        .history(history);
    if let Some(n) = cache_samples {
        b = b.resource_limits(ResourceLimits {
            max_samples: n,
            max_instances: 1,
            max_samples_per_instance: n,
        });
    }
    if profile.lifespan != RmwTime::INFINITE {
        b = b.lifespan(Lifespan {
            duration: dds_duration(profile.lifespan),
        });
    }
    b.build()
}

/// One writer's offer on a topic: its DDS type name, offered QoS and type hash (if any).
pub type Offer = (String, QosProfile, Option<String>);

/// Every ROS topic the discovered writers offer (participants other than `own`'s), each with
/// the offer of every writer on it, in name order.
pub fn graph_topics(writers: &[DiscoveredWriterData], own: GUID) -> BTreeMap<String, Vec<Offer>> {
    let mut out: BTreeMap<String, Vec<Offer>> = BTreeMap::new();
    for w in writers {
        if w.writer_proxy.remote_writer_guid.prefix == own.prefix {
            continue;
        }
        let p = &w.publication_topic_data;
        let Some(topic) = names::ros_topic_from_dds(&p.topic_name) else {
            continue;
        };
        out.entry(topic).or_default().push((
            p.type_name.clone(),
            offered_profile(w),
            names::type_hash_from_user_data(&w.user_data),
        ));
    }
    out
}

/// A raw reader of `topic` matching its writers' `offers`.
pub struct RawReader {
    /// The reader; samples come as complete CDR payloads.
    pub reader: SimpleDataReader<RawCdr, RawAdapter>,
    /// The ROS type, e.g. `nav_msgs/msg/Odometry`.
    pub ros_type: String,
    /// The QoS requested.
    pub request: QosProfile,
}

/// Why a topic could not be read raw.
#[derive(Debug, thiserror::Error)]
pub enum RawReaderError {
    /// No writer offers the topic (any more).
    #[error("no writer offers the topic")]
    NoOffer,
    /// The DDS type name is not a mangled ROS 2 message type.
    #[error("DDS type '{0}' is not a ROS 2 message type")]
    NotRos(String),
    /// rustdds refused the topic or the reader.
    #[error("creating the DDS {what}: {reason}")]
    Dds { what: &'static str, reason: String },
}

/// Creates a raw reader of `topic` on `subscriber` with the QoS `request` (`None`: the
/// strongest every one of the `offers` can serve, [`request_for_offers`]); `cache_samples`
/// as in [`dds_qos`].
pub fn raw_reader(
    dp: &rustdds::DomainParticipant,
    subscriber: &rustdds::Subscriber,
    topic: &str,
    offers: &[Offer],
    request: Option<QosProfile>,
    cache_samples: Option<i32>,
) -> Result<RawReader, RawReaderError> {
    let dds_type = offers
        .first()
        .map(|o| o.0.clone())
        .ok_or(RawReaderError::NoOffer)?;
    let ros_type = names::ros_type_from_dds(&dds_type)
        .ok_or_else(|| RawReaderError::NotRos(dds_type.clone()))?;
    let request = request.unwrap_or_else(|| {
        let profiles: Vec<QosProfile> = offers.iter().map(|o| o.1).collect();
        request_for_offers(&profiles)
    });
    let qos = dds_qos(&request, cache_samples);
    let dds_topic = dp
        .create_topic(
            names::dds_topic_from_ros(topic),
            dds_type,
            &qos,
            TopicKind::NoKey,
        )
        .map_err(|e| RawReaderError::Dds {
            what: "topic",
            reason: e.to_string(),
        })?;
    let reader = subscriber
        .create_simple_datareader_no_key::<RawCdr, RawAdapter>(&dds_topic, Some(qos))
        .map_err(|e| RawReaderError::Dds {
            what: "reader",
            reason: e.to_string(),
        })?;
    Ok(RawReader {
        reader,
        ros_type,
        request,
    })
}
