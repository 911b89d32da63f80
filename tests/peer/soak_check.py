"""Check a soak run of launch_scripts/soak.sh (issue 15, "Soak").

usage: soak_check.py OUT_DIR WARMUP_S [WHEEL_PERIOD_NS]

OUT_DIR holds bag/ (the recorder's), samples.csv (t_s,node,pid,rss_kb,fds) and
cycle_NNN.json (goal_sender's results, one per cycle of goals). Prints one JSON report and
exits 1 if a reliable sample was lost, a node's RSS or FD count grew more than 5 % from the
first sample at or after WARMUP_S to the last, or a goal that cycle 1 (driven from a fresh
start) reached was missed by a later cycle.

Lost samples, by stamps (the sim's /wheel_states comes every WHEEL_PERIOD_NS of sim time,
default 10 ms = 100 Hz; in lockstep /odom, /ground_truth/odom and /cmd_vel_stamped each
answer one /wheel_states with its stamp): /wheel_states must have no gap, and each of the
others must carry every /wheel_states stamp between its own first and last one. Stamps are
read from the raw CDR (the header's stamp follows the 4-byte encapsulation), so millions of
samples take seconds.
"""

import csv
import glob
import json
import os
import struct
import sys

from rosbags.rosbag2 import Reader

GROWTH_LIMIT = 0.05
FOLLOWERS = ["/odom", "/ground_truth/odom", "/cmd_vel_stamped"]
COUNTED = ["/motor_cmd", "/bumper", "/goal_pose", "/executor/status"]


def stamp_ns(raw):
    little = raw[1] == 1
    sec, nsec = struct.unpack("<iI" if little else ">iI", bytes(raw[4:12]))
    return sec * 1_000_000_000 + nsec


def read_bag(bag):
    stamps = {t: [] for t in ["/wheel_states"] + FOLLOWERS}
    counts = {t: 0 for t in COUNTED}
    with Reader(bag) as reader:
        for conn, _log_ns, raw in reader.messages():
            if conn.topic in stamps:
                stamps[conn.topic].append(stamp_ns(raw))
            elif conn.topic in counts:
                counts[conn.topic] += 1
    return stamps, counts


def lost_samples(stamps, period_ns):
    report = {}
    wheel = sorted(stamps["/wheel_states"])
    uniq = sorted(set(wheel))
    gaps = []
    missing = 0
    for a, b in zip(uniq, uniq[1:]):
        k = round((b - a) / period_ns)
        if k != 1 or abs((b - a) - period_ns) > period_ns // 10:
            gaps.append([a, b])
            missing += max(k - 1, 0)
    report["/wheel_states"] = {
        "samples": len(wheel),
        "distinct_stamps": len(uniq),
        "repeated_stamps": len(wheel) - len(uniq),
        "sim_s": (uniq[-1] - uniq[0]) / 1e9 if uniq else 0.0,
        "gaps": len(gaps),
        "missing": missing,
        "first_gaps_ns": gaps[:5],
    }
    wheel_set = set(uniq)
    lost = missing
    for t in FOLLOWERS:
        got = sorted(set(stamps[t]))
        if got:
            want = [s for s in uniq if got[0] <= s <= got[-1]]
            gotset = set(got)
            miss = [s for s in want if s not in gotset]
            extra = [s for s in got if s not in wheel_set]
        else:
            want, miss, extra = [], [], []
        lost += len(miss)
        report[t] = {
            "samples": len(stamps[t]),
            "distinct_stamps": len(got),
            "expected_in_window": len(want),
            "missing": len(miss),
            "not_a_wheel_stamp": len(extra),
            "first_missing_ns": miss[:5],
        }
    return report, lost


def growth(out, warmup_s):
    rows = {}
    with open(os.path.join(out, "samples.csv")) as f:
        for r in csv.DictReader(f):
            if not (r["rss_kb"] and r["fds"]):
                continue  # the process ended while it was read
            rows.setdefault(r["node"], []).append(
                (int(r["t_s"]), int(r["rss_kb"]), int(r["fds"])))
    report, bad = {}, []
    for node, rs in sorted(rows.items()):
        rs.sort()
        warm = next((r for r in rs if r[0] >= warmup_s), None)
        end = rs[-1]
        if warm is None or warm is end:
            report[node] = {"samples": len(rs), "error": "no sample after the warm-up"}
            bad.append(node)
            continue
        g_rss = (end[1] - warm[1]) / warm[1]
        g_fds = (end[2] - warm[2]) / warm[2]
        report[node] = {
            "samples": len(rs),
            "warm_t_s": warm[0], "end_t_s": end[0],
            "rss_kb_warm": warm[1], "rss_kb_end": end[1], "rss_kb_max": max(r[1] for r in rs),
            "rss_growth": round(g_rss, 4),
            "fds_warm": warm[2], "fds_end": end[2], "fds_max": max(r[2] for r in rs),
            "fds_growth": round(g_fds, 4),
        }
        if g_rss > GROWTH_LIMIT or g_fds > GROWTH_LIMIT:
            bad.append(node)
    return report, bad


def goals(out):
    files = sorted(glob.glob(os.path.join(out, "cycle_*.json")))
    cycles = []
    for f in files:
        with open(f) as fh:
            cycles.append(json.load(fh)["goals"])
    if not cycles:
        return {"cycles": 0, "error": "no cycle finished"}, ["no cycle"]
    fresh = cycles[0]
    missed = []
    reached = sum(g["reached"] for c in cycles for g in c)
    for n, c in enumerate(cycles[1:], start=2):
        for g, ref in zip(c, fresh):
            if ref["reached"] and not g["reached"]:
                missed.append({"cycle": n, "goal": g["index"], "status": g["status"]})
        if len(c) != len(fresh):
            missed.append({"cycle": n, "error": f"{len(c)} goals, not {len(fresh)}"})
    report = {
        "cycles": len(cycles),
        "goals": sum(len(c) for c in cycles),
        "reached": reached,
        "collisions": sum(g["collisions"] for c in cycles for g in c),
        "fresh_start": [{"goal": g["index"], "reached": g["reached"],
                         "time_s": round(g["time_s"], 2)} for g in fresh],
        "missed_that_fresh_start_reached": missed,
        "sim_s_driving": round(sum(g["time_s"] for c in cycles for g in c), 1),
    }
    return report, missed


def main():
    out, warmup_s = sys.argv[1], float(sys.argv[2])
    period_ns = int(sys.argv[3]) if len(sys.argv) > 3 else 10_000_000
    stamps, counts = read_bag(os.path.join(out, "bag"))
    lost_report, lost = lost_samples(stamps, period_ns)
    mem_report, grew = growth(out, warmup_s)
    goal_report, missed = goals(out)
    ok = lost == 0 and not grew and not missed
    print(json.dumps({
        "ok": ok,
        "reliable": lost_report,
        "counted": counts,
        "lost_reliable_samples": lost,
        "growth_limit": GROWTH_LIMIT,
        "nodes": mem_report,
        "nodes_over_limit": grew,
        "goals": goal_report,
    }, indent=1))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
