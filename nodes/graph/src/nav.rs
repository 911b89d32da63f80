//! The navigation graph: sim → sonar, odometry → policy_executor → velocity_controller →
//! sim, with goal_sender as the client. Every topic once, with the node that writes it and
//! those that read it; every node with the arguments of one run.

use std::path::{Path, PathBuf};

/// One topic of the graph (names relative to the nodes' namespace unless they start
/// with `/`).
#[derive(Clone, Copy, Debug)]
pub struct Topic {
    pub name: &'static str,
    pub msg_type: &'static str,
    /// The QoS both ends use (`node_runtime::qos`).
    pub qos: &'static str,
    pub from: &'static str,
    pub to: &'static [&'static str],
    /// Used in lockstep only / outside it only / always.
    pub when: When,
}

/// When a topic carries the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum When {
    Always,
    Lockstep,
    NotLockstep,
}

/// The node set's topics (DESIGN.md's topic table, as the nodes create them).
pub const TOPICS: &[Topic] = &[
    Topic {
        name: "/clock",
        msg_type: "rosgraph_msgs/msg/Clock",
        qos: "clock (best effort, keep last 1)",
        from: "sim",
        to: &[
            "sonar",
            "odometry",
            "velocity_controller",
            "policy_executor",
            "goal_sender",
        ],
        when: When::Always,
    },
    Topic {
        name: "bumper",
        msg_type: "std_msgs/msg/Bool",
        qos: "reliable, keep last 10",
        from: "sim",
        to: &["policy_executor", "goal_sender"],
        when: When::Always,
    },
    Topic {
        name: "wheel_states",
        msg_type: "sensor_msgs/msg/JointState",
        qos: "reliable, keep last 10",
        from: "sim",
        to: &["odometry"],
        when: When::Always,
    },
    Topic {
        name: "ground_truth/odom",
        msg_type: "nav_msgs/msg/Odometry",
        qos: "reliable, keep last 10",
        from: "sim",
        to: &["goal_sender"],
        when: When::Always,
    },
    Topic {
        name: "sonar/echo",
        msg_type: "std_msgs/msg/Float64MultiArray",
        qos: "sensor data (best effort, keep last 5)",
        from: "sim",
        to: &["sonar"],
        when: When::Always,
    },
    Topic {
        name: "sonar/range_00 … sonar/range_15",
        msg_type: "sensor_msgs/msg/Range",
        qos: "sensor data (best effort, keep last 5)",
        from: "sonar",
        to: &["policy_executor"],
        when: When::Always,
    },
    Topic {
        name: "odom",
        msg_type: "nav_msgs/msg/Odometry",
        qos: "reliable, keep last 10",
        from: "odometry",
        to: &["policy_executor", "velocity_controller"],
        when: When::Always,
    },
    Topic {
        name: "goal_pose",
        msg_type: "geometry_msgs/msg/PoseStamped",
        qos: "reliable, keep last 10",
        from: "goal_sender",
        to: &["policy_executor"],
        when: When::Always,
    },
    Topic {
        name: "executor/status",
        msg_type: "std_msgs/msg/String",
        qos: "reliable, transient local, keep last 1",
        from: "policy_executor",
        to: &["goal_sender"],
        when: When::Always,
    },
    Topic {
        name: "cmd_vel_stamped",
        msg_type: "geometry_msgs/msg/TwistStamped",
        qos: "reliable, keep last 10",
        from: "policy_executor",
        to: &["velocity_controller"],
        when: When::Lockstep,
    },
    Topic {
        name: "cmd_vel",
        msg_type: "geometry_msgs/msg/Twist",
        qos: "reliable, keep last 10",
        from: "policy_executor",
        to: &["velocity_controller"],
        when: When::NotLockstep,
    },
    Topic {
        name: "motor_cmd",
        msg_type: "std_msgs/msg/Float64MultiArray",
        qos: "reliable, keep last 10",
        from: "velocity_controller",
        to: &["sim"],
        when: When::Always,
    },
];

/// The nodes of the set, in start order (the sim last: its first period then finds every
/// subscription matched), then the client.
pub const NODES: [&str; 6] = [
    "sonar",
    "odometry",
    "velocity_controller",
    "policy_executor",
    "sim",
    "goal_sender",
];

/// One node of a run: its binary (named as the node) and its command line.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeRun {
    pub node: &'static str,
    pub argv: Vec<String>,
}

