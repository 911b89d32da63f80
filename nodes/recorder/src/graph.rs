//! The DDS side shared by `record` and `play`: raw CDR readers/writers on rustdds, QoS
//! conversion, and the context (until the node runtime provides it).
//!
//! Raw payloads: rustdds hands a `DeserializerAdapter` the serialized body (after the 4-byte
//! encapsulation header) and its representation identifier. [`RawAdapter`] keeps the bytes,
//! putting the header back in front, so the bag holds the complete payload as rosbag2 stores
//! it. For playback, [`RawLeWriter`]/[`RawBeWriter`] hand rustdds the body of a recorded
//! payload and name its representation, and rustdds writes the header again.

use std::convert::Infallible;

use recorder::qos::{self as bagqos, QosProfile, RmwTime};
use rustdds::bytes::Bytes;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::policy::{Durability, History, Lifespan, Liveliness, Reliability, ResourceLimits};
use rustdds::{Duration as DdsDuration, QosPolicies, QosPolicyBuilder, RepresentationIdentifier};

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
