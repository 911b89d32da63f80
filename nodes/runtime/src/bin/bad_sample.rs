//! `bad_sample`: a hostile publisher for the fault tests. It writes raw bytes as the CDR
//! payload of a topic under any type name (so our readers match it as one of their own
//! writers), e.g. a sample cut short or one whose sequence length is 2^31:
//!
//! ```text
//! bad_sample --topic /wheel_states --type sensor_msgs/msg/JointState \
//!     --payload 000000 --payload 0000000000000000010000000000000000000080 --repeat 20
//! ```
//!
//! `--service NAME --type PKG/srv/TYPE` (instead of `--topic`) writes the payloads as
//! requests of service `NAME`, where ros2-client 0.12's server reads them (its
//! `create_server`, `ServiceMapping::Enhanced`, as our `service_server`): on the DDS topic
//! `rq/<NAME>Request` (`Name::to_dds_name("rq", …, "Request")`) under the DDS type
//! `<PKG>::srv::dds_::<TYPE>_Request_`. With Enhanced mapping the payload is the request's
//! CDR alone (no header); the request id travels as the related sample identity of the
//! write, which the server reads only after the body decoded, so a body that does not
//! decode is refused before it is looked for (none is written here), e.g.
//!
//! ```text
//! bad_sample --service /odometry/set_pose --type nav_msgs/srv/SetMap --payload 000000
//! ```
//!
//! `--reply NAME --type PKG/srv/TYPE` writes them as responses of service `NAME`, where
//! ros2-client 0.12's client reads them (its `create_client`, as our `service_client`): on
//! `rr/<NAME>Reply` under `<PKG>::srv::dds_::<TYPE>_Response_`. The client takes every
//! response on that topic and decodes it before it looks whose request it answers, so a
//! body that does not decode reaches its error path whatever the request ids, e.g.
//!
//! ```text
//! bad_sample --reply /sim/reset --type std_srvs/srv/Trigger --payload 000000
//! ```
//!
//! Each `--payload` (hex) is sent `--repeat` times, in turn, on a reliable keep-all writer,
//! 3 s after start (discovery; `--wait S` for another wait), then it stays 2 s for repairs
//! and exits 0. It honours `ROS_SECURITY_*` as a node does (enclave:
//! `ROS_SECURITY_ENCLAVE_OVERRIDE` or `/`). A bad flag is one line on stderr and exit 2;
//! a failure once running, one line and exit 1.

use std::time::Duration;

use anyhow::{anyhow, bail};
use node_runtime::ros2_client::{
    MessageTypeName, Name, NodeName, NodeOptions,
    qos::{History, QosProfile, Reliability},
};
use node_runtime::{context_from_env, domain_id_from_env};
use rustdds::{QosPolicies, TopicDescription, TopicKind};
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

/// Where the payloads go.
#[derive(Debug, PartialEq, Eq)]
enum Target {
    /// A ROS topic: the DDS topic `rt/<name>`, type `<pkg>::msg::dds_::<Type>_`.
    Topic,
    /// A ROS service's requests: the DDS topic `rq/<name>Request`, type
    /// `<pkg>::srv::dds_::<Type>_Request_`.
    Service,
    /// A ROS service's responses: the DDS topic `rr/<name>Reply`, type
    /// `<pkg>::srv::dds_::<Type>_Response_`.
    Reply,
}

struct Args {
    target: Target,
    /// The ROS name of the topic or service, as given and parsed.
    name: String,
    ros_name: Name,
    /// The type's package and name (`PKG/msg/TYPE` or `PKG/srv/TYPE`).
    package: String,
    type_base: String,
    payloads: Vec<Vec<u8>>,
    repeat: usize,
    wait: Duration,
}

fn hex(s: &str) -> anyhow::Result<Vec<u8>> {
    if !s.len().is_multiple_of(2) {
        bail!("--payload {s}: an even number of hex digits");
    }
    (0..s.len())
        .step_by(2)
        .map(|i| {
            s.get(i..i + 2)
                .and_then(|d| u8::from_str_radix(d, 16).ok())
                .ok_or_else(|| anyhow!("--payload {s}: not hex at {i}"))
        })
        .collect()
}

