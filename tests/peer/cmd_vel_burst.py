"""A burst of /cmd_vel from rclpy, as fast as it publishes.

Usage: cmd_vel_burst.py COUNT

Publishes COUNT geometry_msgs/Twist on /cmd_vel (reliable, keep last 10, as
`create_publisher(Twist, "/cmd_vel", 10)` makes it), every seventh with NaN, inf or 1e300
in every field, the others a small valid command; then a zero command. Reports how many it
published and how fast. The test checks the nodes afterwards.
"""
import math
import sys
import time

from geometry_msgs.msg import Twist

from peerlib import check, main, spin_until

BAD = (math.nan, math.inf, -math.inf, 1e300, -1e300)


def body(node):
    count = int(sys.argv[1])
    pub = node.create_publisher(Twist, "/cmd_vel", 10)
    # The burst is for the node set's reader: wait until one has matched.
    check(spin_until(node, lambda: pub.get_subscription_count() > 0, 30.0),
          "no /cmd_vel subscriber matched")
    msgs = []
    for i in range(7):
        t = Twist()
        if i == 6:
            v = BAD[(len(msgs)) % len(BAD)]
            t.linear.x = t.linear.y = t.linear.z = v
            t.angular.x = t.angular.y = t.angular.z = v
        else:
            t.linear.x = 0.05 * (i % 3)
            t.angular.z = 0.1 * (i % 2)
        msgs.append(t)
    start = time.time()
    for i in range(count):
        pub.publish(msgs[i % 7])
    seconds = time.time() - start
    pub.publish(Twist())
    spin_until(node, lambda: False, 1.0)
    return {"published": count, "seconds": seconds, "per_second": count / max(seconds, 1e-9),
            "subscribers": pub.get_subscription_count()}


if __name__ == "__main__":
    main(body)
