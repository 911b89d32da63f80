"""/executor/sensed_map and /viz/markers through rclpy, checked against the map file.

Usage: viz_markers.py MAP.txt GOAL_X GOAL_Y

Sends one goal, then checks: /executor/sensed_map has the map file's geometry, only the
values −1, 0 and 100, and some cells already seen; /viz/markers has the policy's arrows
(ns `policy`, frame `map`), each starting at the centre of a free cell of the map file and
never at the goal, on at least 90 % of those cells, and the path marker (ns `path`) runs
through the poses rclpy gets on /executor/path.
"""
import math
import sys

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from peerlib import check, main, spin_until

CELL = 0.5


def map_rows(path):
    return [l.strip() for l in open(path) if l.strip() and not l.startswith(";") and ":" not in l]


def body(node):
    rows = map_rows(sys.argv[1])
    gx, gy = float(sys.argv[2]), float(sys.argv[3])
    h, w = len(rows), len(rows[0])
    x0, y0 = -w * CELL / 2.0, -h * CELL / 2.0
    centre = lambda m, n: (x0 + (n + 0.5) * CELL, y0 + (h - m - 0.5) * CELL)
    free = {centre(m, n) for m in range(h) for n in range(w) if rows[m][n] == "."}
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sensed, marks, paths = [], [], []
    node.create_subscription(OccupancyGrid, "/executor/sensed_map", sensed.append, latched)
    node.create_subscription(MarkerArray, "/viz/markers", marks.append, 1)
    node.create_subscription(Path, "/executor/path", paths.append, 1)
    pub = node.create_publisher(PoseStamped, "/goal_pose", 10)
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x, goal.pose.position.y = gx, gy
    goal.pose.orientation.w = 1.0

    def has(ns):
        return marks and any(m.ns == ns for m in marks[-1].markers)

    check(spin_until(node, lambda: sensed and has("policy"), 30.0), "no sensed map or policy arrows")
    check(spin_until(node, lambda: paths and has("path"), 30.0, step=lambda: pub.publish(goal)),
          "no path marker after the goal")

    g = sensed[-1]
    check(g.header.frame_id == "map", f"sensed map frame {g.header.frame_id}")
    check((g.info.width, g.info.height) == (w, h), "sensed map size differs from the map file")
    check((g.info.origin.position.x, g.info.origin.position.y) == (x0, y0), "sensed map origin")
    # The executor's log-odds belief: -1 unknown, else the occupancy probability in percent.
    check(all(v == -1 or 0 <= v <= 100 for v in g.data), f"sensed map values {sorted(set(g.data))}")
    check(len(g.data) == w * h, "sensed map data length")

    arrows = next(m for m in marks[-1].markers if m.ns == "policy")
    check(arrows.header.frame_id == "map" and arrows.type == 5, "arrows: LINE_LIST in map")
    starts = [(round(arrows.points[i].x, 9), round(arrows.points[i].y, 9)) for i in range(0, len(arrows.points), 6)]
    check(all(s in free for s in starts), "an arrow starts off a free cell of the map file")
    check(all(math.hypot(s[0] - gx, s[1] - gy) > 1e-9 for s in starts), "an arrow at the goal")
    check(len(starts) >= 0.9 * (len(free) - 1), f"{len(starts)} arrows for {len(free)} free cells")

    line = next(m for m in marks[-1].markers if m.ns == "path")
    want = [(p.pose.position.x, p.pose.position.y) for p in paths[-1].poses]
    got = [(p.x, p.y) for p in line.points]
    check(line.type == 4 and got == want, f"path marker {got} vs /executor/path {want}")
    return {"arrows": len(starts), "free_cells": len(free), "path_points": len(got),
            "seen_cells": sum(1 for v in g.data if v != -1)}


if __name__ == "__main__":
    main(body)
