"""One Foxglove client subscribed to every channel of the viz bridge, for the dds_loop
benchmark: subscribes to each channel as it is advertised and reads every message until
interrupted, then prints how many it got.

Usage: viz_subscribe_all.py PORT
"""
import asyncio
import json
import signal
import sys

import websockets


async def run(port, stop):
    got = 0
    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"],
                                  max_size=None) as ws:
        next_id = 0
        while not stop.is_set():
            try:
                msg = await asyncio.wait_for(ws.recv(), 0.5)
            except asyncio.TimeoutError:
                continue
            if isinstance(msg, bytes):
                got += 1
                continue
            m = json.loads(msg)
            if m.get("op") == "advertise":
                subs = []
                for c in m["channels"]:
                    subs.append({"id": next_id, "channelId": c["id"]})
                    next_id += 1
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
    print(json.dumps({"messages": got}))


def main():
    port = sys.argv[1]
    loop = asyncio.new_event_loop()
    stop = asyncio.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(s, stop.set)
    for _ in range(100):
        try:
            loop.run_until_complete(run(port, stop))
            return
        except OSError:
            # The bridge is not listening yet.
            loop.run_until_complete(asyncio.sleep(0.1))
    sys.exit("viz_subscribe_all: no bridge on port " + port)


if __name__ == "__main__":
    main()
