//! The bag core against its contract: rosbag2 layout, splitting, compression, files cut off
//! by a crash, and damaged or foreign files.

// Test helpers outside #[test] fns panic on failure by design.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use msgs::{Odometry, Twist, Vector3};
use recorder::info::BagInfo;
use recorder::qos::{Durability, QosProfile, Reliability};
use recorder::reader::{self, BagReader, scan_file};
use recorder::{BagMetadata, BagWriter, ChunkCompression, TopicSpec, WriterOptions};

const T0_NS: u64 = 1_765_000_000_000_000_000;

fn spec(name: &str, type_name: &str) -> TopicSpec {
    TopicSpec {
        name: name.into(),
        type_name: type_name.into(),
        offered_qos: vec![QosProfile::offered(
            Reliability::Reliable,
            Durability::Volatile,
        )],
        type_hash: String::new(),
    }
}

fn twist(i: u32) -> Vec<u8> {
    msgs::to_cdr(&Twist {
        linear: Vector3 {
            x: f64::from(i),
            y: 0.5,
            z: -1.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.25,
        },
    })
}

/// Writes `n` Twist messages 10 ms apart and returns the bag directory.
fn write_twists(root: &Path, name: &str, n: u32, options: WriterOptions) -> PathBuf {
    let dir = root.join(name);
    let mut w = BagWriter::create(&dir, options).unwrap();
    let t = w
        .add_topic(spec("/cmd_vel", "geometry_msgs/msg/Twist"))
        .unwrap();
    assert!(!t.schema_missing);
    for i in 0..n {
        let log = T0_NS + u64::from(i) * 10_000_000;
        w.write(t.id, log, log - 1_000, &twist(i)).unwrap();
    }
    w.close().unwrap();
    dir
}

fn read_all(dir: &Path) -> Vec<recorder::BagMessage> {
    BagReader::open(dir)
        .unwrap()
        .messages()
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
}

#[test]
fn bag_directory_is_laid_out_as_rosbag2_writes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    let cmd = w
        .add_topic(spec("/cmd_vel", "geometry_msgs/msg/Twist"))
        .unwrap();
    let odom = w.add_topic(spec("/odom", "nav_msgs/msg/Odometry")).unwrap();
    let odd = w.add_topic(spec("/custom", "my_pkg/msg/Unknown")).unwrap();
    assert!(
        odd.schema_missing,
        "a type msgs does not know has no schema"
    );
    let odom_payload = msgs::to_cdr(&Odometry::default());
    w.write(cmd.id, T0_NS, T0_NS - 5, &twist(1)).unwrap();
    w.write(odom.id, T0_NS + 1_000, T0_NS + 900, &odom_payload)
        .unwrap();
    w.write(
        odd.id,
        T0_NS + 2_000,
        T0_NS + 1_900,
        &[0, 1, 0, 0, 7, 0, 0, 0],
    )
    .unwrap();
    let meta = w.close().unwrap();

    assert_eq!(meta.message_count, 3);
    assert_eq!(meta.relative_file_paths, vec!["run_0.mcap".to_string()]);
    assert_eq!(meta.files[0].message_count, 3);
    assert_eq!(meta.starting_time.nanoseconds_since_epoch, T0_NS);
    assert_eq!(meta.duration.nanoseconds, 2_000);
    assert_eq!(meta.ros_distro, "jazzy");
    assert_eq!(BagMetadata::read(&dir).unwrap(), meta);

    let scan = scan_file(&dir.join("run_0.mcap"), &mut |_, _| {}).unwrap();
    assert!(scan.complete, "{:?}", scan.problem);
    assert_eq!(scan.profile, "ros2");
    let mut by_topic: Vec<_> = scan.channels.values().collect();
    by_topic.sort_by(|a, b| a.topic.cmp(&b.topic));
    let odom_ch = by_topic.iter().find(|c| c.topic == "/odom").unwrap();
    assert_eq!(odom_ch.schema_encoding, "ros2msg");
    assert_eq!(odom_ch.type_name, "nav_msgs/msg/Odometry");
    let text = String::from_utf8(odom_ch.schema_text.clone()).unwrap();
    assert!(
        text.contains("MSG: geometry_msgs/PoseWithCovariance"),
        "{text}"
    );
    assert!(odom_ch.offered_qos_text.contains("reliability: reliable"));
    let custom = by_topic.iter().find(|c| c.topic == "/custom").unwrap();
    assert_eq!(custom.schema_encoding, "", "no schema for an unknown type");
    let record = scan.rosbag2_metadata.expect("rosbag2 metadata record");
    assert!(record.contains("storage_identifier: mcap"), "{record}");

    let all = read_all(&dir);
    assert_eq!(all.len(), 3);
    assert_eq!(all[0].topic, "/cmd_vel");
    assert_eq!(all[0].publish_time_ns, T0_NS - 5);
    assert_eq!(all[1].data, odom_payload);
    assert_eq!(
        all[2].type_name, "my_pkg/msg/Unknown",
        "type from metadata.yaml"
    );
}

