"""rclpy side of tests/tests/trainer_dds.rs: listens to /trainer/progress while q_trainer
trains and checks the layout [episode, return, success_rate, epsilon]."""
import math
import sys

from std_msgs.msg import Float64MultiArray

from peerlib import check, main, spin_until


def body(node):
    got = []
    node.create_subscription(Float64MultiArray, "/trainer/progress", got.append, 100)
    print("ready", flush=True)
    check(spin_until(node, lambda: len(got) >= 3, float(sys.argv[1])), f"only {len(got)} progress messages")
    first, last = got[0], got[-1]
    check(first.layout.dim[0].label == "episode,return,success_rate,epsilon", "layout label")
    check(all(len(m.data) == 4 for m in got), "4 values per message")
    episodes = [m.data[0] for m in got]
    check(episodes == sorted(episodes), "episode numbers go up")
    check(all(0.0 <= m.data[2] <= 1.0 and 0.0 <= m.data[3] <= 1.0 for m in got), "rates in [0, 1]")
    check(all(math.isfinite(m.data[1]) for m in got), "finite returns")
    return {"count": len(got), "last_episode": last.data[0], "last_epsilon": last.data[3]}


main(body)
