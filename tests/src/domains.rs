//! `ROS_DOMAIN_ID`s of the DDS tests, one per test, so tests run in parallel without
//! hearing each other. Ranges: foundation 10–29, physical loop 30–39, across a lossy link
//! 40–49, executor and main job 50–79, arm 80–99, parameter verbs 100–109, lockstep
//! evaluation 110–129, recorder 150–169, viz 170–179, online learning 180–199;
//! `cargo bench -p node_runtime --bench twist_rtt` uses 200–211 (`TWIST_RTT_DOMAIN`); faults
//! 212–230 and soak (launch_scripts/soak.sh, by hand) 43; a secured domain 130–139.
//! Add new ones here; `all_distinct` checks them.

/// rclpy Twist → runtime_probe relay → rclpy.
pub const TWIST_RELAY: u16 = 10;
/// runtime_probe samples decoded field by field in rclpy.
pub const SAMPLES_DECODE: u16 = 11;
/// rclpy parameter client against runtime_probe.
pub const PARAM_CLIENT: u16 = 12;
/// `use_sim_time` following an rclpy `/clock`.
pub const SIM_TIME: u16 = 13;
/// `-r` remaps and `__ns`.
pub const REMAP_NS: u16 = 14;
/// `-p` and `--params-file` seen through the parameter services.
pub const PARAMS_CLI_FILE: u16 = 15;
/// SIGINT leaves the graph.
pub const SHUTDOWN_LEAVES_GRAPH: u16 = 16;
/// `/rosout` carries the node's log.
pub const ROSOUT: u16 = 17;
/// A late joiner on a keep-last-1 latched topic gets the newest value only.
pub const LATCHED_LATE_JOINER: u16 = 25;
/// `/rosout` recorded into a bag that rosbags decodes.
pub const ROSOUT_BAG: u16 = 26;
/// A late joiner on `/rosout` gets no record older than the lifespan.
pub const ROSOUT_LIFESPAN: u16 = 27;
/// A clean record, play and node start/stop print no WARN or ERROR.
pub const CLEAN_RUN: u16 = 28;
/// Physical loop through DDS: step response (default gains).
pub const DDS_STEP: u16 = 30;
/// Physical loop through DDS: step response with `ki = 0`.
pub const DDS_STEP_NO_KI: u16 = 31;
/// Physical loop through DDS: stale `/cmd_vel` brakes.
pub const DDS_STALE_CMD: u16 = 32;
/// Physical loop through DDS: NaN `/cmd_vel` is not driven.
pub const DDS_NAN_CMD: u16 = 33;
/// Physical loop through DDS: collision and `/bumper`.
pub const DDS_BUMPER: u16 = 34;
/// Physical loop through DDS: `/sim/reset`.
pub const DDS_RESET: u16 = 35;
/// Physical loop through DDS: rclpy decodes ranges, tf, clock, odometry, wheels.
pub const DDS_DECODE: u16 = 36;
/// Physical loop through DDS: controller gains set from rclpy.
pub const DDS_GAINS: u16 = 37;
/// Physical loop through DDS: the controller on its own sim-time timer, no lockstep.
pub const DDS_TIMER_TRIGGER: u16 = 38;

/// Two robots in /robot1 and /robot2 with `frame_prefix`: frames and logger names apart.
pub const FRAME_PREFIX_TWO_ROBOTS: u16 = 20;
/// A bad `frame_prefix` is refused at start (no DDS traffic, own domain all the same).
pub const FRAME_PREFIX_REFUSED: u16 = 21;

/// rclpy asks runtime_probe's `~/get_type_description` for each of its types.
pub const TYPE_DESCRIPTION: u16 = 22;

/// ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on both ends: rclpy Twist relayed back.
pub const LOCALHOST_RELAY: u16 = 19;

/// rclpy listens to `/trainer/progress` while q_trainer trains.
pub const TRAINER_PROGRESS: u16 = 18;

