"""Check a bag with the Python tools users have: rosbags opens the bag directory, and
mcap-ros2-support decodes every message, compared field by field with bag_common.expected.

usage: bag_check.py BAG_DIR COUNT TOPIC[,TOPIC...] [--best-effort-min FRACTION]

Reliable topics must hold exactly COUNT messages i = 0..COUNT-1 in order; best-effort
topics (bag_common.BEST_EFFORT) at least FRACTION of them (default 0.9), in increasing order.
Prints a JSON report; exits 1 on any mismatch.
"""

import glob
import json
import os
import sys

from rosbags.rosbag2 import Reader
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bag_common as bc  # noqa: E402


def main():
    bag, count, topics = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(",")
    args = sys.argv[4:]
    best_min = float(args[args.index("--best-effort-min") + 1]) if "--best-effort-min" in args else 0.9
    errors = []
    report = {"rosbags": {}, "decoded": {}}

    # 1. rosbags opens the directory (metadata.yaml + every storage file).
    with Reader(bag) as reader:
        report["rosbags"]["message_count"] = reader.message_count
        report["rosbags"]["duration_ns"] = reader.duration
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {}
        for conn, _t, _raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
        report["rosbags"]["counts"] = counts
        for c in reader.connections:
            if not c.ext.offered_qos_profiles and c.topic in topics:
                errors.append(f"rosbags: {c.topic} has no offered_qos_profiles")
    for t in topics:
        want_type = "tf2_msgs/msg/TFMessage" if t == "/tf" else bc.TOPICS[t]
        if types.get(t) != want_type:
            errors.append(f"rosbags: {t} type {types.get(t)!r} != {want_type!r}")

    # 2. mcap-ros2-support decodes each file's messages from the ros2msg schemas alone.
    seen = {t: [] for t in topics}
    files = sorted(glob.glob(os.path.join(bag, "*.mcap")),
                   key=lambda p: int(p.rsplit("_", 1)[1].split(".")[0]))
    for path in files:
        with open(path, "rb") as f:
            r = make_reader(f, decoder_factories=[DecoderFactory()])
            header = r.get_header()
            if header.profile != "ros2":
                errors.append(f"{path}: profile {header.profile!r}")
            for schema, channel, message, msg in r.iter_decoded_messages():
                if channel.topic not in seen:
                    continue
                if schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                    errors.append(f"{channel.topic}: encodings {schema.encoding}/{channel.message_encoding}")
                if "offered_qos_profiles" not in channel.metadata:
                    errors.append(f"{channel.topic}: channel metadata lacks offered_qos_profiles")
                i = bc.index_of(channel.topic, msg)
                bc.compare(f"{channel.topic}[{i}]", bc.expected(channel.topic, i), msg, errors)
                if message.publish_time > message.log_time:
                    errors.append(f"{channel.topic}[{i}]: published after it was received")
                seen[channel.topic].append(i)
    for t, idx in seen.items():
        report["decoded"][t] = len(idx)
        if idx != sorted(idx) or len(set(idx)) != len(idx):
            errors.append(f"{t}: messages out of order or duplicated")
        if t in bc.BEST_EFFORT:
            if len(idx) < best_min * count:
                errors.append(f"{t}: {len(idx)} of {count} best-effort messages")
        elif idx != list(range(count)):
            missing = sorted(set(range(count)) - set(idx))
            errors.append(f"{t}: {len(idx)} of {count} messages, missing {missing[:10]}")
    report["errors"] = errors[:50]
    print(json.dumps(report))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
