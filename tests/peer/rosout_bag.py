"""Reads /rosout from a bag with rosbags, as a user would, and decodes every record.

usage: rosout_bag.py BAG_DIR NODE TEXT
Exits 1 unless the bag's /rosout connection is rcl_interfaces/msg/Log with a schema rosbags
accepts, every record decodes, and one record of NODE contains TEXT. Prints a JSON report.
"""
import json
import sys

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg


def main():
    bag, node, text = sys.argv[1:4]
    errors = []
    records = []
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/rosout"]
        if not conns:
            print(json.dumps({"errors": ["no /rosout connection"]}))
            return 1
        store = get_typestore(Stores.EMPTY)
        for c in conns:
            if c.msgtype != "rcl_interfaces/msg/Log":
                errors.append(f"/rosout type {c.msgtype}")
            # The bag's own schema text, not rosbags' built-in store: what any reader gets.
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for c, _t, raw in reader.messages(connections=conns):
            m = store.deserialize_cdr(raw, c.msgtype)
            records.append({"name": m.name, "level": m.level, "msg": m.msg, "sec": m.stamp.sec})
    if not any(r["name"] == node and text in r["msg"] for r in records):
        errors.append(f"no record of {node} with {text!r}")
    print(json.dumps({"records": len(records), "names": sorted({r["name"] for r in records}),
                      "errors": errors}))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
