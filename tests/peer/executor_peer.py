"""rclpy peer for policy_executor (issue 5): sends one /goal_pose and watches
/executor/status go `driving` -> `reached` (or reports what it said instead).

usage: executor_peer.py X Y [TIMEOUT_S]
Prints {"statuses": [...], "reached": bool, "truth": [x, y]} and exits 0 only if the
status went driving -> reached.
"""
import sys
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from peerlib import check, main, spin_until


def body(node):
    x, y = float(sys.argv[1]), float(sys.argv[2])
    timeout_s = float(sys.argv[3]) if len(sys.argv) > 3 else 120.0
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    statuses = []
    truth = [None]
    node.create_subscription(String, "/executor/status", lambda m: statuses.append(m.data), latched)
    node.create_subscription(
        Odometry, "/ground_truth/odom",
        lambda m: truth.__setitem__(0, [m.pose.pose.position.x, m.pose.pose.position.y]), 10)
    pub = node.create_publisher(PoseStamped, "/goal_pose", 10)
    check(spin_until(node, lambda: statuses and truth[0] is not None and pub.get_subscription_count() > 0, 60.0),
          f"executor or sim not seen (statuses {statuses}, truth {truth[0]})")
    before = len(statuses)
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x = x
    goal.pose.position.y = y
    goal.pose.orientation.w = 1.0
    sent = [time.time()]
    pub.publish(goal)

    def resend():
        # A goal published before discovery completes is lost; the executor ignores repeats.
        if len(statuses) == before and time.time() - sent[0] > 3.0:
            pub.publish(goal)
            sent[0] = time.time()

    def final():
        new = statuses[before:]
        return any(s == "reached" or s.startswith("failed") for s in new)

    spin_until(node, final, timeout_s, resend)
    new = statuses[before:]
    check("driving" in new, f"no `driving` after the goal: {new}")
    check("reached" in new and new.index("driving") < new.index("reached"),
          f"status did not go driving -> reached: {new}")
    return {"statuses": new, "reached": True, "truth": truth[0]}


if __name__ == "__main__":
    main(body)
