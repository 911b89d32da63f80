"""An rclpy participant without DDS Security credentials on a domain that may be secured.

For --seconds it lists the graph's topics (get_topic_names_and_types) and publishes /cmd_vel
(0.5 m/s, 0.3 rad/s) and /goal_pose (map (1.25, 1.25)) every 0.1 s, then prints one JSON
line: every topic it saw, the most subscriptions each of its publishers matched, and how
many samples it sent. The test decides what that must be (the pip Fast DDS has no DDS
Security, so on a secured domain this is the outsider).
"""
import argparse
import time

import rclpy
from geometry_msgs.msg import PoseStamped, Twist

import peerlib


def body(node, seconds):
    cmd = node.create_publisher(Twist, "/cmd_vel", 10)
    goal = node.create_publisher(PoseStamped, "/goal_pose", 10)
    twist = Twist()
    twist.linear.x = 0.5
    twist.angular.z = 0.3
    pose = PoseStamped()
    pose.header.frame_id = "map"
    pose.pose.position.x = 1.25
    pose.pose.position.y = 1.25
    pose.pose.orientation.w = 1.0
    topics = set()
    matched = {"/cmd_vel": 0, "/goal_pose": 0}
    sent = 0
    end = time.time() + seconds
    next_send = time.time()
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        for name, _types in node.get_topic_names_and_types():
            topics.add(name)
        matched["/cmd_vel"] = max(matched["/cmd_vel"], cmd.get_subscription_count())
        matched["/goal_pose"] = max(matched["/goal_pose"], goal.get_subscription_count())
        if time.time() >= next_send:
            cmd.publish(twist)
            goal.publish(pose)
            sent += 1
            next_send += 0.1
    return {"topics": sorted(topics), "matched": matched, "sent": sent}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, required=True)
    a = ap.parse_args()
    peerlib.main(lambda node: body(node, a.seconds))
