//! `runtime_probe`: the runtime's own example node, used by the interop tests against rclpy.
//!
//! - relays `cmd_vel` (Twist) to `cmd_vel_echo`, multiplied by the parameter `gain`
//!   (so a `set_parameters` from rclpy has a visible effect; gains above 100 are refused);
//! - publishes fixed, known samples at `rate_hz` on `probe/odom` (Odometry), `probe/range`
//!   (Range, +inf reading), `probe/joint_states` (JointState, non-ASCII names),
//!   `probe/array` (Float64MultiArray with NaN/±inf and a 1000-element tail) and
//!   `probe/clock` (Clock), for the peer to decode field by field;
//! - publishes its node clock on `probe/now` (Clock) so a test can see `use_sim_time` follow
//!   an rclpy `/clock`;
//! - publishes `latched_count` values `v0`, `v1`, … once at start on `probe/latched`
//!   (String, reliable, transient local, keep last 1) and logs `latched done` after the last,
//!   so a late joiner can check that it gets the newest value only.

use msgs::{
    Clock, Covariance, Float64MultiArray, Header, JointState, Odometry, Point, Pose,
    PoseWithCovariance, Quaternion, Range, StringMsg, Time, Twist, TwistWithCovariance, Vector3,
};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{Invalid, NodeParams, NodeRuntime, check_positive, check_range, qos};
use serde::{Deserialize, Serialize};

/// The probe's parameters.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Factor applied to relayed twists [-]; 0 … 100.
    gain: f64,
    /// Sample publishing rate [Hz]; > 0.
    rate_hz: f64,
    /// Frame of the samples' headers.
    frame_id: String,
    /// Free text, echoed in the log at start.
    label: String,
    /// How many values to publish on `probe/latched` at start [-]; 0 … 1000.
    latched_count: i64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            gain: 1.0,
            rate_hz: 20.0,
            frame_id: "odom".into(),
            label: "probe".into(),
            latched_count: 3,
        }
    }
}

impl NodeParams for Params {
    fn validate(&self) -> Result<(), Invalid> {
        check_range("gain", self.gain, 0.0, 100.0)?;
        check_positive("rate_hz", self.rate_hz)?;
        if !(0..=1000).contains(&self.latched_count) {
            return Err(Invalid::new("latched_count", "an integer in [0, 1000]"));
        }
        if self.frame_id.starts_with('/') {
            return Err(Invalid::new("frame_id", "a frame id without a leading '/'"));
        }
        Ok(())
    }

    fn describe(key: &str) -> Option<&'static str> {
        Some(match key {
            "gain" => "Factor applied to relayed twists [-], 0 to 100",
            "rate_hz" => "Sample publishing rate [Hz], > 0",
            "frame_id" => "Frame of the samples' headers (no leading '/')",
            "label" => "Free text, echoed in the log at start",
            "latched_count" => "Values published once at start on probe/latched [-], 0 to 1000",
            _ => return None,
        })
    }

    fn applied_at_run_time(key: &str) -> bool {
        // rate_hz sets the sample timer, made once at start.
        matches!(key, "gain" | "frame_id" | "label")
    }
}

fn stamp() -> Time {
    Time {
        sec: 1_700_000_000,
        nanosec: 123_456_789,
    }
}

fn odometry(frame: &str) -> Odometry {
    let mut pose_cov = [0.0; 36];
    for (i, c) in pose_cov.iter_mut().enumerate() {
        *c = i as f64 * 0.5;
    }
    Odometry {
        header: Header::new(stamp(), frame),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: 1.25,
                    y: -0.75,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(0.5),
            },
            covariance: Covariance(pose_cov),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: 0.5,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: -0.25,
                },
            },
            covariance: Covariance::diagonal([0.01, 0.01, 1e6, 1e6, 1e6, 0.02]),
        },
    }
}

