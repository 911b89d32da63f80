"""rclpy side of the physical-loop DDS tests (tests/tests/physical_loop_dds.rs): the four
nodes (sim, sonar, odometry, velocity_controller) run as separate processes; this script
drives the robot with geometry_msgs/Twist and reads back what a ROS 2 user would.

Time is the sim's: every wait below is "until a message stamped at least t arrived", so the
checks do not depend on how fast the machine runs the sim. Floats are assigned as Python
floats (the PyPI rclpy serialises an int's bits into a float field).

usage: physical_peer.py MODE
  step     command (0.5 m/s, 0.5 rad/s) (cmd_vel timeout off); report the mean twist over
           [4 s, 5 s] after the robot starts moving, by /ground_truth/odom and /odom
  stale    drive at 0.5 m/s, stop publishing; report the twist 3 s later
  nan      publish only NaN commands for 2 s; report how far the robot moved
  bumper   drive at 0.5 m/s into the wall ahead; report the bumper and the farthest x
  reset    drive, stop, call /sim/reset; report the pose after it
  decode   at rest: the 16 Range topics, /clock, /wheel_states, /bumper, /odom decoded field
           by field, /tf and /tf_static type and QoS from the graph; then drive at 0.3 m/s
           and check /odom and the wheels
  gains    drive a 1 m circle (0.5 m/s, 0.5 rad/s); set ki_linear to 0 through SetParameters;
           report the speeds
           before and after
  tfbag DIR  decode /tf and /tf_static from a bag recorded during decode (no rclpy)
"""
import math
import sys
import time

import rclpy
from rclpy.qos import (QoSProfile, QoSDurabilityPolicy, QoSReliabilityPolicy,
                       qos_profile_sensor_data)
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from peerlib import check, close, main, main_offline, spin_until

# Wall-clock bounds: generous timeouts only, never the thing measured.
TIMEOUT_S = 120.0
WHEEL_RADIUS_M = 0.0975


