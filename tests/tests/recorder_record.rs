//! `recorder record` against real rclpy publishers (and a Rust publisher for TFMessage, which
//! rclpy from PyPI cannot publish: tf2_msgs is not there): the bag opens with `rosbags` and
//! every message decodes with `mcap-ros2-support` to the published values; 10 000 reliable
//! messages published as fast as rclpy can all land in the bag, in order.

mod recorder_common;

use pioneer_tests::domains;

use std::time::Duration;

use recorder::qos::{Durability, QosProfile, Reliability};
use recorder::{BagWriter, TopicSpec, WriterOptions};
use recorder_common::*;

const ALL_TOPICS: &str = "/cmd_vel,/sonar/range_00,/odom,/wheel_states,/clock,/motor_cmd";

/// The `/tf` messages of tests/peer/bag_common.py `expected("/tf", i)`, as a bag to play.
fn tf_bag(dir: &std::path::Path, count: u32, period_ns: u64) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).expect("bag");
    let t = w
        .add_topic(TopicSpec {
            name: "/tf".into(),
            type_name: "tf2_msgs/msg/TFMessage".into(),
            offered_qos: vec![QosProfile::offered(
                Reliability::Reliable,
                Durability::Volatile,
            )],
            type_hash: String::new(),
        })
        .expect("topic");
    for i in 0..count {
        let stamp = msgs::Time {
            sec: 1000 + i as i32,
            nanosec: 1000 * i,
        };
        let m = msgs::TfMessage {
            transforms: vec![msgs::TransformStamped {
                header: msgs::Header {
                    stamp,
                    frame_id: "odom".into(),
                },
                child_frame_id: "base_link".into(),
                transform: msgs::Transform {
                    translation: msgs::Vector3 {
                        x: 0.5 * f64::from(i),
                        y: 1.0,
                        z: 0.0,
                    },
                    rotation: msgs::Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    },
                },
            }],
        };
        let log = 1_000_000_000_000 + u64::from(i) * period_ns;
        w.write(t.id, log, log, &msgs::to_cdr(&m)).expect("write");
    }
    w.close().expect("close");
}

#[test]
fn rclpy_and_rust_publishers_recorded_bag_decodes_field_by_field() {
    const DOMAIN: u16 = domains::RECORDER_FIELDS;
    let tmp = tempfile::tempdir().expect("tmp");
    let src = tmp.path().join("tf_src");
    tf_bag(&src, 50, 10_000_000);
    let bag = tmp.path().join("bag");
    let rec = spawn_piped(recorder(
        DOMAIN,
        &[
            "record",
            "-o",
            bag.to_str().expect("utf8"),
            "-a",
            "--exclude",
            "^/(rosout|parameter_events)$",
            // Split and lz4 here, so rosbags and mcap-ros2-support read a multi-file bag.
            "--compression",
            "lz4",
            "--max-bag-size",
            "16000",
        ],
    ));
    // /tf from our own player (a Rust publisher), the rest from rclpy.
    let player = spawn_piped(recorder(
        DOMAIN,
        &[
            "play",
            src.to_str().expect("utf8"),
            "--wait-for-subscribers",
            "20",
            // The recorder finds /tf only when the player's writer appears (-a), then
            // subscribes; a reliable, volatile writer sends nothing to a reader whose
            // match is still one-sided, so give discovery time on a loaded machine.
            "--delay",
            "2.0",
        ],
    ));
    let out = run_ok(python(
        DOMAIN,
        "bag_publish.py",
        &["50".into(), "100".into()],
    ));
    assert!(out.contains("\"published\": 50"), "{out}");
    let mut player = player;
    wait_with_timeout(&mut player, Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(500));
    let rec_out = interrupt_and_wait(rec, Duration::from_secs(20));
    assert!(
        rec_out.status.success(),
        "recorder: {}",
        String::from_utf8_lossy(&rec_out.stderr)
    );
    let info = run_ok(recorder(DOMAIN, &["info", bag.to_str().expect("utf8")]));
    // All 50, the last too: the player stays in the graph after its acknowledgements until
    // the recorder has taken it (rustdds drops a departed writer's untaken samples).
    assert!(
        info.contains("Type: tf2_msgs/msg/TFMessage | Count: 50"),
        "{info}"
    );
    assert!(!info.contains("Note:"), "{info}");
    assert!(info.contains("Compression:       lz4"), "{info}");
    assert!(
        bag.join("bag_1.mcap").is_file(),
        "split into several files:\n{info}"
    );
    let metadata = std::fs::read_to_string(bag.join("metadata.yaml")).expect("metadata");
    assert!(
        metadata.contains("type_description_hash: RIHS01_"),
        "type hash from rclpy's discovery data:\n{metadata}"
    );
    let check = run_ok(python(
        DOMAIN,
        "bag_check.py",
        &[
            bag.display().to_string(),
            "50".into(),
            format!("{ALL_TOPICS},/tf"),
        ],
    ));
    assert!(check.contains("\"errors\": []"), "{check}");
}

