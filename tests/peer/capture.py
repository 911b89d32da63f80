"""Captures the UDP packets of every interface of this network namespace with a raw
AF_PACKET socket (needs CAP_NET_RAW; no tcpdump needed) for --seconds, and writes to --out
one JSON object: how many UDP packets and payload bytes it saw, and in how many payloads
each --needle (text) occurs. Prints "capturing" on stderr once the socket is open.
"""
import argparse
import json
import socket
import sys
import time

ETH_P_ALL = 0x0003
ETH_P_IP = 0x0800


def udp_payload(frame):
    """The UDP payload of an Ethernet frame carrying IPv4 (lo has a zero Ethernet header
    too), or None."""
    if len(frame) < 14 + 20 or int.from_bytes(frame[12:14], "big") != ETH_P_IP:
        return None
    ip = frame[14:]
    ihl = (ip[0] & 0x0F) * 4
    if ip[9] != 17 or len(ip) < ihl + 8:
        return None
    return ip[ihl + 8:]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--needle", action="append", default=[])
    a = ap.parse_args()
    needles = [n.encode() for n in a.needle]
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    s.settimeout(0.2)
    print("capturing", file=sys.stderr, flush=True)
    packets = 0
    payload_bytes = 0
    hits = {n.decode(): 0 for n in needles}
    end = time.time() + a.seconds
    while time.time() < end:
        try:
            frame = s.recv(70000)
        except socket.timeout:
            continue
        payload = udp_payload(frame)
        if payload is None:
            continue
        packets += 1
        payload_bytes += len(payload)
        for n in needles:
            if n in payload:
                hits[n.decode()] += 1
    with open(a.out, "w") as f:
        json.dump({"udp_packets": packets, "udp_bytes": payload_bytes, "hits": hits}, f)


if __name__ == "__main__":
    main()
