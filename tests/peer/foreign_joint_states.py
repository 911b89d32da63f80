"""rclpy side of arm_dds.rs's foreign-joint-states test: another publisher on
/arm/joint_states (a different robot's joints, as on a shared domain), at 50 Hz for argv[1]
seconds of wall time, while policy_executor runs its arm episodes. Prints how many it sent
and how many the executor's subscription had matched."""
import sys
import time

import rclpy
from sensor_msgs.msg import JointState

from peerlib import main


def body(node):
    pub = node.create_publisher(JointState, "/arm/joint_states", 10)
    sent = 0
    matched = 0
    end = time.time() + float(sys.argv[1])
    while time.time() < end:
        m = JointState()
        m.header.stamp = node.get_clock().now().to_msg()
        m.name = ["wrist_joint"]
        m.position = [0.5]
        pub.publish(m)
        sent += 1
        matched = max(matched, pub.get_subscription_count())
        rclpy.spin_once(node, timeout_sec=0.02)
    return {"sent": sent, "matched": matched}


main(body)
