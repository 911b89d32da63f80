"""rclpy peer: subscribe raw and log what `recorder play` sends.

usage: bag_listen.py OUT_JSON SECONDS [--until N] TOPIC=TYPE[=best_effort] ...

Writes OUT_JSON.ready once subscribed, then records every message as [topic, receive time
(s since the epoch, from the middleware), payload hex] into OUT_JSON, for at most SECONDS, or (--until N) until every
reliable topic has N messages, plus half a second for stragglers.
"""

import json
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
import importlib


def get_message(type_name):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def recorder_cb(got, topic):
    """Callback logging the DDS receive time (set by the middleware, so a stalled Python
    thread does not skew it; falls back to the callback time)."""
    def cb(data, info):
        received_ns = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
        t = received_ns / 1e9 if received_ns else time.time()
        got.append([topic, t, data.hex()])
    return cb


def main():
    out, seconds = sys.argv[1], float(sys.argv[2])
    specs = sys.argv[3:]
    until = None
    if specs[:1] == ["--until"]:
        until, specs = int(specs[1]), specs[2:]
    rclpy.init()
    node = rclpy.create_node("bag_peer_listener")
    got = []
    subs = []
    reliable = set()
    for spec in specs:
        parts = spec.split("=")
        topic, type_name = parts[0], parts[1]
        reliability = (ReliabilityPolicy.BEST_EFFORT if len(parts) > 2 and parts[2] == "best_effort"
                       else ReliabilityPolicy.RELIABLE)
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=reliability)
        if reliability == ReliabilityPolicy.RELIABLE:
            reliable.add(topic)

        subs.append(node.create_subscription(get_message(type_name), topic, recorder_cb(got, topic),
                                             qos, raw=True))
    with open(out + ".ready", "w") as f:
        f.write("ready\n")
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
        if until is not None and all(sum(1 for g in got if g[0] == t) >= until for t in reliable):
            end = min(end, time.monotonic() + 0.5)
            until = None
    with open(out, "w") as f:
        json.dump(got, f)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