fn parse(argv: &[String]) -> anyhow::Result<Args> {
    let (mut topic, mut service, mut reply) = (None::<String>, None::<String>, None::<String>);
    let mut type_name = String::new();
    let mut payloads = Vec::new();
    let (mut repeat, mut wait) = (1, DISCOVERY);
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        let value = it
            .next()
            .ok_or_else(|| anyhow!("{flag}: a value is missing"))?;
        match flag.as_str() {
            "--topic" => topic = Some(value.clone()),
            "--service" => service = Some(value.clone()),
            "--reply" => reply = Some(value.clone()),
            "--type" => type_name.clone_from(value),
            "--payload" => payloads.push(hex(value)?),
            "--repeat" => {
                repeat = value
                    .parse()
                    .map_err(|_| anyhow!("--repeat {value}: a count"))?;
            }
            "--wait" => {
                wait = value
                    .parse::<f64>()
                    .ok()
                    .and_then(|s| Duration::try_from_secs_f64(s).ok())
                    .filter(|d| *d <= Duration::from_secs(600))
                    .ok_or_else(|| anyhow!("--wait {value}: seconds in [0, 600]"))?;
            }
            _ => bail!("unknown flag {flag}"),
        }
    }
    let (target, name) = match (topic, service, reply) {
        (Some(t), None, None) if !t.is_empty() => (Target::Topic, t),
        (None, Some(s), None) if !s.is_empty() => (Target::Service, s),
        (None, None, Some(r)) if !r.is_empty() => (Target::Reply, r),
        (None, None, None) => (Target::Topic, String::new()),
        _ => bail!("--topic, --service and --reply: one of them"),
    };
    if name.is_empty() || payloads.is_empty() {
        bail!(
            "usage: bad_sample --topic T --type PKG/msg/TYPE --payload HEX… \
             (or --service S / --reply S --type PKG/srv/TYPE)"
        );
    }
    let (flag, kind) = match target {
        Target::Topic => ("--topic", "msg"),
        Target::Service => ("--service", "srv"),
        Target::Reply => ("--reply", "srv"),
    };
    let (package, type_base) = type_name
        .split_once(&format!("/{kind}/"))
        .filter(|(p, t)| !p.is_empty() && !t.is_empty())
        .ok_or_else(|| anyhow!("--type {type_name}: expected PKG/{kind}/TYPE"))?;
    Ok(Args {
        ros_name: Name::parse(&name).map_err(|e| anyhow!("{flag} {name}: {e:?}"))?,
        target,
        name,
        package: package.to_owned(),
        type_base: type_base.to_owned(),
        payloads,
        repeat,
        wait,
    })
}

/// The DDS topic and type a service server of ros2-client 0.12 reads `name`'s requests on
/// (`Node::create_server`: `to_dds_name("rq", node, "Request")` and
/// `ServiceTypeName::dds_request_type`, which is not public), for a node in `/`; with
/// `reply`, those its client reads the responses on (`"rr"`, `"Reply"`, `_Response_`).
fn service_topic(
    name: &Name,
    node: &NodeName,
    package: &str,
    type_base: &str,
    reply: bool,
) -> (String, String) {
    let (prefix, suffix, part) = if reply {
        ("rr", "Reply", "Response")
    } else {
        ("rq", "Request", "Request")
    };
    (
        name.to_dds_name(prefix, node, suffix),
        format!("{package}::srv::dds_::{type_base}_{part}_"),
    )
}

