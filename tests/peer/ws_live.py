#!/usr/bin/env python3
"""Peer check: a Foxglove WebSocket client watches a flight live.

Usage:
    python3 tests/peer/ws_live.py PORT OUT.json [--topics /vehicle/pose,/monitor]
                                  [--count 20] [--timeout 60]

Connects to ws://127.0.0.1:PORT with the `websockets` package, asking for the subprotocol
`foxglove.websocket.v1`, as the Foxglove app does, and speaks the protocol itself: it reads
the `serverInfo` and `advertise` operations (JSON text frames), subscribes to the channels of
the given topics (`subscribe`, one subscription id per channel), and counts the binary
`MessageData` frames (opcode 0x01, u32 subscription id, u64 log time in ns, payload) per
topic until each has --count messages, or the timeout. JSON payloads (the monitor) are
parsed, and the last one kept.

Writes OUT: {"subprotocol": ..., "server": name, "topics": {topic: count}, "advertised":
[topics], "last": {topic: last JSON message or null}}. Exit 1 with `FAIL: reason` when the
server cannot be reached, does not speak the protocol, does not advertise a topic, or a topic
gets no message.
"""

import asyncio
import json
import struct
import sys
import time

import websockets


async def watch(port, topics, count, timeout):
    uri = f"ws://127.0.0.1:{port}"
    deadline = time.monotonic() + timeout
    while True:
        try:
            ws = await websockets.connect(uri, subprotocols=["foxglove.websocket.v1"], max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.1)
    result = {"subprotocol": ws.subprotocol, "server": None, "topics": {}, "advertised": [], "last": {}}
    channels = {}  # topic -> channel advertisement
    subs = {}  # subscription id -> topic
    counts = {t: 0 for t in topics}
    async with ws:
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
            except asyncio.TimeoutError:
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "serverInfo":
                    result["server"] = op.get("name")
                elif op.get("op") == "advertise":
                    for ch in op["channels"]:
                        channels[ch["topic"]] = ch
                        result["advertised"].append(ch["topic"])
                    want = [
                        {"id": len(subs) + i + 1, "channelId": channels[t]["id"]}
                        for i, t in enumerate(t for t in topics if t in channels and t not in subs.values())
                    ]
                    for w in want:
                        subs[w["id"]] = next(t for t in topics if t in channels and channels[t]["id"] == w["channelId"])
                    if want:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": want}))
                continue
            if frame[0] != 0x01:
                continue
            sub, _log_time = struct.unpack_from("<IQ", frame, 1)
            topic = subs.get(sub)
            if topic is None:
                continue
            counts[topic] += 1
            payload = frame[13:]
            if channels[topic]["encoding"] == "json":
                result["last"][topic] = json.loads(payload)
            if all(c >= count for c in counts.values()):
                break
    result["topics"] = counts
    return result


def main():
    args = [a for a in sys.argv[1:]]
    opts = {"--topics": "/vehicle/pose,/monitor", "--count": "20", "--timeout": "60"}
    pos = []
    i = 0
    while i < len(args):
        if args[i] in opts:
            opts[args[i]] = args[i + 1]
            i += 2
        else:
            pos.append(args[i])
            i += 1
    if len(pos) != 2:
        print(__doc__)
        return 2
    port, out = int(pos[0]), pos[1]
    topics = opts["--topics"].split(",")
    try:
        r = asyncio.run(watch(port, topics, int(opts["--count"]), float(opts["--timeout"])))
    except Exception as e:  # noqa: BLE001
        print(f"FAIL: {type(e).__name__}: {e}")
        return 1
    with open(out, "w") as o:
        json.dump(r, o, indent=1, sort_keys=True)
    if r["subprotocol"] != "foxglove.websocket.v1":
        print(f"FAIL: the server chose subprotocol {r['subprotocol']!r}")
        return 1
    for t in topics:
        if t not in r["advertised"]:
            print(f"FAIL: {t} was not advertised (advertised: {r['advertised']})")
            return 1
        if r["topics"][t] == 0:
            print(f"FAIL: no message on {t}")
            return 1
    print(" ".join(f"{t}: {n}" for t, n in r["topics"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
