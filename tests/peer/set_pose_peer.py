"""rclpy side of the episode-start test (tests/tests/online_dds.rs): the physical loop (sim,
sonar, odometry, velocity_controller) runs as separate processes; this script starts an
episode where a learner would, with /sim/set_pose and /odometry/set_pose (both
nav_msgs/srv/SetMap: an empty map and the pose in initial_pose, in map resp. odom), and reports where the
robot and its estimate are. Then it sends bad requests (a pose in the arena wall, outside
the arena, NaN, a map without a cell size) and reports the replies and the reasons the sim
gave on /rosout (SetMap's response is one bool). Last, a new arena with the pose, as SetMap
means it: the sim's arena with one obstacle more, which /map then shows.

usage: set_pose_peer.py
       set_pose_peer.py once SERVICE X Y YAW FRAME
                           one call of SERVICE (SetMap, the pose alone; no loop needed),
                           its reply reported ({"success": ...}): the good call after bad
                           requests in tests/tests/faults_dds.rs
"""
import math
import sys

import rclpy
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import SetMap
from rcl_interfaces.msg import Log
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from peerlib import check, main, spin_until
from physical_peer import TIMEOUT_S, Robot

GOOD = (1.25, -0.75, 1.0)
BAD = {"wall": (2.4, 0.0, 0.0), "outside": (3.0, 0.0, 0.0), "nan": (math.nan, 0.0, 0.0)}


def request(x, y, yaw, frame="map"):
    req = SetMap.Request()
    req.initial_pose.header.frame_id = frame
    p = req.initial_pose.pose.pose
    p.position.x = float(x)
    p.position.y = float(y)
    p.orientation.z = math.sin(yaw / 2.0)
    p.orientation.w = math.cos(yaw / 2.0)
    return req


def call(node, client, req):
    future = client.call_async(req)
    rclpy.spin_until_future_complete(node, future, timeout_sec=TIMEOUT_S)
    check(future.done(), f"no reply from {client.srv_name}")
    return future.result().success


def body(node):
    r = Robot(node)
    log = []
    node.create_subscription(
        Log, "/rosout", lambda m: log.append((m.name, m.level, m.msg)),
        QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE,
                   durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
    sim = node.create_client(SetMap, "/sim/set_pose")
    odom = node.create_client(SetMap, "/odometry/set_pose")
    for c in (sim, odom):
        check(c.wait_for_service(timeout_sec=TIMEOUT_S), f"no {c.srv_name} service")
    r.wait_ready()
    r.send(0.0, 0.0)
    ok_sim = call(node, sim, request(*GOOD))
    ok_odom = call(node, odom, request(*GOOD, frame="odom"))
    t_set = r.sim_now()
    r.wait_until(t_set + 0.5, step=lambda: r.send(0.0, 0.0, 1))
    gt = r.gt[-1]
    spin_until(node, lambda: r.odom and r.odom[-1][0] >= t_set + 0.4, TIMEOUT_S)
    o = r.odom[-1]
    out = {"sim_success": ok_sim, "odom_success": ok_odom,
           "x": gt[1], "y": gt[2], "yaw": gt[3], "v": gt[4], "w": gt[5],
           "odom_x": o[1], "odom_y": o[2], "odom_yaw": o[3]}
    for name, pose in BAD.items():
        out[f"{name}_success"] = call(node, sim, request(*pose))
    with_map = request(0.25, 0.25, 0.0)
    with_map.map.info.width = 1
    with_map.map.info.height = 1
    with_map.map.data = [0]
    out["map_success"] = call(node, sim, with_map)
    out["odom_nan_success"] = call(node, odom, request(math.nan, 0.0, 0.0, frame="odom"))
    t_bad = r.sim_now()
    r.wait_until(t_bad + 0.3)
    out["after_bad_x"], out["after_bad_y"] = r.gt[-1][1], r.gt[-1][2]
    # A new 10 x 10 arena of 0.5 m cells (the sim's size, centred on the origin) with an
    # obstacle in the cell east of the robot (x 1.5 .. 2.0 m, y -1.0 .. -0.5 m: column 8 of
    # row 3 counted from the bottom, as OccupancyGrid's data runs).
    maps = []
    node.create_subscription(
        OccupancyGrid, "/map", maps.append,
        QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                   durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
    spin_until(node, lambda: maps, TIMEOUT_S)
    new_map = request(*GOOD)
    g = new_map.map
    g.header.frame_id = "map"
    g.info.width, g.info.height, g.info.resolution = 10, 10, 0.5
    g.info.origin.position.x, g.info.origin.position.y = -2.5, -2.5
    g.info.origin.orientation.w = 1.0
    data = [0] * 100
    data[3 * 10 + 8] = 100
    g.data = data
    out["new_map_success"] = call(node, sim, new_map)
    spin_until(node, lambda: len(maps) >= 2, TIMEOUT_S)
    out["map_before_obstacle"] = int(maps[0].data[38])
    out["map_after_obstacle"] = int(maps[-1].data[38])
    out["map_after_occupied"] = sum(1 for v in maps[-1].data if v >= 50)
    want = 5  # four sim refusals and one odometry refusal
    spin_until(node, lambda: sum("refused" in m for _, _, m in log) >= want, TIMEOUT_S)
    out["refusals"] = [f"{n}: {m}" for n, _, m in log if "refused" in m]
    return out


def once(node, service, x, y, yaw, frame):
    client = node.create_client(SetMap, service)
    check(client.wait_for_service(timeout_sec=TIMEOUT_S), f"no {service} service")
    return {"success": call(node, client, request(float(x), float(y), float(yaw), frame))}


if __name__ == "__main__":
    if len(sys.argv) == 7 and sys.argv[1] == "once":
        main(lambda node: once(node, *sys.argv[2:]))
    elif len(sys.argv) != 1:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    else:
        main(body)
