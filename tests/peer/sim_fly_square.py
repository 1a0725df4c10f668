#!/usr/bin/env python3
"""Peer check: a pymavlink client flies a 2 m square against `handover sim`.

Usage:
    python3 tests/peer/sim_fly_square.py --autopilot px4|ardupilot --port PORT [--speed K]
                                         [--system-id N]

The simulator sends MAVLink 2 over UDP to 127.0.0.1:PORT and answers whoever talks back, so
this script listens there (`udpin:127.0.0.1:PORT`). It uses pymavlink alone, the way a
third-party companion would:

PX4: waits for a heartbeat and for HOME_POSITION (streamed unasked once the estimate is
valid) and a LOCAL_POSITION_NED after it, pre-streams
SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED, position only) at 20 Hz for 1.5 s,
switches to OFFBOARD (DO_SET_MODE main mode 6), arms, climbs to 2 m above the ground
position it started from, flies the square, comes back, switches to AUTO.LAND and waits for
EXTENDED_SYS_STATE to say ON_GROUND (then for the automatic disarm, disarming itself if it
does not come).

ArduPilot (copter): requests its streams with MAV_CMD_SET_MESSAGE_INTERVAL (LOCAL_POSITION_NED
50 Hz, ATTITUDE 10 Hz, EXTENDED_SYS_STATE 5 Hz, HOME_POSITION 1 Hz, GLOBAL_POSITION_INT 5 Hz,
SYS_STATUS 1 Hz; only LOCAL_POSITION_NED must be ACCEPTED, and if HOME_POSITION is not, it is
polled with MAV_CMD_REQUEST_MESSAGE), waits for HOME_POSITION and a LOCAL_POSITION_NED
(about 20 s of sim time), switches to GUIDED (mode 4), arms, takes off with
MAV_CMD_NAV_TAKEOFF to 2 m, then streams the same setpoints (1.5 s at the hover point first),
flies the square, comes back, switches to LAND (mode 9) and waits for the disarm.

The square, relative to the start position S, at 2 m above it: (+2, 0), (+2, +2), (0, +2),
(0, 0) (north, east), holding 1 s at each corner; the last corner is the point above S.

Checks on the LOCAL_POSITION_NED telemetry: the highest point is 2 +/- 0.3 m above S; each
corner was passed within 0.3 m (3-D); the vehicle ends within 0.5 m of S horizontally and
within 0.3 m of its height; it is disarmed at the end. Exit 0 with a one-line summary on
stdout; exit 1 with `FAIL: reason` on stdout otherwise (progress goes to stderr). Whatever
happens, an armed vehicle is landed and disarmed before the script exits.

Time: --speed K says how much faster than real time the sim runs. Every wait is a span of
sim time, measured with the time_boot_ms of the telemetry (ATTITUDE, LOCAL_POSITION_NED,
GLOBAL_POSITION_INT; before any arrives, real time x K), and guarded by a real-time limit of
3 x that span / K + 2 s in case the sim falls behind; a vehicle silent for 3 s + 2 heartbeat
periods of real time is taken as gone. The first heartbeat may take up to 20 s of real time
(the sim may still be starting). The setpoint stream is paced at 20 Hz of sim time (20 K
messages a second of real time).

The `Link` class is shared with sim_refusals.py.
"""

import argparse
import math
import os
import struct
import sys
import time

os.environ.setdefault("MAVLINK20", "1")  # speak MAVLink 2 from the first packet

from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink

# PX4 custom_mode: main mode in bits 16-23, sub mode in bits 24-31.
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
            7: "STABILIZED", 8: "RATTITUDE"}
PX4_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                8: "FOLLOW_TARGET", 9: "PRECLAND"}
PX4_OFFBOARD = (6, 0)
PX4_LOITER = (4, 3)
PX4_LAND = (4, 6)
PX4_POSCTL = (3, 0)
AP_MODES = {0: "STABILIZE", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
            9: "LAND", 16: "POSHOLD"}
