"""The rclpy ends of the Twist round-trip benchmark (nodes/runtime/benches/twist_rtt.rs).

usage: twist_rtt.py echo
         republish every geometry_msgs/Twist from `cmd_vel` on `cmd_vel_echo`, unchanged
       twist_rtt.py ping COUNT WARMUP
         publish a Twist on `cmd_vel` (linear.x = sequence number), wait for it to come
         back on `cmd_vel_echo`, then send the next; after WARMUP round trips, time COUNT
         of them and print one JSON line {"n", "lost", "p50_us", "p99_us", "mean_us",
         "max_us"}

Both ends are written as an rclpy user writes them: subscription callbacks on the default
single-threaded executor, reliable keep-last-10 QoS (DESIGN.md's /cmd_vel QoS).
"""
import json
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

QOS = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                 durability=QoSDurabilityPolicy.VOLATILE)
# A round trip not back within this long counts as lost and is sent again [s].
LOST_AFTER_S = 1.0
# Give up if the peer has not answered at all within this long [s].
DISCOVERY_S = 30.0


def echo():
    node = Node("twist_rtt_echo")
    pub = node.create_publisher(Twist, "cmd_vel_echo", QOS)
    node.create_subscription(Twist, "cmd_vel", pub.publish, QOS)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass


def percentile(sorted_us, q):
    return sorted_us[min(len(sorted_us) - 1, int(q * len(sorted_us)))]


def ping(count, warmup):
    node = Node("twist_rtt_ping")
    pub = node.create_publisher(Twist, "cmd_vel", QOS)
    state = {"seq": -1, "sent_ns": 0, "rtts_ns": [], "lost": 0, "done": False}

    def send(seq):
        msg = Twist()
        msg.linear.x = float(seq)
        state["seq"], state["sent_ns"] = seq, time.perf_counter_ns()
        pub.publish(msg)

    def on_echo(msg):
        now = time.perf_counter_ns()
        if int(msg.linear.x) != state["seq"]:
            return  # a late answer to a resent or a discovery probe
        seq = state["seq"]
        if seq >= warmup:
            state["rtts_ns"].append(now - state["sent_ns"])
        if seq + 1 >= warmup + count:
            state["done"] = True
        else:
            send(seq + 1)

    node.create_subscription(Twist, "cmd_vel_echo", on_echo, QOS)

    # Discovery: probe with sequence 0 until the first answer comes back.
    started = time.time()

    def watchdog():
        if state["done"]:
            return
        if time.perf_counter_ns() - state["sent_ns"] > LOST_AFTER_S * 1e9:
            if state["seq"] > 0:
                state["lost"] += 1
            send(max(state["seq"], 0))

    node.create_timer(0.1, watchdog)
    send(0)
    while not state["done"]:
        rclpy.spin_once(node, timeout_sec=0.1)
        if not state["rtts_ns"] and state["seq"] <= 0 and time.time() - started > DISCOVERY_S:
            print("no answer on cmd_vel_echo", file=sys.stderr)
            sys.exit(1)
    us = sorted(r / 1000.0 for r in state["rtts_ns"])
    print(json.dumps({"n": len(us), "lost": state["lost"], "p50_us": percentile(us, 0.50),
                      "p99_us": percentile(us, 0.99), "mean_us": sum(us) / len(us),
                      "max_us": us[-1]}))


if __name__ == "__main__":
    rclpy.init()
    if sys.argv[1:2] == ["echo"]:
        echo()
    elif sys.argv[1:2] == ["ping"] and len(sys.argv) == 4:
        ping(int(sys.argv[2]), int(sys.argv[3]))
    else:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    rclpy.try_shutdown()