fn range() -> Range {
    Range {
        header: Header::new(stamp(), "sonar_03"),
        radiation_type: Range::ULTRASOUND,
        field_of_view: 0.2618,
        min_range: 0.1,
        max_range: 5.0,
        range: f32::INFINITY,
        variance: 0.0004,
    }
}

fn joint_state() -> JointState {
    JointState {
        header: Header::new(stamp(), ""),
        name: vec![
            "left_wheel_joint".into(),
            "right_wheel_joint".into(),
            "gelenk_ä_日本".into(),
        ],
        position: vec![1.5, -2.25, 0.0],
        velocity: vec![3.0, 3.5, f64::NAN],
        effort: vec![],
    }
}

fn array() -> Float64MultiArray {
    let mut data = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 1e-300];
    data.extend((0..1000).map(|i| f64::from(i) * 0.25));
    Float64MultiArray::vector("samples", data)
}

fn main() {
    let mut node = NodeRuntime::<Params>::from_env("runtime_probe");
    if let Err(e) = run(&mut node) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

fn run(node: &mut NodeRuntime<Params>) -> anyhow::Result<()> {
    let p = node.params();
    node.logger().info(format!(
        "started as {} on domain {} (label {:?}, gain {}, use_sim_time {})",
        node.fqn(),
        node.domain_id(),
        p.label,
        p.gain,
        node.use_sim_time()
    ));
    let cmd_in = node.subscription::<Twist>("cmd_vel", qos::reliable(10))?;
    let cmd_out = node.publisher::<Twist>("cmd_vel_echo", qos::reliable(10))?;
    let odom = node.publisher::<Odometry>("probe/odom", qos::reliable(10))?;
    let range_pub = node.publisher::<Range>("probe/range", qos::sensor_data())?;
    let joints = node.publisher::<JointState>("probe/joint_states", qos::reliable(10))?;
    let arr = node.publisher::<Float64MultiArray>("probe/array", qos::reliable(10))?;
    let clock_sample = node.publisher::<Clock>("probe/clock", qos::reliable(10))?;
    let now_pub = node.publisher::<Clock>("probe/now", qos::reliable(10))?;
    let latched = node.publisher::<StringMsg>("probe/latched", qos::transient_local(1))?;
    for i in 0..p.latched_count {
        latched.publish(StringMsg {
            data: format!("v{i}"),
        })?;
    }
    node.logger().info("latched done");
    let updates = node.param_updates();
    let shutdown = node.shutdown().clone();
    let clock = node.clock().clone();
    let log = node.logger().clone();
    let mut params = p;

    node_runtime::smol::block_on(async {
        let mut tick = node_runtime::smol::Timer::interval(std::time::Duration::from_secs_f64(
            1.0 / params.rate_hz,
        ));
        loop {
            select! {
                m = cmd_in.recv().fuse() => {
                    let t = m?;
                    let scaled = Twist {
                        linear: Vector3 { x: t.linear.x * params.gain, y: t.linear.y * params.gain, z: t.linear.z * params.gain },
                        angular: Vector3 { x: t.angular.x * params.gain, y: t.angular.y * params.gain, z: t.angular.z * params.gain },
                    };
                    cmd_out.publish(scaled)?;
                }
                _ = node_runtime::futures::StreamExt::next(&mut tick).fuse() => {
                    odom.publish(odometry(&params.frame_id))?;
                    range_pub.publish(range())?;
                    joints.publish(joint_state())?;
                    arr.publish(array())?;
                    clock_sample.publish(Clock { clock: Time { sec: 42, nanosec: 500_000_000 } })?;
                    now_pub.publish(Clock { clock: clock.now() })?;
                }
                p = updates.recv().fuse() => {
                    if let Ok(p) = p {
                        log.info(format!("parameters updated: gain {} -> {}", params.gain, p.gain));
                        params = p;
                    }
                }
                () = shutdown.wait().fuse() => break,
            }
        }
        anyhow::Ok(())
    })?;
    node.logger().info("shutting down");
    Ok(())
}