AP_GUIDED = 4
AP_LAND = 9

# Position only: ignore velocity, acceleration, yaw and yaw rate.
POSITION_ONLY = (mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
                 | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
                 | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
                 | mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
                 | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
assert POSITION_ONLY == 3576

SETPOINT_PERIOD = 0.05  # s of sim time (20 Hz)
TIME_MESSAGES = ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")
INT_PARAM_TYPES = {
    mav.MAV_PARAM_TYPE_UINT8: "<B", mav.MAV_PARAM_TYPE_INT8: "<b",
    mav.MAV_PARAM_TYPE_UINT16: "<H", mav.MAV_PARAM_TYPE_INT16: "<h",
    mav.MAV_PARAM_TYPE_UINT32: "<I", mav.MAV_PARAM_TYPE_INT32: "<i",
}
FORCE_DISARM = 21196.0
SILENCE_S = 3.0  # s of real time (plus two heartbeat periods) without a message: it is gone


class Fail(Exception):
    """A check failed or the sim did not behave; the message is the reason."""


def log(text):
    print(text, file=sys.stderr, flush=True)


def px4_mode(custom_mode):
    """(main, sub) of a PX4 custom_mode."""
    return ((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


def px4_mode_name(mode):
    main, sub = mode
    name = PX4_MAIN.get(main, "main %d" % main)
    if main == 4:
        name += "." + PX4_AUTO_SUB.get(sub, "sub %d" % sub)
    elif sub:
        name += ".%d" % sub
    return name


def cmd_name(command):
    entry = mav.enums["MAV_CMD"].get(command)
    return entry.name if entry else "command %d" % command


def result_name(result):
    entry = mav.enums["MAV_RESULT"].get(result)
    return entry.name if entry else "result %d" % result


def decode_param(value, param_type):
    """A PARAM_VALUE's value. Integer parameters may come cast to float (ArduPilot) or with
    their bytes copied into the float (PX4); a non-integral float means the latter."""
    fmt = INT_PARAM_TYPES.get(param_type)
    if fmt is None:
        return value
    if math.isfinite(value) and float(value).is_integer():
        return int(value)
    raw = struct.pack("<f", value)
    return struct.unpack(fmt, raw[:struct.calcsize(fmt)])[0]


class Link:
    """One UDP link to the vehicle: its latest state, the sim clock, the setpoint stream and
    commands with acknowledgements. Everything happens in `pump`, called by every wait."""

    def __init__(self, port, speed, system_id=None, host="127.0.0.1"):
        if speed <= 0:
            raise Fail("--speed must be positive")
        self.speed = float(speed)
        self.silence = SILENCE_S + 2.0 / self.speed
        self.conn = mavutil.mavlink_connection(
            "udpin:%s:%d" % (host, port), source_system=255,
            source_component=mav.MAV_COMP_ID_MISSIONPLANNER)
        # Port 0 binds any free port; say which, for whoever starts the sim.
        log("listening on UDP port %d" % self.conn.port.getsockname()[1])
        self.want_sysid = system_id
        self.sysid = None
        self.compid = None
        self.autopilot = None
        # Vehicle state, each with the sim time it was last seen.
        self.custom_mode = None
        self.armed = None
        self.hb_t = None
        self.heartbeats = []  # (t, armed, custom_mode)
        self.pos = None  # (x, y, z, vx, vy, vz)
        self.pos_t = None
        self.landed_state = None
        self.landed_t = None
        self.home = None
        self.home_t = None
        self.acks = []  # (t, command, result)
        self.params = {}
        self.hooks = []  # called as hook(msg, t) for every message from the vehicle
        self.ground_z = None  # local z where the vehicle stood, once known
        # Sim clock: before any time_boot_ms arrives, real time x speed; after, the latest
        # time_boot_ms received (shifted by a constant to stay continuous).
        self._real0 = time.monotonic()
        self._boot_last = None
        self._offset = 0.0
        self._now_last = 0.0
        self._real_last_msg = None  # real time of the last message from the vehicle
        # Setpoint stream.
        self.target = None
        self._next_sp = 0.0
        self.sp_count = 0
        self.sp_last_t = None

    # ----- clock -----

    def now(self):
        """Sim time in seconds: the time_boot_ms of the latest ATTITUDE, LOCAL_POSITION_NED or
        GLOBAL_POSITION_INT (plus a constant), so an event is stamped with the telemetry that
        came just before it; before any of those, real time x speed."""
        if self._boot_last is None:
            t = (time.monotonic() - self._real0) * self.speed
        else:
            t = self._offset + self._boot_last
        self._now_last = max(self._now_last, t)
        return self._now_last

    def boot_time(self, t):
        """Sim time `t` as the sim's own time since boot, in seconds."""
        return t - self._offset

    def _see_boot(self, ms):
        boot = ms / 1000.0
        if self._boot_last is None:
            self._offset = self.now() - boot
        elif boot <= self._boot_last:
            return
        self._boot_last = boot

    # ----- receiving -----

    def pump(self, real_wait=0.0):
        """Sends due setpoints and handles every pending message, waiting up to `real_wait`
        seconds of real time for more."""
        end = time.monotonic() + real_wait
        while True:
            self._service_stream()
            while True:
                m = self.conn.recv_msg()
                if m is None:
                    break
                self._handle(m)
                self._service_stream()
            real = time.monotonic()
            if real >= end:
                return
            wait = end - real
            if self.target is not None:
                wait = min(wait, max(self._next_sp - real, 0.0))
            self.conn.select(wait)

    def _handle(self, m):
        kind = m.get_type()
        if kind == "BAD_DATA":
            return
        src = m.get_srcSystem()
        if kind == "HEARTBEAT" and self.sysid is None:
            if m.autopilot == mav.MAV_AUTOPILOT_INVALID or m.type == mav.MAV_TYPE_GCS:
                return
            if self.want_sysid is not None and src != self.want_sysid:
                return
            self.sysid, self.compid, self.autopilot = src, m.get_srcComponent(), m.autopilot
        if self.sysid is None or src != self.sysid:
            return
        self._real_last_msg = time.monotonic()
        if kind in TIME_MESSAGES:
            self._see_boot(m.time_boot_ms)
        t = self.now()
        if kind == "HEARTBEAT":
            if m.get_srcComponent() != self.compid:
                return
            self.custom_mode = m.custom_mode
            self.armed = bool(m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            self.hb_t = t
            self.heartbeats.append((t, self.armed, m.custom_mode))
        elif kind == "LOCAL_POSITION_NED":
            self.pos = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
            self.pos_t = t
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = m.landed_state
            self.landed_t = t
        elif kind == "HOME_POSITION":
            if self.home is None:
                log("  HOME_POSITION at boot time %.2f s" % self.boot_time(t))
            self.home = m
            self.home_t = t
        elif kind == "COMMAND_ACK":
            self.acks.append((t, m.command, m.result))
        elif kind == "PARAM_VALUE":
            self.params[m.param_id] = decode_param(m.param_value, m.param_type)
        elif kind == "STATUSTEXT":
            log("  [sim %.2f s] STATUSTEXT %s" % (self.boot_time(t), m.text))
        for hook in self.hooks:
            hook(m, t)

    # ----- waiting -----

    def silent_for(self):
        """Real seconds since the vehicle last sent anything (0 before it was heard)."""
        return 0.0 if self._real_last_msg is None else time.monotonic() - self._real_last_msg

    def real_limit(self, timeout):
        """The real-time guard of a wait of `timeout` s of sim time: 3 x timeout / speed + 2 s
        (the sim may fall behind --speed on a loaded machine)."""
        return 3.0 * timeout / self.speed + 2.0

    def wait(self, cond, timeout, what):
        """Pumps until cond() is truthy and returns its value; Fail after `timeout` s of sim
        time, after `real_limit(timeout)` s of real time, or when the vehicle has been silent
        for SILENCE s, with `what` (a string, or a function giving one) in the reason."""
        t0 = self.now()
        real_end = time.monotonic() + self.real_limit(timeout)
        while True:
            value = cond()
            if value:
                return value
            if self.now() - t0 > timeout:
                what = what() if callable(what) else what
                raise Fail("timed out after %.1f s of sim time waiting for %s" % (timeout, what))
            if time.monotonic() > real_end:
                what = what() if callable(what) else what
                raise Fail("timed out after %.1f s of real time waiting for %s (the sim runs "
                           "slower than --speed %g)" % (self.real_limit(timeout), what,
                                                        self.speed))
            if self.silent_for() > self.silence:
                what = what() if callable(what) else what
                raise Fail("the vehicle has sent nothing for %.1f s of real time (waiting for "
                           "%s)" % (self.silence, what))
            self.pump(min(0.02 / self.speed, 0.01))

    def sleep(self, span):
        """Pumps for `span` s of sim time."""
        t_end = self.now() + span
        self.wait(lambda: self.now() >= t_end, span + 1.0, "%.1f s of sim time to pass" % span)

    def connect(self, autopilot, real_timeout=20.0):
        """Waits (up to `real_timeout` s of real time: the sim may still be starting) for the
        first autopilot heartbeat and checks its autopilot id."""
        log("waiting for a heartbeat on udp %s" % self.conn.address)
        self.wait(lambda: self.sysid is not None, real_timeout * self.speed,
                  "a vehicle HEARTBEAT")
        if self.autopilot != autopilot:
            raise Fail("the vehicle's HEARTBEAT says autopilot %d, expected %d"
                       % (self.autopilot, autopilot))
        log("vehicle: system %d component %d autopilot %d"
            % (self.sysid, self.compid, self.autopilot))

    def next_heartbeat(self, after, timeout=3.0):
        """The first heartbeat seen after sim time `after`: (t, armed, custom_mode)."""
        self.wait(lambda: self.hb_t is not None and self.hb_t > after, timeout, "a HEARTBEAT")
        return next(hb for hb in self.heartbeats if hb[0] > after)

    def wait_mode(self, match, timeout, what):
        """Waits for a heartbeat whose custom_mode satisfies `match`."""
        return self.wait(lambda: self.custom_mode is not None and match(self.custom_mode),
                         timeout, what)

    def wait_armed(self, armed, timeout, after=None):
        """Waits for a heartbeat, later than `after`, saying armed (or disarmed)."""
        after = self.now() if after is None else after
        self.wait(lambda: self.hb_t is not None and self.hb_t > after and self.armed == armed,
                  timeout, "a HEARTBEAT saying %s" % ("armed" if armed else "disarmed"))

    # ----- sending -----

    def send_command(self, command, params, confirmation=0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, self.compid, command, confirmation, *p)

    def command(self, command, *params, tries=3, ack_timeout=1.5):
        """COMMAND_LONG, resent (confirmation + 1) while no COMMAND_ACK comes; returns the
        ack's result. IN_PROGRESS acks keep it waiting."""
        for attempt in range(tries):
            mark = len(self.acks)
            self.send_command(command, params, attempt)
            progress = [False]

            def answered():
                for _, cmd, result in self.acks[mark:]:
                    if cmd != command:
                        continue
                    if result == mav.MAV_RESULT_IN_PROGRESS:
                        progress[0] = True
                        continue
                    return (result,)
                return None
            t0 = self.now()
            real_end = time.monotonic() + self.real_limit(ack_timeout)
            while True:
                got = answered()
                if got:
                    return got[0]
                limit = ack_timeout * (10 if progress[0] else 1)
                if self.now() - t0 > limit or time.monotonic() > real_end:
                    break
                if self.silent_for() > self.silence:
                    raise Fail("the vehicle has sent nothing for %.1f s of real time (waiting "
                               "for the COMMAND_ACK of %s)" % (self.silence, cmd_name(command)))
                self.pump(min(0.02 / self.speed, 0.01))
        raise Fail("no COMMAND_ACK for %s after %d tries" % (cmd_name(command), tries))

    def expect_accepted(self, command, *params, what=None):
        result = self.command(command, *params)
        if result != mav.MAV_RESULT_ACCEPTED:
            raise Fail("%s was answered %s, expected MAV_RESULT_ACCEPTED"
                       % (what or cmd_name(command), result_name(result)))

    def set_mode(self, main_or_number, sub=0):
        """DO_SET_MODE with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; returns the ack's result."""
        return self.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            float(main_or_number), float(sub))

    def arm(self, arm=True, force=False):
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0,
                            FORCE_DISARM if force else 0.0)

    def arm_until_accepted(self, timeout):
        """Arms, retrying once a second of sim time while refused (the vehicle may still be
        getting ready); Fail with the last answer after `timeout`."""
        t0 = self.now()
        while True:
            result = self.arm(True)
            if result == mav.MAV_RESULT_ACCEPTED:
                return
            if self.now() - t0 > timeout:
                raise Fail("arming was refused for %.0f s of sim time (last answer %s)"
                           % (timeout, result_name(result)))
            log("  arming answered %s, retrying" % result_name(result))
            self.sleep(1.0)

    def request_message(self, msg_id):
        """MAV_CMD_REQUEST_MESSAGE without waiting for the ack."""
        self.send_command(mav.MAV_CMD_REQUEST_MESSAGE, [float(msg_id)])

    def set_message_interval(self, msg_id, interval_us):
        return self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), float(interval_us))

    def read_param(self, name, timeout=2.0, tries=3):
        """PARAM_REQUEST_READ by name; the decoded value, or None if no answer."""
        for _ in range(tries):
            self.params.pop(name, None)
            self.conn.mav.param_request_read_send(self.sysid, self.compid, name.encode(), -1)
            try:
                self.wait(lambda: name in self.params, timeout, "PARAM_VALUE " + name)
                return self.params[name]
            except Fail:
                continue
        return None

    def stream(self, target):
        """Streams position setpoints (x, y, z) at 20 Hz of sim time; None stops."""
        if target is not None and self.target is None:
            self._next_sp = time.monotonic()
        self.target = None if target is None else tuple(float(v) for v in target)
        self._service_stream()

    def _service_stream(self):
        if self.target is None or self.sysid is None:
            return
        real = time.monotonic()
        if real < self._next_sp:
            return
        period = SETPOINT_PERIOD / self.speed
        self._next_sp += period
        if self._next_sp < real:
            self._next_sp = real + period
        t = self.now()
        x, y, z = self.target
        self.conn.mav.set_position_target_local_ned_send(
            int(self.boot_time(t) * 1000) & 0xFFFFFFFF, self.sysid, self.compid,
            mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)
        self.sp_count += 1
        self.sp_last_t = t

    # ----- vehicle helpers -----

    def px4_mode(self):
        return None if self.custom_mode is None else px4_mode(self.custom_mode)

    def mode_name(self):
        if self.custom_mode is None:
            return "unknown"
        if self.autopilot == mav.MAV_AUTOPILOT_PX4:
            return px4_mode_name(px4_mode(self.custom_mode))
        return AP_MODES.get(self.custom_mode, "mode %d" % self.custom_mode)

    def wait_ready(self, timeout, request_home=False):
        """Waits for HOME_POSITION (the estimate is valid) and a LOCAL_POSITION_NED after it;
        with `request_home`, asks for HOME_POSITION (REQUEST_MESSAGE) every 2 s of sim time."""
        last_request = [-1e9]

        def ready():
            if self.home is None:
                if request_home and self.now() - last_request[0] >= 2.0:
                    self.request_message(mav.MAVLINK_MSG_ID_HOME_POSITION)
                    last_request[0] = self.now()
                return False
            return self.pos_t is not None and self.pos_t > self.home_t
        self.wait(ready, timeout, "HOME_POSITION and LOCAL_POSITION_NED (a valid estimate)")

    def average_position(self, span=0.3):
        """Mean LOCAL_POSITION_NED (x, y, z) over `span` s of sim time."""
        samples = []

        def hook(m, _t):
            if m.get_type() == "LOCAL_POSITION_NED":
                samples.append((m.x, m.y, m.z))
        self.hooks.append(hook)
        try:
            self.sleep(span)
            self.wait(lambda: samples, 2.0, "LOCAL_POSITION_NED")
        finally:
            self.hooks.remove(hook)
        n = float(len(samples))
        return tuple(sum(s[i] for s in samples) / n for i in range(3))

    def airborne(self):
        if self.landed_state in (mav.MAV_LANDED_STATE_IN_AIR, mav.MAV_LANDED_STATE_TAKEOFF,
                                 mav.MAV_LANDED_STATE_LANDING):
            return True
        return (self.ground_z is not None and self.pos is not None
                and self.ground_z - self.pos[2] > 0.3)

    def land_mode(self):
        """Switches to the landing mode (PX4 AUTO.LAND, else NAV_LAND; ArduPilot LAND);
        returns how."""
        if self.autopilot == mav.MAV_AUTOPILOT_PX4:
            result = self.set_mode(*PX4_LAND)
            if result == mav.MAV_RESULT_ACCEPTED:
                return "DO_SET_MODE AUTO.LAND"
            log("  DO_SET_MODE AUTO.LAND answered %s, trying MAV_CMD_NAV_LAND"
                % result_name(result))
            nan = float("nan")
            self.expect_accepted(mav.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, 0)
            return "MAV_CMD_NAV_LAND"
        self.expect_accepted(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                             float(AP_LAND), what="DO_SET_MODE LAND (9)")
        return "DO_SET_MODE LAND"

    def is_land_mode(self, custom_mode):
        if self.autopilot == mav.MAV_AUTOPILOT_PX4:
            return px4_mode(custom_mode) == PX4_LAND
        return custom_mode == AP_LAND

    def safe_end(self, timeout=40.0):
        """Best effort, for the failure path: stop the stream, land if airborne, disarm."""
        try:
            self.stream(None)
            if self.sysid is None or not self.armed:
                return
            if self.silent_for() > self.silence:
                log("cleanup: the vehicle is silent; nothing to land")
                return
            log("cleanup: vehicle still armed (%s)" % self.mode_name())
            if self.airborne():
                log("cleanup: landing")
                self.land_mode()
                t0 = self.now()
                self.wait(lambda: not self.armed
                          or (self.landed_t is not None and self.landed_t > t0
                              and self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND)
                          or (self.ground_z is not None and self.pos is not None
                              and self.ground_z - self.pos[2] < 0.2
                              and abs(self.pos[5]) < 0.1),
                          timeout, "the vehicle to land")
                try:
                    self.wait_armed(False, 3.0)
                except Fail:
                    pass
            if self.armed:
                log("cleanup: disarming")
                self.arm(False, force=True)
                self.wait_armed(False, 3.0)
        except Exception as e:  # never hide the original failure
            log("cleanup: %s" % e)


