"""Deterministic message contents shared by the bag peer scripts.

Message ``i`` of each topic carries ``i`` in a field (so a checker can tell which message it
is looking at) and every other field is a function of ``i``; floats are always Python floats
(the PyPI rclpy serialises an int's bits into a float field).
"""

import math

SONAR_FOV_RAD = 0.5236
# Topic -> ROS type. TFMessage is published from Rust (tf2_msgs is not on PyPI).
TOPICS = {
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/sonar/range_00": "sensor_msgs/msg/Range",
    "/odom": "nav_msgs/msg/Odometry",
    "/wheel_states": "sensor_msgs/msg/JointState",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/motor_cmd": "std_msgs/msg/Float64MultiArray",
}
BEST_EFFORT = {"/sonar/range_00", "/clock"}


def stamp(i):
    return {"sec": 1000 + i, "nanosec": 1000 * i}


def expected(topic, i):
    """Plain-dict form of message i on topic (nested dicts / lists, like a decoded msg)."""
    if topic == "/cmd_vel":
        return {"linear": {"x": i + 0.5, "y": -1.25, "z": 1e-3 * i},
                "angular": {"x": 0.0, "y": 2.5, "z": -0.75 * i}}
    if topic == "/sonar/range_00":
        rng = math.inf if i % 10 == 9 else 0.25 + 0.5 * i
        return {"header": {"stamp": stamp(i), "frame_id": "sonar_00"},
                "radiation_type": 0, "field_of_view": SONAR_FOV_RAD, "min_range": 0.1,
                "max_range": 5.0 + i, "range": rng, "variance": 0.0025}
    if topic == "/odom":
        yaw = 0.01 * i
        return {"header": {"stamp": stamp(i), "frame_id": "odom"},
                "child_frame_id": "base_link",
                "pose": {"pose": {"position": {"x": 0.1 * i, "y": -0.2 * i, "z": 0.0},
                                  "orientation": {"x": 0.0, "y": 0.0,
                                                  "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}},
                         "covariance": [0.01 * k + i for k in range(36)]},
                "twist": {"twist": {"linear": {"x": 0.5, "y": 0.0, "z": 0.0},
                                    "angular": {"x": 0.0, "y": 0.0, "z": 0.1 * i}},
                          "covariance": [0.001 * k for k in range(36)]}}
    if topic == "/wheel_states":
        return {"header": {"stamp": stamp(i), "frame_id": ""},
                "name": ["left_wheel_joint", "right_wheel_joint"],
                "position": [0.1 * i, -0.1 * i], "velocity": [1.0 + i, 2.0], "effort": []}
    if topic == "/clock":
        return {"clock": stamp(i)}
    if topic == "/motor_cmd":
        return {"layout": {"dim": [{"label": "volts", "size": 2, "stride": 2}], "data_offset": 0},
                "data": [0.01 * i, -0.01 * i if i % 7 else math.nan]}
    if topic == "/tf":
        return {"transforms": [
            {"header": {"stamp": stamp(i), "frame_id": "odom"}, "child_frame_id": "base_link",
             "transform": {"translation": {"x": 0.5 * i, "y": 1.0, "z": 0.0},
                           "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]}
    raise KeyError(topic)


def index_of(topic, msg):
    """Which i a decoded message (attribute access) is."""
    if topic == "/cmd_vel":
        return round(msg.linear.x - 0.5)
    if topic == "/clock":
        return msg.clock.sec - 1000
    if topic == "/motor_cmd":
        return round(msg.data[0] / 0.01)
    if topic == "/tf":
        return msg.transforms[0].header.stamp.sec - 1000
    return msg.header.stamp.sec - 1000


FLOAT32_FIELDS = {"field_of_view", "min_range", "max_range", "range", "variance"}


def compare(path, want, got, errors):
    """Field-by-field comparison of a dict `want` against a decoded message `got`."""
    if isinstance(want, dict):
        for k, v in want.items():
            compare(f"{path}.{k}", v, getattr(got, k), errors)
    elif isinstance(want, list):
        got = list(got)
        if len(got) != len(want):
            errors.append(f"{path}: length {len(got)} != {len(want)}")
            return
        for n, (w, g) in enumerate(zip(want, got)):
            compare(f"{path}[{n}]", w, g, errors)
    elif isinstance(want, float):
        tol = 1e-6 * max(1.0, abs(want)) if path.split(".")[-1] in FLOAT32_FIELDS else 0.0
        if math.isnan(want):
            ok = isinstance(got, float) and math.isnan(got)
        elif math.isinf(want):
            ok = got == want
        else:
            ok = abs(got - want) <= tol
        if not ok:
            errors.append(f"{path}: {got!r} != {want!r}")
    elif got != want:
        errors.append(f"{path}: {got!r} != {want!r}")
