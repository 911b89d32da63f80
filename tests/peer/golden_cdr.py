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
from std_msgs.msg import Header, String, Bool, ColorRGBA, Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from geometry_msgs.msg import (Vector3, Point, Quaternion, Pose, PoseStamped, PoseWithCovariance,
                               Twist, TwistStamped, TwistWithCovariance, Transform, TransformStamped, PointStamped)
from sensor_msgs.msg import Range, JointState, CompressedImage
from nav_msgs.msg import Odometry, Path, OccupancyGrid, MapMetaData
from visualization_msgs.msg import Marker, MarkerArray, MeshFile, UVCoordinate
from rosgraph_msgs.msg import Clock
from rcl_interfaces.msg import Log
from std_srvs.srv import Trigger
from type_description_interfaces.msg import (Field, FieldType, IndividualTypeDescription, KeyValue,
                                             TypeDescription, TypeSource)
from type_description_interfaces.srv import GetTypeDescription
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
    s["twist_stamped"] = TwistStamped(header=header("base_link"), twist=twist())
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
    s["color_rgba"] = ColorRGBA(r=1.0, g=0.5, b=0.25, a=0.75)
    info = MapMetaData(map_load_time=stamp(), resolution=0.5, width=3, height=2,
                       origin=Pose(position=Point(x=-0.75, y=-0.5, z=0.0)))
    s["map_meta_data"] = info
    s["occupancy_grid"] = OccupancyGrid(header=header("map"), info=info, data=[0, 100, -1, 0, 0, 100])
    s["occupancy_grid_empty"] = OccupancyGrid()
    s["compressed_image"] = CompressedImage(header=header("camera"), format="png", data=[0, 1, 254, 255])
    s["uv_coordinate"] = UVCoordinate(u=0.25, v=0.75)
    s["mesh_file"] = MeshFile(filename="robot.stl", data=[7, 8, 9])
    s["marker"] = marker()
    s["marker_empty"] = Marker()
    s["marker_array"] = MarkerArray(markers=[marker(), Marker(header=header("map"), ns="plan", id=1,
                                                              type=Marker.DELETEALL, action=Marker.DELETEALL)])
    # ~/get_type_description (REP 2011): Twist's description, as the service sends it.
    nested = FieldType(type_id=1, capacity=0, string_capacity=0, nested_type_name="geometry_msgs/msg/Vector3")
    s["field_type"] = FieldType(type_id=59, capacity=36, string_capacity=0, nested_type_name="")
    s["field"] = Field(name="linear", type=nested, default_value="")
    twist_td = IndividualTypeDescription(type_name="geometry_msgs/msg/Twist",
                                         fields=[Field(name="linear", type=nested, default_value=""),
                                                 Field(name="angular", type=nested, default_value="")])
    vector3_td = IndividualTypeDescription(
        type_name="geometry_msgs/msg/Vector3",
        fields=[Field(name=n, type=FieldType(type_id=11), default_value="0.0") for n in ("x", "y", "z")])
    s["individual_type_description"] = twist_td
    s["type_description"] = TypeDescription(type_description=twist_td, referenced_type_descriptions=[vector3_td])
    s["type_source"] = TypeSource(type_name="geometry_msgs/msg/Twist", encoding="msg",
                                  raw_file_contents="geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n")
    s["key_value"] = KeyValue(key="k", value="v ✓")
    s["get_type_description_request"] = GetTypeDescription.Request(
        type_name="geometry_msgs/msg/Twist", type_hash="RIHS01_00", include_type_sources=True)
    s["get_type_description_response"] = GetTypeDescription.Response(
        successful=True, failure_reason="", type_description=s["type_description"],
        type_sources=[s["type_source"]], extra_information=[s["key_value"]])
    return s


def marker():
    return Marker(header=header("sonar_03"), ns="sonar", id=3, type=Marker.TRIANGLE_LIST, action=Marker.ADD,
                  pose=pose(), scale=Vector3(x=1.0, y=1.0, z=1.0), color=ColorRGBA(r=0.0, g=0.5, b=1.0, a=0.5),
                  lifetime=Duration(sec=0, nanosec=500000000), frame_locked=True,
                  points=[Point(x=0.0, y=0.0, z=0.0), Point(x=1.5, y=0.2, z=0.0), Point(x=1.5, y=-0.2, z=0.0)],
                  colors=[ColorRGBA(r=1.0, g=0.0, b=0.0, a=1.0)], texture_resource="",
                  texture=CompressedImage(header=header(""), format="", data=[]),
                  uv_coordinates=[UVCoordinate(u=0.5, v=0.5)], text="ß", mesh_resource="",
                  mesh_file=MeshFile(filename="", data=[]), mesh_use_embedded_materials=False)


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
                dtype = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int8": np.int8,
                         "int32": np.int32,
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
    store.register(get_types_from_msg("string type_name\nstring type_hash\nbool include_type_sources",
                                      "type_description_interfaces/msg/GetTypeDescription_Request"))
    store.register(get_types_from_msg(
        "bool successful\nstring failure_reason\ntype_description_interfaces/TypeDescription type_description\n"
        "type_description_interfaces/TypeSource[] type_sources\ntype_description_interfaces/KeyValue[] extra_information",
        "type_description_interfaces/msg/GetTypeDescription_Response"))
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
