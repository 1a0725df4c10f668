#!/usr/bin/env python3
"""Peer check: PX4's offboard refusals and failsafe, as `handover sim --autopilot px4` plays
them, seen by a pymavlink client.

Usage:
    python3 tests/peer/sim_refusals.py --port PORT [--speed K] [--system-id N]

Listens on udpin:127.0.0.1:PORT (the sim runs with --udp-out 127.0.0.1:PORT), waits for a
valid estimate (HOME_POSITION), reads COM_OF_LOSS_T and COM_OBL_RC_ACT (falling back to the
defaults 1.0 and 5 if the sim does not answer), then checks, in order:

  (a) disarmed, DO_SET_MODE OFFBOARD with no setpoints ever sent is ACCEPTED and the next
      heartbeat shows OFFBOARD;
  (b) arming in OFFBOARD without a setpoint stream is answered TEMPORARILY_REJECTED and the
      vehicle stays disarmed;
  (c) switched to AUTO.LOITER (main 4, sub 3) and armed there (ACCEPTED), OFFBOARD is
      refused while armed without a stream (any answer but ACCEPTED, and the heartbeat stays
      out of OFFBOARD); then it is disarmed again, well before COM_DISARM_PRFLT;
  (d) with setpoints streaming at 20 Hz (sim time) for 1.5 s, OFFBOARD and then arming are
      ACCEPTED and the vehicle climbs to 2 m; the stream stops and the mode leaves OFFBOARD for
      the one COM_OBL_RC_ACT names (5: AUTO.LOITER) no sooner than COM_OF_LOSS_T - 0.15 s and
      within COM_OF_LOSS_T + 0.5 s of sim time after the last setpoint;
  (e) SET_MESSAGE_INTERVAL on HEARTBEAT (10 Hz) is answered FAILED, and the heartbeat stays
      at 1 Hz (over 4.5 s of sim time: median gap 0.8-1.25 s, no gap under 0.8 s).

Then the vehicle is landed (AUTO.LAND) and disarmed. Each check prints one `ok` line on
stdout; the first failure prints `FAIL: reason` and exits 1 (the vehicle is still landed and
disarmed). Exit 0 after all of them.

Timing of (d): sim time is the time_boot_ms of ATTITUDE / LOCAL_POSITION_NED (50 Hz); a
heartbeat's time is the sim time at which it arrives. The end of the stream is the sim's own
time when it read a TIMESYNC request sent right after the last setpoint (its answer's tc1),
so a script that fell behind the sim on a loaded machine still dates it in the sim's clock;
without an answer, the telemetry's time when the last setpoint went out. The stream is stopped 0.75 s after a
heartbeat, so that heartbeats come 0.25 s and 1.25 s after the last setpoint: a failsafe at
COM_OF_LOSS_T (1.0 s) shows in the second. From COM_OF_LOSS_T - 0.5 s on, the script also
asks for a heartbeat (MAV_CMD_REQUEST_MESSAGE 0) every 0.1 s of sim time; if the sim answers,
the failsafe is timed to 0.1 s (or to the sim's own time step, if coarser), and if it
refuses, only the periodic heartbeats count. A sim that advances its clock in coarse steps
(high --speed) blurs this measure by up to a step: keep K at 20 or below for this check.
"""

import argparse
import sys
import time

sys.dont_write_bytecode = True  # importing the shared Link leaves no __pycache__ behind

from sim_fly_square import (PX4_LOITER, PX4_OFFBOARD, PX4_POSCTL, Fail, Link, log, mav,
                            px4_mode, px4_mode_name, result_name)  # noqa: E402

# COM_OBL_RC_ACT -> the PX4 mode the vehicle fails over to (main, sub).
OBL_RC_ACT_MODE = {0: PX4_POSCTL, 1: (2, 0), 2: (1, 0), 3: (4, 5), 4: (4, 6), 5: PX4_LOITER}
DEFAULT_LOSS_T = 1.0
DEFAULT_RC_ACT = 5


def ok(text):
    print("ok %s" % text, flush=True)


def heartbeat_mode(hb):
    return px4_mode(hb[2])


