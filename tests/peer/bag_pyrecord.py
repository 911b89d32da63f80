"""Baseline for the benchmark: a minimal Python recorder (rclpy raw subscription + the
`mcap` writer, profile ros2, zstd chunks), doing what `recorder record TOPIC` does.

usage: bag_pyrecord.py OUT.mcap TOPIC TYPE      (stop with SIGINT; prints a JSON count)
"""

import importlib
import json
import signal
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from mcap.writer import Writer, CompressionType


def main():
    out, topic, type_name = sys.argv[1], sys.argv[2], sys.argv[3]
    pkg, kind, name = type_name.split("/")
    cls = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("py_recorder")
    f = open(out, "wb")
    w = Writer(f, compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="bag_pyrecord")
    schema = w.register_schema(name=type_name, encoding="ros2msg", data=b"")
    channel = w.register_channel(topic=topic, message_encoding="cdr", schema_id=schema,
                                 metadata={"offered_qos_profiles": ""})
    count = [0]

    def cb(data):
        now = time.time_ns()
        w.add_message(channel_id=channel, log_time=now, publish_time=now, data=data,
                      sequence=count[0])
        count[0] += 1
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(cls, topic, cb, qos, raw=True)
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
    w.finish()
    f.close()
    print(json.dumps({"recorded": count[0]}))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
