"""rclpy side of the runtime interop tests (tests/tests/interop_runtime.rs).

usage: runtime_peer.py MODE [args]
  relay GAIN NS             publish Twist on NS/cmd_vel, expect GAIN x it on NS/cmd_vel_echo
  decode                    decode every runtime_probe sample field by field
  params NODE EXPECT_LABEL  list/get/set parameters of NODE; a refused set keeps the value
  simtime                   publish /clock, expect probe/now to follow it
  remap NODE NS IN OUT      node NODE in NS; Twist on IN comes back on OUT
  leave NODE                wait for NODE in the graph, then for it to leave (test sends SIGINT)
  rosout NODE               a /rosout record from NODE
  rosout_late NODE LIFESPAN_S EXPECT
                            a late joiner on /rosout (rcl's QoS) gets no record of NODE older
                            than LIFESPAN_S, and one containing EXPECT (- for none); a record
                            logged after it joined reaches it
  graph_timing NODE TOPIC READY_FILE
                            touches READY_FILE, then polls the graph every 10 ms until NODE's
                            name and TOPIC are both seen; reports when each appeared and how
                            many graph changes lay between them
  latched TOPIC NEWEST      late joiners (depth 1 and depth 10, reliable, transient local)
                            on TOPIC (std_msgs/String) get NEWEST and nothing else
"""
import math
import sys
import time

import rclpy
from rclpy.qos import qos_profile_sensor_data
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Range, JointState
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String
from rosgraph_msgs.msg import Clock
from rcl_interfaces.msg import Log, Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters

from peerlib import check, close, main, spin_until


def twist(x, z):
    t = Twist()
    t.linear.x = float(x)
    t.angular.z = float(z)
    return t


def relay_roundtrip(node, topic_in, topic_out, expect_gain, timeout=15.0):
    got = []
    node.create_subscription(Twist, topic_out, got.append, 10)
    pub = node.create_publisher(Twist, topic_in, 10)
    sent = twist(0.5, -1.25)
    ok = spin_until(node, lambda: got, timeout, step=lambda: pub.publish(sent))
    check(ok, f"no Twist came back on {topic_out}")
    m = got[-1]
    check(close(m.linear.x, 0.5 * expect_gain) and close(m.angular.z, -1.25 * expect_gain),
          f"echo {m.linear.x}, {m.angular.z} != {expect_gain} x (0.5, -1.25)")
    check(m.linear.y == 0.0 and m.linear.z == 0.0 and m.angular.x == 0.0 and m.angular.y == 0.0,
          "unexpected non-zero components")
    return {"linear_x": m.linear.x, "angular_z": m.angular.z}


def mode_relay(node, gain, ns):
    ns = ns.rstrip("/")
    return relay_roundtrip(node, f"{ns}/cmd_vel", f"{ns}/cmd_vel_echo", float(gain))


