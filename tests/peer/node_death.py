"""rclpy peer for issue 15's "Node death": sends one /goal_pose, waits until the robot
drives, `kill -9`s process PID mid-drive, and watches what follows.

usage: node_death.py X Y PID EXPECT [TIMEOUT_S]

EXPECT is the /executor/status the kill must bring (a prefix, e.g. `waiting: the robot does
not follow`), or `reached` (the drive goes on to the goal). With a status prefix the script
also waits for the robot to come to rest (ground truth below 0.01 m/s) and measures, in sim
time (the ground truth's stamps), how long after the last /motor_cmd it got there: the
newest ground-truth stamp seen when each /motor_cmd arrived stands for that command's time.

Prints {"statuses": [...], "speed_at_kill_m_s", "speed_at_last_motor_cmd_m_s",
"at_rest_after_last_motor_cmd_s", "status_after_kill_s", "motor_cmds_after_kill"} and exits 0
only if EXPECT came (and, for a status, the robot came to rest).
"""
import math
import os
import signal
import sys

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

from peerlib import check, main, spin_until

REST_M_S = 0.01
# The kill comes once the robot is well under way (it cruises at ~0.34 m/s): killed while it
# still accelerated through 0.1 m/s, its last /motor_cmd a period earlier found it slower
# than the 0.1 m/s the test asks of "driving" (seen once under nextest).
DRIVING_M_S = 0.2


def body(node):
    x, y, pid, expect = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    timeout_s = float(sys.argv[5]) if len(sys.argv) > 5 else 60.0
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    statuses = []  # (truth stamp when it came, text)
    truth = []  # (stamp_s, speed)
    motor = []  # truth stamp when each /motor_cmd came

    def now():
        return truth[-1][0] if truth else None

    def on_truth(m):
        v = m.twist.twist.linear
        t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        truth.append((t, math.hypot(v.x, v.y)))

    node.create_subscription(String, "/executor/status",
                             lambda m: statuses.append((now(), m.data)), latched)
    node.create_subscription(Odometry, "/ground_truth/odom", on_truth, reliable)
    node.create_subscription(Float64MultiArray, "/motor_cmd", lambda m: motor.append(now()),
                             reliable)
    pub = node.create_publisher(PoseStamped, "/goal_pose", 10)
    check(spin_until(node, lambda: statuses and truth and pub.get_subscription_count() > 0, 60.0),
          f"executor or sim not seen (statuses {statuses}, {len(truth)} ground truths)")
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x = x
    goal.pose.position.y = y
    goal.pose.orientation.w = 1.0
    before = len(statuses)
    pub.publish(goal)
    resent = [0]

    def resend():
        if len(statuses) == before and len(truth) - resent[0] > 300:
            pub.publish(goal)  # lost before discovery; the executor ignores repeats
            resent[0] = len(truth)

    check(spin_until(node, lambda: any(s == "driving" for _, s in statuses[before:])
                     and truth[-1][1] > DRIVING_M_S, 60.0, resend),
          f"never drove: {[s for _, s in statuses[before:]]}")
    kill_t, kill_speed = truth[-1]
    motor_at_kill = len(motor)
    os.kill(pid, signal.SIGKILL)
    seen = len(statuses)

    def came():
        return next(((t, s) for t, s in statuses[seen:] if s.startswith(expect)), None)

    def done():
        hit = came()
        if hit is None:
            return False
        if expect == "reached":
            return True
        return truth[-1][1] < REST_M_S and truth[-1][0] > hit[0]

    finished = spin_until(node, done, timeout_s)
    after = [s for _, s in statuses[seen:]]
    check(finished, f"no `{expect}` (and rest) within {timeout_s} s of the kill: {after}")
    hit = came()
    report = {
        "statuses": after,
        "speed_at_kill_m_s": kill_speed,
        "status_after_kill_s": hit[0] - kill_t,
        "motor_cmds_after_kill": len(motor) - motor_at_kill,
    }
    if expect != "reached":
        last_cmd = motor[-1]
        speed_then = next(v for t, v in reversed(truth) if t <= last_cmd)
        rest = next(t for t, v in truth if t > last_cmd and v < REST_M_S)
        report["speed_at_last_motor_cmd_m_s"] = speed_then
        report["at_rest_after_last_motor_cmd_s"] = rest - last_cmd
    return report


if __name__ == "__main__":
    main(body)