/// What a navigation run is made of: the flags of `executor_eval` (and of the DDS tests'
/// node sets) that reach the nodes. [`NavRun::new`] gives the params files' values.
#[derive(Clone, Debug)]
pub struct NavRun {
    /// Workspace root (its `params/NODE.yaml` are the nodes' parameters files).
    pub root: PathBuf,
    /// The executor's policy (`policy_files`); `None`: named in [`Self::extra`] or none.
    pub policy: Option<PathBuf>,
    /// The executor's arena size [cells] (`grid_rows`, `grid_cols`); `None`: its params file's.
    pub grid: Option<usize>,
    /// Sim real-time factor (0 = as fast as possible).
    pub rtf: f64,
    /// Lockstep on sim time (always at rtf 0).
    pub lockstep: bool,
    /// Wheel slip std (fraction); `None`: params/sim.yaml's.
    pub slip: Option<f64>,
    /// Sim disc radius [m]; `None`: params/sim.yaml's.
    pub robot_radius_m: Option<f64>,
    /// The executor's `goal_timeout_s` [s sim]; `None`: its params file's (no limit).
    pub goal_timeout_s: Option<f64>,
    /// `--log-level` of policy_executor and goal_sender.
    pub log_level: Option<String>,
    /// More arguments of a node, after the set's own (so they win): `(node, args)`.
    pub extra: Vec<(&'static str, Vec<String>)>,
}

/// The sim's lockstep keys for an evaluation run. The waits nest: executor (sonar 1 s,
/// goal 30 s) < controller (40 s) < sim (50 s), so nobody gives up on a node that is only
/// waiting for another. The sim holds sim time at its first period until the whole chain
/// answers (start-up order).
const LOCKSTEP_SIM: [&str; 3] = [
    "lockstep:=true",
    "lockstep_timeout_s:=50.0",
    "lockstep_start_timeout_s:=120.0",
];

fn p(kv: impl Into<String>) -> [String; 2] {
    ["-p".to_string(), kv.into()]
}

impl NavRun {
    /// The set at real-time factor `rtf` (0: lockstep) with the parameters files of
    /// `root/params` and nothing else set.
    pub fn new(root: impl Into<PathBuf>, rtf: f64) -> NavRun {
        NavRun {
            root: root.into(),
            policy: None,
            grid: None,
            rtf,
            lockstep: false,
            slip: None,
            robot_radius_m: None,
            goal_timeout_s: None,
            log_level: None,
            extra: Vec::new(),
        }
    }

    /// Sets parameter `key:=value` (`kv`) of `node`, after the set's own.
    pub fn param(mut self, node: &'static str, kv: impl Into<String>) -> NavRun {
        self.extra.push((node, p(kv).to_vec()));
        self
    }

    /// Lockstep on sim time: at rtf 0 always.
    pub fn in_lockstep(&self) -> bool {
        self.lockstep || self.rtf == 0.0
    }

    /// `--ros-args [--params-file params/NODE.yaml] own… extra…`.
    fn ros(&self, node: &str, own: Vec<String>) -> Vec<String> {
        let mut v = vec!["--ros-args".to_string()];
        let file = self.root.join("params").join(format!("{node}.yaml"));
        if file.exists() {
            v.push("--params-file".into());
            v.push(file.display().to_string());
        }
        v.extend(own);
        for (n, args) in &self.extra {
            if *n == node {
                v.extend(args.iter().cloned());
            }
        }
        v
    }

    /// `use_sim_time:=true`, and in lockstep `extra` too.
    fn with(&self, extra: &[&str]) -> Vec<String> {
        let mut v = p("use_sim_time:=true").to_vec();
        if self.in_lockstep() {
            v.extend(extra.iter().flat_map(|kv| p(*kv)));
        }
        v
    }

    fn log_level(&self) -> Vec<String> {
        self.log_level
            .iter()
            .flat_map(|l| ["--log-level".to_string(), l.clone()])
            .collect()
    }

    /// The five nodes of the loop, the sim on `map_file` (`None`: its params file's), in
    /// [`NODES`] order, each with the command line its process gets (and from which
    /// [`crate::inproc`] reads its parameters).
    pub fn loop_nodes(&self, map_file: Option<&Path>) -> Vec<NodeRun> {
        let mut out = Vec::new();
        for (node, extra) in [
            ("sonar", &[][..]),
            ("odometry", &[][..]),
            (
                "velocity_controller",
                &["control_trigger:=lockstep", "cmd_wait_timeout_s:=40.0"][..],
            ),
        ] {
            out.push(NodeRun {
                node,
                argv: self.ros(node, self.with(extra)),
            });
        }
        // A goal can take a while to come at the start (goal_sender's discovery on a busy
        // machine); later ones come within a second of `reached`.
        let mut exec = self.with(&["lockstep:=true", "lockstep_goal_wait_s:=30.0"]);
        if let Some(policy) = &self.policy {
            exec.extend(p(format!("policy_files:=[{}]", policy.display())));
        }
        if let Some(grid) = self.grid {
            exec.extend(p(format!("grid_rows:={grid}")));
            exec.extend(p(format!("grid_cols:={grid}")));
        }
        if let Some(limit) = self.goal_timeout_s {
            exec.extend(p(format!("goal_timeout_s:={limit:?}")));
        }
        exec.extend(self.log_level());
        out.push(NodeRun {
            node: "policy_executor",
            argv: self.ros("policy_executor", exec),
        });
        let mut sim = Vec::new();
        if let Some(map) = map_file {
            sim.extend(p(format!("map_file:={}", map.display())));
        }
        sim.extend(p(format!("real_time_factor:={}", self.rtf)));
        if let Some(r) = self.robot_radius_m {
            sim.extend(p(format!("robot_radius_m:={r}")));
        }
        if self.in_lockstep() {
            sim.extend(LOCKSTEP_SIM.iter().flat_map(|kv| p(*kv)));
        }
        if let Some(slip) = self.slip {
            sim.extend(p(format!("wheel_slip_std:={slip}")));
        }
        out.push(NodeRun {
            node: "sim",
            argv: self.ros("sim", sim),
        });
        out
    }

