//! Bag core throughput without DDS: messages/s and MB/s that `BagWriter` sustains for
//! typical payloads and each chunk compression, and how fast `BagReader` reads them back.
//! (The DDS comparison with a Python rclpy + mcap recorder is tests/peer/bag_bench.py.)

use std::time::Instant;

use recorder::qos::{Durability, QosProfile, Reliability};
use recorder::{BagReader, BagWriter, ChunkCompression, TopicSpec, WriterOptions};

fn payloads(kind: &str, n: u32) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| {
            let x = f64::from(i);
            match kind {
                "Twist" => msgs::to_cdr(&msgs::Twist {
                    linear: msgs::Vector3 { x, y: 0.1, z: 0.0 },
                    angular: msgs::Vector3 {
                        x: 0.0,
                        y: 0.0,
                        z: -x,
                    },
                }),
                _ => {
                    let mut o = msgs::Odometry::default();
                    o.header.frame_id = "odom".into();
                    o.child_frame_id = "base_link".into();
                    o.pose.pose.position.x = x * 1e-3;
                    msgs::to_cdr(&o)
                }
            }
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    const N: u32 = 200_000;
    let tmp = std::env::temp_dir().join(format!("recorder-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    println!(
        "{:<10} {:<6} {:>14} {:>10} {:>14} {:>10}",
        "type", "chunks", "write msg/s", "MB/s", "read msg/s", "ratio"
    );
    for (kind, type_name) in [
        ("Twist", "geometry_msgs/msg/Twist"),
        ("Odometry", "nav_msgs/msg/Odometry"),
    ] {
        let data = payloads(kind, N);
        let raw_bytes: usize = data.iter().map(Vec::len).sum();
        for c in [
            ChunkCompression::Zstd,
            ChunkCompression::Lz4,
            ChunkCompression::None,
        ] {
            let dir = tmp.join(format!("{kind}-{}", c.mcap_name()));
            let start = Instant::now();
            let mut w = BagWriter::create(
                &dir,
                WriterOptions {
                    compression: c,
                    ..WriterOptions::default()
                },
            )?;
            let t = w.add_topic(TopicSpec {
                name: "/t".into(),
                type_name: type_name.into(),
                offered_qos: vec![QosProfile::offered(
                    Reliability::Reliable,
                    Durability::Volatile,
                )],
                type_hash: String::new(),
            })?;
            for (i, p) in data.iter().enumerate() {
                let ns = 1_700_000_000_000_000_000 + i as u64 * 1_000;
                w.write(t.id, ns, ns, p)?;
            }
            w.close()?;
            let write_s = start.elapsed().as_secs_f64();
            let on_disk: u64 = std::fs::read_dir(&dir)?
                .filter_map(|e| e.ok()?.metadata().ok())
                .map(|m| m.len())
                .sum();
            let start = Instant::now();
            let n = BagReader::open(&dir)?.messages().count();
            let read_s = start.elapsed().as_secs_f64();
            assert_eq!(n, N as usize);
            println!(
                "{kind:<10} {:<6} {:>14.0} {:>10.1} {:>14.0} {:>10.2}",
                if c.mcap_name().is_empty() {
                    "none"
                } else {
                    c.mcap_name()
                },
                f64::from(N) / write_s,
                raw_bytes as f64 / write_s / 1e6,
                f64::from(N) / read_s,
                raw_bytes as f64 / on_disk as f64
            );
        }
    }
    std::fs::remove_dir_all(&tmp)?;
    Ok(())
}
