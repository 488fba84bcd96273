"""Mission protocol (missions, fences, rallies) with a real pymavlink client over loopback."""

from __future__ import annotations

import pytest

from gcs_harness import M2, SimThread, client, collect, drain, wait_msg

MT_MISSION, MT_FENCE, MT_RALLY = 0, 1, 2


@pytest.fixture
def st(tmp_path):
    s = SimThread(speedup=4.0, state_dir=tmp_path / "state")
    yield s
    s.close()


def connect(st):
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT") is not None
    return c


def items(home, n):
    lat0, lon0 = int(home[0] * 1e7), int(home[1] * 1e7)
    return [(M2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M2.MAV_CMD_NAV_WAYPOINT, lat0 + 100 * i, lon0 + 50 * i, 10.0 + i)
            for i in range(n)]


def upload(c, wps, mtype=MT_MISSION, use_float=False):
    """Upload like a GCS: count, then answer every request; returns the final MISSION_ACK."""
    c.mav.mission_count_send(1, 1, len(wps), mtype)
    while True:
        m = wait_msg(c, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 10)
        assert m is not None, "no request"
        if m.get_type() == "MISSION_ACK":
            return m
        assert m.mission_type == mtype
        frame, cmd, x, y, z = wps[m.seq]
        if use_float:
            c.mav.mission_item_send(1, 1, m.seq, frame - 3 if frame >= 5 else frame, cmd, 0, 1, 0, 0, 0, 0,
                                    x * 1e-7, y * 1e-7, z, mtype)
        else:
            c.mav.mission_item_int_send(1, 1, m.seq, frame, cmd, 0, 1, 0, 0, 0, 0, x, y, z, mtype)


def download(c, mtype=MT_MISSION, use_int=True):
    c.mav.mission_request_list_send(1, 1, mtype)
    cnt = wait_msg(c, "MISSION_COUNT", 10, lambda m: m.mission_type == mtype)
    assert cnt is not None
    out = []
    for seq in range(cnt.count):
        if use_int:
            c.mav.mission_request_int_send(1, 1, seq, mtype)
            m = wait_msg(c, "MISSION_ITEM_INT", 10, lambda m: m.seq == seq)
        else:
            c.mav.mission_request_send(1, 1, seq, mtype)
            m = wait_msg(c, "MISSION_ITEM", 10, lambda m: m.seq == seq)
        assert m is not None and m.mission_type == mtype
        out.append(m)
    c.mav.mission_ack_send(1, 1, M2.MAV_MISSION_ACCEPTED, mtype)
    return out


def test_empty_lists_then_upload_download_clear(st):
    c = connect(st)
    st.wait_until(lambda s: s.fc.est.gps_ok, 20)
    home_items = download(c)
    assert len(home_items) == 1 and home_items[0].command == M2.MAV_CMD_NAV_WAYPOINT    # item 0 = home
    assert download(c, MT_FENCE) == [] and download(c, MT_RALLY) == []
    from quad_sitl.link.vehicle_state import home
    h = home(st.server)
    wps = [(M2.MAV_FRAME_GLOBAL, M2.MAV_CMD_NAV_WAYPOINT, int(h[0] * 1e7), int(h[1] * 1e7), h[2])] + items(h, 3)
    ack = upload(c, wps)
    assert ack.type == M2.MAV_MISSION_ACCEPTED and ack.mission_type == MT_MISSION
    got = download(c)
    assert len(got) == 4
    for m, (frame, cmd, x, y, z) in zip(got[1:], wps[1:]):
        assert (m.frame, m.command, m.x, m.y, m.z) == (frame, cmd, x, y, pytest.approx(z))
    floats = download(c, use_int=False)                              # deprecated MISSION_REQUEST path
    assert floats[2].x == pytest.approx(wps[2][2] * 1e-7, abs=1e-6)
    assert st.server.protocol("mission").count == 4
    # fence points upload too (kept, not enforced)
    fence = [(M2.MAV_FRAME_GLOBAL_INT, M2.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, x, y, 0.0)
             for _, _, x, y, _ in items(h, 4)]
    assert upload(c, fence, MT_FENCE).type == M2.MAV_MISSION_ACCEPTED
    assert len(download(c, MT_FENCE)) == 4
    # set current -> MISSION_CURRENT
    c.mav.mission_set_current_send(1, 1, 2)
    assert wait_msg(c, "MISSION_CURRENT", 5, lambda m: m.seq == 2) is not None
    # persisted in the state dir, off the tick: a fresh unit (a reboot, which closes the old one
    # and so flushes it) loads it
    from quad_sitl.link.protocols.mission import Mission
    st.server.protocol("mission").flush()
    assert Mission(st.server).count == 4 and len(Mission(st.server).items(MT_FENCE)) == 4
    c.mav.mission_clear_all_send(1, 1, M2.MAV_MISSION_TYPE_ALL)
    assert wait_msg(c, "MISSION_ACK", 5).type == M2.MAV_MISSION_ACCEPTED
    assert len(download(c)) == 1 and download(c, MT_FENCE) == []


def test_float_items_out_of_order_and_bad_requests(st):
    c = connect(st)
    from quad_sitl.link.vehicle_state import home
    h = home(st.server)
    wps = [(M2.MAV_FRAME_GLOBAL, M2.MAV_CMD_NAV_WAYPOINT, 0, 0, 0.0)] + items(h, 2)
    assert upload(c, wps, use_float=True).type == M2.MAV_MISSION_ACCEPTED
    got = download(c)
    assert abs(got[1].x - wps[1][2]) <= 50 and got[2].frame == M2.MAV_FRAME_GLOBAL_RELATIVE_ALT   # float32 lat
    drain(c)
    c.mav.mission_request_int_send(1, 1, 50, MT_MISSION)
    assert wait_msg(c, "MISSION_ACK", 5).type == M2.MAV_MISSION_INVALID_SEQUENCE
    c.mav.mission_count_send(1, 1, 3, MT_RALLY)
    assert wait_msg(c, "MISSION_REQUEST_INT", 5, lambda m: m.seq == 0) is not None
    c.mav.mission_item_int_send(1, 1, 2, 6, M2.MAV_CMD_NAV_RALLY_POINT, 0, 1, 0, 0, 0, 0, 1, 2, 3.0, MT_RALLY)
    msgs = collect(c, 1.0, ["MISSION_ACK", "MISSION_REQUEST_INT"])
    assert any(m.get_type() == "MISSION_ACK" and m.type == M2.MAV_MISSION_INVALID_SEQUENCE for m in msgs)
    assert any(m.get_type() == "MISSION_REQUEST_INT" and m.seq == 0 for m in msgs)         # asked again
    c.mav.mission_count_send(1, 1, 5000, MT_MISSION)
    assert wait_msg(c, "MISSION_ACK", 5, lambda m: m.mission_type == MT_MISSION).type == M2.MAV_MISSION_NO_SPACE
    c.mav.mission_request_list_send(1, 1, 7)
    assert wait_msg(c, "MISSION_ACK", 5).type == M2.MAV_MISSION_UNSUPPORTED
    assert not st.server.handler_errors
