"""Small helpers shared by the rclpy peer scripts.

Every script prints one JSON line with what it saw and exits 0 only if all its checks
passed; a failed check exits 1 with the reason on stderr. Floats are always assigned as
Python floats: the PyPI rclpy serialises an int's bits into a float field.
"""
import json
import math
import sys
import time

import rclpy
from rclpy.node import Node


class CheckFailed(Exception):
    pass


def check(cond, what):
    if not cond:
        raise CheckFailed(what)


def close(a, b, tol=1e-9):
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    if isinstance(a, float) and math.isinf(a):
        return a == b
    return abs(a - b) <= tol


def spin_until(node, cond, timeout_s, step=None):
    """Spins `node` until cond() is true or the timeout; calls step() every turn."""
    end = time.time() + timeout_s
    while time.time() < end:
        if step:
            step()
        rclpy.spin_once(node, timeout_sec=0.05)
        if cond():
            return True
    return False


def main(body):
    """Runs body(node) -> dict under rclpy, printing the result as JSON."""
    rclpy.init()
    node = Node("peer_" + str(abs(hash(time.time())) % 100000))
    try:
        result = body(node)
        print(json.dumps(result, default=str))
        code = 0
    except CheckFailed as e:
        print(f"check failed: {e}", file=sys.stderr)
        code = 1
    finally:
        node.destroy_node()
        rclpy.shutdown()
    sys.exit(code)


def main_offline(body, *args):
    """Runs body(*args) -> dict without rclpy (e.g. reading a bag), printing the result as
    JSON; a failed check or an unreadable file is one line on stderr and exit 1."""
    try:
        result = body(*args)
    except Exception as e:
        print(f"check failed: {e}", file=sys.stderr)
        sys.exit(1)
    print(json.dumps(result, default=str))
    sys.exit(0)