def secs(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def yaw_of(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def twist(v, w):
    t = Twist()
    t.linear.x = float(v)
    t.angular.z = float(w)
    return t


class Robot:
    """Follows /ground_truth/odom (and /odom, /bumper) and keeps every sample."""

    def __init__(self, node, odom=True):
        self.node = node
        self.gt = []      # (t, x, y, yaw, v, w)
        self.odom = []    # (t, x, y, yaw, v, w)
        self.bumper = []  # bool, in arrival order
        node.create_subscription(Odometry, "/ground_truth/odom", lambda m: self.gt.append(sample(m)), 100)
        if odom:
            node.create_subscription(Odometry, "/odom", lambda m: self.odom.append(sample(m)), 100)
        node.create_subscription(Bool, "/bumper", lambda m: self.bumper.append(m.data), 100)
        self.cmd = node.create_publisher(Twist, "/cmd_vel", 10)
        self.last_send = 0.0
        # /clock with depth 1 always holds the newest sim time, however far this script's
        # processing of the reliable topics lags behind.
        self.clock = -1.0
        node.create_subscription(Clock, "/clock", self.on_clock,
                                 QoSProfile(depth=1, reliability=QoSReliabilityPolicy.BEST_EFFORT))

    def on_clock(self, m):
        self.clock = max(self.clock, secs(m.clock))

    def sim_now(self):
        """The sim's time now (for marking when something was done)."""
        return max(self.clock, self.now())

    def now(self):
        return self.gt[-1][0] if self.gt else -1.0

    def wait_ready(self):
        """Until the sim publishes and the controller listens on /cmd_vel."""
        ok = spin_until(self.node, lambda: self.gt and self.cmd.get_subscription_count() > 0, TIMEOUT_S)
        check(ok, "no /ground_truth/odom, or nobody subscribes /cmd_vel")

    def wait_until(self, t, step=None):
        check(spin_until(self.node, lambda: self.now() >= t, TIMEOUT_S, step=step),
              f"sim time did not reach {t:.2f} s (at {self.now():.2f})")

    def send(self, v, w, times=3):
        """Publishes the command `times` times; a repeat (times=1) at most every 20 ms of wall
        time, so a caller spinning per message does not flood the controller."""
        if times == 1 and time.time() - self.last_send < 0.02:
            return
        self.last_send = time.time()
        for _ in range(times):
            self.cmd.publish(twist(v, w))

    def drive_until_moving(self, v, w):
        """Commands (v, w) until the robot moves; returns the sim time it started moving, so
        the windows below do not depend on how long the command took to arrive."""
        ok = spin_until(self.node, lambda: self.gt and (abs(self.gt[-1][4]) > 0.005 or abs(self.gt[-1][5]) > 0.005),
                        TIMEOUT_S, step=lambda: self.send(v, w, 1))
        check(ok, "the robot never moved")
        return self.gt[-1][0]

    def mean(self, samples, t0, t1):
        window = [s for s in samples if t0 <= s[0] <= t1]
        check(len(window) >= 5, f"only {len(window)} samples in [{t0:.2f}, {t1:.2f}]")
        n = float(len(window))
        return sum(s[4] for s in window) / n, sum(s[5] for s in window) / n


def sample(m):
    p = m.pose.pose
    t = m.twist.twist
    return (secs(m.header.stamp), p.position.x, p.position.y, yaw_of(p.orientation),
            t.linear.x, t.angular.z)


def mode_step(node):
    r = Robot(node)
    r.wait_ready()
    t0 = r.drive_until_moving(0.5, 0.5)
    r.wait_until(t0 + 5.2)
    gv, gw = r.mean(r.gt, t0 + 4.0, t0 + 5.0)
    ov, ow = r.mean(r.odom, t0 + 4.0, t0 + 5.0)
    return {"t0": t0, "gt_v": gv, "gt_w": gw, "odom_v": ov, "odom_w": ow,
            "gt_v_err": abs(gv - 0.5) / 0.5, "gt_w_err": abs(gw - 0.5) / 0.5,
            "odom_v_err": abs(ov - 0.5) / 0.5, "odom_w_err": abs(ow - 0.5) / 0.5}


def mode_stale(node):
    r = Robot(node, odom=False)
    r.wait_ready()
    # Keep commanding until the robot is clearly moving, then fall silent.
    ok = spin_until(node, lambda: r.gt[-1][4] > 0.3, TIMEOUT_S, step=lambda: r.send(0.5, 0.0, 1))
    check(ok, "the robot never drove")
    t_stop = r.sim_now()
    v_driving = r.gt[-1][4]
    r.wait_until(t_stop + 3.0)
    last = [s for s in r.gt if s[0] >= t_stop + 2.0]
    moved_last_s = abs(last[-1][1] - last[0][1])
    return {"v_driving": v_driving, "v_end": r.gt[-1][4], "moved_in_last_s_m": moved_last_s,
            "t_stop": t_stop}


def mode_nan(node):
    r = Robot(node, odom=False)
    r.wait_ready()
    t0 = r.now()
    x0, y0 = r.gt[-1][1], r.gt[-1][2]
    r.wait_until(t0 + 2.0, step=lambda: r.send(math.nan, 0.2, 1))
    r.wait_until(r.sim_now() + 1.0, step=lambda: r.send(0.2, math.inf, 1))
    moved = max(math.hypot(s[1] - x0, s[2] - y0) for s in r.gt if s[0] >= t0)
    fastest = max(abs(s[4]) for s in r.gt if s[0] >= t0)
    return {"moved_m": moved, "fastest_mps": fastest}


def mode_bumper(node):
    r = Robot(node, odom=False)
    r.wait_ready()
    r.drive_until_moving(0.5, 0.0)
    ok = spin_until(node, lambda: any(r.bumper), TIMEOUT_S, step=lambda: r.send(0.5, 0.0, 1))
    check(ok, "the bumper never went on")
    # Keep pushing against the wall for another second.
    r.wait_until(r.sim_now() + 1.0, step=lambda: r.send(0.5, 0.0, 1))
    max_x = max(s[1] for s in r.gt)
    return {"bumper_seen": any(r.bumper), "bumper_first": r.bumper[0] if r.bumper else None,
            "max_x": max_x, "final_x": r.gt[-1][1], "final_v": r.gt[-1][4]}


def call_trigger(node, service):
    client = node.create_client(Trigger, service)
    check(client.wait_for_service(timeout_sec=TIMEOUT_S), f"no {service} service")
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=TIMEOUT_S)
    check(future.done(), f"no reply from {service}")
    return future.result()


def mode_reset(node):
    r = Robot(node)
    r.wait_ready()
    t0 = r.drive_until_moving(0.5, 0.4)
    r.wait_until(t0 + 2.0, step=lambda: r.send(0.5, 0.4, 1))
    moved = r.gt[-1]
    r.send(0.0, 0.0)
    r.wait_until(r.sim_now() + 1.5, step=lambda: r.send(0.0, 0.0, 1))
    odom_moved = r.odom[-1]
    resp = call_trigger(node, "/sim/reset")
    # The odometry does not see the robot carried back: its own reset puts /odom back too.
    odom_resp = call_trigger(node, "/odometry/reset")
    t_reset = r.sim_now()
    r.wait_until(t_reset + 0.5)
    after = r.gt[-1]
    # /odom is processed here after /ground_truth/odom of the same instant at the latest.
    spin_until(node, lambda: r.odom and r.odom[-1][0] >= t_reset + 0.4, TIMEOUT_S)
    odom_after = [o for o in r.odom if o[0] >= t_reset + 0.4]
    check(odom_after, f"no /odom stamped after {t_reset + 0.4:.2f} s (last at "
                      f"{r.odom[-1][0] if r.odom else None}, ground truth at {r.now():.2f})")
    o = odom_after[-1]
    return {"moved_x": moved[1], "moved_y": moved[2], "success": resp.success,
            "message": resp.message, "x": after[1], "y": after[2], "yaw": after[3],
            "v": after[4], "w": after[5],
            "odom_moved_x": odom_moved[1], "odom_moved_y": odom_moved[2],
            "odom_success": odom_resp.success, "odom_message": odom_resp.message,
            "odom_x": o[1], "odom_y": o[2], "odom_yaw": o[3]}


def mode_decode(node):
    ranges = {}
    for i in range(16):
        node.create_subscription(Range, f"/sonar/range_{i:02d}",
                                 lambda m, i=i: ranges.setdefault(i, []).append(m), qos_profile_sensor_data)
    clocks = []
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(secs(m.clock)),
                             QoSProfile(depth=1, reliability=QoSReliabilityPolicy.BEST_EFFORT))
    wheels = []
    node.create_subscription(JointState, "/wheel_states", wheels.append, 100)
    odoms = []
    node.create_subscription(Odometry, "/odom", odoms.append, 100)
    r = Robot(node, odom=False)
    r.wait_ready()
    ok = spin_until(node, lambda: all(len(ranges.get(i, [])) >= 3 for i in range(16))
                    and len(clocks) >= 3 and wheels and odoms and r.bumper, TIMEOUT_S)
    check(ok, f"missing: ranges {sorted(ranges)}, clock {len(clocks)}, "
              f"wheels {len(wheels)}, odom {len(odoms)}, bumper {len(r.bumper)}")

    # --- 16 Range topics at rest: robot at (0, 1) facing +x in a 10 m x 10 m arena ---
    out = {}
    for i in range(16):
        m = ranges[i][-1]
        check(m.header.frame_id == f"sonar_{i:02d}", f"range_{i:02d} frame {m.header.frame_id!r}")
        check(m.radiation_type == Range.ULTRASOUND, f"range_{i:02d} radiation type")
        # params/sonar.yaml: 0.5236 rad (30 deg), as float32.
        check(close(m.field_of_view, 0.5236, 1e-6), f"range_{i:02d} fov {m.field_of_view}")
        check(close(m.min_range, 0.1, 1e-6) and close(m.max_range, 5.0, 1e-6), f"range_{i:02d} limits")
        check(close(m.variance, 1e-4, 1e-9), f"range_{i:02d} variance {m.variance}")
        check(math.isinf(m.range) or m.min_range <= m.range <= m.max_range, f"range_{i:02d} = {m.range}")
        check(secs(m.header.stamp) > 0.0, f"range_{i:02d} is not stamped with sim time")
        # JSON has no infinity: out-of-range readings are reported as "inf" / "-inf".
        out[f"range_{i:02d}"] = m.range if math.isfinite(m.range) else ("inf" if m.range > 0 else "-inf")
    # Side sonars 0 and 15 face +90 deg from y = +0.136 m: the wall at y = 5 m is
    # 5 - 1 - 0.136 = 3.864 m away. 7 and 8 face -90 deg: 5 + 1 - 0.136 = 5.864 m > 5 m
    # max range, so +inf as sensor_msgs/Range documents.
    for i in (0, 15):
        vals = [m.range for m in ranges[i][-3:]]
        check(all(abs(v - 3.864) < 0.05 for v in vals), f"range_{i:02d} {vals} != 3.864 +- 0.05")
    for i in (7, 8):
        check(all(math.isinf(m.range) and m.range > 0 for m in ranges[i][-3:]), f"range_{i:02d} not +inf")

    # --- /tf and /tf_static: PyPI has no ros-jazzy-tf2-msgs wheel, so rclpy cannot decode
    # TFMessage here; check what the graph says instead: the type and tf2's QoS (the
    # transforms' values are unit-tested in the cores and decoded from bags by the recorder).
    graph = {}
    for topic, nodes, durability in (("/tf", {"odometry"}, QoSDurabilityPolicy.VOLATILE),
                                     ("/tf_static", {"sim", "sonar"}, QoSDurabilityPolicy.TRANSIENT_LOCAL)):
        pubs = node.get_publishers_info_by_topic(topic)
        check({p.node_name for p in pubs} == nodes, f"{topic} publishers {[p.node_name for p in pubs]}")
        for p in pubs:
            check(p.topic_type == "tf2_msgs/msg/TFMessage", f"{topic} type {p.topic_type}")
            check(p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE, f"{topic} not reliable")
            check(p.qos_profile.durability == durability, f"{topic} durability {p.qos_profile.durability}")
        graph[topic] = sorted(p.node_name for p in pubs)

    # --- /clock: rosgraph_msgs/Clock, sim time, not going backwards ---
    check(all(b >= a for a, b in zip(clocks, clocks[1:])), "clock went backwards")
    # /clock (depth 1, always the newest) is never behind the ground truth processed so far.
    check(clocks[-1] >= r.now() - 0.05, f"clock {clocks[-1]} behind ground truth stamp {r.now()}")

    # --- /wheel_states, /bumper, /odom, /tf at rest ---
    w = wheels[-1]
    check(list(w.name) == ["left_wheel_joint", "right_wheel_joint"], f"wheel names {list(w.name)}")
    check(len(w.position) == 2 and len(w.velocity) == 2 and len(w.effort) == 0, "wheel arrays")
    check(not any(r.bumper), "bumper pressed at rest")
    o = odoms[-1]
    check(o.header.frame_id == "odom" and o.child_frame_id == "base_link", "odom frames")
    diag = [o.pose.covariance[i * 7] for i in range(6)]
    check(diag == [0.001, 0.001, 0.001, 0.001, 0.001, 0.01], f"odom pose covariance {diag}")
    check(abs(o.pose.pose.position.x) < 1e-9 and abs(o.twist.twist.linear.x) < 1e-9, "odom moved at rest")

    # --- drive at 0.3 m/s with Twist: odometry and the wheels follow ---
    t0 = r.drive_until_moving(0.3, 0.0)
    r.wait_until(t0 + 3.0, step=lambda: r.send(0.3, 0.0, 1))
    o = odoms[-1]
    check(close(o.twist.twist.linear.x, 0.3, 0.015), f"odom v {o.twist.twist.linear.x} != 0.3")
    check(o.pose.pose.position.x > 0.5, f"odom x {o.pose.pose.position.x} after 3 s at 0.3 m/s")
    gt_x = [s for s in r.gt if s[0] == secs(o.header.stamp)]
    if gt_x:
        check(abs(gt_x[0][1] - o.pose.pose.position.x) < 0.05, "odom far from ground truth")
    w = wheels[-1]
    for k in (0, 1):
        check(close(w.velocity[k], 0.3 / WHEEL_RADIUS_M, 0.3), f"wheel velocity {w.velocity[k]}")
    out.update({"odom_v": o.twist.twist.linear.x, "odom_x": o.pose.pose.position.x,
                "wheel_velocity": list(w.velocity), "clock_last": clocks[-1], "tf_publishers": graph})
    return out


