"""Offboard control (SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, SET_ATTITUDE_TARGET) with a real
pymavlink client over loopback; "truth" is the plant's state read under the sim lock.

Streams are paced in sim time (one message per ``period`` sim seconds), so the GUIDED timeouts
(3 s) are sim seconds whatever the speed-up.
"""

from __future__ import annotations

import math

from gcs_harness import c, st  # noqa: F401 - the shared emulator and GPS client fixtures
from gcs_harness import M2, arm_when_ready, command, set_mode, take_off, wait_msg
from mavlink_defs import modes as M
from quad_sitl.fc.control_math import q_from_euler

POS_ONLY, VEL_ONLY = 0xFF8, 0xFC7          # yaw and yaw rate ignored too
RATES_IGNORED = 0x07                       # SET_ATTITUDE_TARGET: attitude + thrust





def state(sim):
    """The plant's true state (call under the lock: wait_until predicates already are)."""
    s = sim.plant.snap
    return dict(pn=s.pn, pe=s.pe, pd=s.pd, vn=s.vn, ve=s.ve, vd=s.vd,
                roll=math.degrees(math.atan2(s.r32, s.r33)), yaw=math.atan2(s.r21, s.r11))


def truth(st):
    with st.lock:
        return state(st.sim)


def stream(st, c, send, seconds, period=0.1, sample=None):
    """Call ``send()`` every ``period`` sim seconds for ``seconds``; ``sample(truth)`` after each."""
    end = st.sim.time_s + seconds
    while st.sim.time_s < end:
        send()
        c.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        st.wait_sim(period)
        if sample is not None:
            sample(truth(st))


def local_ned(c, mask, frame=M2.MAV_FRAME_LOCAL_NED, pos=(0, 0, 0), vel=(0, 0, 0), yaw=0.0, yaw_rate=0.0):
    c.mav.set_position_target_local_ned_send(0, 1, 1, frame, mask, *pos, *vel, 0, 0, 0, yaw, yaw_rate)


def dist(t, n, e, d):
    return math.sqrt((t["pn"] - n) ** 2 + (t["pe"] - e) ** 2 + (t["pd"] - d) ** 2)


def test_local_ned_position_velocity_and_stop(st, c):
    take_off(st, c, 5.0)
    # position target from the EKF origin (MAV_FRAME_LOCAL_NED), yaw ignored
    local_ned(c, POS_ONLY, pos=(12.0, 6.0, -7.0))
    assert st.wait_until(lambda s: dist(state(s), 12.0, 6.0, -7.0) < 1.0, 40, beat=c), truth(st)
    st.wait_sim(3.0)
    err = dist(truth(st), 12.0, 6.0, -7.0)
    print(f"FIG local_ned position error after settling {err:.2f} m")
    assert err < 1.0, truth(st)
    # LOCAL_OFFSET_NED: 4 m east of here, with an absolute yaw of 90 deg (facing east)
    local_ned(c, POS_ONLY & ~0x400, frame=M2.MAV_FRAME_LOCAL_OFFSET_NED, pos=(0.0, 4.0, 0.0), yaw=math.pi / 2)
    assert st.wait_until(lambda s: dist(state(s), 12.0, 10.0, -7.0) < 1.0
                         and abs(state(s)["yaw"] - math.pi / 2) < math.radians(5), 40, beat=c), truth(st)
    # BODY_OFFSET_NED: 3 m ahead (= east, heading 90 deg) and 1 m up, yaw relative: +0
    local_ned(c, POS_ONLY & ~0x400, frame=M2.MAV_FRAME_BODY_OFFSET_NED, pos=(3.0, 0.0, -1.0), yaw=0.0)
    assert st.wait_until(lambda s: dist(state(s), 12.0, 13.0, -8.0) < 1.0, 40, beat=c), truth(st)
    assert abs(truth(st)["yaw"] - math.pi / 2) < math.radians(5), truth(st)
    # velocity only: 2 m/s north, streamed at 10 Hz (sim) for 8 s
    got = []
    stream(st, c, lambda: local_ned(c, VEL_ONLY, vel=(2.0, 0.0, 0.0)), 8.0, sample=got.append)
    steady = got[-30:]                                          # the last 3 s
    vn = sum(t["vn"] for t in steady) / len(steady)
    print(f"FIG velocity target 2.0 m/s north: mean {vn:.3f} m/s over the last 3 s")
    assert 1.6 <= vn <= 2.4, vn
    assert all(abs(t["ve"]) < 0.4 and abs(t["vd"]) < 0.4 for t in steady), steady[-1]
    # the stream stops: the last command holds GUIDED_TIMEOUT_S (3 s), then the vehicle stops
    t_stop = st.sim.time_s
    st.wait_sim(2.5)
    assert truth(st)["vn"] > 1.6, truth(st)
    assert st.wait_until(lambda s: s.plant.snap.vn < 1.0, 5.0)
    print(f"FIG vn < 1 m/s {st.sim.time_s - t_stop:.2f} s after the last velocity message")
    # the last message of the 10 Hz stream may have landed up to one period before t_stop
    assert 2.9 <= st.sim.time_s - t_stop <= 4.5, st.sim.time_s - t_stop
    assert st.wait_until(lambda s: math.hypot(s.plant.snap.vn, s.plant.snap.ve) < 0.2, 6.0), truth(st)
    assert st.server.protocol("offboard").stats["rejected"] == 0
    assert not st.server.handler_errors