#[test]
fn ten_thousand_reliable_messages_all_recorded_in_order() {
    const DOMAIN: u16 = domains::RECORDER_NO_LOSS;
    let tmp = tempfile::tempdir().expect("tmp");
    let bag = tmp.path().join("burst");
    let rec = spawn_piped(recorder(
        DOMAIN,
        &["record", "-o", bag.to_str().expect("utf8"), "/cmd_vel"],
    ));
    let out = run_ok(python(
        DOMAIN,
        "bag_publish.py",
        &[
            "10000".into(),
            "0".into(),
            "--topics".into(),
            "/cmd_vel".into(),
            "--burst".into(),
        ],
    ));
    // SIGTERM, as a process manager stops it: the bag must be closed complete.
    let rec_out = signal_and_wait(rec, "-TERM", Duration::from_secs(30));
    assert!(rec_out.status.success());
    let check = run_ok(python(
        DOMAIN,
        "bag_check.py",
        &[bag.display().to_string(), "10000".into(), "/cmd_vel".into()],
    ));
    assert!(
        check.contains("\"errors\": []"),
        "publisher: {out}\ncheck: {check}"
    );
    eprintln!("publisher: {out}");
}

#[test]
fn a_recording_killed_with_sigkill_is_described_and_recovered() {
    const DOMAIN: u16 = domains::RECORDER_KILL9;
    let tmp = tempfile::tempdir().expect("tmp");
    let bag = tmp.path().join("killed");
    let mut rec = spawn_piped(recorder(
        DOMAIN,
        &[
            "record",
            "-o",
            bag.to_str().expect("utf8"),
            "/cmd_vel",
            "--flush-period",
            "0.2",
        ],
    ));
    // 300 messages over 3 s; the publisher lingers 1 s after the last, so every message
    // has been flushed (period 0.2 s) when the recorder is killed.
    run_ok(python(
        DOMAIN,
        "bag_publish.py",
        &[
            "300".into(),
            "100".into(),
            "--topics".into(),
            "/cmd_vel".into(),
        ],
    ));
    rec.kill().expect("kill -9");
    let _ = rec.wait();
    assert!(
        !bag.join("metadata.yaml").exists(),
        "a killed recorder wrote no metadata"
    );

    let info = run_ok(recorder(DOMAIN, &["info", bag.to_str().expect("utf8")]));
    assert!(info.contains("Note:"), "{info}");
    assert!(info.contains("Count: 300"), "{info}");

    let reindex = run_ok(recorder(DOMAIN, &["reindex", bag.to_str().expect("utf8")]));
    assert!(reindex.contains("recovered"), "{reindex}");
    let info = run_ok(recorder(DOMAIN, &["info", bag.to_str().expect("utf8")]));
    assert!(!info.contains("Note:"), "{info}");
    let check = run_ok(python(
        DOMAIN,
        "bag_check.py",
        &[bag.display().to_string(), "300".into(), "/cmd_vel".into()],
    ));
    assert!(check.contains("\"errors\": []"), "{check}");
}

/// `recorder record -a -o BAG` with `extra`, which must be refused: exit 2, one line on
/// stderr (returned), and no bag directory made.
fn refused_record(bag: &std::path::Path, extra: &[&str]) -> String {
    let mut args = vec!["record", "-a", "-o", bag.to_str().expect("utf8")];
    args.extend_from_slice(extra);
    let out = recorder(0, &args).output().expect("recorder runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        !bag.exists(),
        "a bag directory was created for a refused start"
    );
    err
}

/// The recorder is a ROS node like the others: a bad parameter stops it at start with one
/// line naming the key and the expectation, before any bag is created.
#[test]
fn a_bad_recorder_parameter_stops_it_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("never");
    let err = refused_record(&bag, &["--ros-args", "-p", "compression:=gzip"]);
    assert!(
        err.contains("'compression'") && err.contains("one of zstd, lz4, none"),
        "{err}"
    );
    // A flag stands for its parameter and is checked as it is.
    let err = refused_record(&bag, &["--chunk-size", "0"]);
    assert!(
        err.contains(
            "--chunk-size: expected an integer in [1024, 1e10] (as the parameter `chunk_size`)"
        ),
        "{err}"
    );
}
