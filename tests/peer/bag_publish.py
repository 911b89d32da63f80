"""rclpy peer: publish the bag test topics with known contents.

usage: bag_publish.py COUNT RATE_HZ [--wait-subscribers N] [--topics a,b] [--burst]

Publishes message i = 0..COUNT-1 on every topic of bag_common.TOPICS (or --topics), with
the QoS of DESIGN.md (sonar: sensor data; /clock: best effort keep last 1; the rest reliable
10), waiting first until each topic has a subscriber. --burst publishes as fast as rclpy can
(reliable keep-all), then waits for the recorder to acknowledge. Prints a JSON summary.
"""

import json
import sys
import time

import rclpy
from rclpy.qos import (QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy,
                       qos_profile_sensor_data)
from geometry_msgs.msg import Twist
from sensor_msgs.msg import Range, JointState
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

sys.path.insert(0, __file__.rsplit("/", 1)[0])
import bag_common as bc  # noqa: E402

CLASSES = {"/cmd_vel": Twist, "/sonar/range_00": Range, "/odom": Odometry,
           "/wheel_states": JointState, "/clock": Clock, "/motor_cmd": Float64MultiArray}


def fill(obj, value):
    """Assign a bag_common.expected dict onto a ROS message object."""
    for k, v in value.items():
        if isinstance(v, dict):
            fill(getattr(obj, k), v)
        elif k == "dim":
            dims = []
            for d in v:
                m = MultiArrayDimension()
                fill(m, d)
                dims.append(m)
            setattr(obj, k, dims)
        else:
            setattr(obj, k, v)


def qos_for(topic, burst):
    if burst:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if topic == "/sonar/range_00":
        return qos_profile_sensor_data
    if topic == "/clock":
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def main():
    count, rate_hz = int(sys.argv[1]), float(sys.argv[2])
    args = sys.argv[3:]
    topics = list(bc.TOPICS)
    burst = "--burst" in args
    if "--topics" in args:
        topics = args[args.index("--topics") + 1].split(",")
    rclpy.init()
    node = rclpy.create_node("bag_peer_publisher")
    pubs = {t: node.create_publisher(CLASSES[t], t, qos_for(t, burst)) for t in topics}
    deadline = time.monotonic() + 20.0
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print(json.dumps({"error": "no subscriber"}))
            return 2
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)  # let the subscription finish matching (reliable handshake)
    period = 1.0 / rate_hz if rate_hz > 0 else 0.0
    start = time.monotonic()
    for i in range(count):
        for t, p in pubs.items():
            msg = CLASSES[t]()
            fill(msg, bc.expected(t, i))
            p.publish(msg)
        if period:
            target = start + (i + 1) * period
            while time.monotonic() < target:
                time.sleep(min(0.002, max(0.0, target - time.monotonic())))
    elapsed = time.monotonic() - start
    time.sleep(1.0)  # reliable delivery of the tail
    print(json.dumps({"published": count, "topics": topics, "seconds": elapsed,
                      "rate": count * len(topics) / elapsed if elapsed > 0 else None}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
