"""Golden CDR vectors: the bytes real ROS 2 Jazzy type support produces for fixed samples.

Each sample is built here with the generated Python message classes and serialised with
rclpy.serialization.serialize_message (Fast CDR, through the C type support). tf2_msgs is
not on PyPI, so TFMessage comes from rosbags' Jazzy typestore serialiser instead, and every
other sample is cross-checked against that serialiser too.

The same samples are built in Rust in tests/tests/golden_cdr.rs. Run:
    python tests/peer/golden_cdr.py > tests/golden/cdr_vectors.json
CI runs it live and compares with the committed file.
"""
import json
import math
import sys

from rclpy.serialization import deserialize_message, serialize_message
from builtin_interfaces.msg import Time, Duration
from std_msgs.msg import Header, String, Bool, Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from geometry_msgs.msg import (Vector3, Point, Quaternion, Pose, PoseStamped, PoseWithCovariance,
                               Twist, TwistWithCovariance, Transform, TransformStamped, PointStamped)
from sensor_msgs.msg import Range, JointState
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from rcl_interfaces.msg import Log
from std_srvs.srv import Trigger
from rosbags.typesys import Stores, get_typestore

NAN = float("nan")
INF = float("inf")


def stamp():
    return Time(sec=1700000000, nanosec=123456789)


def header(frame="odom"):
    return Header(stamp=stamp(), frame_id=frame)


def pose():
    return Pose(position=Point(x=1.25, y=-0.75, z=0.5),
                orientation=Quaternion(x=0.0, y=0.0, z=0.247403959254522, w=0.968912421710645))


def twist():
    return Twist(linear=Vector3(x=0.5, y=-0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=-0.25))


def cov(k):
    return [float(i) * k for i in range(36)]


def samples():
    s = {}
    s["time"] = Time(sec=-5, nanosec=999999999)
    s["duration"] = Duration(sec=3, nanosec=7)
    s["header_unicode"] = header("odom_ä_日本")
    s["string_empty"] = String(data="")
    s["string_long"] = String(data="x" * 1000 + "ß")
    s["bool_true"] = Bool(data=True)
    a = Float64MultiArray()
    a.layout.dim = [MultiArrayDimension(label="rows", size=2, stride=6),
                    MultiArrayDimension(label="cols", size=3, stride=3)]
    a.layout.data_offset = 1
    a.data = [NAN, INF, -INF, -0.0, 1e-300, 2.5]
    s["f64array_special"] = a
    s["multi_array_dimension"] = MultiArrayDimension(label="rows", size=2, stride=6)
    s["multi_array_layout"] = MultiArrayLayout(dim=[MultiArrayDimension(label="cols", size=3, stride=3)], data_offset=1)
    s["f64array_empty"] = Float64MultiArray()
    s["f64array_long"] = Float64MultiArray(data=[float(i) * 0.25 for i in range(1000)])
    s["vector3"] = Vector3(x=1.0, y=-2.0, z=3.5)
    s["point"] = Point(x=0.25, y=0.75, z=-1.0)
    s["quaternion_default"] = Quaternion()
    s["pose"] = pose()
    s["pose_stamped"] = PoseStamped(header=header("map"), pose=pose())
    s["pose_with_covariance"] = PoseWithCovariance(pose=pose(), covariance=cov(0.5))
    s["twist"] = twist()
    s["twist_with_covariance"] = TwistWithCovariance(twist=twist(), covariance=cov(-1.0))
    s["transform"] = Transform(translation=Vector3(x=0.1, y=0.2, z=0.3), rotation=pose().orientation)
    s["transform_stamped"] = TransformStamped(header=header("odom"), child_frame_id="base_link",
                                              transform=Transform(translation=Vector3(x=0.1, y=0.2, z=0.3),
                                                                  rotation=pose().orientation))
    s["point_stamped"] = PointStamped(header=header("arm_base"), point=Point(x=0.3, y=0.0, z=0.05))
    for name, value in (("range_inf", INF), ("range_neg_inf", -INF), ("range_nan", NAN), ("range_value", 1.5)):
        s[name] = Range(header=header("sonar_03"), radiation_type=Range.ULTRASOUND, field_of_view=0.2618,
                        min_range=0.1, max_range=5.0, range=value, variance=0.0004)
    s["joint_state"] = JointState(header=header(""),
                                  name=["left_wheel_joint", "right_wheel_joint", "gelenk_ä_日本"],
                                  position=[1.5, -2.25, 0.0], velocity=[3.0, 3.5, NAN], effort=[])
    s["joint_state_empty"] = JointState()
    s["odometry"] = Odometry(header=header("odom"), child_frame_id="base_link",
                             pose=PoseWithCovariance(pose=pose(), covariance=cov(0.5)),
                             twist=TwistWithCovariance(twist=twist(), covariance=cov(0.01)))
    s["path"] = Path(header=header("map"),
                     poses=[PoseStamped(header=header("map"), pose=pose()) for _ in range(3)])
    s["path_empty"] = Path(header=header("map"))
    s["clock"] = Clock(clock=Time(sec=42, nanosec=500000000))
    s["log"] = Log(stamp=Time(sec=1700000000, nanosec=123456789), level=Log.WARN, name="sim",
                   msg="Kollision ✓", file="nodes/sim/src/main.rs", function="run", line=42)
    s["trigger_request"] = Trigger.Request()
    s["trigger_response"] = Trigger.Response(success=True, message="ok ✓")
    return s


