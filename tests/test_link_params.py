"""Parameter protocol with real pymavlink clients over loopback, in-process and `quad-sitl run`.

List (count, indices, types, values, banner), set + PARAM_VALUE broadcast to two clients, read
by name/index, refused sets (range, NaN, unknown, wrong type) that change nothing, live gain
change in the FC, Copter 3.2 names, persistence across restarts, --wipe, --defaults files,
kill -9 during a set loop, and the reboot command.
"""

from __future__ import annotations

import math
import time

import pytest

from gcs_harness import M2, arm_when_ready, RunProcess, SimThread, client, collect, command, drain, wait_msg
from quad_sitl.params.store import ParamStore, float32

REPO_PARM = __import__("gcs_harness").REPO / "examples" / "params" / "thesis_table_3_2_copter32.parm"


@pytest.fixture
def make(tmp_path):
    made = []

    def _make(endpoints=("udpin:127.0.0.1:0",), **kw):
        st = SimThread(endpoints, state_dir=kw.pop("state_dir", tmp_path / "state"), **kw)
        made.append(st)
        return st

    yield _make
    for st in made:
        st.close()


def fetch_all(c, expected: int, timeout=20.0, texts=None) -> dict:
    """PARAM_REQUEST_LIST; {index: PARAM_VALUE}; STATUSTEXTs seen meanwhile go to ``texts``."""
    c.mav.param_request_list_send(1, 1)
    got, dup, deadline = {}, 0, time.monotonic() + timeout
    while len(got) < expected and time.monotonic() < deadline:
        m = c.recv_match(type=["PARAM_VALUE", "STATUSTEXT"], blocking=True, timeout=0.2)
        if m is not None and m.get_type() == "STATUSTEXT":
            if texts is not None:
                texts.append((len(got), m.text))
            continue
        if m is None or m.param_index == 65535:
            continue
        dup += m.param_index in got
        got[m.param_index] = m
    assert dup == 0, f"{dup} indices sent twice"
    return got


def set_param(c, name, value, ptype=M2.MAV_PARAM_TYPE_REAL32, timeout=10.0):
    c.mav.param_set_send(1, 1, name.encode(), value, ptype)
    return wait_msg(c, "PARAM_VALUE", timeout, lambda m: m.param_id == name)


def read_param(c, name=None, index=-1, timeout=10.0):
    c.mav.param_request_read_send(1, 1, (name or "").encode(), index)
    return wait_msg(c, "PARAM_VALUE", timeout, lambda m: name is None or m.param_id == name)


def test_full_list_count_indices_types_values_and_banner(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT") is not None
    store = st.params
    n = store.count
    texts = []
    got = fetch_all(c, n, texts=texts)
    assert texts and texts[0][0] == 0 and texts[0][1].startswith("ArduCopter V4"), texts   # banner first
    assert sorted(got) == list(range(n))
    for i, m in got.items():
        name = store.name_at(i)
        assert m.param_id == name and m.param_count == n
        assert m.param_type == store.mav_type(name)
        assert m.param_value == float32(store.values_as_float(name))
    assert {m.param_type for m in got.values()} <= {2, 4, 6, 9}


def test_set_is_broadcast_to_two_clients_and_read_back(make):
    st = make(["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"])
    a = client(f"udpout:127.0.0.1:{st.port(0)}")
    b = client(f"tcp:127.0.0.1:{st.port(1)}")
    for c in (a, b):
        assert wait_msg(c, "HEARTBEAT") is not None
        drain(c)
    m = set_param(a, "ATC_RAT_RLL_P", 0.15)
    assert m is not None and m.param_index == 65535 and m.param_value == float32(0.15)
    mb = wait_msg(b, "PARAM_VALUE", 10, lambda m: m.param_id == "ATC_RAT_RLL_P")
    assert mb is not None and mb.param_index == 65535 and mb.param_value == float32(0.15)
    assert st.params.get("ATC_RAT_RLL_P") == pytest.approx(0.15)
    by_name = read_param(b, "ATC_RAT_RLL_P")
    assert by_name.param_index == 65535 and by_name.param_value == float32(0.15)
    i = st.params.index_of("FLTMODE3")
    by_index = read_param(b, None, i)
    assert by_index.param_id == "FLTMODE3" and by_index.param_index == i
    b.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)              # unknown: no reply (ArduPilot)
    b.mav.param_request_read_send(1, 1, b"", 30000)
    assert not [m for m in collect(b, 1.0, "PARAM_VALUE") if m.param_id in ("NO_SUCH_PARAM", "")]
    # an unchanged value is still echoed
    assert set_param(b, "ATC_RAT_RLL_P", 0.15) is not None


