#!/usr/bin/env python3
"""Peer check: a pymavlink ground station on `handover demo --forward`'s endpoint.

Usage:
    python3 tests/peer/forward_gcs.py [--autopilot px4|ardupilot] [--timeout SECONDS]

Listens on `udpin:127.0.0.1:0` (any free port, said on stderr as "listening on UDP port N"),
where `handover demo --forward udpout:127.0.0.1:N` sends everything it hears from the vehicle.
Like QGroundControl beside a companion, it:

1. sees the vehicle's heartbeats (system 1, component 1) and its telemetry
   (LOCAL_POSITION_NED, ATTITUDE);
2. waits until the vehicle flies in the companion's mode (PX4 OFFBOARD, ArduPilot GUIDED),
   armed, more than 0.5 m above where it was first seen;
3. commands MAV_CMD_NAV_RETURN_TO_LAUNCH as system 255 and waits for the vehicle's
   COMMAND_ACK (ACCEPTED; one addressed to another system is not its answer), then for the
   heartbeat to show RTL or, for a vehicle already above home, the landing RTL goes on to
   (PX4 AUTO.RTL or AUTO.LAND, ArduPilot mode 6 or 9);
4. reads on until the vehicle is disarmed (RTL lands) or the endpoint falls silent for 3 s
   (the companion's flight ends when the pilot takes over, and its endpoints with it),
   checking that nothing commanded the vehicle out of RTL and its landing meanwhile (the
   companion stands back).

Exit 0 with a one-line JSON summary on stdout; exit 1 with `FAIL: reason` otherwise.
"""

import argparse
import json
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

PX4_OFFBOARD = 6
PX4_RTL = (4, 5)
PX4_LAND = (4, 6)
AP_GUIDED = 4
AP_RTL = 6
AP_LAND = 9


def log(s):
    print(s, file=sys.stderr, flush=True)


def fail(why):
    print("FAIL: " + why, flush=True)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--autopilot", default="px4", choices=["px4", "ardupilot"])
    ap.add_argument("--timeout", type=float, default=90.0)
    a = ap.parse_args()
    px4 = a.autopilot == "px4"
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                      source_component=190, dialect="ardupilotmega")
    log("listening on UDP port %d" % conn.port.getsockname()[1])
    deadline = time.monotonic() + a.timeout
    seen = {"HEARTBEAT": 0, "LOCAL_POSITION_NED": 0, "ATTITUDE": 0}
    first_z = None
    z = None
    armed = False
    mode = None
    phase = "flying"
    sent_at = None
    ack = None
    rtl_seen = False
    modes_after_rtl = set()
    last = time.monotonic()
    while time.monotonic() < deadline:
        m = conn.recv_match(blocking=True, timeout=0.5)
        if m is None:
            if phase == "returning" and time.monotonic() - last > 3.0:
                phase = "done"
                break
            continue
        last = time.monotonic()
        t = m.get_type()
        if t in seen and m.get_srcSystem() == 1:
            seen[t] += 1
        if t == "LOCAL_POSITION_NED":
            z = -m.z
            if first_z is None:
                first_z = z
        elif t == "HEARTBEAT" and m.get_srcSystem() == 1 and m.get_srcComponent() == 1:
            armed = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if px4:
                mode = ((m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF)
                ours = mode[0] == PX4_OFFBOARD
                rtl = mode in (PX4_RTL, PX4_LAND)
            else:
                mode = m.custom_mode
                ours = mode == AP_GUIDED
                rtl = mode in (AP_RTL, AP_LAND)
            if phase == "acked" and rtl:
                rtl_seen = True
                phase = "returning"
                log("the vehicle is in RTL")
            if phase == "returning":
                if not rtl:
                    fail("the vehicle left RTL for mode %s" % (mode,))
                modes_after_rtl.add(str(mode))
                if not armed:
                    phase = "done"
                    break
            if (phase == "flying" and ours and armed and z is not None
                    and first_z is not None and z - first_z > 0.5):
                # Two more heartbeats of flight in the companion's mode, then RTL.
                seen["flying"] = seen.get("flying", 0) + 1
                if seen["flying"] >= 2:
                    conn.mav.command_long_send(
                        1, 1, mavutil.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0,
                        0, 0, 0, 0, 0, 0, 0)
                    sent_at = time.monotonic()
                    phase = "sent"
                    log("RTL sent")
        elif t == "COMMAND_ACK" and phase == "sent":
            if (m.command == mavutil.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
                    and m.target_system == 255):
                ack = m.result
                if ack != mavutil.mavlink.MAV_RESULT_ACCEPTED:
                    fail("RTL refused: result %d" % ack)
                phase = "acked"
                log("RTL accepted")
        if phase == "sent" and time.monotonic() - sent_at > 10:
            fail("no COMMAND_ACK for the RTL within 10 s")
    if seen["HEARTBEAT"] < 3 or seen["LOCAL_POSITION_NED"] < 10:
        fail("too little from the vehicle: %s" % seen)
    if phase != "done":
        fail("ended in phase %s (mode %s, armed %s); seen %s" % (phase, mode, armed, seen))
    print(json.dumps({"heartbeats": seen["HEARTBEAT"],
                      "local_positions": seen["LOCAL_POSITION_NED"],
                      "attitudes": seen["ATTITUDE"], "rtl_ack": ack, "rtl_seen": rtl_seen,
                      "modes_after_rtl": sorted(modes_after_rtl),
                      "disarmed_seen": not armed}), flush=True)


if __name__ == "__main__":
    main()