def to_plain(msg):
    """A generated message as nested dicts, for the rosbags cross-check."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [to_plain(v) for v in msg]
    return msg


def rosbags_bytes(store, typename, plain):
    cls = store.types[typename]

    def build(cls_name, value):
        cls = store.types[cls_name]
        fields = store.fielddefs[cls_name][1]
        kwargs = {}
        for fname, fdesc in fields:
            # The dummy member of an empty structure is not a Python field; it is 0.
            kwargs[fname] = convert(fdesc, value.get(fname, 0))
        return cls(**kwargs)

    def convert(fdesc, value):
        import numpy as np
        kind, rest = fdesc
        if kind == 2:  # NAME (nested message)
            return build(rest, value)
        if kind == 1:  # BASE
            return value
        if kind in (3, 4):  # ARRAY / SEQUENCE
            elem = rest[0]
            if elem[0] == 1 and elem[1][0] != "string":
                dtype = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int32": np.int32,
                         "uint32": np.uint32, "bool": np.bool_}[elem[1][0]]
                return np.array(value, dtype=dtype)
            return [convert(elem, v) for v in value]
        raise ValueError(fdesc)

    return bytes(store.serialize_cdr(build(typename, plain), typename))


def tf_message_bytes(store):
    plain = {"transforms": [to_plain(samples()["transform_stamped"]),
                            to_plain(TransformStamped(header=header("base_link"), child_frame_id="sonar_00",
                                                      transform=Transform(translation=Vector3(x=0.069, y=0.136, z=0.2),
                                                                          rotation=Quaternion(z=0.7071067811865476,
                                                                                              w=0.7071067811865476))))]}
    return rosbags_bytes(store, "tf2_msgs/msg/TFMessage", plain)


def main():
    store = get_typestore(Stores.ROS2_JAZZY)
    # rosbags' store has no services; register Trigger's two halves from their .srv text.
    from rosbags.typesys import get_types_from_msg
    store.register(get_types_from_msg("uint8 structure_needs_at_least_one_member", "std_srvs/msg/Trigger_Request"))
    store.register(get_types_from_msg("bool success\nstring message", "std_srvs/msg/Trigger_Response"))
    out = {}
    for name, msg in samples().items():
        data = bytes(serialize_message(msg))
        typename = type(msg).__module__.split(".")[0] + "/" + type(msg).__module__.split(".")[1].strip("_") + "/" + type(msg).__name__
        if typename.split("/")[1] == "srv":
            typename = typename.replace("/Request", "_Request").replace("/Response", "_Response")
        # Fast CDR leaves alignment padding uninitialised, ends a payload on a 4-byte
        # boundary or pads a trailing empty sequence, up to 8 bytes in all;
        # rosbags zero-fills padding and writes neither tail. So: the rosbags bytes are the
        # golden vector; rclpy's may differ only where those have (zero) padding, may be up
        # to 8 bytes longer, and each side must decode the other's bytes to this message.
        store_name = typename.replace("/srv/", "/msg/")  # rosbags keeps services as msgs
        cross = rosbags_bytes(store, store_name, to_plain(msg))
        extra = len(data) - len(cross)
        diff = [i for i in range(min(len(data), len(cross))) if data[i] != cross[i]]
        if not 0 <= extra <= 8 or any(cross[i] != 0 for i in diff):
            sys.exit(f"{name}: rclpy and rosbags disagree beyond padding")
        back = deserialize_message(cross, type(msg))
        if repr(back) != repr(deserialize_message(data, type(msg))):
            sys.exit(f"{name}: rclpy decodes the rosbags bytes differently: {back!r}")
        if repr(store.deserialize_cdr(data[:len(cross)], store_name)) != repr(store.deserialize_cdr(cross, store_name)):
            sys.exit(f"{name}: rosbags decodes rclpy's bytes differently")
        out[name] = {"type": typename, "cdr": cross.hex(), "rclpy": data.hex()}
    tf = tf_message_bytes(store).hex()
    out["tf_message"] = {"type": "tf2_msgs/msg/TFMessage", "cdr": tf, "rclpy": tf}
    json.dump(out, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