fn run(a: &Args) -> anyhow::Result<()> {
    // Secured as a node is when ROS_SECURITY_ENABLE=true (enclave: the override or `/`).
    let (ctx, _security) = context_from_env(domain_id_from_env()?, None)?;
    let node_name = NodeName::new("/", "bad_sample").map_err(|e| anyhow!("{e:?}"))?;
    let mut node = ctx
        .new_node(node_name.clone(), NodeOptions::new().enable_rosout(false))
        .map_err(|e| anyhow!("{e:?}"))?;
    let qos = QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: node_runtime::ros2_client::qos::WhenFull::Wait(Duration::from_secs(1)),
        })
        .history(History::KeepAll);
    // From here a refusal ends the process with the participant alive: dropped on the
    // way out of a refused create_topic, rustdds's discovery thread once panicked joining
    // itself ("failed to join thread: Resource deadlock avoided"), four more lines after
    // the one that says why (a CI run of tests/security.rs).
    let topic = match a.target {
        Target::Topic => node
            .create_topic(
                &a.ros_name,
                MessageTypeName::new(&a.package, &a.type_base),
                &qos,
            )
            .map_err(|e| format!("{e:?}")),
        // As ros2-client's create_server and create_client make their topics: on the
        // participant.
        Target::Service | Target::Reply => {
            let (dds_name, dds_type) = service_topic(
                &a.ros_name,
                &node_name,
                &a.package,
                &a.type_base,
                a.target == Target::Reply,
            );
            let dds_qos: QosPolicies = (&qos).into();
            ctx.domain_participant()
                .create_topic(dds_name, dds_type, &dds_qos, TopicKind::NoKey)
                .map_err(|e| format!("{e:?}"))
        }
    }
    .unwrap_or_else(|e| die(&e));
    let publisher = node
        .create_publisher::<Raw>(&topic, Some(qos))
        .unwrap_or_else(|e| die(&format!("publisher {}: {e:?}", a.name)));
    // ros2-client counts matched readers only on a spinning node; wait for discovery
    // (SPDP and SEDP on one host take well under a second) instead.
    std::thread::sleep(a.wait);
    for _ in 0..a.repeat {
        for p in &a.payloads {
            publisher
                .publish(Raw(p.clone()))
                .map_err(|e| anyhow!("publish: {:?}", e.forget_data()))?;
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // ros2-client has no wait for acknowledgements: stay up while the reader repairs
    // what it missed (a reader cannot take samples of a writer that has left).
    std::thread::sleep(Duration::from_secs(2));
    match a.target {
        Target::Topic => println!("sent {} samples on {}", a.repeat * a.payloads.len(), a.name),
        Target::Service | Target::Reply => println!(
            "sent {} {} of {} on {}",
            a.repeat * a.payloads.len(),
            if a.target == Target::Reply {
                "responses"
            } else {
                "requests"
            },
            a.name,
            TopicDescription::name(&topic)
        ),
    }
    Ok(())
}

/// Says why in one line and ends the process at once, without dropping anything.
fn die(why: &str) -> ! {
    eprintln!("bad_sample: error: {why}");
    std::process::exit(1);
}

fn main() {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let a = parse(&argv).unwrap_or_else(|e| {
        eprintln!("bad_sample: error: {e}");
        std::process::exit(2);
    });
    if let Err(e) = run(&a) {
        die(&e.to_string());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> anyhow::Result<Args> {
        parse(&s.split_whitespace().map(String::from).collect::<Vec<_>>())
    }

    #[test]
    fn a_service_request_goes_where_ros2_clients_enhanced_server_reads_it() {
        let a = args("--service /odometry/set_pose --type nav_msgs/srv/SetMap --payload 000000")
            .expect("parses");
        assert_eq!(a.target, Target::Service);
        let node = NodeName::new("/", "bad_sample").expect("a node name");
        assert_eq!(
            service_topic(&a.ros_name, &node, &a.package, &a.type_base, false),
            (
                "rq/odometry/set_poseRequest".to_owned(),
                "nav_msgs::srv::dds_::SetMap_Request_".to_owned()
            )
        );
    }

    #[test]
    fn a_service_response_goes_where_ros2_clients_client_reads_it() {
        let a = args("--reply /sim/reset --type std_srvs/srv/Trigger --payload 000000")
            .expect("parses");
        assert_eq!(a.target, Target::Reply);
        let node = NodeName::new("/", "bad_sample").expect("a node name");
        assert_eq!(
            service_topic(&a.ros_name, &node, &a.package, &a.type_base, true),
            (
                "rr/sim/resetReply".to_owned(),
                "std_srvs::srv::dds_::Trigger_Response_".to_owned()
            )
        );
    }

    #[test]
    fn a_topic_still_takes_a_msg_type_and_a_service_an_srv_type() {
        let a = args("--topic /cmd_vel --type geometry_msgs/msg/Twist --payload 00").expect("ok");
        assert_eq!(
            (a.target, a.package.as_str()),
            (Target::Topic, "geometry_msgs")
        );
        let e = |s: &str| args(s).err().map(|e| e.to_string()).unwrap_or_default();
        assert_eq!(
            e("--topic /cmd_vel --type std_srvs/srv/Trigger --payload 00"),
            "--type std_srvs/srv/Trigger: expected PKG/msg/TYPE"
        );
        assert_eq!(
            e("--service /odometry/reset --type std_msgs/msg/Bool --payload 00"),
            "--type std_msgs/msg/Bool: expected PKG/srv/TYPE"
        );
        assert_eq!(
            e("--topic /a --service /b --type std_srvs/srv/Trigger --payload 00"),
            "--topic, --service and --reply: one of them"
        );
        assert!(e("--type std_srvs/srv/Trigger --payload 00").starts_with("usage: "));
        assert!(
            e("--service /odometry//reset --type std_srvs/srv/Trigger --payload 00")
                .starts_with("--service /odometry//reset: ")
        );
    }
}
