"""Compare the bag recorded on the robot's side of a lossy link with the one recorded across it.

usage: link_bags.py ROBOT_BAG BASE_BAG DROP_FROM_NS DROP_TO_NS RELIABLE[,..] BEST_EFFORT[,..]
       link_bags.py --timeline ROBOT_BAG BASE_BAG CUT_FROM_NS CUT_TO_NS

Messages are matched by their header stamp. For each reliable topic: every message the robot's
recorder got with a stamp between the first and the last stamp the base recorder got must be
in the base bag too (`missing` counts those that are not). For each best-effort topic: of the
messages the robot's recorder received (bag log time, wall clock) while the link dropped
packets, the share that never reached the base (`loss`). Prints one JSON object.

--timeline, for a partition from CUT_FROM to CUT_TO (wall clock): the robot's speed by its
ground truth when the link was cut (by the sim's publish times), how long after the cut (sim seconds, by the stamps) it
began to slow down (0.02 m/s below that) and was at rest (< 0.01 m/s), and how long (wall
seconds) after the link came back the first /odom reached the base (`odom_back_after_s`).
"""

import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)


def stamps(bag, topics):
    """topic -> list of (stamp_ns, log_time_ns)."""
    out = {t: [] for t in topics}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in out]
        for conn, log_ns, raw in reader.messages(connections=conns):
            msg = STORE.deserialize_cdr(raw, conn.msgtype)
            s = msg.header.stamp
            out[conn.topic].append((s.sec * 1_000_000_000 + s.nanosec, log_ns))
    return out


def timeline(robot_bag, base_bag, cut_from, cut_to):
    # (sim stamp, speed) of the robot's ground truth; the cut in sim time is the stamp of the
    # last sample the sim had published (the record's publish time: the DDS source
    # timestamp, wall clock, same host) when the link was cut. Not the recorder's log time:
    # on a loaded machine the recorder takes samples a few hundred ms late, which put the
    # cut that much too early and the braking onset that much too late.
    speeds, cut_sim = [], None
    for path in sorted(Path(robot_bag).glob("*.mcap")):
        with open(path, "rb") as f:
            for _schema, _channel, message in make_reader(f).iter_messages(
                topics=["/ground_truth/odom"]
            ):
                msg = STORE.deserialize_cdr(message.data, "nav_msgs/msg/Odometry")
                v = msg.twist.twist.linear
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                speeds.append((stamp, (v.x * v.x + v.y * v.y) ** 0.5))
                if message.publish_time <= cut_from and (cut_sim is None or stamp > cut_sim):
                    cut_sim = stamp
    speeds.sort()
    report = {"speed_at_cut_m_s": None, "braking_after_s": None, "stopped_after_s": None}
    if cut_sim is not None:
        v_cut = next(v for t, v in speeds if t == cut_sim)
        after = [(t, v) for t, v in speeds if t >= cut_sim]
        braking = next((t for t, v in after if v < v_cut - 0.02), None)
        stopped = next((t for t, v in after if v < 0.01), None)
        report["speed_at_cut_m_s"] = v_cut
        if braking is not None:
            report["braking_after_s"] = (braking - cut_sim) / 1e9
        if stopped is not None:
            report["stopped_after_s"] = (stopped - cut_sim) / 1e9
    odom_back = None
    with Reader(base_bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/odom"]
        for _conn, log_ns, _raw in reader.messages(connections=conns):
            if log_ns > cut_to:
                odom_back = log_ns if odom_back is None else min(odom_back, log_ns)
    report["odom_back_after_s"] = (odom_back - cut_to) / 1e9 if odom_back is not None else None
    print(json.dumps(report))


def main():
    if sys.argv[1] == "--timeline":
        timeline(sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]))
        return
    robot_bag, base_bag = sys.argv[1], sys.argv[2]
    drop_from, drop_to = int(sys.argv[3]), int(sys.argv[4])
    reliable = [t for t in sys.argv[5].split(",") if t]
    best = [t for t in sys.argv[6].split(",") if t]
    robot = stamps(robot_bag, reliable + best)
    base = stamps(base_bag, reliable + best)
    report = {"reliable": {}, "best_effort": {}}
    for t in reliable:
        got = {s for s, _ in base[t]}
        if got:
            lo, hi = min(got), max(got)
            want = [s for s, _ in robot[t] if lo <= s <= hi]
        else:
            want = [s for s, _ in robot[t]]
        missing = [s for s in want if s not in got]
        report["reliable"][t] = {
            "robot": len(robot[t]),
            "base": len(base[t]),
            "in_window": len(want),
            "missing": len(missing),
            "duplicates": len(base[t]) - len(got),
            "first_missing_ns": missing[:5],
        }
    for t in best:
        got = {s for s, _ in base[t]}
        sent = [s for s, log in robot[t] if drop_from <= log <= drop_to]
        lost = sum(1 for s in sent if s not in got)
        report["best_effort"][t] = {
            "sent_while_dropping": len(sent),
            "lost": lost,
            "loss": lost / len(sent) if sent else None,
        }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