#[test]
fn split_by_size_spreads_messages_over_numbered_files() {
    let tmp = tempfile::tempdir().unwrap();
    let options = WriterOptions {
        chunk_size_bytes: 4 * 1024,
        max_file_size_bytes: Some(16 * 1024),
        ..WriterOptions::default()
    };
    let dir = write_twists(tmp.path(), "big", 2_000, options);
    let meta = BagMetadata::read(&dir).unwrap();
    assert!(meta.files.len() >= 3, "{} files", meta.files.len());
    for (i, f) in meta.files.iter().enumerate() {
        assert_eq!(f.path, format!("big_{i}.mcap"));
        assert!(dir.join(&f.path).is_file());
    }
    assert_eq!(
        meta.files.iter().map(|f| f.message_count).sum::<u64>(),
        2_000
    );
    let all = read_all(&dir);
    assert_eq!(all.len(), 2_000);
    for (i, m) in all.iter().enumerate() {
        assert_eq!(m.data, twist(i as u32), "message {i} in order");
    }
}

#[test]
fn split_by_duration_starts_a_file_per_interval() {
    let tmp = tempfile::tempdir().unwrap();
    let options = WriterOptions {
        max_file_duration_ns: Some(1_000_000_000),
        ..WriterOptions::default()
    };
    // 300 messages 10 ms apart = 2.99 s → files of [0,1) s, [1,2) s, [2,2.99] s.
    let dir = write_twists(tmp.path(), "long", 300, options);
    let meta = BagMetadata::read(&dir).unwrap();
    let counts: Vec<u64> = meta.files.iter().map(|f| f.message_count).collect();
    assert_eq!(counts, vec![100, 100, 100]);
    assert_eq!(meta.duration.nanoseconds, 2_990_000_000);
    assert_eq!(read_all(&dir).len(), 300);
}

#[test]
fn each_compression_is_used_for_the_chunks_and_reads_back() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, c) in [
        ("z", ChunkCompression::Zstd),
        ("l", ChunkCompression::Lz4),
        ("n", ChunkCompression::None),
    ] {
        let options = WriterOptions {
            compression: c,
            chunk_size_bytes: 8 * 1024,
            ..WriterOptions::default()
        };
        let dir = write_twists(tmp.path(), name, 1_000, options);
        let info = BagInfo::of(&dir).unwrap();
        assert!(info.is_clean(), "{:?}", info.notes);
        let expected = if c == ChunkCompression::None {
            "none"
        } else {
            c.mcap_name()
        };
        assert_eq!(info.compression, vec![expected.to_string()]);
        assert_eq!(info.message_count, 1_000);
        assert_eq!(read_all(&dir).len(), 1_000);
    }
}

/// A recording killed with -9 while writing a chunk: the chunks flushed before are on disk
/// whole, the last one only half, and the summary never was.
fn killed_recording(root: &Path, total: u32, flush_every: u32) -> (PathBuf, u32) {
    let dir = root.join("killed");
    let file = dir.join("killed_0.mcap");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    let t = w
        .add_topic(spec("/cmd_vel", "geometry_msgs/msg/Twist"))
        .unwrap();
    let mut flushed = 0;
    let mut on_disk = Vec::new();
    for i in 0..total {
        w.write(t.id, T0_NS + u64::from(i), T0_NS + u64::from(i), &twist(i))
            .unwrap();
        if (i + 1) % flush_every == 0 {
            w.flush().unwrap();
            flushed = i + 1;
            on_disk = std::fs::read(&file).unwrap();
        }
    }
    w.flush().unwrap();
    let with_last_chunk = std::fs::read(&file).unwrap();
    drop(w);
    // 30 bytes into the last chunk record (its header alone is longer).
    let torn = on_disk.len() + 30;
    assert!(torn < with_last_chunk.len());
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    std::fs::write(&file, &with_last_chunk[..torn]).unwrap();
    (dir, flushed)
}

