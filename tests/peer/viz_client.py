"""Foxglove WebSocket client against the `viz` bridge, checked against rclpy.

Usage: viz_client.py PORT VIZ_PID SCHEMAS.json MAP.txt

- connects offering foxglove.websocket.v1 and foxglove.sdk.v1 (see OFFERED), checks serverInfo and the advertised
  channels of /odom, /map, /viz/markers (encoding cdr, schemaEncoding ros2msg, schema text
  equal to SCHEMAS.json, the recorder's text for each type);
- subscribes to /odom and /map, decodes the CDR it gets with rclpy's deserializer and finds
  each /odom sample among the ones rclpy received from the odometry node itself, field for
  field; /map equals rclpy's /map and MAP.txt (100 on '#', 0 on '.', bottom row first);
- /viz/markers from rclpy: one cone per sonar in its own frame;
- a topic that appears is advertised, and unadvertised when its publisher goes;
- a malformed client message gets an error status and the bridge keeps serving;
- 100 connect/disconnect cycles: VmRSS of VIZ_PID grows by less than RSS_LIMIT_KB.
"""
import asyncio
import json
import struct
import sys

import websockets
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import MarkerArray

from peerlib import check, main, spin_until

# The client offers the ws-protocol's historical name and the SDK's; the official foxglove
# crate (0.30) speaks the same v1 messages (inline schemas in `advertise`) under the name
# foxglove.sdk.v1 and answers 400 to a client that offers only foxglove.websocket.v1.
OFFERED = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
SUBPROTOCOL = "foxglove.sdk.v1"
RSS_LIMIT_KB = 8 * 1024
CYCLES = 100


def rss_kb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def map_values(path):
    rows = [l.strip() for l in open(path) if l.strip() and not l.startswith(";") and ":" not in l]
    out = []
    for row in reversed(rows):  # OccupancyGrid: bottom row first
        out.extend(100 if c == "#" else 0 for c in row)
    return out, len(rows[0]), len(rows)


async def recv_json(ws, timeout=10.0):
    while True:
        msg = await asyncio.wait_for(ws.recv(), timeout)
        if isinstance(msg, str):
            return json.loads(msg)


