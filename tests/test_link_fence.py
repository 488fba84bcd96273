"""The geofence seen by a ground station: a real pymavlink client over loopback (issue 9).

FENCE_ENABLE=1 with a 50 m circle: the vehicle flown north at 3 m/s (GUIDED velocity targets)
stops near 50 m and the breach is reported as ArduCopter 4.5.7 reports it (checked on the SITL
binary): STATUSTEXT severity NOTICE "Fence Breached", HEARTBEAT custom_mode RTL, FENCE_STATUS
breach_status 1 / breach_count 1 / FENCE_BREACH_BOUNDARY, SYS_STATUS GEOFENCE present and enabled
but not healthy. A polygon uploaded as MAV_MISSION_TYPE_FENCE items is enforced too.
"""

from __future__ import annotations

import math

import pytest

from gcs_harness import M2, SimThread, command, gps_client, set_mode, take_off, wait_msg
from mavlink_defs import modes as M

VEL_ONLY = 0xFC7
GEO = M2.MAV_SYS_STATUS_GEOFENCE


@pytest.fixture
def st():
    s = SimThread(speedup=8.0)
    with s.lock:
        s.params.set("FENCE_ENABLE", 1)
        s.params.set("FENCE_RADIUS", 50)
    yield s
    s.close()


def geofence_bits(m):
    return tuple(bool(x & GEO) for x in (m.onboard_control_sensors_present, m.onboard_control_sensors_enabled,
                                         m.onboard_control_sensors_health))


def test_circle_fence_stops_near_50m_and_reports_the_breach(st):
    c = gps_client(st)
    for msg_id in (M2.MAVLINK_MSG_ID_SYS_STATUS, M2.MAVLINK_MSG_ID_FENCE_STATUS):
        assert command(c, M2.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 200000).result == M2.MAV_RESULT_ACCEPTED
    ok = wait_msg(c, "SYS_STATUS")
    assert geofence_bits(ok) == (True, True, True)
    fs = wait_msg(c, "FENCE_STATUS")
    assert (fs.breach_status, fs.breach_count, fs.breach_type) == (0, 0, M2.FENCE_BREACH_NONE)
    take_off(st, c, 10.0)
    peak = [0.0]
    breach_r = []

    def fly(s):
        p = s.plant.snap
        r = math.hypot(p.pn, p.pe)
        peak[0] = max(peak[0], r)
        if s.fc.fence.breaches and not breach_r:
            breach_r.append(r)
        return s.fc.mode_num == M.RTL and r < peak[0] - 5.0      # turned back

    got = []                      # read as it comes (a backlog of datagrams would overflow the socket)
    end = st.sim.time_s + 40.0
    while st.sim.time_s < end and not st.wait_until(fly, 0.2):
        c.mav.set_position_target_local_ned_send(0, 1, 1, M2.MAV_FRAME_LOCAL_NED, VEL_ONLY, 0, 0, 0,
                                                 3.0, 0, 0, 0, 0, 0, 0, 0)
        while (m := c.recv_match(blocking=False)) is not None:
            got.append(m)
    print(f"FIG fence 50 m: breached at {breach_r[0]:.2f} m, farthest {peak[0]:.2f} m")
    assert 49.5 <= breach_r[0] <= 51.0 and peak[0] < 55.0
    texts = [(m.severity, m.text) for m in got if m.get_type() == "STATUSTEXT" and "Fence" in m.text]
    assert texts == [(M2.MAV_SEVERITY_NOTICE, "Fence Breached")]
    hb = [m for m in got if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
    assert hb[-1].custom_mode == M.RTL
    fs = [m for m in got if m.get_type() == "FENCE_STATUS" and m.breach_status == 1]
    assert (fs[0].breach_count, fs[0].breach_type, fs[0].breach_mitigation) == (1, M2.FENCE_BREACH_BOUNDARY,
                                                                                M2.FENCE_MITIGATE_NONE)
    assert fs[0].breach_time > 0
    bad = [m for m in got if m.get_type() == "SYS_STATUS" and not m.onboard_control_sensors_health & GEO]
    assert bad and geofence_bits(bad[0]) == (True, True, False)
    # DO_FENCE_ENABLE 0: no longer enabled, the breach cleared, FENCE_STATUS stops
    assert command(c, M2.MAV_CMD_DO_FENCE_ENABLE, 0).result == M2.MAV_RESULT_ACCEPTED
    off = wait_msg(c, "SYS_STATUS", 5, lambda m: not m.onboard_control_sensors_enabled & GEO)
    assert geofence_bits(off) == (True, False, True)
    assert command(c, M2.MAV_CMD_DO_FENCE_ENABLE, 7).result == M2.MAV_RESULT_FAILED


def upload_fence(c, items):
    c.mav.mission_count_send(1, 1, len(items), M2.MAV_MISSION_TYPE_FENCE)
    while True:
        m = wait_msg(c, ["MISSION_REQUEST_INT", "MISSION_ACK"], 5)
        assert m is not None
        if m.get_type() == "MISSION_ACK":
            return m.type
        cmd, count, lat, lon = items[m.seq]
        c.mav.mission_item_int_send(1, 1, m.seq, M2.MAV_FRAME_GLOBAL, cmd, 0, 1, count, 0, 0, 0,
                                    lat, lon, 0, M2.MAV_MISSION_TYPE_FENCE)


def test_uploaded_polygon_refuses_arming_outside(st):
    c = gps_client(st)
    with st.lock:
        st.params.set("FENCE_TYPE", 4)
        lat, lon = st.sim.fc.est.lat_deg, st.sim.fc.est.lon_deg
    d = 1e7 / 111319.49                                    # degE7 per metre of latitude
    k = 1.0 / math.cos(math.radians(lat))
    corners = [(100, -50), (200, -50), (200, 50), (100, 50)]  # an inclusion zone 100..200 m north
    items = [(M2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4, int(lat * 1e7 + n * d), int(lon * 1e7 + e * d * k))
             for n, e in corners]
    assert upload_fence(c, items) == M2.MAV_MISSION_ACCEPTED
    assert st.wait_until(lambda s: s.fc.fence.breaches != 0, 2.0)
    assert set_mode(c, M.LOITER).result == M2.MAV_RESULT_ACCEPTED
    ack = command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == M2.MAV_RESULT_FAILED
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: m.text == "PreArm: vehicle outside fence") is not None