/// Recorder: rclpy + Rust publishers, every field decoded from the bag.
pub const RECORDER_FIELDS: u16 = 150;
/// Recorder: 10 000 reliable messages, none lost.
pub const RECORDER_NO_LOSS: u16 = 151;
/// Recorder: a bag cut off by kill -9.
pub const RECORDER_KILL9: u16 = 152;
/// Recorder: play at --rate 1.
pub const RECORDER_PLAY_RATE_1: u16 = 153;
/// Recorder: play at --rate 10.
pub const RECORDER_PLAY_RATE_10: u16 = 154;
/// viz: a Foxglove WebSocket client against the bridge, checked against rclpy.
pub const VIZ_BRIDGE: u16 = 170;
/// viz: the executor's /executor/sensed_map and policy arrows on /viz/markers.
pub const VIZ_MARKERS: u16 = 171;

/// Recorder benchmark (tests/peer/bag_bench.py default).
pub const RECORDER_BENCH: u16 = 169;

/// Executor: task 1, four goals across the empty arena (`executor_dds`).
pub const EXECUTOR_TASK1: u16 = 50;
/// Executor: task 2 around the fixed obstacles of params/maps/task2_fixed.txt.
pub const EXECUTOR_TASK2: u16 = 51;
/// Executor: task 3 on a map it was not trained on.
pub const EXECUTOR_TASK3: u16 = 52;
/// Executor: an rclpy script sends `/goal_pose` and watches `/executor/status`.
pub const EXECUTOR_RCLPY: u16 = 53;
/// Executor: goals off the map and in an obstacle fail without moving.
pub const EXECUTOR_BAD_GOALS: u16 = 54;
/// Executor: a policy for the wrong grid is refused.
pub const EXECUTOR_WRONG_GRID: u16 = 55;
/// Executor: killing `sim` mid-run stops the executor with the reason.
pub const EXECUTOR_SIM_KILLED: u16 = 56;
/// `launch_scripts/navigate.sh` stops every node on Ctrl-C.
pub const EXECUTOR_NAVIGATE_SH: u16 = 57;
/// `launch_scripts/navigate.sh --record` writes a complete bag.
pub const EXECUTOR_NAVIGATE_RECORD: u16 = 58;
/// `navigate.sh --respawn`: velocity_controller killed mid-drive is restarted.
pub const EXECUTOR_NAVIGATE_RESPAWN: u16 = 59;

/// Parameter verbs from rclpy on every node of the set (in a network namespace of its own).
pub const PARAM_VERBS_ALL_NODES: u16 = 100;
/// A 64 kB parameter service reply reaches rclpy (in a network namespace of its own).
pub const PARAM_LARGE_REPLY: u16 = 101;
/// After a large reply to a small-MTU peer, the server still answers.
pub const PARAM_AFTER_BIG_REPLY: u16 = 102;

/// Arm: any-part policy through DDS (sim + policy_executor) vs in-process evaluate.
pub const ARM_DDS_ANY: u16 = 80;
/// Arm: gripper-only policy through DDS vs in-process evaluate.
pub const ARM_DDS_GRIPPER: u16 = 81;
/// Arm: rclpy decodes /arm/joint_states, /arm/target, /arm/contact; command and reset.
pub const ARM_RCLPY_DECODE: u16 = 82;
/// Arm: the executor refuses a policy trained for another goal.
pub const ARM_POLICY_REFUSED: u16 = 83;
/// Arm through DDS with `/sim/reset` responses that do not decode (bad_sample --reply).
pub const ARM_BAD_RESET_REPLIES: u16 = 84;