def test_global_int_targets(st, c):
    take_off(st, c, 5.0)
    fc = st.sim.fc
    with st.lock:
        h_lat, h_lon, h_alt = fc.home
        hn, he, hd = fc.home_ned()
    lat = h_lat + 15.0 / 111319.5                                             # ~15 m north of home
    c.mav.set_position_target_global_int_send(0, 1, 1, M2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POS_ONLY,
                                              int(lat * 1e7), int(h_lon * 1e7), 8.0, 0, 0, 0, 0, 0, 0, 0, 0)
    with st.lock:
        n, e, _ = fc.location_to_ned(lat, h_lon, 0.0)
    assert st.wait_until(lambda s: dist(state(s), n, e, hd - 8.0) < 1.0, 40, beat=c), (truth(st), n, e)
    # the reply stream: POSITION_TARGET_GLOBAL_INT on request, altitude AMSL
    assert command(c, M2.MAV_CMD_REQUEST_MESSAGE, M2.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT).result == \
        M2.MAV_RESULT_ACCEPTED
    m = wait_msg(c, "POSITION_TARGET_GLOBAL_INT", 5, keep=True)
    assert m is not None and abs(m.lat_int - int(lat * 1e7)) <= 2 and abs(m.alt - (h_alt + 8.0)) < 0.05, m
    # MAV_FRAME_GLOBAL_INT: altitude AMSL, back over home at 6 m
    c.mav.set_position_target_global_int_send(0, 1, 1, M2.MAV_FRAME_GLOBAL_INT, POS_ONLY, int(h_lat * 1e7),
                                              int(h_lon * 1e7), h_alt + 6.0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert st.wait_until(lambda s: dist(state(s), hn, he, hd - 6.0) < 1.0, 40, beat=c), truth(st)
    # velocity (zero) with a yaw rate of 0.3 rad/s, GLOBAL_INT streamed for 3 s: the heading turns
    y0 = truth(st)["yaw"]
    stream(st, c, lambda: c.mav.set_position_target_global_int_send(
        0, 1, 1, M2.MAV_FRAME_GLOBAL_INT, VEL_ONLY & ~0x800, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.3), 3.0)
    turned = math.remainder(truth(st)["yaw"] - y0, math.tau)
    print(f"FIG yaw rate 0.3 rad/s for 3 s: turned {turned:.3f} rad")
    assert 0.6 <= turned <= 1.05, turned
    # acceleration only: not emulated, ignored (one STATUSTEXT)
    ob = st.server.protocol("offboard")
    c.mav.set_position_target_global_int_send(0, 1, 1, M2.MAV_FRAME_GLOBAL_INT, 0xC3F, 0, 0, 0, 0, 0, 0,
                                              1.0, 0, 0, 0, 0)
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: "acceleration" in m.text) is not None
    assert ob.stats["accel_only"] == 1
    # the yaw rate stops GUIDED_TIMEOUT_S after the last message; then back over home at 6 m, AMSL
    def target_yaw():
        with st.lock:
            return st.sim.fc.attitude.get_att_target_euler_rad()[2]
    st.wait_sim(3.5)
    y1 = target_yaw()
    st.wait_sim(2.0)
    assert abs(math.remainder(target_yaw() - y1, math.tau)) < 0.01           # the target stopped turning
    assert abs(math.remainder(truth(st)["yaw"] - y1, math.tau)) < 0.15      # (the yaw loop rings a little)
    # a bad frame is rejected as ArduCopter does: GUIDED re-initialised, holding where it is
    before = st.server.protocol("offboard").stats["rejected"]
    c.mav.set_position_target_global_int_send(0, 1, 1, M2.MAV_FRAME_LOCAL_NED, POS_ONLY, int(lat * 1e7),
                                              int(h_lon * 1e7), 6.0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert st.wait_until(lambda s: st.server.protocol("offboard").stats["rejected"] == before + 1, 3.0)
    st.wait_sim(3.0)
    assert dist(truth(st), hn, he, hd - 6.0) < 1.0, truth(st)
    assert not st.server.handler_errors


def test_targets_ignored_outside_guided(st, c):
    ob = st.server.protocol("offboard")
    # STABILIZE, armed on the ground, throttle low: nothing moves, nothing changes mode
    assert arm_when_ready(c).result == M2.MAV_RESULT_ACCEPTED
    assert st.sim.fc.mode_num == M.STABILIZE
    start = truth(st)
    stream(st, c, lambda: (local_ned(c, VEL_ONLY, vel=(3.0, 0.0, -2.0)),
                           c.mav.set_attitude_target_send(0, 1, 1, RATES_IGNORED, q_from_euler(0.3, 0, 0),
                                                          0, 0, 0, 1.0)), 2.0)
    end = truth(st)
    assert dist(end, start["pn"], start["pe"], start["pd"]) < 0.05 and abs(end["roll"]) < 1.0, end
    assert st.sim.fc.mode_num == M.STABILIZE and ob.stats["not_guided"] >= 30
    assert ob.stats["local_ned"] == ob.stats["attitude"] == 0
    # LOITER in flight (sticks centred): a position target is ignored, the vehicle stays put
    assert command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M2.MAV_RESULT_ACCEPTED
    take_off(st, c, 5.0)
    with st.lock:
        st.sim.set_rc(3, 1500)
    assert set_mode(c, M.LOITER).result == M2.MAV_RESULT_ACCEPTED
    st.wait_sim(2.0)
    here = truth(st)
    stream(st, c, lambda: local_ned(c, POS_ONLY, pos=(here["pn"] + 20.0, here["pe"], here["pd"])), 4.0)
    assert dist(truth(st), here["pn"], here["pe"], here["pd"]) < 1.0, truth(st)
    assert st.sim.fc.mode_num == M.LOITER and ob.stats["local_ned"] == 0


def test_attitude_target_roll_and_climb(st, c):
    take_off(st, c, 6.0)
    with st.lock:
        yaw = st.sim.fc.attitude.get_att_target_euler_rad()[2]
    q = q_from_euler(math.radians(10.0), 0.0, yaw)
    alt0 = st.sim.altitude_m()
    got = []
    stream(st, c, lambda: c.mav.set_attitude_target_send(0, 1, 1, RATES_IGNORED, q, 0, 0, 0, 0.5), 4.0,
           sample=got.append)
    assert st.sim.fc.mode.sub == "angle"
    rolls = [t["roll"] for t in got[-15:]]                   # the last 1.5 s
    print(f"FIG roll target 10 deg: last 1.5 s {min(rolls):.2f}..{max(rolls):.2f} deg")
    assert all(abs(r - 10.0) < 3.0 for r in rolls), rolls
    assert abs(st.sim.altitude_m() - alt0) < 1.0, st.sim.altitude_m()     # thrust 0.5: hold height
    assert got[-1]["ve"] > 1.0                               # rolled right: accelerating east (yaw ~0)
    # thrust 0.75: climb at half WPNAV_SPEED_UP, level
    up = float(st.params.get("WPNAV_SPEED_UP")) * 0.01 * 0.5
    got = []
    level = q_from_euler(0.0, 0.0, yaw)
    stream(st, c, lambda: c.mav.set_attitude_target_send(0, 1, 1, RATES_IGNORED, level, 0, 0, 0, 0.75), 4.0,
           sample=got.append)
    climb = -sum(t["vd"] for t in got[-15:]) / 15
    print(f"FIG thrust 0.75: climb {climb:.3f} m/s, expected {up:.3f}")
    assert 0.8 * up <= climb <= 1.2 * up, (climb, up)
    assert all(abs(t["roll"]) < 3.0 for t in got[-15:])
    # stream stops: after GUIDED_TIMEOUT_S the vehicle levels and holds its height
    stream(st, c, lambda: c.mav.set_attitude_target_send(0, 1, 1, RATES_IGNORED, q, 0, 0, 0, 0.5), 2.0)
    st.wait_sim(4.0)
    t = truth(st)
    assert abs(t["roll"]) < 3.0 and abs(t["vd"]) < 0.3, t
    # THROTTLE_IGNORE is rejected (hold position: GUIDED back to its WP sub-mode)
    c.mav.set_attitude_target_send(0, 1, 1, RATES_IGNORED | 0x40, q, 0, 0, 0, 0.5)
    assert st.wait_until(lambda s: s.fc.mode.sub == "wp", 3.0)
    assert not st.server.handler_errors