def mode_decode(node):
    got = {}
    node.create_subscription(Odometry, "/probe/odom", lambda m: got.setdefault("odom", m), 10)
    node.create_subscription(Range, "/probe/range", lambda m: got.setdefault("range", m), qos_profile_sensor_data)
    node.create_subscription(JointState, "/probe/joint_states", lambda m: got.setdefault("joints", m), 10)
    node.create_subscription(Float64MultiArray, "/probe/array", lambda m: got.setdefault("array", m), 10)
    node.create_subscription(Clock, "/probe/clock", lambda m: got.setdefault("clock", m), 10)
    check(spin_until(node, lambda: len(got) == 5, 20.0), f"only got {sorted(got)}")

    o = got["odom"]
    check(o.header.stamp.sec == 1700000000 and o.header.stamp.nanosec == 123456789, "odom stamp")
    check(o.header.frame_id == "odom" and o.child_frame_id == "base_link", "odom frames")
    p = o.pose.pose
    check((p.position.x, p.position.y, p.position.z) == (1.25, -0.75, 0.0), "odom position")
    check(close(p.orientation.z, math.sin(0.25)) and close(p.orientation.w, math.cos(0.25)), "odom yaw 0.5")
    check(list(o.pose.covariance) == [i * 0.5 for i in range(36)], "odom pose covariance")
    t = o.twist.twist
    check((t.linear.x, t.angular.z) == (0.5, -0.25), "odom twist")
    diag = [o.twist.covariance[i * 7] for i in range(6)]
    check(diag == [0.01, 0.01, 1e6, 1e6, 1e6, 0.02], f"odom twist covariance diagonal {diag}")

    r = got["range"]
    check(r.header.frame_id == "sonar_03" and r.radiation_type == Range.ULTRASOUND, "range header/type")
    check(close(r.field_of_view, 0.2618, 1e-6) and close(r.min_range, 0.1, 1e-6) and r.max_range == 5.0, "range limits")
    check(math.isinf(r.range) and r.range > 0, f"range +inf, got {r.range}")
    check(close(r.variance, 0.0004, 1e-9), "range variance")

    j = got["joints"]
    check(list(j.name) == ["left_wheel_joint", "right_wheel_joint", "gelenk_ä_日本"], f"joint names {list(j.name)}")
    check(list(j.position) == [1.5, -2.25, 0.0], "joint positions")
    check(j.velocity[0] == 3.0 and j.velocity[1] == 3.5 and math.isnan(j.velocity[2]), "joint velocities")
    check(len(j.effort) == 0, "joint effort empty")

    a = got["array"]
    check(len(a.layout.dim) == 1 and a.layout.dim[0].label == "samples", "array layout")
    check(a.layout.dim[0].size == 1005 and a.layout.data_offset == 0, "array size")
    d = list(a.data)
    check(math.isnan(d[0]) and d[1] == math.inf and d[2] == -math.inf, "array NaN/inf")
    check(d[3] == 0.0 and math.copysign(1.0, d[3]) < 0 and d[4] == 1e-300, "array -0.0, denormal-ish")
    check(d[5:] == [i * 0.25 for i in range(1000)], "array long tail")

    c = got["clock"]
    check(c.clock.sec == 42 and c.clock.nanosec == 500000000, "clock")
    # The graph must look like ROS 2's: one type per topic, and no stray /clock reader
    # typed builtin_interfaces/msg/Time (ros2-client's Spinner adds one; we run none).
    topics = dict(node.get_topic_names_and_types())
    check(all(len(types) == 1 for types in topics.values()), f"a topic with several types: {topics}")
    check("/clock" not in topics, f"/clock advertised by a node that does not use it: {topics.get('/clock')}")
    return {"decoded": sorted(got), "topics": sorted(topics)}


def call(node, srv_type, name, request, timeout=15.0):
    client = node.create_client(srv_type, name)
    check(client.wait_for_service(timeout_sec=timeout), f"service {name} not available")
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    check(future.done(), f"no reply from {name}")
    return future.result()


def dbl(name, v):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(v)))


def mode_params(node, target, expect_label):
    names = call(node, ListParameters, f"{target}/list_parameters", ListParameters.Request()).result.names
    for n in ("gain", "rate_hz", "frame_id", "label", "use_sim_time"):
        check(n in names, f"{n} not listed: {list(names)}")
    vals = call(node, GetParameters, f"{target}/get_parameters", GetParameters.Request(names=["gain", "label", "rate_hz"])).values
    check(vals[0].type == ParameterType.PARAMETER_DOUBLE, "gain is a double")
    check(vals[1].type == ParameterType.PARAMETER_STRING and vals[1].string_value == expect_label,
          f"label {vals[1].string_value!r} != {expect_label!r}")
    desc = call(node, DescribeParameters, f"{target}/describe_parameters", DescribeParameters.Request(names=["gain"])).descriptors
    check(desc[0].type == ParameterType.PARAMETER_DOUBLE, "describe gain")
    check("Factor applied to relayed twists" in desc[0].description, f"describe gain: {desc[0].description!r}")
    res = call(node, SetParameters, f"{target}/set_parameters",
               SetParameters.Request(parameters=[dbl("gain", 3.0), dbl("gain", 250.0)])).results
    check(res[0].successful, f"gain 3.0 refused: {res[0].reason}")
    check(not res[1].successful and "gain" in res[1].reason and "100" in res[1].reason,
          f"gain 250 should be refused with a reason naming the limit, got {res[1]}")
    wrong = Parameter(name="gain", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="fast"))
    res2 = call(node, SetParameters, f"{target}/set_parameters", SetParameters.Request(parameters=[wrong])).results
    check(not res2[0].successful, "a string for a double should be refused")
    after = call(node, GetParameters, f"{target}/get_parameters", GetParameters.Request(names=["gain"])).values[0]
    check(after.double_value == 3.0, f"gain after sets {after.double_value} != 3.0")
    # The node reacts to the accepted set: its relay now multiplies by 3.
    echo = relay_roundtrip(node, "/cmd_vel", "/cmd_vel_echo", 3.0)
    return {"names": sorted(names), "gain": after.double_value, "refused": res[1].reason, "echo": echo}