class ParamClient:
    """`target`'s get/set_parameters clients, made once: before the drive, so that no new
    endpoint is announced while the loop is being measured."""

    def __init__(self, node, target):
        self.node, self.target = node, target
        self.get = node.create_client(GetParameters, f"{target}/get_parameters")
        self.set = node.create_client(SetParameters, f"{target}/set_parameters")
        for c, what in ((self.get, "get"), (self.set, "set")):
            check(c.wait_for_service(timeout_sec=TIMEOUT_S), f"no {target}/{what}_parameters")

    def call(self, client, request, what):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=TIMEOUT_S)
        check(future.done(), f"no reply from {self.target}/{what}_parameters")
        return future.result()

    def set_double(self, name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))
        return self.call(self.set, SetParameters.Request(parameters=[p]), "set").results[0]

    def get_double(self, name):
        return self.call(self.get, GetParameters.Request(names=[name]), "get").values[0].double_value


def mode_gains(node):
    # A 1 m circle: the parameter calls take seconds of wall time, tens of seconds of sim
    # time at real_time_factor 10, and a straight drive would reach the arena's wall.
    r = Robot(node)
    params = ParamClient(node, "/velocity_controller")
    r.wait_ready()
    t0 = r.drive_until_moving(0.5, 0.5)
    r.wait_until(t0 + 4.0)
    v_before, _ = r.mean(r.odom, t0 + 3.0, t0 + 4.0)
    ki_before = params.get_double("ki_linear")
    res = params.set_double("ki_linear", 0.0)
    check(res.successful, f"ki_linear := 0.0 refused: {res.reason}")
    bad = params.set_double("kp_linear", -1.0)
    check(not bad.successful and "kp_linear" in bad.reason, f"kp_linear -1 should be refused: {bad}")
    t1 = r.sim_now()
    r.wait_until(t1 + 4.0)
    v_after, w_after = r.mean(r.odom, t1 + 3.0, t1 + 4.0)
    return {"ki_before": ki_before, "ki_after": params.get_double("ki_linear"),
            "v_before": v_before, "v_after": v_after, "w_after": w_after, "refused": bad.reason,
            "sim_s_setting_gains": t1 - (t0 + 4.0)}


