//! `recorder play` received by an rclpy subscriber: the same bytes as in the bag, in order,
//! on the bag's timing scaled by `--rate` (1 and 10), and `/clock` from bag time.

mod recorder_common;

use pioneer_tests::domains;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use recorder::qos::{Durability, QosProfile, Reliability};
use recorder::{BagReader, BagWriter, TopicSpec, WriterOptions};
use recorder_common::*;

const BAG_START_NS: u64 = 1_700_000_000_000_000_000;
// 200 messages 50 ms apart: a 10 s bag (1 s at --rate 10), long enough that the timing
// checks below tell the rates apart on a loaded machine.
const PERIOD_NS: u64 = 50_000_000;
const COUNT: u32 = 200;

fn source_bag(dir: &Path) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).expect("bag");
    let reliable = vec![QosProfile::offered(
        Reliability::Reliable,
        Durability::Volatile,
    )];
    let best = vec![QosProfile::offered(
        Reliability::BestEffort,
        Durability::Volatile,
    )];
    let cmd = w
        .add_topic(TopicSpec {
            name: "/cmd_vel".into(),
            type_name: "geometry_msgs/msg/Twist".into(),
            offered_qos: reliable.clone(),
            type_hash: String::new(),
        })
        .expect("topic");
    let odom = w
        .add_topic(TopicSpec {
            name: "/odom".into(),
            type_name: "nav_msgs/msg/Odometry".into(),
            offered_qos: reliable,
            type_hash: String::new(),
        })
        .expect("topic");
    let range = w
        .add_topic(TopicSpec {
            name: "/sonar/range_00".into(),
            type_name: "sensor_msgs/msg/Range".into(),
            offered_qos: best,
            type_hash: String::new(),
        })
        .expect("topic");
    for i in 0..COUNT {
        let t = BAG_START_NS + u64::from(i) * PERIOD_NS;
        let x = f64::from(i);
        let twist = msgs::Twist {
            linear: msgs::Vector3 { x, y: 0.0, z: 0.0 },
            angular: msgs::Vector3 {
                x: 0.0,
                y: 0.0,
                z: -x,
            },
        };
        w.write(cmd.id, t, t, &msgs::to_cdr(&twist)).expect("write");
        let mut o = msgs::Odometry::default();
        o.header.frame_id = "odom".into();
        o.child_frame_id = "base_link".into();
        o.pose.pose.position.x = 0.01 * x;
        w.write(odom.id, t + 1_000, t + 1_000, &msgs::to_cdr(&o))
            .expect("write");
        let r = msgs::Range {
            range: 0.5 + 0.01 * i as f32,
            max_range: 5.0,
            ..msgs::Range::default()
        };
        w.write(range.id, t + 2_000, t + 2_000, &msgs::to_cdr(&r))
            .expect("write");
    }
    w.close().expect("close");
}