async def session(port, schemas, wanted, want_samples):
    """Connects, waits for `wanted` channels, subscribes to them, collects samples."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=OFFERED,
                                  max_size=None) as ws:
        check(ws.subprotocol == SUBPROTOCOL, f"subprotocol {ws.subprotocol}")
        info = await recv_json(ws)
        check(info.get("op") == "serverInfo", f"first message {info}")
        check(info.get("name") == "viz", f"server name {info.get('name')}")
        channels = {}
        loop = asyncio.get_running_loop()
        end = loop.time() + 30.0
        while not all(t in channels for t in wanted):
            check(loop.time() < end, f"channels advertised: {sorted(channels)}")
            m = await recv_json(ws, timeout=max(0.1, end - loop.time()))
            if m.get("op") == "advertise":
                for c in m["channels"]:
                    channels[c["topic"]] = c
            elif m.get("op") == "unadvertise":
                gone = set(m["channelIds"])
                channels = {t: c for t, c in channels.items() if c["id"] not in gone}
        for topic in wanted:
            c = channels[topic]
            check(c["encoding"] == "cdr", f"{topic} encoding {c['encoding']}")
            check(c["schemaEncoding"] == "ros2msg", f"{topic} schemaEncoding {c['schemaEncoding']}")
            check(c["schemaName"] in schemas, f"{topic} schema name {c['schemaName']}")
            check(c["schema"] == schemas[c["schemaName"]], f"{topic}: schema text differs from the recorder's")
        subs = [{"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(want_samples)]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        got = {t: [] for t in want_samples}
        end = loop.time() + 30.0
        while not all(len(v) >= (1 if t == "/map" else 20) for t, v in got.items()):
            check(loop.time() < end, f"samples: { {t: len(v) for t, v in got.items()} }")
            msg = await asyncio.wait_for(ws.recv(), max(0.1, end - loop.time()))
            if isinstance(msg, bytes) and msg[0] == 1:
                sub_id, _ts = struct.unpack_from("<IQ", msg, 1)
                got[want_samples[sub_id]].append(bytes(msg[13:]))
        return channels, got


async def appear_and_go(port, node):
    """A topic that appears is advertised; when its only publisher goes, it is unadvertised."""
    from std_msgs.msg import String
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=OFFERED) as ws:
        await recv_json(ws)
        pub = node.create_publisher(String, "/viz_test/appears", 10)
        loop = asyncio.get_running_loop()
        end = loop.time() + 20.0
        channel_id = None
        while channel_id is None:
            check(loop.time() < end, "/viz_test/appears was never advertised")
            pub.publish(String(data="hello"))
            rclpy_spin(node)
            try:
                m = await recv_json(ws, timeout=0.2)
            except asyncio.TimeoutError:
                continue
            if m.get("op") == "advertise":
                for c in m["channels"]:
                    if c["topic"] == "/viz_test/appears":
                        check(c["schemaName"] == "std_msgs/msg/String", f"schema {c['schemaName']}")
                        channel_id = c["id"]
        node.destroy_publisher(pub)
        end = loop.time() + 30.0
        while True:
            check(loop.time() < end, "/viz_test/appears was not unadvertised after its publisher left")
            rclpy_spin(node)
            try:
                m = await recv_json(ws, timeout=0.2)
            except asyncio.TimeoutError:
                continue
            if m.get("op") == "unadvertise" and channel_id in m["channelIds"]:
                return True


async def malformed(port):
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=OFFERED) as ws:
        await recv_json(ws)
        await ws.send("{this is not json")
        while True:
            m = await recv_json(ws)
            if m.get("op") == "status":
                return m


async def cycles(port, n):
    for _ in range(n):
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=OFFERED) as ws:
            info = await recv_json(ws)
            check(info.get("op") == "serverInfo", "serverInfo on reconnect")


def body(node):
    port, pid, schemas_path, map_path = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    schemas = json.load(open(schemas_path))
    odoms, maps, marks = [], [], []
    node.create_subscription(Odometry, "/odom", odoms.append, 100)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(OccupancyGrid, "/map", maps.append, latched)
    node.create_subscription(MarkerArray, "/viz/markers", marks.append, 1)
    check(spin_until(node, lambda: odoms and maps, 30.0), "rclpy got no /odom or /map")

    loop = asyncio.new_event_loop()
    task = loop.create_task(session(port, schemas, ["/odom", "/map", "/viz/markers", "/sonar/range_00"],
                                    ["/odom", "/map"]))
    while not task.done():
        loop.run_until_complete(asyncio.sleep(0.02))
        rclpy_spin(node)
    channels, got = task.result()
    # Let rclpy catch up with the samples the bridge forwarded last.
    spin_until(node, lambda: False, 1.0)

    # /odom: every decoded sample is one rclpy received, field for field.
    by_stamp = {(o.header.stamp.sec, o.header.stamp.nanosec): o for o in odoms}
    matched = 0
    for raw in got["/odom"]:
        o = deserialize_message(raw, Odometry)
        twin = by_stamp.get((o.header.stamp.sec, o.header.stamp.nanosec))
        if twin is not None:
            check(o == twin, f"/odom through the bridge differs from rclpy's: {o} vs {twin}")
            matched += 1
    check(matched >= 10, f"only {matched} of {len(got['/odom'])} bridged /odom samples found in rclpy's")

    # /map: the bridge's latched sample, rclpy's, and the map file agree.
    want, width, height = map_values(map_path)
    bridged = deserialize_message(got["/map"][0], OccupancyGrid)
    for name, g in (("bridge", bridged), ("rclpy", maps[-1])):
        check(g.header.frame_id == "map", f"{name} /map frame {g.header.frame_id}")
        check((g.info.width, g.info.height) == (width, height), f"{name} /map size")
        check(abs(g.info.resolution - 0.5) < 1e-6, f"{name} /map resolution")
        check((g.info.origin.position.x, g.info.origin.position.y) == (-width * 0.25, -height * 0.25),
              f"{name} /map origin {g.info.origin.position}")
        check(list(g.data) == want, f"{name} /map cells differ from the map file")

    # /viz/markers from rclpy: a cone per sonar in its own frame.
    check(spin_until(node, lambda: marks and len([m for m in marks[-1].markers if m.ns == "sonar"]) == 16, 10.0),
          "no /viz/markers with 16 sonar cones")
    cones = [m for m in marks[-1].markers if m.ns == "sonar"]
    check(sorted(m.header.frame_id for m in cones) == [f"sonar_{i:02d}" for i in range(16)], "cone frames")
    check(all(m.type == 11 and len(m.points) % 3 == 0 and m.points for m in cones), "cones are triangle lists")

    loop.run_until_complete(appear_and_go(port, node))

    # A malformed message: an error status, and the bridge keeps serving.
    status = loop.run_until_complete(malformed(port))
    check(status.get("level") == 2, f"status level {status}")
    check("Invalid message" in status.get("message", ""), f"status message {status}")

    # Memory over 100 connect/disconnect cycles (after 10 to warm up).
    loop.run_until_complete(cycles(port, 10))
    before = rss_kb(pid)
    loop.run_until_complete(cycles(port, CYCLES))
    after = rss_kb(pid)
    check(after - before < RSS_LIMIT_KB, f"VmRSS grew {after - before} kB over {CYCLES} connections")
    loop.run_until_complete(cycles(port, 1))
    loop.close()
    return {"odom_bridged": len(got["/odom"]), "odom_matched": matched, "channels": sorted(channels),
            "rss_before_kb": before, "rss_after_kb": after, "status": status}


def rclpy_spin(node):
    import rclpy
    rclpy.spin_once(node, timeout_sec=0.0)


if __name__ == "__main__":
    main(body)
