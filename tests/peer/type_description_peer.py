"""rclpy side of tests/tests/type_hash.rs: asks a node's `~/get_type_description`
(type_description_interfaces/srv/GetTypeDescription, REP 2011) for the types it uses,
keyed by the hash rosidl generated for each (the venv's share/<pkg>/msg/<Type>.json), and
checks the description field for field against that file.

usage: type_description_peer.py NODE_FQN UNUSED_TYPE [--no-sources] TYPE...
  e.g. /runtime_probe std_msgs/msg/Bool geometry_msgs/msg/Twist
"""
import json
import os
import sys

from type_description_interfaces.srv import GetTypeDescription

from peerlib import check, main, spin_until

TIMEOUT_S = 30.0


def generated(type_name):
    pkg, kind, name = type_name.split("/")
    with open(os.path.join(sys.prefix, "share", pkg, kind, f"{name}.json")) as f:
        return json.load(f)


def hash_of(type_name):
    return next(h["hash_string"] for h in generated(type_name)["type_hashes"]
                if h["type_name"] == type_name)


def wire_to_json(individual):
    """An IndividualTypeDescription message as the generated JSON writes it."""
    return {"type_name": individual.type_name,
            "fields": [{"name": f.name,
                        "type": {"type_id": f.type.type_id, "capacity": f.type.capacity,
                                 "string_capacity": f.type.string_capacity,
                                 "nested_type_name": f.type.nested_type_name},
                        "default_value": f.default_value} for f in individual.fields]}


def body(node):
    target, unused, rest = sys.argv[1], sys.argv[2], sys.argv[3:]
    sources = "--no-sources" not in rest
    types = [t for t in rest if t != "--no-sources"]
    client = node.create_client(GetTypeDescription, f"{target}/get_type_description")
    check(client.wait_for_service(timeout_sec=TIMEOUT_S), f"{target}/get_type_description not offered")

    def ask(type_name, type_hash):
        req = GetTypeDescription.Request(type_name=type_name, type_hash=type_hash,
                                         include_type_sources=sources)
        future = client.call_async(req)
        check(spin_until(node, future.done, TIMEOUT_S), f"no answer for {type_name}")
        return future.result()

    out = {}
    for t in types:
        r = ask(t, hash_of(t))
        check(r.successful, f"{t}: {r.failure_reason}")
        want = generated(t)["type_description_msg"]
        got = r.type_description
        check(wire_to_json(got.type_description) == want["type_description"],
              f"{t}: description {wire_to_json(got.type_description)}")
        check([wire_to_json(x) for x in got.referenced_type_descriptions]
              == want["referenced_type_descriptions"], f"{t}: referenced descriptions")
        names = [s.type_name for s in r.type_sources]
        if sources:
            check(names[0] == t and sorted(names[1:]) == [x["type_name"] for x in want["referenced_type_descriptions"]],
                  f"{t}: sources {names}")
            check(all(s.encoding == "msg" and s.raw_file_contents for s in r.type_sources), f"{t}: source text")
        out[t] = {"fields": len(got.type_description.fields),
                  "referenced": len(got.referenced_type_descriptions), "sources": len(names)}
    r = ask(unused, hash_of(unused))
    check(not r.successful and r.failure_reason, f"{unused} is not used, yet: {r.successful}")
    out["unused"] = r.failure_reason
    # What rclpy's graph shows for our endpoints (rustdds sends no USER_DATA: README).
    pubs = node.get_publishers_info_by_topic("/cmd_vel_echo")
    out["endpoint_type_hash"] = str(pubs[0].topic_type_hash) if pubs else None
    return out


if __name__ == "__main__":
    if len(sys.argv) < 4:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(body)