/// Plays the source bag at `rate` to an rclpy listener and checks what arrived.
fn play_and_check(domain: u16, rate: f64, max_timing_error_s: f64, clock: bool) {
    let tmp = tempfile::tempdir().expect("tmp");
    let bag = tmp.path().join("src");
    source_bag(&bag);
    let out = tmp.path().join("heard.json");
    // An upper bound only: the listener stops once it has every reliable message.
    let listen_s = 60.0;
    let mut topics = vec![
        "/cmd_vel=geometry_msgs/msg/Twist".to_string(),
        "/odom=nav_msgs/msg/Odometry".to_string(),
        "/sonar/range_00=sensor_msgs/msg/Range=best_effort".to_string(),
    ];
    if clock {
        topics.push("/clock=rosgraph_msgs/msg/Clock=best_effort".into());
    }
    let mut args = vec![
        out.display().to_string(),
        format!("{listen_s}"),
        "--until".to_string(),
        COUNT.to_string(),
    ];
    args.extend(topics);
    let mut listener = spawn_piped(python(domain, "bag_listen.py", &args));
    wait_for_file(&out.with_extension("json.ready"), Duration::from_secs(20));
    let rate_s = format!("{rate}");
    let mut play_args = vec![
        "play",
        bag.to_str().expect("utf8"),
        "--rate",
        &rate_s,
        "--wait-for-subscribers",
        "20",
        "--delay",
        "0.3",
    ];
    if clock {
        play_args.extend(["--clock", "200"]);
    }
    run_ok(recorder(domain, &play_args));
    wait_with_timeout(&mut listener, Duration::from_secs(30));
    let heard: Vec<(String, f64, String)> =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("listener output"))
            .expect("json");

    let reader = BagReader::open(&bag).expect("open");
    let mut recorded: BTreeMap<String, Vec<(u64, String)>> = BTreeMap::new();
    for m in reader.messages() {
        let m = m.expect("message");
        let hex: String = m.data.iter().map(|b| format!("{b:02x}")).collect();
        recorded
            .entry(m.topic)
            .or_default()
            .push((m.log_time_ns, hex));
    }
    let mut got: BTreeMap<String, Vec<(f64, String)>> = BTreeMap::new();
    for (topic, t, hex) in heard {
        got.entry(topic).or_default().push((t, hex));
    }
    for (topic, want) in &recorded {
        let have = got.get(topic).cloned().unwrap_or_default();
        let want_hex: Vec<&String> = want.iter().map(|(_, h)| h).collect();
        let have_hex: Vec<&String> = have.iter().map(|(_, h)| h).collect();
        if topic == "/sonar/range_00" {
            assert!(
                have.len() * 10 >= want.len() * 9,
                "{topic}: {} of {}",
                have.len(),
                want.len()
            );
            assert!(
                have_hex.iter().all(|h| want_hex.contains(h)),
                "{topic}: unknown payload"
            );
        } else {
            assert_eq!(have_hex, want_hex, "{topic}: same bytes, same order");
            // Timing, robust to a shared 2-core machine (no tight wall-clock bounds):
            // (1) the arrival times against the bag offsets have a least-squares slope of
            //     1/rate within 15 % (playing all at once, or at the wrong rate, fails);
            // (2) against that ideal line, relative to the median lag, 95 % of arrivals are
            //     within `max_timing_error_s` and none is more than 0.5 s off.
            let xs: Vec<f64> = want
                .iter()
                .map(|(l, _)| (l - want[0].0) as f64 / 1e9)
                .collect();
            let ys: Vec<f64> = have.iter().map(|(t, _)| *t).collect();
            let n = xs.len() as f64;
            let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
            let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
            let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
            let slope = sxy / sxx;
            assert!(
                (slope * rate - 1.0).abs() <= 0.15,
                "{topic} at rate {rate}: playback runs at {:.3}x bag time, expected {rate}x",
                1.0 / slope
            );
            let lag: Vec<f64> = xs.iter().zip(&ys).map(|(x, y)| y - x / rate).collect();
            let mut sorted = lag.clone();
            sorted.sort_by(f64::total_cmp);
            let median = sorted[sorted.len() / 2];
            let mut errors: Vec<f64> = lag.iter().map(|l| (l - median).abs()).collect();
            errors.sort_by(f64::total_cmp);
            let p95 = errors[errors.len() * 95 / 100];
            let worst = errors[errors.len() - 1];
            eprintln!(
                "{topic} at rate {rate}: speed {:.3}x, timing error p95 {p95:.4} s, max {worst:.4} s",
                1.0 / slope
            );
            assert!(
                p95 <= max_timing_error_s && worst <= 0.5,
                "{topic} at rate {rate}: timing error p95 {p95:.4} s (limit {max_timing_error_s}), max {worst:.4} s"
            );
        }
    }
    if clock {
        let clocks = got.get("/clock").cloned().unwrap_or_default();
        assert!(clocks.len() >= 5, "{} /clock messages", clocks.len());
        for (_, hex) in &clocks {
            let bytes: Vec<u8> = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex"))
                .collect();
            let c: msgs::Clock = msgs::from_cdr(&bytes).expect("clock decodes");
            let ns = c.clock.sec as u64 * 1_000_000_000 + u64::from(c.clock.nanosec);
            let end = BAG_START_NS + u64::from(COUNT) * PERIOD_NS;
            assert!(
                (BAG_START_NS..=end + 100_000_000).contains(&ns),
                "clock {ns} outside the bag"
            );
        }
    }
}

#[test]
fn play_at_rate_1_matches_bag_contents_and_timing() {
    play_and_check(domains::RECORDER_PLAY_RATE_1, 1.0, 0.150, false);
}

#[test]
fn play_at_rate_10_matches_bag_contents_and_timing_with_clock() {
    play_and_check(domains::RECORDER_PLAY_RATE_10, 10.0, 0.150, true);
}