    /// The client: goal_sender with `goals` on `map_file`, writing `json` and `plot`.
    pub fn client(
        &self,
        goals: &[(f64, f64)],
        map_file: &Path,
        json: &Path,
        plot: &Path,
    ) -> NodeRun {
        let goals: Vec<String> = goals.iter().map(|(x, y)| format!("{x},{y}")).collect();
        let mut argv = vec![
            format!("--goals={}", goals.join(";")),
            "--map".into(),
            map_file.display().to_string(),
            "--json".into(),
            json.display().to_string(),
            "--plot".into(),
            plot.display().to_string(),
        ];
        if let Some(limit) = self.client_timeout_s() {
            argv.push(format!("--timeout-s={limit:?}"));
        }
        argv.extend(["--ros-args".to_string()]);
        argv.extend(p("use_sim_time:=true"));
        argv.extend(self.log_level());
        NodeRun {
            node: "goal_sender",
            argv,
        }
    }

    /// goal_sender's own limit per goal [s sim]: 30 s behind the executor's, a backstop
    /// (`None` with no executor limit: goal_sender's default).
    pub fn client_timeout_s(&self) -> Option<f64> {
        self.goal_timeout_s.map(|t| t + 30.0)
    }
}

/// The graph as a Markdown table (README's map of the node set).
pub fn topics_table() -> String {
    let mut s = String::from(
        "| topic | type | QoS | from | to | when |\n| --- | --- | --- | --- | --- | --- |\n",
    );
    for t in TOPICS {
        let when = match t.when {
            When::Always => "always",
            When::Lockstep => "lockstep",
            When::NotLockstep => "not in lockstep",
        };
        s.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {when} |\n",
            t.name,
            t.msg_type,
            t.qos,
            t.from,
            t.to.join(", ")
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_runs_between_nodes_of_the_set_and_every_loop_node_reads_one() {
        for t in TOPICS {
            assert!(NODES.contains(&t.from), "{}: writer {}", t.name, t.from);
            for r in t.to {
                assert!(NODES.contains(r), "{}: reader {r}", t.name);
                assert_ne!(*r, t.from, "{}: a node reading itself", t.name);
            }
        }
        for n in NODES {
            assert!(
                TOPICS
                    .iter()
                    .any(|t| t.to.contains(&n) && t.when != When::NotLockstep),
                "{n} reads nothing in lockstep"
            );
        }
    }

    #[test]
    fn the_lockstep_loop_nodes_get_the_keys_that_make_them_wait_for_each_other() {
        let run = NavRun {
            policy: Some(PathBuf::from("p.policy")),
            grid: Some(10),
            slip: Some(0.03),
            goal_timeout_s: Some(120.0),
            ..NavRun::new("/nonexistent", 0.0)
        }
        .param("policy_executor", "task:=task3")
        .param("sim", "wheel_slip_std:=0.05");
        let nodes = run.loop_nodes(Some(Path::new("m.txt")));
        let names: Vec<&str> = nodes.iter().map(|n| n.node).collect();
        assert_eq!(names, NODES[..5].to_vec());
        let args = |n: &str| nodes.iter().find(|r| r.node == n).map(|r| r.argv.join(" "));
        let ctrl = args("velocity_controller").unwrap_or_default();
        assert!(ctrl.contains("control_trigger:=lockstep"), "{ctrl}");
        let exec = args("policy_executor").unwrap_or_default();
        assert!(
            exec.contains("lockstep:=true") && exec.contains("goal_timeout_s:=120.0"),
            "{exec}"
        );
        let sim = args("sim").unwrap_or_default();
        assert!(
            sim.contains("lockstep:=true") && sim.contains("wheel_slip_std:=0.03"),
            "{sim}"
        );
        assert!(sim.contains("map_file:=m.txt"), "{sim}");
        // A node's extra arguments come after the set's own: the later value wins.
        assert!(
            sim.ends_with("wheel_slip_std:=0.05") && exec.ends_with("task:=task3"),
            "{sim}\n{exec}"
        );
        // No params/ under the root: no --params-file.
        assert!(!sim.contains("--params-file"), "{sim}");
        assert!(topics_table().lines().count() == TOPICS.len() + 2);
    }

    #[test]
    fn readmes_map_of_the_node_set_is_this_table() {
        let readme =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"))
                .expect("README.md at the workspace root");
        assert!(
            readme.contains(&topics_table()),
            "README's topic table of the navigation graph is not nav::TOPICS; put this in:\n{}",
            topics_table()
        );
    }
}