def mode_simtime(node):
    pub = node.create_publisher(Clock, "/clock", 10)
    seen = []
    node.create_subscription(Clock, "/probe/now", lambda m: seen.append(m.clock.sec + m.clock.nanosec * 1e-9), 10)
    k = [0]

    def step():
        c = Clock()
        c.clock.sec = 5000 + k[0]
        c.clock.nanosec = 250000000
        pub.publish(c)
        k[0] += 1
        time.sleep(0.02)

    ok = spin_until(node, lambda: any(s >= 5020.0 for s in seen), 20.0, step=step)
    check(ok, f"probe/now never reached sim time 5020 s (saw {seen[-5:]})")
    sim = [s for s in seen if s >= 5000.0]
    check(all(abs(s - round(s - 0.25) - 0.25) < 1e-6 for s in sim), "probe/now is not on the /clock grid")
    check(all(b >= a for a, b in zip(sim, sim[1:])), "sim time ran backwards")
    return {"last": seen[-1], "count": len(seen)}


def node_present(node, name, ns):
    return (name, ns) in node.get_node_names_and_namespaces()


def mode_remap(node, target, ns, topic_in, topic_out):
    check(spin_until(node, lambda: node_present(node, target, ns), 15.0),
          f"{ns}/{target} not in graph: {node.get_node_names_and_namespaces()}")
    echo = relay_roundtrip(node, topic_in, topic_out, 1.0)
    got = []
    node.create_subscription(Odometry, f"{ns.rstrip('/')}/probe/odom", got.append, 10)
    check(spin_until(node, lambda: got, 10.0), "probe/odom not under the namespace")
    topics = dict(node.get_topic_names_and_types())
    check(f"{ns}/cmd_vel_echo" in topics, f"{ns}/cmd_vel_echo not in {sorted(topics)}")
    return {"echo": echo, "topics": sorted(t for t in topics if t.startswith(ns))}


def mode_leave(node, target):
    check(spin_until(node, lambda: node_present(node, target, "/"), 15.0), f"{target} never appeared")
    print("present", flush=True)
    t0 = time.time()
    check(spin_until(node, lambda: not node_present(node, target, "/"), 20.0), f"{target} did not leave the graph")
    return {"left_after_s": round(time.time() - t0, 2)}


def mode_rosout(node, target):
    """A parameter set makes the node log "parameters updated"; that record must reach
    /rosout with the node's name and INFO level. (Volatile subscription: it matches a
    volatile or a transient-local /rosout publisher.)"""
    got = []
    node.create_subscription(Log, "/rosout", lambda m: got.append(m) if m.name == target else None, 100)
    call(node, SetParameters, f"/{target}/set_parameters", SetParameters.Request(parameters=[dbl("gain", 2.0)]))
    check(spin_until(node, lambda: any("parameters updated" in m.msg for m in got), 15.0),
          f"no 'parameters updated' record from {target} on /rosout: {[m.msg for m in got]}")
    rec = next(m for m in got if "parameters updated" in m.msg)
    check(rec.level == Log.INFO, f"level {rec.level}")
    return {"msg": rec.msg, "level": rec.level}