def check_a(link):
    if link.armed:
        raise Fail("(a) the vehicle is armed at the start")
    result = link.set_mode(*PX4_OFFBOARD)
    if result != mav.MAV_RESULT_ACCEPTED:
        raise Fail("(a) DO_SET_MODE OFFBOARD while disarmed with no setpoints was answered %s, "
                   "expected ACCEPTED" % result_name(result))
    t_ack = link.now()
    hb = link.next_heartbeat(t_ack)
    if heartbeat_mode(hb) != PX4_OFFBOARD:
        # One heartbeat may have been on its way already.
        hb = link.next_heartbeat(hb[0])
    if heartbeat_mode(hb) != PX4_OFFBOARD:
        raise Fail("(a) OFFBOARD was accepted but the heartbeat shows %s"
                   % px4_mode_name(heartbeat_mode(hb)))
    ok("(a) disarmed, OFFBOARD with no setpoints: ACCEPTED, heartbeat shows OFFBOARD")


def check_b(link):
    result = link.arm(True)
    if result != mav.MAV_RESULT_TEMPORARILY_REJECTED:
        raise Fail("(b) arming in OFFBOARD without a setpoint stream was answered %s, expected "
                   "TEMPORARILY_REJECTED" % result_name(result))
    hb = link.next_heartbeat(link.now())
    if hb[1]:
        raise Fail("(b) arming was refused but the heartbeat says armed")
    ok("(b) arming in OFFBOARD without a setpoint stream: TEMPORARILY_REJECTED, still disarmed")


def check_c(link):
    result = link.set_mode(*PX4_LOITER)
    if result != mav.MAV_RESULT_ACCEPTED:
        raise Fail("(c) DO_SET_MODE AUTO.LOITER while disarmed was answered %s"
                   % result_name(result))
    link.wait_mode(lambda cm: px4_mode(cm) == PX4_LOITER, 3.0, "a HEARTBEAT in AUTO.LOITER")
    t_arm = link.now()
    result = link.arm(True)
    if result != mav.MAV_RESULT_ACCEPTED:
        raise Fail("(c) arming in AUTO.LOITER with a valid estimate was answered %s"
                   % result_name(result))
    link.wait_armed(True, 3.0)
    result = link.set_mode(*PX4_OFFBOARD)
    if result == mav.MAV_RESULT_ACCEPTED:
        raise Fail("(c) OFFBOARD while armed with no setpoint stream was ACCEPTED")
    hb = link.next_heartbeat(link.now())
    if heartbeat_mode(hb) == PX4_OFFBOARD:
        raise Fail("(c) OFFBOARD was refused but the heartbeat shows OFFBOARD")
    refused = result
    refused_in = link.now() - t_arm
    if not hb[1]:
        raise Fail("(c) the vehicle disarmed within %.1f s of arming in AUTO.LOITER"
                   % refused_in)
    result = link.arm(False)
    if result != mav.MAV_RESULT_ACCEPTED:
        raise Fail("(c) disarming on the ground was answered %s" % result_name(result))
    link.wait_armed(False, 3.0)
    ok("(c) armed in AUTO.LOITER, OFFBOARD without a stream: %s, heartbeat shows %s "
       "(%.1f s after arming); disarmed again"
       % (result_name(refused), px4_mode_name(heartbeat_mode(hb)), refused_in))


def sim_time_of_request(link, timeout=2.0):
    """Sends a TIMESYNC request now and returns the sim's time when it read it (its answer's
    tc1, on the link's clock), or None if it does not answer within `timeout` s of sim time."""
    ts1 = time.monotonic_ns() & 0x3FFFFFFFFFFFFFFF
    answers = []

    def hook(m, t):
        if m.get_type() == "TIMESYNC" and m.tc1 != 0 and m.ts1 == ts1:
            answers.append(m.tc1 / 1e9)

    link.hooks.append(hook)
    try:
        link.conn.mav.timesync_send(0, ts1)
        link.wait(lambda: answers, timeout, "the TIMESYNC answer")
    except Fail:
        return None
    finally:
        link.hooks.remove(hook)
    return answers[0] + (link.now() - link.boot_time(link.now()))