/// Across a link (two network namespaces joined by veth): 5 % of UDP dropped.
pub const LINK_LOSS_5: u16 = 40;
/// Across a link: 20 % of UDP dropped.
pub const LINK_LOSS_20: u16 = 41;
/// Across a link: a 5 s partition mid-drive.
pub const LINK_PARTITION: u16 = 42;
/// Faults (issue 15, 212–230): an idle `recorder record` under
/// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` prints no warning.
pub const IDLE_LOCALHOST_RECORD: u16 = 212;
/// Faults: `kill -9` of velocity_controller, then odometry, ends no other node.
pub const KILLED_READERS: u16 = 213;
/// Faults: samples that do not decode, on every subscribed topic of the node set.
pub const UNDECODABLE_SAMPLES: u16 = 214;
/// Faults: the executor reports a dead velocity_controller while driving.
pub const CONTROLLER_KILLED: u16 = 215;
/// Faults: `kill -9` of odometry mid-drive.
pub const ODOMETRY_KILLED: u16 = 216;
/// Faults: `kill -9` of sonar mid-drive.
pub const SONAR_KILLED: u16 = 217;
/// Faults: Ctrl-C ends `q_trainer train` (a node while it trains).
pub const CTRL_C_TRAIN: u16 = 218;
/// Faults: Ctrl-C ends `executor_eval` and its node set.
pub const CTRL_C_EVAL: u16 = 219;
/// Faults: `executor_eval` refuses a corrupt policy before starting anything.
pub const CORRUPT_POLICY_EVAL: u16 = 220;
/// Faults: NaN/inf/1e300 in every float field, wrong array lengths.
pub const HOSTILE_VALUES: u16 = 221;
/// Faults: a burst of 100 000 `/cmd_vel` from rclpy into a running node set.
pub const CMD_VEL_BURST: u16 = 222;
/// Faults: service requests that do not decode (`/odometry/set_pose`), then a good call.
pub const UNDECODABLE_REQUESTS: u16 = 223;
/// The runtime's one loop with a deferred service, two nodes in one process.
pub const CORE_LOOP: u16 = 224;
/// The runtime's one loop with a core whose wake is always due (as the unpaced sim).
pub const CORE_LOOP_DUE: u16 = 225;
/// Arm episodes while another publisher's joint states come on `/arm/joint_states`.
pub const ARM_FOREIGN_STATES: u16 = 226;
/// `core_loop_dds.rs`: a core that asks for the same past wake again.
pub const CORE_LOOP_SPENT_WAKE: u16 = 227;
/// The soak (`launch_scripts/soak.sh`, by hand, not CI): README's figures were measured on it.
pub const SOAK: u16 = 43;
/// Lockstep evaluation (executor_eval at rtf 0), first of two runs with the same seed.
pub const EXECUTOR_LOCKSTEP_EVAL_A: u16 = 110;
/// The second run, at the same time as the first (a busy machine).
pub const EXECUTOR_LOCKSTEP_EVAL_B: u16 = 111;
/// Online learning: `/sim/set_pose` + `/odometry/set_pose` from rclpy, bad requests refused.
pub const ONLINE_SET_POSE: u16 = 180;
/// Online learning: a small task-1 run through DDS, its policy then driven by the executor.
pub const ONLINE_TASK1: u16 = 181;
/// Online learning: the arm learnt through the sim's `/arm/*` topics, equal to the model's.
pub const ONLINE_ARM: u16 = 182;
/// Online learning: an arm policy fine-tuned online from a model-trained one (`--init`).
pub const ONLINE_ARM_INIT: u16 = 183;
/// Online learning: `--init` refusals for the arm (another goal), before any DDS traffic.
pub const ONLINE_ARM_INIT_REFUSED: u16 = 184;
/// Online learning: task 3 fine-tuned online on random maps, first run.
pub const ONLINE_TASK3_A: u16 = 185;
/// Online learning: the same task-3 run again (same seed, same file).
pub const ONLINE_TASK3_B: u16 = 186;
/// Online learning: the task-3 file run by policy_executor (executor_eval through DDS).
pub const ONLINE_TASK3_EXECUTOR: u16 = 187;
/// Online learning: a task-3 `--init` of another task refused before any DDS traffic.
pub const ONLINE_TASK3_REFUSED: u16 = 188;

/// A secured domain (issue 15): Enforce without keys refuses, Permissive runs unsecured.
pub const SECURE_ENFORCE_REFUSED: u16 = 130;
/// A secured domain: the probe's samples on the wire hold no plaintext.
pub const SECURE_CAPTURE: u16 = 131;
/// A secured domain: the same capture unsecured holds the plaintext (the control).
pub const SECURE_CAPTURE_CONTROL: u16 = 132;
/// A secured domain: an rclpy outsider sees and moves nothing.
pub const SECURE_OUTSIDER: u16 = 133;
/// A secured domain: the outsider run unsecured does match (the control).
pub const SECURE_OUTSIDER_CONTROL: u16 = 134;
/// A secured domain: an enclave without `/cmd_vel` in its permissions cannot publish it.
pub const SECURE_NO_PERMISSION: u16 = 135;