#[test]
fn a_file_cut_off_by_kill_reads_up_to_its_last_chunk_and_reindexes() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, flushed) = killed_recording(tmp.path(), 1_050, 100);
    assert_eq!(flushed, 1_000);

    let info = BagInfo::of(&dir).unwrap();
    assert_eq!(info.message_count, 1_000, "every flushed chunk is readable");
    assert!(!info.is_clean());
    let notes = info.notes.join("\n");
    assert!(notes.contains("metadata.yaml missing"), "{notes}");
    assert!(notes.contains("interrupted"), "{notes}");
    assert!(info.render().contains("Note:"));

    let all = read_all(&dir);
    assert_eq!(all.len(), 1_000);
    assert_eq!(all[999].data, twist(999));

    let report = reader::reindex(&dir).unwrap();
    assert_eq!(report.metadata.message_count, 1_000);
    assert_eq!(report.recovered.len(), 1);
    assert!(
        dir.join("killed_0.mcap.truncated").is_file(),
        "original kept"
    );
    let after = BagInfo::of(&dir).unwrap();
    assert!(after.is_clean(), "{:?}", after.notes);
    assert_eq!(after.topics[0].type_name, "geometry_msgs/msg/Twist");
    assert_eq!(read_all(&dir).len(), 1_000);
}

#[test]
fn a_file_cut_at_any_byte_never_panics() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_twists(
        tmp.path(),
        "cut",
        300,
        WriterOptions {
            chunk_size_bytes: 2 * 1024,
            ..WriterOptions::default()
        },
    );
    let full = std::fs::read(dir.join("cut_0.mcap")).unwrap();
    let probe = tmp.path().join("probe.mcap");
    let mut last = 0;
    for len in (0..full.len()).step_by(97) {
        std::fs::write(&probe, &full[..len]).unwrap();
        match scan_file(&probe, &mut |_, _| {}) {
            Ok(scan) => {
                assert!(!scan.complete);
                assert!(
                    scan.message_count >= last,
                    "more bytes never read fewer messages"
                );
                last = scan.message_count;
            }
            Err(e) => assert!(len < 64, "cut at {len}: {e}"),
        }
    }
    assert!(last > 200, "read {last} of 300 before the end");
}

#[test]
fn corrupt_and_foreign_files_give_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let junk = tmp.path().join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file at all, just text").unwrap();
    let e = scan_file(&junk, &mut |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("not an MCAP file"), "{e}");

    let foreign = tmp.path().join("foreign.mcap");
    {
        let f = std::fs::File::create(&foreign).unwrap();
        let mut w = mcap::WriteOptions::new()
            .profile("ros1")
            .create(std::io::BufWriter::new(f))
            .unwrap();
        w.finish().unwrap();
    }
    let e = scan_file(&foreign, &mut |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("not a ROS 2 bag"), "{e}");

    // Flip bytes inside the compressed chunk: the scan stops there and says why.
    let dir = write_twists(tmp.path(), "flip", 500, WriterOptions::default());
    let file = dir.join("flip_0.mcap");
    let mut bytes = std::fs::read(&file).unwrap();
    // Past the header record, inside the first (compressed) chunk.
    for b in &mut bytes[120..184] {
        *b ^= 0x5a;
    }
    std::fs::write(&file, bytes).unwrap();
    let scan = scan_file(&file, &mut |_, _| {}).unwrap();
    assert!(!scan.complete);
    assert!(scan.problem.is_some());
    let info = BagInfo::of(&dir).unwrap();
    assert!(!info.is_clean());

    let empty = tmp.path().join("empty_dir");
    std::fs::create_dir(&empty).unwrap();
    assert!(BagReader::open(&empty).is_err());
    assert!(BagReader::open(&tmp.path().join("nope")).is_err());
    std::fs::write(
        empty.join("metadata.yaml"),
        "rosbag2_bagfile_information: [",
    )
    .unwrap();
    assert!(BagReader::open(&empty).is_err());
}

#[test]
fn an_existing_output_directory_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let e = BagWriter::create(tmp.path(), WriterOptions::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("already exists"), "{e}");
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let da = write_twists(a.path(), "same", 500, WriterOptions::default());
    let db = write_twists(b.path(), "same", 500, WriterOptions::default());
    for f in ["same_0.mcap", "metadata.yaml"] {
        let fa = std::fs::read(da.join(f)).unwrap();
        let fb = std::fs::read(db.join(f)).unwrap();
        assert!(fa == fb, "{f} differs between two identical recordings");
    }
}
