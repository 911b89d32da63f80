//! The `viz` bridge's core, with no DDS and no server in it: its parameters, the channel
//! bookkeeping (which graph topics to advertise to Foxglove, which to take down, which to
//! skip for want of a schema), the `ros2msg` schema of a type (the recorder's, from the msgs
//! crate), and the markers built from the messages that pass through.

mod markers;
mod params;

use std::collections::{BTreeMap, BTreeSet};

pub use markers::{MarkerState, arrow_segments, sonar_cone};
pub use params::{DESCRIPTIONS, VizParams};

/// The message encoding of every forwarded channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// The schema encoding of every forwarded channel (the ROS 2 `.msg` text with its
/// dependencies, as rosbag2 and foxglove_bridge send it).
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// A channel schema: its name (the full ROS type, e.g. `nav_msgs/msg/Odometry`, as
/// foxglove_bridge names it) and the `ros2msg` text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelSchema {
    /// The full ROS type name.
    pub name: String,
    /// The same text the recorder writes into a bag for this type.
    pub text: String,
}

/// The schema of `ros_type`, if the msgs crate defines the type.
pub fn schema_for(ros_type: &str) -> Option<ChannelSchema> {
    msgs::type_info(ros_type).map(|t| ChannelSchema {
        name: t.full_name(),
        text: t.schema_text(),
    })
}

/// A per-topic cap on what reaches the clients: a token bucket of `rate_hz` samples per
/// second with a burst of a tenth of a second's worth (at least one), so a topic arriving
/// at the cap with jitter passes whole and a flood (a run at `real_time_factor 0`) is
/// thinned evenly. A rate of 0 passes everything.
#[derive(Clone, Debug)]
pub struct RateLimit {
    rate_hz: f64,
    burst: f64,
    tokens: f64,
    last_s: Option<f64>,
}

impl RateLimit {
    /// A full bucket for `rate_hz` samples per second (0: no limit).
    pub fn new(rate_hz: f64) -> RateLimit {
        let burst = (rate_hz / 10.0).max(1.0);
        RateLimit {
            rate_hz,
            burst,
            tokens: burst,
            last_s: None,
        }
    }

    /// Whether a sample arriving at `now_s` [s, any monotonic clock] may be forwarded.
    pub fn admit(&mut self, now_s: f64) -> bool {
        if self.rate_hz <= 0.0 {
            return true;
        }
        if let Some(last) = self.last_s {
            let dt = (now_s - last).max(0.0);
            self.tokens = (self.tokens + dt * self.rate_hz).min(self.burst);
        }
        self.last_s = Some(now_s);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// What to do after a look at the graph.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ChannelChanges {
    /// New topics to advertise: topic, ROS type, schema.
    pub advertise: Vec<(String, String, ChannelSchema)>,
    /// Topics gone from the graph (or whose type changed): take their channels down.
    pub close: Vec<String>,
    /// Topics seen for the first time whose type has no schema: topic, ROS type (log once).
    pub skipped: Vec<(String, String)>,
}

/// Which graph topics are open as channels and which were skipped.
#[derive(Clone, Debug, Default)]
pub struct Channels {
    open: BTreeMap<String, String>,
    skipped: BTreeSet<(String, String)>,
}

impl Channels {
    /// An empty book.
    pub fn new() -> Channels {
        Channels::default()
    }

    /// Compares `graph` (topic → ROS type, as the DDS graph offers now) with what is open.
    /// A topic whose type changed is closed and advertised again with its new schema. A
    /// skipped topic is reported once per (topic, type) until it leaves the graph.
    pub fn update(&mut self, graph: &BTreeMap<String, String>) -> ChannelChanges {
        let mut changes = ChannelChanges::default();
        let gone: Vec<String> = self
            .open
            .iter()
            .filter(|(topic, ty)| graph.get(*topic) != Some(*ty))
            .map(|(topic, _)| topic.clone())
            .collect();
        for topic in gone {
            self.open.remove(&topic);
            changes.close.push(topic);
        }
        self.skipped
            .retain(|(topic, ty)| graph.get(topic) == Some(ty));
        for (topic, ty) in graph {
            if self.open.contains_key(topic) {
                continue;
            }
            match schema_for(ty) {
                Some(schema) => {
                    self.open.insert(topic.clone(), ty.clone());
                    changes.advertise.push((topic.clone(), ty.clone(), schema));
                }
                None => {
                    if self.skipped.insert((topic.clone(), ty.clone())) {
                        changes.skipped.push((topic.clone(), ty.clone()));
                    }
                }
            }
        }
        changes
    }