/// Every domain above, for the distinctness check.
pub const ALL: &[u16] = &[
    SECURE_ENFORCE_REFUSED,
    SECURE_CAPTURE,
    SECURE_CAPTURE_CONTROL,
    SECURE_OUTSIDER,
    SECURE_OUTSIDER_CONTROL,
    SECURE_NO_PERMISSION,
    ONLINE_SET_POSE,
    ONLINE_TASK1,
    ONLINE_ARM,
    ONLINE_ARM_INIT,
    ONLINE_ARM_INIT_REFUSED,
    ONLINE_TASK3_A,
    ONLINE_TASK3_B,
    ONLINE_TASK3_EXECUTOR,
    ONLINE_TASK3_REFUSED,
    PARAM_VERBS_ALL_NODES,
    PARAM_LARGE_REPLY,
    PARAM_AFTER_BIG_REPLY,
    EXECUTOR_TASK1,
    EXECUTOR_TASK2,
    EXECUTOR_TASK3,
    EXECUTOR_RCLPY,
    EXECUTOR_BAD_GOALS,
    EXECUTOR_WRONG_GRID,
    EXECUTOR_SIM_KILLED,
    EXECUTOR_NAVIGATE_SH,
    EXECUTOR_NAVIGATE_RECORD,
    EXECUTOR_NAVIGATE_RESPAWN,
    TWIST_RELAY,
    LOCALHOST_RELAY,
    SAMPLES_DECODE,
    PARAM_CLIENT,
    SIM_TIME,
    REMAP_NS,
    PARAMS_CLI_FILE,
    SHUTDOWN_LEAVES_GRAPH,
    ROSOUT,
    FRAME_PREFIX_TWO_ROBOTS,
    FRAME_PREFIX_REFUSED,
    TYPE_DESCRIPTION,
    LATCHED_LATE_JOINER,
    ROSOUT_BAG,
    ROSOUT_LIFESPAN,
    CLEAN_RUN,
    DDS_STEP,
    DDS_STEP_NO_KI,
    DDS_STALE_CMD,
    DDS_NAN_CMD,
    DDS_BUMPER,
    DDS_RESET,
    DDS_DECODE,
    DDS_GAINS,
    DDS_TIMER_TRIGGER,
    ARM_DDS_ANY,
    ARM_DDS_GRIPPER,
    ARM_RCLPY_DECODE,
    ARM_POLICY_REFUSED,
    ARM_BAD_RESET_REPLIES,
    EXECUTOR_LOCKSTEP_EVAL_A,
    EXECUTOR_LOCKSTEP_EVAL_B,
    VIZ_BRIDGE,
    VIZ_MARKERS,
    LINK_LOSS_5,
    LINK_LOSS_20,
    LINK_PARTITION,
    IDLE_LOCALHOST_RECORD,
    KILLED_READERS,
    UNDECODABLE_SAMPLES,
    CONTROLLER_KILLED,
    ODOMETRY_KILLED,
    SONAR_KILLED,
    CTRL_C_TRAIN,
    CTRL_C_EVAL,
    CORRUPT_POLICY_EVAL,
    HOSTILE_VALUES,
    CMD_VEL_BURST,
    UNDECODABLE_REQUESTS,
    CORE_LOOP,
    CORE_LOOP_DUE,
    ARM_FOREIGN_STATES,
    CORE_LOOP_SPENT_WAKE,
    SOAK,
];

#[cfg(test)]
mod tests {
    #[test]
    fn all_distinct_and_valid() {
        let mut v = super::ALL.to_vec();
        v.sort_unstable();
        let n = v.len();
        v.dedup();
        assert_eq!(v.len(), n, "two tests share a ROS_DOMAIN_ID");
        assert!(v.iter().all(|d| *d <= 232));
    }
}