def distance(a, b):
    return math.sqrt(sum((a[i] - b[i]) ** 2 for i in range(len(a))))


def fly(link, autopilot_name):
    px4 = autopilot_name == "px4"
    link.connect(mav.MAV_AUTOPILOT_PX4 if px4 else mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    t_begin = link.now()

    home_streamed = True
    if not px4:
        # ArduPilot sends nothing until asked, message by message.
        for msg_id, interval_us, needed in (
                (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20000, True),
                (mav.MAVLINK_MSG_ID_ATTITUDE, 100000, False),
                (mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 200000, False),
                (mav.MAVLINK_MSG_ID_HOME_POSITION, 1000000, False),
                (mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200000, False),
                (mav.MAVLINK_MSG_ID_SYS_STATUS, 1000000, False)):
            result = link.set_message_interval(msg_id, interval_us)
            name = mav.mavlink_map[msg_id].msgname
            if result != mav.MAV_RESULT_ACCEPTED:
                if needed:
                    raise Fail("SET_MESSAGE_INTERVAL %s was answered %s"
                               % (name, result_name(result)))
                log("  SET_MESSAGE_INTERVAL %s answered %s" % (name, result_name(result)))
                if msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
                    home_streamed = False
        log("streams requested")

    log("waiting for a valid position estimate")
    link.wait_ready(60.0 if px4 else 120.0, request_home=not home_streamed)
    start = link.average_position()
    log("start position (%.3f, %.3f, %.3f) at boot time %.2f s"
        % (start + (link.boot_time(link.now()),)))
    x0, y0, z0 = start
    link.ground_z = z0
    hover = (x0, y0, z0 - 2.0)

    track = []  # (t, x, y, z) from arming on

    def record(m, t):
        if m.get_type() == "LOCAL_POSITION_NED":
            track.append((t, m.x, m.y, m.z))

    if px4:
        link.stream(hover)
        link.sleep(1.5)
        if link.sp_count < 20:
            raise Fail("only %d setpoints went out in 1.5 s of sim time" % link.sp_count)
        log("pre-streamed %d setpoints; switching to OFFBOARD" % link.sp_count)
        link.expect_accepted(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                             6.0, 0.0, what="DO_SET_MODE OFFBOARD")
        link.wait_mode(lambda cm: px4_mode(cm) == PX4_OFFBOARD, 3.0,
                       "a HEARTBEAT in OFFBOARD")
        link.hooks.append(record)
        link.arm_until_accepted(10.0)
        link.wait_armed(True, 3.0)
        log("armed in OFFBOARD")
    else:
        link.expect_accepted(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                             float(AP_GUIDED), what="DO_SET_MODE GUIDED (4)")
        link.wait_mode(lambda cm: cm == AP_GUIDED, 3.0, "a HEARTBEAT in GUIDED")
        link.hooks.append(record)
        link.arm_until_accepted(30.0)
        link.wait_armed(True, 3.0)
        log("armed in GUIDED; taking off to 2 m")
        link.expect_accepted(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)
        link.wait(lambda: link.pos is not None and z0 - link.pos[2] >= 1.8, 20.0,
                  "the takeoff to reach 1.8 m")
        link.stream(hover)
        link.sleep(1.5)
        log("takeoff done; streaming setpoints")

    segments = []  # (name, point, t_from, t_to)

    def arrived(point, t_from, tol):
        """Within `tol`, or within the 0.3 m check and no longer moving (a steady offset is
        left to the check to report)."""
        if link.pos is None or link.pos_t <= t_from:
            return False
        d = distance(link.pos[:3], point)
        return d < tol or (d < 0.3 and math.sqrt(sum(v * v for v in link.pos[3:])) < 0.05)

    def goto(name, point, timeout=20.0, tol=0.15, hold=1.0):
        link.stream(point)
        t_from = link.now()
        link.wait(lambda: arrived(point, t_from, tol), timeout,
                  lambda: "%s %s (relative to the start) to be reached within %.2f m; it is "
                  "at %s" % (name, fmt_point(point, start), tol,
                             fmt_point(link.pos[:3], start) if link.pos else "?"))
        link.sleep(hold)
        segments.append((name, point, t_from, link.now()))
        log("  %s reached" % name)

    goto("climb point", hover)
    corners = [(x0 + 2.0, y0, z0 - 2.0), (x0 + 2.0, y0 + 2.0, z0 - 2.0),
               (x0, y0 + 2.0, z0 - 2.0), (x0, y0, z0 - 2.0)]
    for i, corner in enumerate(corners):
        goto("corner %d" % (i + 1), corner)

    airborne = [False]  # EXTENDED_SYS_STATE said IN_AIR or LANDING after the land command

    def watch(m, _t):
        if m.get_type() == "EXTENDED_SYS_STATE" and m.landed_state in (
                mav.MAV_LANDED_STATE_IN_AIR, mav.MAV_LANDED_STATE_LANDING):
            airborne[0] = True
    t_land = link.now()
    link.hooks.append(watch)
    how = link.land_mode()
    link.stream(None)
    log("landing (%s)" % how)
    link.wait_mode(link.is_land_mode, 3.0, "a HEARTBEAT in the landing mode")
    disarm_how = "by itself"
    if px4:
        if link.landed_t is None:
            raise Fail("no EXTENDED_SYS_STATE received (PX4 streams it unasked)")
        link.wait(lambda: airborne[0] and link.landed_t > t_land
                  and link.landed_state == mav.MAV_LANDED_STATE_ON_GROUND, 30.0,
                  "EXTENDED_SYS_STATE landed_state ON_GROUND after the landing")
        log("  ON_GROUND")
        try:
            link.wait_armed(False, 5.0)
        except Fail:
            log("  still armed 5 s after touchdown; disarming")
            link.expect_accepted(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, what="disarming")
            link.wait_armed(False, 3.0)
            disarm_how = "when told"
    else:
        link.wait_armed(False, 40.0)
    link.sleep(0.5)  # a last few positions on the ground
    link.hooks.remove(record)
    t_end = link.now()

    # ----- checks -----
    if not track:
        raise Fail("no LOCAL_POSITION_NED during the flight")
    max_h = max(z0 - z for _, _, _, z in track)
    if abs(max_h - 2.0) > 0.3:
        raise Fail("the highest point was %.3f m above the start, expected 2 +/- 0.3 m" % max_h)
    corner_miss = []
    for name, point, t_from, t_to in segments[1:]:
        near = [distance((x, y, z), point) for t, x, y, z in track if t_from <= t <= t_to]
        if not near:
            raise Fail("no LOCAL_POSITION_NED while flying to %s" % name)
        miss = min(near)
        if miss > 0.3:
            raise Fail("%s was passed %.3f m away at best, expected within 0.3 m" % (name, miss))
        corner_miss.append(miss)
    _, xe, ye, ze = track[-1]
    off = math.hypot(xe - x0, ye - y0)
    if off > 0.5:
        raise Fail("the vehicle ended %.3f m from its start horizontally, expected within 0.5 m"
                   % off)
    if abs(ze - z0) > 0.3:
        raise Fail("the vehicle ended %.3f m above its start height, expected on the ground"
                   % (z0 - ze))
    if link.armed:
        raise Fail("the vehicle is still armed at the end")
    return ("ok %s: max height %.2f m above start (ground z %+.2f), corners within %s m, "
            "landed %.2f m from start, disarmed %s, %.1f s of sim time"
            % (autopilot_name, max_h, z0, "/".join("%.2f" % c for c in corner_miss), off,
               disarm_how, t_end - t_begin))


def fmt_point(p, origin):
    return "(%+.2f, %+.2f, %+.2f)" % (p[0] - origin[0], p[1] - origin[1], p[2] - origin[2])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    ap.add_argument("--port", type=int, required=True,
                    help="UDP port the sim sends to (it is given --udp-out 127.0.0.1:PORT); "
                         "0: any free one, said on standard error")
    ap.add_argument("--speed", type=float, default=1.0,
                    help="the sim's --speed K (how much faster than real time)")
    ap.add_argument("--system-id", type=int, default=None,
                    help="only talk to this system id (default: the first autopilot heard)")
    args = ap.parse_args()
    link = None
    try:
        link = Link(args.port, args.speed, args.system_id)
        print(fly(link, args.autopilot), flush=True)
        return 0
    except Fail as e:
        print("FAIL: %s" % e, flush=True)
        return 1
    finally:
        if link is not None:
            link.safe_end()


if __name__ == "__main__":
    sys.exit(main())