@pytest.mark.parametrize("name, value, ptype, words", [
    ("ATC_RAT_RLL_P", 50.0, 9, ["ATC_RAT_RLL_P", "50", "0..2"]),
    ("ATC_RAT_RLL_P", float("nan"), 9, ["ATC_RAT_RLL_P", "nan", "0..2"]),
    ("ATC_RAT_RLL_P", -0.5, 9, ["ATC_RAT_RLL_P", "-0.5", "0..2"]),
    ("ATC_RAT_RLL_P", 0.1, M2.MAV_PARAM_TYPE_INT8, ["ATC_RAT_RLL_P", "type 2", "0..2"]),
    ("FLTMODE1", 2.5, 9, ["FLTMODE1", "2.5", "0..29"]),
    ("FLTMODE1", 5.0, 0, ["FLTMODE1", "type 0", "0..29"]),
    ("SIM_RATE_HZ", float("inf"), 9, ["SIM_RATE_HZ", "inf", "400..2000"]),
])
def test_refused_set_changes_nothing_and_explains(make, name, value, ptype, words):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT") is not None
    before, version = dict(st.params.items()), st.params.version
    c.mav.param_set_send(1, 1, name.encode(), value, ptype)
    msgs = collect(c, 1.5, ["STATUSTEXT", "PARAM_VALUE"])
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    assert any(all(w in t for w in words) for t in texts), texts
    pv = [m for m in msgs if m.get_type() == "PARAM_VALUE" and m.param_id == name]
    assert len(pv) == 1 and pv[0].param_value == float32(before[name]) and pv[0].param_index == 65535
    assert dict(st.params.items()) == before and st.params.version == version
    assert not st.params.is_saved(name)