def check_d(link, start, loss_t, fail_mode):
    x0, y0, z0 = start
    hover = (x0, y0, z0 - 2.0)
    link.stream(hover)
    link.sleep(1.5)
    result = link.set_mode(*PX4_OFFBOARD)
    if result != mav.MAV_RESULT_ACCEPTED:
        raise Fail("(d) DO_SET_MODE OFFBOARD with a live stream was answered %s"
                   % result_name(result))
    link.wait_mode(lambda cm: px4_mode(cm) == PX4_OFFBOARD, 3.0, "a HEARTBEAT in OFFBOARD")
    result = link.arm(True)
    if result != mav.MAV_RESULT_ACCEPTED:
        raise Fail("(d) arming in OFFBOARD with a live stream was answered %s"
                   % result_name(result))
    link.wait_armed(True, 3.0)
    link.wait(lambda: link.pos is not None and abs(link.pos[2] - hover[2]) < 0.3
              and abs(link.pos[0] - x0) < 0.3 and abs(link.pos[1] - y0) < 0.3, 20.0,
              lambda: "the climb to 2 m in OFFBOARD (z now %s, target %.2f)"
              % ("%.2f" % link.pos[2] if link.pos else "?", hover[2]))
    link.sleep(0.5)
    if px4_mode(link.custom_mode) != PX4_OFFBOARD:
        raise Fail("(d) the vehicle left OFFBOARD (%s) while the stream was live"
                   % link.mode_name())
    ok("(d) with a live stream: OFFBOARD ACCEPTED, arming ACCEPTED, climbed to 2 m")

    # Stop the stream 0.75 s after a heartbeat (period measured from the last ones).
    hb_times = [hb[0] for hb in link.heartbeats[-4:]]
    period = 1.0
    if len(hb_times) >= 2:
        period = (hb_times[-1] - hb_times[0]) / (len(hb_times) - 1)
        if not 0.5 <= period <= 1.5:
            raise Fail("(d) heartbeats come every %.2f s of sim time, expected 1 s" % period)
    last_hb = link.hb_t
    t_cut = last_hb + period - 0.25
    while t_cut < link.now() + 0.05:
        t_cut += period
    link.wait(lambda: link.now() >= t_cut, 3.0, "the moment to stop the stream")
    link.stream(None)
    t_stop = link.sp_last_t
    next_hb = [len(link.heartbeats)]
    ack_mark = len(link.acks)
    # The script's clock is the latest telemetry it has read: on a loaded machine it may be
    # behind the sim when the last setpoint goes out. The sim's own time when it read a
    # TIMESYNC sent right after that setpoint dates the end of the stream in the sim's clock.
    read_at = sim_time_of_request(link)
    if read_at is not None and read_at > t_stop:
        t_stop = read_at
    log("  stream stopped at boot time %.3f s (%d setpoints sent; %s)"
        % (link.boot_time(t_stop), link.sp_count,
           "dated by the sim's TIMESYNC answer" if read_at is not None
           else "no TIMESYNC answer: dated by the telemetry"))

    observed = []  # (seconds after t_stop, (main, sub), armed) of each heartbeat from now on
    polling = [True]
    last_poll = [-1e9]

    def failed_over():
        for t, armed, cm in link.heartbeats[next_hb[0]:]:
            observed.append((t - t_stop, px4_mode(cm), armed))
        next_hb[0] = len(link.heartbeats)
        for _, cmd, result in link.acks[ack_mark:]:
            if cmd == mav.MAV_CMD_REQUEST_MESSAGE and result != mav.MAV_RESULT_ACCEPTED:
                polling[0] = False
        if (polling[0] and link.now() - t_stop >= max(loss_t - 0.5, 0.0)
                and link.now() - last_poll[0] >= 0.099):
            link.request_message(mav.MAVLINK_MSG_ID_HEARTBEAT)
            last_poll[0] = link.now()
        return any(o[1] != PX4_OFFBOARD for o in observed)

    try:
        link.wait(failed_over, loss_t + 5.0, "the mode to leave OFFBOARD after the stream stopped")
    except Fail:
        raise Fail("(d) still OFFBOARD %.1f s of sim time after the stream stopped (heartbeats "
                   "at %s s)" % (loss_t + 5.0, ", ".join("%.2f" % o[0] for o in observed)))
    first = next(o for o in observed if o[1] != PX4_OFFBOARD)
    before = [o[0] for o in observed if o[0] < first[0]]
    last_offboard = max(before) if before else None
    if first[0] > loss_t + 0.5:
        raise Fail("(d) the failsafe showed %.2f s after the last setpoint, expected within "
                   "COM_OF_LOSS_T + 0.5 = %.2f s (last OFFBOARD heartbeat at %s s)"
                   % (first[0], loss_t + 0.5,
                      "%.2f" % last_offboard if last_offboard is not None else "none"))
    if first[0] < loss_t - 0.15:
        raise Fail("(d) the failsafe showed only %.2f s after the last setpoint, expected "
                   "COM_OF_LOSS_T = %.2f s" % (first[0], loss_t))
    if first[1] != fail_mode:
        raise Fail("(d) on losing the stream the vehicle went to %s, expected %s"
                   % (px4_mode_name(first[1]), px4_mode_name(fail_mode)))
    if not first[2]:
        raise Fail("(d) on losing the stream the vehicle disarmed (in the air)")
    ok("(d) stream stopped: %s %.2f s of sim time after the last setpoint (limit %.2f s; last "
       "OFFBOARD heartbeat at %s s; %s)"
       % (px4_mode_name(first[1]), first[0], loss_t + 0.5,
          "%.2f" % last_offboard if last_offboard is not None else "none",
          "heartbeats polled" if polling[0] else "periodic heartbeats only"))


