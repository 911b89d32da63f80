"""Benchmark: our `recorder record` vs a Python rclpy + mcap recorder (bag_pyrecord.py) on
the same load, an rclpy publisher (bag_publish.py) sending reliable keep-all messages as fast
as it can (rate 0) or at a fixed rate. Prints, per recorder and load: the rate the publisher
sustained [msg/s], messages recorded (loss), recorder CPU time and CPU share of one core.

usage: bag_bench.py RECORDER_BIN [COUNT] [DOMAIN]
"""

import glob
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

from mcap.reader import make_reader

HERE = os.path.dirname(os.path.abspath(__file__))
PY = sys.executable


def count_mcap(paths):
    n = 0
    for p in paths:
        with open(p, "rb") as f:
            summary = make_reader(f).get_summary()
            n += summary.statistics.message_count if summary and summary.statistics else 0
    return n


def run_one(which, recorder_bin, topic, type_name, count, rate, domain, tmp):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    out = os.path.join(tmp, f"{which}-{topic.strip('/')}-{rate}")
    if which == "ours":
        cmd = [recorder_bin, "record", "-o", out, topic]
    else:
        cmd = [PY, os.path.join(HERE, "bag_pyrecord.py"), out + ".mcap", topic, type_name]
    rec = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    pub = subprocess.run([PY, os.path.join(HERE, "bag_publish.py"), str(count), str(rate),
                          "--topics", topic] + (["--burst"] if rate == 0 else []),
                         env=env, capture_output=True, text=True, timeout=600)
    published = json.loads(pub.stdout.strip().splitlines()[-1])
    start_stop = time.monotonic()
    rec.send_signal(signal.SIGINT)
    _, _status, usage = os.wait4(rec.pid, 0)
    rec.returncode = 0
    files = sorted(glob.glob(os.path.join(out, "*.mcap"))) if which == "ours" else [out + ".mcap"]
    recorded = count_mcap(files)
    cpu_s = usage.ru_utime + usage.ru_stime
    window_s = published["seconds"] + 1.0 + (time.monotonic() - start_stop)
    return {"recorder": which, "topic": topic, "load": "max" if rate == 0 else f"{rate:g} Hz",
            "published": count, "pub_rate": published["rate"], "recorded": recorded,
            "lost": count - recorded, "cpu_s": cpu_s, "cpu_share": cpu_s / (window_s + 1.0)}


def main():
    recorder_bin = sys.argv[1]
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 10000
    domain = int(sys.argv[3]) if len(sys.argv) > 3 else 169
    loads = [("/cmd_vel", "geometry_msgs/msg/Twist", 0), ("/odom", "nav_msgs/msg/Odometry", 0),
             ("/cmd_vel", "geometry_msgs/msg/Twist", 2000)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for topic, type_name, rate in loads:
            for which in ("ours", "python"):
                rows.append(run_one(which, recorder_bin, topic, type_name, count, rate, domain, tmp))
    print(f"{'recorder':<8} {'topic':<9} {'load':<8} {'pub msg/s':>10} {'recorded':>9} "
          f"{'lost':>5} {'cpu s':>7} {'cpu %':>6}")
    for r in rows:
        print(f"{r['recorder']:<8} {r['topic']:<9} {r['load']:<8} {r['pub_rate']:>10.0f} "
              f"{r['recorded']:>9} {r['lost']:>5} {r['cpu_s']:>7.2f} {100 * r['cpu_share']:>6.1f}")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
