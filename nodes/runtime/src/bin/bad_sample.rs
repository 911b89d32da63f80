//! `bad_sample`: a hostile publisher for the fault tests. It writes raw bytes as the CDR
//! payload of a topic under any type name (so our readers match it as one of their own
//! writers), e.g. a sample cut short or one whose sequence length is 2^31:
//!
//! ```text
//! bad_sample --topic /wheel_states --type sensor_msgs/msg/JointState \
//!     --payload 000000 --payload 0000000000000000010000000000000000000080 --repeat 20
//! ```
//!
//! Each `--payload` (hex) is sent `--repeat` times, in turn, on a reliable keep-all writer,
//! 3 s after start (discovery; `--wait S` for another wait), then it stays 2 s for repairs
//! and exits 0. It honours `ROS_SECURITY_*` as a node does (enclave:
//! `ROS_SECURITY_ENCLAVE_OVERRIDE` or `/`).

use std::time::Duration;

use node_runtime::ros2_client::{
    MessageTypeName, Name, NodeName, NodeOptions,
    qos::{History, QosProfile, Reliability},
};
use node_runtime::{context_from_env, domain_id_from_env};
use serde::{Deserialize, Serialize, Serializer, ser::SerializeTuple};

/// Bytes written as they are: a CDR tuple of `u8` has no length and no padding.
#[derive(Deserialize)]
struct Raw(Vec<u8>);

impl Serialize for Raw {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

impl node_runtime::ros2_client::Message for Raw {}

/// How long the writer waits for readers to match before it publishes, unless `--wait S`
/// says otherwise (a secured match also authenticates and exchanges keys).
const DISCOVERY: Duration = Duration::from_secs(3);

struct Args {
    topic: String,
    type_name: String,
    payloads: Vec<Vec<u8>>,
    repeat: usize,
    wait: Duration,
}

fn hex(s: &str) -> Result<Vec<u8>, String> {
    if !s.len().is_multiple_of(2) {
        return Err(format!("--payload {s}: an even number of hex digits"));
    }
    (0..s.len())
        .step_by(2)
        .map(|i| {
            s.get(i..i + 2)
                .and_then(|d| u8::from_str_radix(d, 16).ok())
                .ok_or_else(|| format!("--payload {s}: not hex at {i}"))
        })
        .collect()
}

fn parse(argv: &[String]) -> Result<Args, String> {
    let mut a = Args {
        topic: String::new(),
        type_name: String::new(),
        payloads: Vec::new(),
        repeat: 1,
        wait: DISCOVERY,
    };
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        let value = it
            .next()
            .ok_or_else(|| format!("{flag}: a value is missing"))?;
        match flag.as_str() {
            "--topic" => a.topic.clone_from(value),
            "--type" => a.type_name.clone_from(value),
            "--payload" => a.payloads.push(hex(value)?),
            "--repeat" => {
                a.repeat = value
                    .parse()
                    .map_err(|_| format!("--repeat {value}: a count"))?;
            }
            "--wait" => {
                a.wait = value
                    .parse::<f64>()
                    .ok()
                    .and_then(|s| Duration::try_from_secs_f64(s).ok())
                    .filter(|d| *d <= Duration::from_secs(600))
                    .ok_or_else(|| format!("--wait {value}: seconds in [0, 600]"))?;
            }
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    if a.topic.is_empty() || a.payloads.is_empty() {
        return Err("usage: bad_sample --topic T --type PKG/msg/TYPE --payload HEX…".into());
    }
    Ok(a)
}

fn run(a: &Args) -> Result<(), String> {
    let (package, name) = a
        .type_name
        .split_once("/msg/")
        .ok_or_else(|| format!("--type {}: expected PKG/msg/TYPE", a.type_name))?;
    // Secured as a node is when ROS_SECURITY_ENABLE=true (enclave: the override or `/`).
    let (ctx, _security) = context_from_env(domain_id_from_env().map_err(|e| e.to_string())?, None)
        .map_err(|e| e.to_string())?;
    let mut node = ctx
        .new_node(
            NodeName::new("/", "bad_sample").map_err(|e| format!("{e:?}"))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| format!("{e:?}"))?;
    let qos = QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: node_runtime::ros2_client::qos::WhenFull::Wait(Duration::from_secs(1)),
        })
        .history(History::KeepAll);
    // From here a refusal ends the process with the participant alive: dropped on the
    // way out of a refused create_topic, rustdds's discovery thread once panicked joining
    // itself ("failed to join thread: Resource deadlock avoided"), four more lines after
    // the one that says why (a CI run of tests/security.rs).
    let topic = node
        .create_topic(
            &Name::parse(&a.topic).map_err(|e| format!("--topic {}: {e:?}", a.topic))?,
            MessageTypeName::new(package, name),
            &qos,
        )
        .unwrap_or_else(|e| die(&format!("{e:?}")));
    let publisher = node
        .create_publisher::<Raw>(&topic, Some(qos))
        .unwrap_or_else(|e| die(&format!("publisher {}: {e:?}", a.topic)));
    // ros2-client counts matched readers only on a spinning node; wait for discovery
    // (SPDP and SEDP on one host take well under a second) instead.
    std::thread::sleep(a.wait);
    for _ in 0..a.repeat {
        for p in &a.payloads {
            publisher
                .publish(Raw(p.clone()))
                .map_err(|e| format!("publish: {:?}", e.forget_data()))?;
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // ros2-client has no wait for acknowledgements: stay up while the reader repairs
    // what it missed (a reader cannot take samples of a writer that has left).
    std::thread::sleep(Duration::from_secs(2));
    println!(
        "sent {} samples on {}",
        a.repeat * a.payloads.len(),
        a.topic
    );
    Ok(())
}

/// Says why in one line and ends the process at once, without dropping anything.
fn die(why: &str) -> ! {
    eprintln!("bad_sample: error: {why}");
    std::process::exit(1);
}

fn main() {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if let Err(e) = parse(&argv).and_then(|a| run(&a)) {
        die(&e);
    }
}