def check_e(link):
    result = link.set_message_interval(mav.MAVLINK_MSG_ID_HEARTBEAT, 100000)
    if result != mav.MAV_RESULT_FAILED:
        raise Fail("(e) SET_MESSAGE_INTERVAL HEARTBEAT 10 Hz was answered %s, expected FAILED"
                   % result_name(result))
    t0 = link.now()
    mark = len(link.heartbeats)
    link.sleep(4.5)
    times = [hb[0] for hb in link.heartbeats[mark:] if hb[0] > t0]
    if len(times) < 3:
        raise Fail("(e) only %d heartbeats in 4.5 s of sim time after SET_MESSAGE_INTERVAL"
                   % len(times))
    gaps = sorted(b - a for a, b in zip(times, times[1:]))
    period = gaps[len(gaps) // 2]  # the median: a lost heartbeat does not move it
    if not 0.8 <= period <= 1.25 or gaps[0] < 0.8:
        raise Fail("(e) after SET_MESSAGE_INTERVAL the heartbeat came every %.2f s of sim "
                   "time (gaps %s), expected 1 s"
                   % (period, ", ".join("%.2f" % g for g in gaps)))
    ok("(e) SET_MESSAGE_INTERVAL on HEARTBEAT: FAILED, heartbeat still every %.2f s" % period)


def land(link):
    how = link.land_mode()
    t_land = link.now()
    link.wait_mode(link.is_land_mode, 3.0, "a HEARTBEAT in AUTO.LAND")
    link.wait(lambda: link.landed_t is not None and link.landed_t > t_land + 0.5
              and link.landed_state == mav.MAV_LANDED_STATE_ON_GROUND, 30.0,
              "EXTENDED_SYS_STATE ON_GROUND after the landing")
    try:
        link.wait_armed(False, 5.0)
        how += ", disarmed by itself"
    except Fail:
        result = link.arm(False)
        if result != mav.MAV_RESULT_ACCEPTED:
            raise Fail("disarming after the landing was answered %s" % result_name(result))
        link.wait_armed(False, 3.0)
        how += ", disarmed when told"
    ok("landed (%s)" % how)


def run(link):
    link.connect(mav.MAV_AUTOPILOT_PX4)
    log("waiting for a valid position estimate")
    link.wait_ready(60.0)
    start = link.average_position()
    link.ground_z = start[2]
    log("start position (%.3f, %.3f, %.3f)" % start)
    loss_t = link.read_param("COM_OF_LOSS_T")
    rc_act = link.read_param("COM_OBL_RC_ACT")
    if loss_t is None:
        log("  COM_OF_LOSS_T not answered; taking the default %.1f" % DEFAULT_LOSS_T)
        loss_t = DEFAULT_LOSS_T
    if rc_act is None:
        log("  COM_OBL_RC_ACT not answered; taking the default %d" % DEFAULT_RC_ACT)
        rc_act = DEFAULT_RC_ACT
    rc_act = int(round(rc_act))
    if rc_act not in OBL_RC_ACT_MODE:
        raise Fail("COM_OBL_RC_ACT = %d is not a mode this check knows" % rc_act)
    fail_mode = OBL_RC_ACT_MODE[rc_act]
    log("COM_OF_LOSS_T = %.2f s, COM_OBL_RC_ACT = %d (%s)"
        % (loss_t, rc_act, px4_mode_name(fail_mode)))
    check_a(link)
    check_b(link)
    check_c(link)
    check_d(link, start, float(loss_t), fail_mode)
    check_e(link)
    land(link)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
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
        run(link)
        print("all refusal checks passed", flush=True)
        return 0
    except Fail as e:
        print("FAIL: %s" % e, flush=True)
        return 1
    finally:
        if link is not None:
            link.safe_end()


if __name__ == "__main__":
    sys.exit(main())