def tf_bag(bag):
    """/tf and /tf_static values, decoded with mcap-ros2-support from a bag the recorder wrote
    while the decode mode drove (rclpy itself cannot: tf2_msgs is not on PyPI)."""
    import glob
    import json
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    tf, static = [], {}
    for path in sorted(glob.glob(f"{bag}/*.mcap")):
        with open(path, "rb") as f:
            for _s, channel, _m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                for t in msg.transforms:
                    if channel.topic == "/tf_static":
                        static[t.child_frame_id] = t
                    else:
                        tf.append(t)
    check(set(static) == {f"sonar_{i:02d}" for i in range(16)} | {"odom"}, f"/tf_static frames {sorted(static)}")
    mo = static["odom"]
    check(mo.header.frame_id == "map" and mo.transform.rotation.w == 1.0
          and mo.transform.translation.x == 0.0, "map -> odom is not the identity")
    s3 = static["sonar_03"]
    check(s3.header.frame_id == "base_link", "sonar_03 parent")
    check((s3.transform.translation.x, s3.transform.translation.y) == (0.166, 0.027), "sonar_03 position")
    check(close(yaw_of(s3.transform.rotation), math.radians(10.0), 1e-9), "sonar_03 heading")
    check(close(yaw_of(static["sonar_07"].transform.rotation), -math.pi / 2.0, 1e-9), "sonar_07 heading")
    check(len(tf) > 10, f"only {len(tf)} /tf transforms")
    check(all(t.header.frame_id == "odom" and t.child_frame_id == "base_link" for t in tf), "/tf frames")
    stamps = [secs(t.header.stamp) for t in tf]
    check(all(b > a for a, b in zip(stamps, stamps[1:])), "/tf stamps not increasing")
    xs = [t.transform.translation.x for t in tf]
    # The decode mode drives straight at 0.3 m/s for 3 s of sim time.
    check(xs[-1] > 0.5 and xs[-1] - xs[0] > 0.3, f"/tf x from {xs[0]} to {xs[-1]}")
    check(all(abs(t.transform.translation.z) == 0.0 for t in tf), "/tf z != 0")
    q = tf[-1].transform.rotation
    check(close(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w, 1.0, 1e-9), "quaternion not unit")
    return {"tf": len(tf), "tf_x_last": xs[-1], "tf_static_frames": sorted(static)}


MODES = {"step": mode_step, "stale": mode_stale, "nan": mode_nan, "bumper": mode_bumper,
         "reset": mode_reset, "decode": mode_decode, "gains": mode_gains}

if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "tfbag":
        main_offline(tf_bag, sys.argv[2])
    if len(sys.argv) != 2 or sys.argv[1] not in MODES:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(MODES[sys.argv[1]])