def test_unknown_name_gets_statustext_only(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT") is not None
    before = dict(st.params.items())
    c.mav.param_set_send(1, 1, b"ATC_RAT_RLX_P", 1.0, 9)
    msgs = collect(c, 1.5, ["STATUSTEXT", "PARAM_VALUE"])
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    assert any("ATC_RAT_RLX_P=1" in t and "unknown" in t and "ATC_RAT_RLL_P?" in t for t in texts), texts
    assert not [m for m in msgs if m.get_type() == "PARAM_VALUE"]
    assert dict(st.params.items()) == before


def test_live_gain_change_reaches_the_fc_and_legacy_names_convert(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT") is not None
    pid = st.sim.fc.attitude.pid_roll
    assert pid.kp == pytest.approx(st.params.get("ATC_RAT_RLL_P"))
    assert set_param(c, "ATC_RAT_RLL_D", 0.0061) is not None
    assert st.wait_until(lambda s: s.fc.attitude.pid_roll.kd == pytest.approx(0.0061), 1.0)
    c.mav.param_set_send(1, 1, b"RATE_RLL_P", 0.164, 9)                 # Copter 3.2 name (thesis Table 3.2)
    m = wait_msg(c, "PARAM_VALUE", 10, lambda m: m.param_id == "ATC_RAT_RLL_P")
    assert m is not None and m.param_value == pytest.approx(0.1476, abs=1e-6)
    assert st.wait_until(lambda s: abs(s.fc.attitude.pid_roll.kp - 0.1476) < 1e-6, 1.0)


def test_store_changes_from_elsewhere_are_broadcast(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT") is not None
    with st.lock:
        st.params.set("PILOT_SPEED_UP", 300, source="test")
    m = wait_msg(c, "PARAM_VALUE", 10, lambda m: m.param_id == "PILOT_SPEED_UP")
    assert m is not None and m.param_value == 300 and m.param_index == 65535


# --- quad-sitl run: persistence, --wipe, --defaults, kill -9, reboot ----------------------------
def test_persistence_wipe_and_reboot(tmp_path):
    state = tmp_path / "state"
    run = RunProcess(state_dir=state, speedup="4")
    try:
        c = run.connect()
        assert set_param(c, "ATC_RAT_RLL_P", 0.155).param_value == float32(0.155)
        assert set_param(c, "ATC_RAT_PIT_I", 0.11) is not None
        # reboot: refused while armed, then restarts with the saved params
        assert arm_when_ready(c, force=True).result == M2.MAV_RESULT_ACCEPTED
        ack = command(c, M2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
        assert ack.result == M2.MAV_RESULT_FAILED
        assert command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196).result == M2.MAV_RESULT_ACCEPTED
        t_before = 0
        while t_before < 6000:                                             # 6 s of uptime first
            c.mav.command_long_send(1, 1, M2.MAV_CMD_REQUEST_MESSAGE, 0, M2.MAVLINK_MSG_ID_SYSTEM_TIME, 0, 0, 0, 0, 0, 0)
            t_before = wait_msg(c, "SYSTEM_TIME", 10).time_boot_ms
            time.sleep(0.2)
        ack = command(c, M2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
        assert ack.result == M2.MAV_RESULT_ACCEPTED
        time.sleep(0.2)
        drain(c)
        c.mav.command_long_send(1, 1, M2.MAV_CMD_REQUEST_MESSAGE, 0, M2.MAVLINK_MSG_ID_SYSTEM_TIME, 0, 0, 0, 0, 0, 0)
        t_after = wait_msg(c, "SYSTEM_TIME", 10).time_boot_ms
        assert t_after < t_before, (t_before, t_after)                   # the FC restarted
        assert read_param(c, "ATC_RAT_RLL_P").param_value == float32(0.155)
    finally:
        assert run.stop() == 0
    run = RunProcess(state_dir=state)
    try:
        c = run.connect()
        assert read_param(c, "ATC_RAT_RLL_P").param_value == float32(0.155)
        assert read_param(c, "ATC_RAT_PIT_I").param_value == float32(0.11)
    finally:
        run.stop()
    run = RunProcess("--wipe", state_dir=state)
    try:
        c = run.connect()
        assert read_param(c, "ATC_RAT_RLL_P").param_value == float32(0.135)
    finally:
        run.stop()
    assert ParamStore(state_dir=state).get("ATC_RAT_PIT_I") == ParamStore().get("ATC_RAT_PIT_I")


def test_defaults_files_mission_planner_mavproxy_and_copter32(tmp_path):
    mp = tmp_path / "mp.param"
    mp.write_text("# Mission Planner\nATC_RAT_PIT_P,0.125\nPILOT_SPEED_UP,333\n")
    mavproxy = tmp_path / "mavproxy.parm"
    mavproxy.write_text("ATC_RAT_YAW_P    0.3\nLAND_SPEED       40   # comment\n")
    state = tmp_path / "state"
    with ParamStore(state_dir=state) as saved:                # a saved value wins over defaults
        saved.set("LAND_SPEED", 45)
    run = RunProcess("--defaults", str(mp), "--defaults", str(mavproxy), "--defaults", str(REPO_PARM),
                     state_dir=state)
    try:
        c = run.connect()
        want = {"ATC_RAT_PIT_P": 0.1476, "PILOT_SPEED_UP": 333, "ATC_RAT_YAW_P": 0.18, "LAND_SPEED": 45,
                "ATC_RAT_RLL_P": 0.1476, "ATC_RAT_RLL_D": 0.0036, "ATC_RAT_PIT_I": 0.0765}
        for name, value in want.items():
            m = read_param(c, name)
            assert m is not None and m.param_value == pytest.approx(value, rel=1e-6), name
    finally:
        run.stop()


def test_kill_9_during_a_set_loop_leaves_a_loadable_store(tmp_path):
    state = tmp_path / "state"
    run = RunProcess(state_dir=state, speedup="10")
    values = [round(0.05 + 0.001 * i, 3) for i in range(400)]
    sent = 0
    try:
        c = run.connect()
        t0 = time.monotonic()
        for v in values:
            c.mav.param_set_send(1, 1, b"ATC_RAT_RLL_P", v, 9)
            c.mav.param_set_send(1, 1, b"ATC_RAT_PIT_P", v, 9)
            sent += 1
            if sent == 150:
                assert wait_msg(c, "PARAM_VALUE", 10, lambda m: m.param_id == "ATC_RAT_PIT_P") is not None
            if sent > 150 and time.monotonic() - t0 > 0.3:
                break
            time.sleep(0.001)
    finally:
        run.kill()                                                          # SIGKILL mid-loop
    store = ParamStore(state_dir=state)
    assert store.warnings == []
    assert float32(store.get("ATC_RAT_RLL_P")) in {float32(v) for v in values[:sent]}
    assert not list(state.glob(".params.parm.*.tmp"))
    run = RunProcess(state_dir=state)
    try:
        c = run.connect()
        m = read_param(c, "ATC_RAT_RLL_P")
        assert m is not None and math.isclose(m.param_value, float32(store.get("ATC_RAT_RLL_P")))
    finally:
        run.stop()


def test_floods_and_garbage_leave_the_store_intact(make):
    import random

    st = make(speedup=8.0)
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT") is not None
    before, version = dict(st.params.items()), st.params.version
    rnd = random.Random(5)
    t0 = st.sim.time_us
    for i in range(1500):
        c.mav.param_request_list_send(1, 1)
        name = bytes(rnd.randrange(1, 256) for _ in range(rnd.randrange(0, 17)))
        c.mav.param_set_send(1, 1, name, rnd.choice([float("nan"), 1e30, -1e30, 0.0, 7.0]), rnd.randrange(0, 256))
        c.mav.param_request_read_send(1, 1, name, rnd.randrange(-32768, 32768))
        if i % 100 == 0:
            c.port.sendto(bytes(rnd.randrange(256) for _ in range(300)), c.destination_addr)   # garbage bytes
    st.wait_sim(1.0)
    assert st.sim.time_us > t0 and st.error is None
    # the flood is parsed within the link's CPU budget: wait until every byte sent was read and parsed
    link, sent = st.server.links[0], c.mav.total_bytes_sent + 15 * 300
    done = st.wait_until(lambda sim: link.stats.rx_bytes >= sent and not link.rx_backlog, sim_timeout=300,
                         wall_timeout=60)
    assert done, (link.stats.as_dict(), len(link.rx_backlog), st.server.input_budget.tokens_s)
    assert dict(st.params.items()) == before and st.params.version == version
    assert not st.server.handler_errors and st.server.internal_errors == 0
    drain(c)
    got = fetch_all(c, st.params.count)                       # still serves a clean list afterwards
    assert sorted(got) == list(range(st.params.count))
