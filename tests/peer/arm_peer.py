"""rclpy side of the arm DDS test (tests/tests/arm_dds.rs): `sim` runs with its arm
(`arm_enabled:=true`); this script reads the arm topics as a ROS 2 user would and drives
the arm once.

Checks, each on message content or sim stamps (wall time only bounds the waits):
  - /arm/joint_states (sensor_msgs/JointState, reliable): names base_joint,
    shoulder_joint, elbow_joint; 3 positions and 3 velocities; upright (all 0) at rest;
  - /arm/target (geometry_msgs/PointStamped, reliable + transient local, so a late joiner
    gets it): frame arm_base, on the ground plane's object centre height (z = 0.075 m for
    the default 0.15 m object), 0.30-0.70 m in front of the arm (y = 0);
  - /arm/contact (std_msgs/String): one of none, ground, object:link, object:gripper;
  - a command [0, 0.5, 0] rad/s on /arm/joint_velocity_cmd moves the shoulder forward
    (positive) and nothing else; a NaN command is refused (the shoulder stays where it is);
  - /sim/reset (std_srvs/Trigger) puts the arm upright again and re-publishes the target
    with a newer stamp.
Floats are assigned as Python floats (the PyPI rclpy serialises an int's bits otherwise).

usage: arm_peer.py
"""
import math

from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from peerlib import check, close, main, spin_until

TIMEOUT_S = 60.0
JOINTS = ["base_joint", "shoulder_joint", "elbow_joint"]
CONTACTS = {"none", "ground", "object:link", "object:gripper"}


def secs(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def body(node):
    reliable = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    seen = {"js": [], "target": [], "contact": []}
    node.create_subscription(JointState, "/arm/joint_states",
                             lambda m: seen["js"].append(m), reliable)
    node.create_subscription(PointStamped, "/arm/target",
                             lambda m: seen["target"].append(m), latched)
    node.create_subscription(String, "/arm/contact",
                             lambda m: seen["contact"].append(m.data), reliable)
    cmd = node.create_publisher(Float64MultiArray, "/arm/joint_velocity_cmd", reliable)
    reset = node.create_client(Trigger, "/sim/reset")

    check(spin_until(node, lambda: seen["js"] and seen["target"] and seen["contact"],
                     TIMEOUT_S), "no /arm/joint_states, /arm/target or /arm/contact")
    js = seen["js"][-1]
    check(list(js.name) == JOINTS, f"joint names {list(js.name)}")
    check(len(js.position) == 3 and len(js.velocity) == 3,
          f"{len(js.position)} positions, {len(js.velocity)} velocities")
    check(all(p == 0.0 for p in js.position), f"not upright at rest: {list(js.position)}")
    t = seen["target"][-1]
    check(t.header.frame_id == "arm_base", f"target frame {t.header.frame_id!r}")
    check(close(t.point.z, 0.075, 1e-9), f"target z {t.point.z}")
    check(0.30 <= t.point.x <= 0.70 and close(t.point.y, 0.0, 1e-9),
          f"target ({t.point.x}, {t.point.y}) not 0.30-0.70 m ahead")
    check(set(seen["contact"]) <= CONTACTS, f"contacts {set(seen['contact'])}")
    target_stamp = secs(t.header.stamp)

    def send(v):
        m = Float64MultiArray()
        m.data = [float(x) for x in v]
        cmd.publish(m)

    # Drive the shoulder forward at 0.5 rad/s for 0.3 s of sim time (re-sent every turn:
    # the sim stops the arm on a stale command).
    start = secs(seen["js"][-1].header.stamp)
    check(spin_until(node, lambda: secs(seen["js"][-1].header.stamp) > start + 0.3,
                     TIMEOUT_S, step=lambda: send([0.0, 0.5, 0.0])), "arm time stands still")
    moved = list(seen["js"][-1].position)
    check(moved[1] > 0.05 and moved[0] == 0.0 and moved[2] == 0.0,
          f"after 0.3 s at 0.5 rad/s on the shoulder: {moved}")
    # A NaN command is refused, and a zero one stops the arm.
    send([0.0, 0.0, 0.0])
    spin_until(node, lambda: False, 0.3)
    held = seen["js"][-1].position[1]
    t_nan = secs(seen["js"][-1].header.stamp)
    check(spin_until(node, lambda: secs(seen["js"][-1].header.stamp) > t_nan + 0.2,
                     TIMEOUT_S, step=lambda: send([0.0, math.nan, 0.0])), "no states")
    after_nan = seen["js"][-1].position[1]
    check(math.isfinite(after_nan) and close(after_nan, held, 1e-12),
          f"NaN command moved the shoulder {held} -> {after_nan}")

    check(reset.wait_for_service(timeout_sec=TIMEOUT_S), "/sim/reset not offered")
    fut = reset.call_async(Trigger.Request())
    check(spin_until(node, lambda: fut.done(), TIMEOUT_S), "/sim/reset did not answer")
    check(fut.result().success, f"/sim/reset: {fut.result().message}")
    check(spin_until(node, lambda: secs(seen["target"][-1].header.stamp) > target_stamp,
                     TIMEOUT_S), "no new /arm/target after /sim/reset")
    t_reset = secs(seen["target"][-1].header.stamp)
    check(spin_until(node, lambda: secs(seen["js"][-1].header.stamp) >= t_reset, TIMEOUT_S),
          "no states after the reset")
    upright = list(seen["js"][-1].position)
    check(all(p == 0.0 for p in upright), f"not upright after /sim/reset: {upright}")
    return {
        "joint_names": list(js.name),
        "target": [t.point.x, t.point.y, t.point.z],
        "target_frame": t.header.frame_id,
        "contacts": sorted(set(seen["contact"])),
        "shoulder_after_drive_rad": moved[1],
        "after_reset": upright,
        "reset_message": fut.result().message,
    }


if __name__ == "__main__":
    main(body)