def mode_rosout_late(node, target, lifespan_s, expect):
    """A late joiner with rcl's /rosout QoS (reliable, transient local, keep last 1000; what
    `ros2 topic echo /rosout` matches) takes what the writer still offers, then asks the node
    for a fresh record."""
    lifespan_s = float(lifespan_s)
    got = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def on_log(m):
        if m.name == target:
            got.append((time.time() - (m.stamp.sec + m.stamp.nanosec * 1e-9), m.msg))

    node.create_subscription(Log, "/rosout", on_log, qos)
    spin_until(node, lambda: False, 3.0)
    offered = list(got)
    too_old = [(round(age, 2), msg) for age, msg in offered if age > lifespan_s]
    check(not too_old, f"late joiner got records older than {lifespan_s} s: {too_old}")
    if expect != "-":
        check(any(expect in msg for _, msg in offered), f"no record with {expect!r} offered: {offered}")
    call(node, SetParameters, f"/{target}/set_parameters", SetParameters.Request(parameters=[dbl("gain", 2.0)]))
    check(spin_until(node, lambda: any("parameters updated" in msg for _, msg in got), 15.0),
          f"the record logged after joining did not arrive: {got}")
    return {"offered": [msg for _, msg in offered], "max_age_s": max((a for a, _ in offered), default=0.0)}


def mode_graph_timing(node, target, topic, ready_file):
    """What `ros2 node list` and `ros2 topic list` see of a node that starts after us. The
    name comes from the node's ros_discovery_info sample, the topic from DDS discovery; in
    rclpy both show within one graph change of each other."""
    open(ready_file, "w").close()
    t0 = time.time()
    seen = {}
    changes = 0
    last = None
    while time.time() - t0 < 30.0 and len(seen) < 2:
        rclpy.spin_once(node, timeout_sec=0.01)
        names = node.get_node_names_and_namespaces()
        topics = [t for t, _ in node.get_topic_names_and_types()]
        snapshot = (sorted(names), sorted(topics))
        if snapshot != last:
            last = snapshot
            changes += 1
        now = time.time() - t0
        if (target, "/") in names and "name" not in seen:
            seen["name"] = (now, changes)
        if topic in topics and "topic" not in seen:
            seen["topic"] = (now, changes)
    check(len(seen) == 2, f"saw only {sorted(seen)} of {target} within 30 s")
    return {"name_s": round(seen["name"][0], 3), "topic_s": round(seen["topic"][0], 3),
            "name_change": seen["name"][1], "topic_change": seen["topic"][1],
            "name_after_topic_s": round(seen["name"][0] - seen["topic"][0], 3)}


def mode_latched(node, topic, newest):
    """Joins after the publisher has published several values on a keep-last-1 latched
    topic: as with an rclcpp publisher, each late joiner gets one sample, the newest. The
    depth-10 reader (what `ros2 topic echo` uses) shows what the writer keeps; the depth-1
    reader is the one the issue names."""
    got = {1: [], 10: []}
    for depth in got:
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(String, topic, lambda m, d=depth: got[d].append(m.data), qos)
    check(spin_until(node, lambda: got[1] and got[10], 15.0), f"no latched sample on {topic}: {got}")
    # Anything older would arrive with the first one (it is in the same repair reply); give
    # stragglers 2 s.
    spin_until(node, lambda: False, 2.0)
    for depth, values in got.items():
        check(values == [newest], f"depth-{depth} late joiner on {topic} got {values}, expected [{newest!r}]")
    return {"depth1": got[1], "depth10": got[10]}


if __name__ == "__main__":
    mode, args = sys.argv[1], sys.argv[2:]
    fn = {"relay": mode_relay, "decode": mode_decode, "params": mode_params, "simtime": mode_simtime,
          "remap": mode_remap, "leave": mode_leave, "rosout": mode_rosout,
          "latched": mode_latched, "rosout_late": mode_rosout_late,
          "graph_timing": mode_graph_timing}[mode]
    main(lambda node: fn(node, *args))
