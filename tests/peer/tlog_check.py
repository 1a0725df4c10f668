#!/usr/bin/env python3
"""Peer check: pymavlink reads a .tlog written by `handover inspect --tlog`.

Usage:
    python3 tests/peer/tlog_check.py FILE.tlog OUT.json

Opens the file with `pymavlink.mavutil.mavlink_connection` (MAVLink 2, the ardupilotmega
dialect), reads every message with `recv_match`, and writes OUT: {"frames": {type: count},
"first": t, "last": t} (the tlog's own timestamps, seconds since the Unix epoch). Bad data
(`BAD_DATA`) is an error. Exit 1 with `FAIL: reason` on stdout.
"""

import json
import os
import sys
from collections import Counter

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    path, out = sys.argv[1:]
    m = mavutil.mavlink_connection(path, dialect="ardupilotmega")
    counts = Counter()
    first = last = None
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        kind = msg.get_type()
        if kind == "BAD_DATA":
            print(f"FAIL: bad data in the tlog after {sum(counts.values())} messages: {msg}")
            return 1
        counts[kind] += 1
        t = getattr(msg, "_timestamp", None)
        if t is not None:
            first = t if first is None else first
            last = t
    with open(out, "w") as o:
        json.dump({"frames": counts, "first": first, "last": last}, o, indent=1, sort_keys=True)
    print(f"pymavlink read {sum(counts.values())} messages of {len(counts)} types")
    return 0


if __name__ == "__main__":
    sys.exit(main())
