"""rclpy side of tests/tests/frame_prefix.rs: two robots (sim, sonar, odometry each) in the
namespaces /robot1 and /robot2 of one domain, started with `frame_prefix:=robot1/` and
`frame_prefix:=robot2/`. A ROS 2 user must be able to tell their frames and logs apart.

usage: frame_prefix_peer.py MODE
  live       each robot's /odom, /ground_truth/odom and /sonar/range_00: frame ids; then
             /robotN/odometry/reset is called and /rosout must carry its record under the
             logger name robotN.odometry (rcl's name for /robotN/odometry)
  tfbag DIR  the (parent, child) frame pairs on /tf and /tf_static in a bag our recorder
             wrote meanwhile (rclpy cannot decode tf2_msgs: no PyPI wheel)
"""
import glob
import sys

from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rclpy.qos import (QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy,
                       qos_profile_sensor_data)
from sensor_msgs.msg import Range
from std_srvs.srv import Trigger

from peerlib import check, main, main_offline, spin_until

ROBOTS = ("robot1", "robot2")
TIMEOUT_S = 60.0


def mode_live(node):
    reliable = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                          durability=QoSDurabilityPolicy.VOLATILE)
    seen = {}

    def keep(key):
        return lambda m: seen.setdefault(key, m)

    for r in ROBOTS:
        node.create_subscription(Odometry, f"/{r}/odom", keep((r, "odom")), reliable)
        node.create_subscription(Odometry, f"/{r}/ground_truth/odom", keep((r, "ground_truth")), reliable)
        node.create_subscription(Range, f"/{r}/sonar/range_00", keep((r, "range_00")), qos_profile_sensor_data)
    wanted = {(r, k) for r in ROBOTS for k in ("odom", "ground_truth", "range_00")}
    check(spin_until(node, lambda: wanted <= set(seen), TIMEOUT_S),
          f"no sample on {sorted(wanted - set(seen))}")
    out = {}
    for r in ROBOTS:
        odom, gt, rng = seen[(r, "odom")], seen[(r, "ground_truth")], seen[(r, "range_00")]
        out[r] = {"odom": [odom.header.frame_id, odom.child_frame_id],
                  "ground_truth": [gt.header.frame_id, gt.child_frame_id],
                  "range_00": rng.header.frame_id}
        check((odom.header.frame_id, odom.child_frame_id) == (f"{r}/odom", f"{r}/base_link"),
              f"/{r}/odom frames {out[r]['odom']}")
        check((gt.header.frame_id, gt.child_frame_id) == (f"{r}/map", f"{r}/base_link"),
              f"/{r}/ground_truth/odom frames {out[r]['ground_truth']}")
        check(rng.header.frame_id == f"{r}/sonar_00", f"/{r}/sonar/range_00 frame {rng.header.frame_id}")

    logs = []
    node.create_subscription(Log, "/rosout", logs.append, QoSProfile(
        depth=100, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.VOLATILE))
    for r in ROBOTS:
        client = node.create_client(Trigger, f"/{r}/odometry/reset")
        check(client.wait_for_service(timeout_sec=TIMEOUT_S), f"/{r}/odometry/reset not offered")

        def reset_logged(r=r):
            return any(m.name == f"{r}.odometry" and "reset" in m.msg for m in logs)
        # Each call logs one record; the /rosout subscription may match only after the
        # first was sent (volatile), so call again until one arrives.
        for _ in range(10):
            future = client.call_async(Trigger.Request())
            check(spin_until(node, future.done, TIMEOUT_S), f"/{r}/odometry/reset did not answer")
            if spin_until(node, reset_logged, 2.0):
                break
        check(reset_logged(), f"no /rosout record named {r}.odometry: {sorted({m.name for m in logs})}")
    out["rosout_names"] = sorted({m.name for m in logs})
    return out


def tf_bag(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    pairs = {"/tf": set(), "/tf_static": set()}
    for path in sorted(glob.glob(f"{bag}/*.mcap")):
        with open(path, "rb") as f:
            for _s, channel, _m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                for t in msg.transforms:
                    pairs[channel.topic].add((t.header.frame_id, t.child_frame_id))
    want_tf = {(f"{r}/odom", f"{r}/base_link") for r in ROBOTS}
    want_static = {(f"{r}/map", f"{r}/odom") for r in ROBOTS} | {
        (f"{r}/base_link", f"{r}/sonar_{i:02d}") for r in ROBOTS for i in range(16)}
    check(pairs["/tf"] == want_tf, f"/tf pairs {sorted(pairs['/tf'])}")
    check(pairs["/tf_static"] == want_static, f"/tf_static pairs {sorted(pairs['/tf_static'])}")
    return {"tf": sorted(pairs["/tf"]), "tf_static": len(pairs["/tf_static"])}


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "tfbag":
        main_offline(tf_bag, sys.argv[2])
    if len(sys.argv) != 2 or sys.argv[1] != "live":
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(mode_live)