    /// Whether `topic` is open.
    pub fn is_open(&self, topic: &str) -> bool {
        self.open.contains_key(topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph(entries: &[(&str, &str)]) -> BTreeMap<String, String> {
        entries
            .iter()
            .map(|(t, ty)| (t.to_string(), ty.to_string()))
            .collect()
    }

    #[test]
    fn rate_limit_passes_a_steady_topic_at_the_cap_and_thins_a_flood() {
        // 100 Hz with ±2 ms jitter against a 100 Hz cap: all 1000 pass.
        let mut r = RateLimit::new(100.0);
        let passed = (0..1000)
            .filter(|&i| {
                let jitter = if i % 2 == 0 { 0.002 } else { -0.002 };
                r.admit(f64::from(i) * 0.01 + jitter)
            })
            .count();
        assert_eq!(passed, 1000);
        // 3 400 Hz for 2 s against 100 Hz: the burst of 10, then 100 per second.
        let mut r = RateLimit::new(100.0);
        let passed = (0..6800)
            .filter(|&i| r.admit(f64::from(i) / 3400.0))
            .count();
        assert!((205..=211).contains(&passed), "{passed}");
        // 0: no limit.
        let mut r = RateLimit::new(0.0);
        assert!((0..10).all(|_| r.admit(0.0)));
    }

    #[test]
    fn schema_is_the_recorders_text() {
        let s = schema_for("nav_msgs/msg/Odometry").unwrap();
        assert_eq!(s.name, "nav_msgs/msg/Odometry");
        assert_eq!(
            s.text,
            msgs::type_info("nav_msgs/msg/Odometry")
                .unwrap()
                .schema_text()
        );
        assert!(s.text.starts_with("std_msgs/Header header\n"));
        assert!(schema_for("rcl_interfaces/msg/ParameterEvent").is_none());
    }

    #[test]
    fn new_topics_are_advertised_gone_ones_closed_unknown_ones_skipped_once() {
        let mut c = Channels::new();
        let g1 = graph(&[
            ("/odom", "nav_msgs/msg/Odometry"),
            ("/parameter_events", "rcl_interfaces/msg/ParameterEvent"),
        ]);
        let ch = c.update(&g1);
        assert_eq!(ch.advertise.len(), 1);
        assert_eq!(ch.advertise[0].0, "/odom");
        assert_eq!(
            ch.skipped,
            vec![(
                "/parameter_events".to_string(),
                "rcl_interfaces/msg/ParameterEvent".to_string()
            )]
        );
        assert!(ch.close.is_empty());
        // Same graph again: nothing to do, and the skipped topic is not reported again.
        assert_eq!(c.update(&g1), ChannelChanges::default());
        // /odom leaves, /map arrives.
        let g2 = graph(&[
            ("/map", "nav_msgs/msg/OccupancyGrid"),
            ("/parameter_events", "rcl_interfaces/msg/ParameterEvent"),
        ]);
        let ch = c.update(&g2);
        assert_eq!(ch.close, vec!["/odom".to_string()]);
        assert_eq!(ch.advertise[0].0, "/map");
        assert!(ch.skipped.is_empty());
        assert!(c.is_open("/map") && !c.is_open("/odom"));
    }

    /// Panel ids in a layout tree (a panel id, or a split with `first` and `second`).
    fn panels(node: &serde_json::Value, out: &mut Vec<String>) {
        match node {
            serde_json::Value::String(id) => out.push(id.clone()),
            other => {
                panels(&other["first"], out);
                panels(&other["second"], out);
            }
        }
    }

    #[test]
    fn layout_file_configures_every_panel_on_topics_of_the_node_set() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/viz_layout.json");
        let layout: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let mut ids = Vec::new();
        panels(&layout["layout"], &mut ids);
        let kinds: Vec<&str> = ids.iter().filter_map(|i| i.split('!').next()).collect();
        assert_eq!(kinds, ["3D", "Plot", "StateTransitions", "Plot"]);
        for id in &ids {
            assert!(layout["configById"][id].is_object(), "{id} has no config");
        }
        let three_d = &layout["configById"]["3D!arena"];
        assert_eq!(three_d["followTf"], "map");
        // DESIGN.md's topics with these types; every message path must start with one.
        let design = [
            ("/map", "nav_msgs/msg/OccupancyGrid"),
            ("/executor/sensed_map", "nav_msgs/msg/OccupancyGrid"),
            ("/viz/markers", "visualization_msgs/msg/MarkerArray"),
            ("/executor/path", "nav_msgs/msg/Path"),
            ("/odom", "nav_msgs/msg/Odometry"),
            ("/ground_truth/odom", "nav_msgs/msg/Odometry"),
            ("/cmd_vel", "geometry_msgs/msg/Twist"),
            ("/executor/status", "std_msgs/msg/String"),
            ("/trainer/progress", "std_msgs/msg/Float64MultiArray"),
        ];
        for (topic, ty) in design {
            assert!(schema_for(ty).is_some(), "{ty}: no schema for {topic}");
        }
        let known = |path: &str| {
            design
                .iter()
                .any(|(t, _)| path.starts_with(&format!("{t}.")))
        };
        for topic in three_d["topics"].as_object().unwrap().keys() {
            assert!(design.iter().any(|(t, _)| t == topic), "3D topic {topic}");
        }
        let mut plotted = Vec::new();
        for id in ids.iter().filter(|i| !i.starts_with("3D")) {
            for p in layout["configById"][id]["paths"].as_array().unwrap() {
                let v = p["value"].as_str().unwrap();
                assert!(
                    known(v),
                    "{id}: message path {v} is on no topic of the node set"
                );
                plotted.push(v.split('.').next().unwrap().to_owned());
            }
        }
        for t in ["/odom", "/cmd_vel", "/executor/status", "/trainer/progress"] {
            assert!(plotted.iter().any(|p| p == t), "{t} not shown");
        }
    }

    #[test]
    fn a_topic_whose_type_changes_is_advertised_again() {
        let mut c = Channels::new();
        c.update(&graph(&[("/x", "std_msgs/msg/String")]));
        let ch = c.update(&graph(&[("/x", "std_msgs/msg/Bool")]));
        assert_eq!(ch.close, vec!["/x".to_string()]);
        assert_eq!(ch.advertise[0].2.name, "std_msgs/msg/Bool");
    }
}
