//! REP 2011 type hashes and descriptions computed from our own `.msg` definitions
//! (`msgs::type_description`) against the ones Jazzy's rosidl generated for the same types:
//! the `share/<pkg>/msg/<Type>.json` files the pip-installed Jazzy packages of the peer venv
//! ship are the test vectors. Then rclpy reads them from a node's `~/get_type_description`.

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use std::time::Duration;

use msgs::type_description::{IndividualTypeDesc, TypeDesc};
use serde_json::Value;

/// `share/` of the peer venv (beside its `bin/python`).
fn venv_share() -> PathBuf {
    let python = pioneer_tests::peer_python();
    python
        .parent()
        .and_then(|bin| bin.parent())
        .map(|venv| venv.join("share"))
        .unwrap()
}

/// The generated JSON for `pkg/kind/Name`; services' request and response types live in
/// the service's file (`srv/Trigger.json` for `Trigger_Request`).
fn generated(info: &msgs::TypeInfo) -> Value {
    let file = info.name.split('_').next().unwrap();
    let path = venv_share().join(format!("{}/{}/{file}.json", info.package, info.kind));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The types the venv has no generated file for: tf2_msgs has no PyPI wheel (DESIGN.md,
/// known hazards). TFMessage's only field type, TransformStamped, is checked.
const NO_VECTOR: &[&str] = &["tf2_msgs/msg/TFMessage"];

/// Every type of ours with a generated file to check against.
fn with_vectors() -> impl Iterator<Item = &'static msgs::TypeInfo> {
    msgs::all_types()
        .iter()
        .copied()
        .filter(|t| !NO_VECTOR.contains(&t.full_name().as_str()))
}

fn individual_json(t: &IndividualTypeDesc) -> Value {
    let fields: Vec<Value> = t
        .fields
        .iter()
        .map(|f| {
            serde_json::json!({
                "name": f.name,
                "type": {
                    "type_id": f.field_type.type_id,
                    "capacity": f.field_type.capacity,
                    "string_capacity": f.field_type.string_capacity,
                    "nested_type_name": f.field_type.nested_type_name,
                },
                "default_value": f.default_value,
            })
        })
        .collect();
    serde_json::json!({ "type_name": t.type_name, "fields": fields })
}

#[test]
fn our_type_hashes_equal_the_ones_rosidl_generated_for_every_type() {
    let mut checked = Vec::new();
    for info in with_vectors() {
        let name = info.full_name();
        let j = generated(info);
        let expected = j["type_hashes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|h| h["type_name"] == name.as_str())
            .unwrap_or_else(|| panic!("{name}: no hash in the generated file"))["hash_string"]
            .as_str()
            .unwrap()
            .to_owned();
        let ours = TypeDesc::of(info).unwrap();
        assert_eq!(
            ours.hash(),
            expected,
            "{name}: hash of {}",
            ours.hashable_json()
        );
        checked.push(name);
    }
    assert_eq!(checked.len() + NO_VECTOR.len(), msgs::all_types().len());
    println!("{} hashes equal: {checked:?}", checked.len());
}

#[test]
fn our_type_descriptions_equal_the_generated_ones_defaults_included() {
    for info in with_vectors().filter(|t| t.kind == "msg") {
        let j = generated(info);
        let td = &j["type_description_msg"];
        let ours = TypeDesc::of(info).unwrap();
        assert_eq!(
            individual_json(&ours.type_description),
            td["type_description"],
            "{}",
            info.full_name()
        );
        let refs: Vec<Value> = ours
            .referenced_type_descriptions
            .iter()
            .map(individual_json)
            .collect();
        assert_eq!(
            Value::Array(refs),
            td["referenced_type_descriptions"],
            "{}",
            info.full_name()
        );
    }
}

#[test]
fn rclpy_gets_each_type_a_node_uses_from_its_get_type_description_service() {
    // The replies (Odometry's with ten .msg sources: several kB) are larger than one
    // datagram of this host's own interfaces, which rustdds 0.15.1 fragments so that Fast
    // DDS drops them (README, "Known limits"); on a loopback-only path they go out whole.
    let ns = pioneer_tests::NetNs::new("typedesc");
    let domain = pioneer_tests::domains::TYPE_DESCRIPTION;
    let node = ns.spawn(
        "runtime_probe",
        &pioneer_tests::bin("runtime_probe"),
        &[],
        domain,
    );
    // Every message type runtime_probe publishes or subscribes, each asked for by the hash
    // rosidl generated; Bool it does not use, so that one is refused.
    let types = [
        "geometry_msgs/msg/Twist",
        "nav_msgs/msg/Odometry",
        "sensor_msgs/msg/Range",
        "sensor_msgs/msg/JointState",
        "std_msgs/msg/Float64MultiArray",
        "rosgraph_msgs/msg/Clock",
    ];
    let mut args = vec!["/runtime_probe", "std_msgs/msg/Bool"];
    args.extend(types);
    let out = ns.run_peer(
        "type_description_peer.py",
        &args,
        domain,
        Duration::from_secs(90),
    );
    pioneer_tests::assert_peer_ok(&out, Some(&node));
    let j = out.json();
    println!("{j}");
    assert_eq!(j["nav_msgs/msg/Odometry"]["referenced"], 9, "{j}");
    assert_eq!(j["nav_msgs/msg/Odometry"]["sources"], 10, "{j}");
    for t in types {
        assert!(j[t]["fields"].as_u64().unwrap() > 0, "{t}: {j}");
    }
    assert!(
        j["unused"]
            .as_str()
            .unwrap()
            .contains("not used by this node"),
        "{j}"
    );
}
