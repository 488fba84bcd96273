"""AUTO flies the stored mission: a real pymavlink client over loopback, the sim at 30x.

What ArduCopter 4.5.7 SITL answered to the same (checked against the binary, instance 1):
armed AUTO without a mission -> COMMAND_ACK FAILED + "Mode change to AUTO failed: init failed";
arming in AUTO -> "Arm: AUTO mode not armable" (this project prefixes every arming check with
"PreArm: ", see quad_sitl/fc/arming.py); a good upload -> MISSION_ACK ACCEPTED +
"Flight plan received"; an item out of order -> MISSION_ACK INVALID_SEQUENCE; an unknown command
(and DO_SET_ROI_LOCATION / DO_SET_ROI_NONE) -> UNSUPPORTED; latitude / longitude out of range -> INVALID_PARAM5_X / INVALID_PARAM6_Y;
MISSION_COUNT 651 -> NO_SPACE + "Only 650 items are supported"; each started item ->
"Mission: N <type>", each reached navigation item -> MISSION_ITEM_REACHED.
"""

from __future__ import annotations

import math

import pytest

from gcs_harness import M2, REPO, SimThread, client, command, wait_msg
from mavlink_defs import modes as M
from quad_sitl.params.store import ParamStore

SPEEDUP = 30.0


@pytest.fixture
def st(tmp_path):
    params = ParamStore(state_dir=tmp_path / "state")
    params.set("CAM1_TYPE", 1)
    s = SimThread(speedup=SPEEDUP, state_dir=tmp_path / "state", params=params)
    yield s
    s.close()


def loc(home, dn, de):
    lat = home[0] + dn / 111319.5
    lon = home[1] + de / (111319.5 * math.cos(math.radians(home[0])))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def item(cmd, xy=(0, 0), alt=0.0, p1=0.0, p2=0.0, p3=0.0, p4=0.0, frame=M2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    return (frame, cmd, p1, p2, p3, p4, xy[0], xy[1], alt)


def upload(c, items, gap_at=None):
    """Answer the vehicle's requests like a GCS (item 0 = home placeholder); returns the
    MISSION_ACK. ``gap_at``: send item gap_at + 1 when gap_at is asked for."""
    allitems = [item(M2.MAV_CMD_NAV_WAYPOINT, frame=M2.MAV_FRAME_GLOBAL_INT)] + list(items)
    c.mav.mission_count_send(1, 1, len(allitems), 0)
    while True:
        m = wait_msg(c, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 10)
        assert m is not None, "the vehicle stopped asking"
        if m.get_type() == "MISSION_ACK":
            return m
        seq = m.seq + 1 if gap_at is not None and m.seq == gap_at else m.seq
        f, cmd, p1, p2, p3, p4, x, y, z = allitems[seq]
        c.mav.mission_item_int_send(1, 1, seq, f, cmd, 0, 1, p1, p2, p3, p4, x, y, z, 0)
        if gap_at is not None and seq != m.seq:
            return wait_msg(c, "MISSION_ACK", 10)


def ready_client(st):
    """A pymavlink client once the vehicle has a position estimate; (client, location)."""
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(c, "HEARTBEAT", 10) is not None
    assert st.wait_until(lambda s: s.fc.est.gps_ok and s.fc.est.healthy, 60)
    with st.lock:
        return c, st.sim.fc.current_location()


def download_commands(c):
    c.mav.mission_request_list_send(1, 1, 0)
    n = wait_msg(c, "MISSION_COUNT", 10).count
    out = []
    for seq in range(1, n):
        c.mav.mission_request_int_send(1, 1, seq, 0)
        out.append(wait_msg(c, "MISSION_ITEM_INT", 10, lambda m: m.seq == seq).command)
    return out


def test_bad_uploads_keep_the_old_mission_and_auto_needs_one(st):
    c, home = ready_client(st)
    # armed without a mission: AUTO refused with ArduCopter's reason
    assert command(c, M2.MAV_CMD_DO_SET_MODE, 1, M.GUIDED).result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.fc.arm()[0], 30)
    ack = command(c, M2.MAV_CMD_DO_SET_MODE, 1, M.AUTO)
    assert ack.result == M2.MAV_RESULT_FAILED
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: m.text == "Mode change to AUTO failed: init failed")
    with st.lock:
        st.sim.fc.disarm(force=True)
    good = [item(M2.MAV_CMD_NAV_TAKEOFF, alt=10), item(M2.MAV_CMD_NAV_WAYPOINT, loc(home, 20, 0), 10),
            item(M2.MAV_CMD_NAV_LAND)]
    assert upload(c, good).type == M2.MAV_MISSION_ACCEPTED
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: m.text == "Flight plan received")
    stored = [M2.MAV_CMD_NAV_TAKEOFF, M2.MAV_CMD_NAV_WAYPOINT, M2.MAV_CMD_NAV_LAND]
    assert download_commands(c) == stored
    assert st.params.get("MIS_TOTAL") == 4                              # home included, as 4.5.7
    # no DO_LAND_START in the mission; a set-current past the end
    assert command(c, M2.MAV_CMD_DO_LAND_START).result == M2.MAV_RESULT_FAILED
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: m.text == "Unable to start landing sequence")
    assert command(c, M2.MAV_CMD_DO_SET_MISSION_CURRENT, 9).result == M2.MAV_RESULT_DENIED
    wp = (M2.MAV_CMD_NAV_WAYPOINT,)
    cases = [
        (dict(items=good + [item(*wp, loc(home, 5, 5), 5)], gap_at=2), M2.MAV_MISSION_INVALID_SEQUENCE),
        (dict(items=[item(*wp, loc(home, 5, 0), 5), item(31000)]), M2.MAV_MISSION_UNSUPPORTED),
        (dict(items=[item(*wp, (950000000, 0), 5)]), M2.MAV_MISSION_INVALID_PARAM5_X),
        (dict(items=[item(*wp, (0, 1900000000), 5)]), M2.MAV_MISSION_INVALID_PARAM6_Y),
        (dict(items=[item(M2.MAV_CMD_DO_SET_ROI_LOCATION, loc(home, 5, 5))]), M2.MAV_MISSION_UNSUPPORTED),
    ]
    for kw, want in cases:
        assert upload(c, **kw).type == want, kw
        assert download_commands(c) == stored, f"the old mission changed after {want}"
    c.mav.mission_count_send(1, 1, 651, 0)
    assert wait_msg(c, "MISSION_ACK", 5).type == M2.MAV_MISSION_NO_SPACE
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: m.text == "Only 650 items are supported")
    assert download_commands(c) == stored
    # arming in AUTO is refused as ArduCopter does
    assert command(c, M2.MAV_CMD_DO_SET_MODE, 1, M.AUTO).result == M2.MAV_RESULT_ACCEPTED
    assert command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M2.MAV_RESULT_FAILED
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: m.text == "PreArm: AUTO mode not armable")


def test_mission_flies_to_the_end_and_persists(st, tmp_path):
    c, home = ready_client(st)
    items = [item(M2.MAV_CMD_NAV_TAKEOFF, alt=8),
             item(M2.MAV_CMD_NAV_WAYPOINT, loc(home, 15, 0), 8, p1=1),
             item(M2.MAV_CMD_DO_DIGICAM_CONTROL, (1, 0)),
             item(M2.MAV_CMD_DO_JUMP, p1=2, p2=1),
             item(M2.MAV_CMD_NAV_WAYPOINT, loc(home, 15, 15), 10),
             item(M2.MAV_CMD_NAV_LAND)]
    assert upload(c, items).type == M2.MAV_MISSION_ACCEPTED
    assert command(c, M2.MAV_CMD_DO_SET_MODE, 1, M.GUIDED).result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.fc.arm()[0], 30)
    assert command(c, M2.MAV_CMD_DO_SET_MODE, 1, M.AUTO).result == M2.MAV_RESULT_ACCEPTED
    c.mav.request_data_stream_send(1, 1, M2.MAV_DATA_STREAM_EXTENDED_STATUS, 4, 1)
    assert command(c, M2.MAV_CMD_MISSION_START).result == M2.MAV_RESULT_ACCEPTED
    reached, texts, shots, currents, nav = [], [], [], set(), []
    seq = 0
    end = st.sim.time_us + int(150e6)
    while st.sim.time_us < end:
        m = wait_msg(c, ["MISSION_ITEM_REACHED", "STATUSTEXT", "CAMERA_FEEDBACK", "MISSION_CURRENT",
                         "NAV_CONTROLLER_OUTPUT"], 5)
        if m is None:
            continue
        t = m.get_type()
        if t == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        elif t == "STATUSTEXT":
            texts.append(m.text)
            if m.text == "Disarming motors":
                break
        elif t == "CAMERA_FEEDBACK":
            shots.append(m)
        elif t == "NAV_CONTROLLER_OUTPUT":
            nav.append((seq, m.wp_dist, m.target_bearing))
        else:
            currents.add(m.seq)
            seq = m.seq
    # the jump repeats item 2 once; LAND is never "reached": touchdown disarms
    assert reached == [1, 2, 2, 5], (reached, texts)
    for text in ("Mission: 1 Takeoff", "Mission: 2 WP", "Mission: 3 DigiCamCtrl", "Mission: 4 Jump 1/1",
                 "Reached command #2", "Mission: 5 WP", "Mission: 6 Land"):
        assert text in texts, (text, texts)
    assert {1, 2, 5, 6} <= currents
    assert [s.img_idx for s in shots] == [1, 2]                 # one picture per pass
    north = [(d, b) for q, d, b in nav if q == 2 and d > 3]      # the 15 m leg north: as 4.5.7 SITL,
    assert north and max(d for d, _ in north) <= 16 and all(min(b, 360 - b) <= 3 for _, b in north), north
    east = [(d, b) for q, d, b in nav if q == 5 and d > 3]       # horizontal distance (m), bearing 0..359
    # the east leg starts at the corner's turn: judged by cross-track (integer bearing x distance);
    # lockstep flights give 0.42 m at 8 m (3 deg), a loaded wall-paced run 0.49 m (94 deg at 7 m)
    cross_m = [abs(d * math.sin(math.radians(b - 90))) for d, b in east]
    assert east and max(cross_m) <= 0.8, sorted(set(east))
    with st.lock:
        fc = st.sim.fc
        assert not fc.armed     # (the disarm resets the mission to item 1, as ArduCopter)
        n, e, _ = fc.location_to_ned(home[0], home[1], 0.0)
        dn, de = fc.est.pn - n, fc.est.pe - e
    assert math.hypot(dn - 15.0, de - 15.0) < 1.5, (dn, de)    # landed under the last waypoint
    assert abs(shots[0].lat * 1e-7 - (home[0] + 15 / 111319.5)) < 2e-5
    # the mission is in the state dir: a new vehicle has it
    st2 = SimThread(speedup=SPEEDUP, state_dir=tmp_path / "state")
    try:
        assert len(st2.sim.fc.mission.items) == len(items)
        assert st2.sim.fc.mission.cmd(4).id == M2.MAV_CMD_DO_JUMP
    finally:
        st2.close()


# --- QGC WPL 110 files, the headless scenario and `quad-sitl run --mission` ---------------------
EXAMPLE = REPO / "examples" / "scenarios"


def test_waypoints_file_round_trip_and_bad_lines(tmp_path):
    from quad_sitl.errors import InputError
    from quad_sitl.fc import mission_file
    items = mission_file.read(EXAMPLE / "square_mission.waypoints")
    assert [i["command"] for i in items] == [22, 16, 203, 16, 16, 21]
    assert items[1]["x"] == int(round(40.33237966 * 1e7)) and items[1]["param1"] == 1.0
    out = tmp_path / "saved.waypoints"
    mission_file.write(out, (40.3322, -3.7652, 667.0), items)
    assert mission_file.read(out) == items
    bad = {"QGC WPL 100\n": "line 1", "QGC WPL 110\n0 1 0 16 0 0 0 0 1 2 3 1\n2 0 3 16 0 0 0 0 1 2 3 1\n": "line 3: seq",
           "QGC WPL 110\n0 1 0 16 0 0 0 0 1 2 3 1\n1 0 3 16 0 0 0 0 1 200 3 1\n": "line 3",
           "QGC WPL 110\n0 1 0 16 0 0 0 0 1 2 3 1\n1 0 3 9999 0 0 0 0 1 2 3 1\n": "line 3",
           "QGC WPL 110\n0 1 0 16 0 0 x 0 1 2 3 1\n": "line 2"}
    for text, where in bad.items():
        f = tmp_path / "bad.waypoints"
        f.write_text(text)
        with pytest.raises(InputError) as e:
            mission_file.read(f)
        assert e.value.key == where and str(f) in str(e.value)


def test_example_scenario_flies_its_mission_and_logs_cmd_and_cam(tmp_path):
    from pymavlink import DFReader

    from quad_sitl.scenario.runner import run_scenario
    result = run_scenario(EXAMPLE / "auto_mission.toml", log_dir=tmp_path)
    assert result.passed, result.summary()
    log = DFReader.DFReader_binary(result.log_path)
    cmds, cams = [], []
    while (m := log.recv_match(type=["CMD", "CAM"])) is not None:
        (cmds if m.get_type() == "CMD" else cams).append(m)
    # the whole mission at log start (home + 6 items), then each command as it starts, except
    # the camera command (ArduCopter logs no CMD for what AP_Mission runs itself)
    assert [(c.CNum, c.CId) for c in cmds[:7]] == [(0, 16), (1, 22), (2, 16), (3, 203), (4, 16), (5, 16), (6, 21)]
    assert all(c.CTot == 7 for c in cmds)
    assert [c.CNum for c in cmds[7:]] == [1, 2, 4, 5, 6]
    assert abs(cmds[2].Lat - 40.33237966) < 1e-7 and cmds[2].Alt == 10.0 and cmds[2].Frame == 3
    assert len(cams) == 1 and cams[0].Img == 1
    assert abs(cams[0].Lat - 40.33237966) < 2e-5 and 8.0 < cams[0].RelAlt < 12.0   # shot at waypoint 2
    assert cmds[8].TimeUS < cams[0].TimeUS <= cmds[9].TimeUS      # after WP 2 started, with WP 4


def test_run_mission_file_is_stored_and_downloads_and_tools_script_round_trips(tmp_path):
    import subprocess
    import sys

    from gcs_harness import RunProcess
    from quad_sitl.fc import mission_file
    want = mission_file.read(EXAMPLE / "square_mission.waypoints")
    run = RunProcess("--mission", str(EXAMPLE / "square_mission.waypoints"), "--no-log", state_dir=tmp_path / "s")
    try:
        c = run.connect()
        assert download_commands(c) == [i["command"] for i in want]
        c.close()
        tool = [sys.executable, str(REPO / "tools" / "mission_file.py")]
        out = tmp_path / "down.waypoints"
        p = subprocess.run(tool + ["download", str(out), "--master", f"tcp:127.0.0.1:{run.port}"],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        assert mission_file.read(out) == want                  # the file, item for item
        small = tmp_path / "small.waypoints"
        mission_file.write(small, (0.0, 0.0, 0.0), want[:2])
        p = subprocess.run(tool + ["upload", str(small), "--master", f"tcp:127.0.0.1:{run.port}"],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 0 and "MAV_MISSION_ACCEPTED" in p.stdout, (p.stdout, p.stderr)
    finally:
        run.stop()
    saved = tmp_path / "s" / "missions.json"
    import json
    assert [i["command"] for i in json.loads(saved.read_text())["0"]] == [22, 16]   # persisted


def test_run_with_a_bad_mission_file_exits_2(tmp_path):
    import subprocess
    import sys
    f = tmp_path / "m.waypoints"
    f.write_text("QGC WPL 110\n0 1 0 16 0 0 0 0 1 2 3 1\n1 0 3 16 0 0 0 0 95 2 3 1\n")
    p = subprocess.run([sys.executable, "-m", "quad_sitl", "run", "--mission", str(f), "--state-dir",
                        str(tmp_path / "s"), "--quiet", "--duration-s", "1"], capture_output=True, text=True,
                       timeout=60, cwd=REPO)
    assert p.returncode == 2
    assert p.stderr.strip() == f"error: {f}: line 3: got 95.0, expected a latitude within +-90 deg"
    assert not (tmp_path / "s" / "missions.json").exists()


# --- real ground stations: MAVProxy `wp load` + `mode auto`, MAVSDK mission_raw -----------------
def test_mavproxy_wp_load_and_mode_auto_fly_the_mission_to_the_end(tmp_path):
    from mavproxy_harness import MAVProxy
    st = SimThread(["tcpin:127.0.0.1:0"], speedup=SPEEDUP, state_dir=tmp_path / "state")
    mp = MAVProxy(st.port(), tmp_path, "wp,mode,arm,rc,cmdlong,misc", streamrate=2)
    try:
        mp.expect("online system 1", 30)
        assert st.wait_until(lambda s: s.fc.est.healthy and s.fc.est.gps_ok, 60)
        with st.lock:
            home = st.sim.fc.current_location()
        lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{home[0]:.8f}\t{home[1]:.8f}\t{home[2]:.3f}\t1",
                 "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t8\t1"]
        for i, (dn, de) in enumerate(((12, 0), (12, 12)), start=2):
            lat, lon = (v * 1e-7 for v in loc(home, dn, de))
            lines.append(f"{i}\t0\t3\t16\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t8\t1")
        lines.append("4\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1")          # RTL: lands at home
        (tmp_path / "m.txt").write_text("\n".join(lines) + "\n")
        mp.send(f"wp load {tmp_path / 'm.txt'}")
        mp.expect(r"Sent all 5 waypoints|Flight plan received", 30)
        assert st.wait_until(lambda s: len(s.fc.mission.items) == 4, 10)
        mp.send("mode GUIDED")
        assert st.wait_until(lambda s: s.fc.mode_num == M.GUIDED, 20)
        for _ in range(10):
            mp.send("arm throttle")
            if st.wait_until(lambda s: s.fc.armed, 4):
                break
        mp.send("mode AUTO")
        assert st.wait_until(lambda s: s.fc.mode_num == M.AUTO, 20)
        mp.send("rc 3 1500")                  # throttle up: auto-armed, the takeoff starts
        mp.expect("Mission: 1 Takeoff", 20)
        assert st.wait_until(lambda s: s.fc.mission.last_reached == 3, 120), st.sim.fc.mission.last_reached
        mp.expect("Reached command #3", 20)
        assert st.wait_until(lambda s: not s.fc.armed, 150), st.sim.altitude_m()
        with st.lock:
            fc = st.sim.fc
            n, e, _ = fc.location_to_ned(home[0], home[1], 0.0)
            dist = math.hypot(fc.est.pn - n, fc.est.pe - e)
        assert dist < 1.5, dist                                      # RTL landed at home
        mp.expect("DISARMED", 20)
    finally:
        mp.close()
        st.close()


def test_mavsdk_mission_raw_uploads_and_flies(tmp_path):
    pytest.importorskip("mavsdk.asyncio")
    import asyncio

    from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
    from test_mavsdk import T, connect, free_udp_port

    port = free_udp_port()
    st = SimThread([f"udpout:127.0.0.1:{port}"], speedup=SPEEDUP, state_dir=tmp_path / "state")

    async def session():
        m, system = await connect(f"udpin://127.0.0.1:{port}")
        mr = MissionRawAsync(system)
        assert st.wait_until(lambda s: s.fc.est.healthy and s.fc.est.gps_ok, 60)
        with st.lock:
            home = st.sim.fc.current_location()
        rel = M2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

        def mi(seq, cmd, x=0, y=0, z=0.0, p1=0.0):
            return MissionItem(seq, rel, cmd, 1 if seq == 0 else 0, 1, p1, 0.0, 0.0, float("nan"), x, y, z, 0)

        # raw items as ArduPilot numbers them: 0 is home (the vehicle keeps its own)
        items = [mi(0, M2.MAV_CMD_NAV_WAYPOINT), mi(1, M2.MAV_CMD_NAV_TAKEOFF, z=6.0),
                 mi(2, M2.MAV_CMD_NAV_WAYPOINT, *loc(home, 10, 0), 6.0), mi(3, M2.MAV_CMD_NAV_LAND, *loc(home, 10, 5))]
        await asyncio.wait_for(mr.upload_mission(items), T)
        got = await asyncio.wait_for(mr.download_mission(), T)
        assert [(i.command, i.x, i.y) for i in got[1:]] == [(i.command, i.x, i.y) for i in items[1:]]
        assert abs(got[0].x * 1e-7 - home[0]) < 1e-5 and got[0].command == M2.MAV_CMD_NAV_WAYPOINT
        with st.lock:
            assert st.sim.fc.set_mode(M.GUIDED)[0]
        assert st.wait_until(lambda s: s.fc.arm()[0], 30)
        await asyncio.wait_for(mr.start_mission(), T)             # MISSION_START in AUTO
        assert st.wait_until(lambda s: s.fc.mode_num == M.AUTO and s.fc.mission.last_reached >= 2, 90)
        assert st.wait_until(lambda s: not s.fc.armed, 90)
        with st.lock:
            fc = st.sim.fc
            n, e, _ = fc.location_to_ned(*(v * 1e-7 for v in loc(home, 10, 5)), 0.0)
            return math.hypot(fc.est.pn - n, fc.est.pe - e)

    try:
        dist = asyncio.run(session())
    finally:
        st.close()
    assert dist < 1.5, dist                                         # landed at the LAND item


# --- the mission items, headless (no link: the FC and its mission directly) ----------------------
def test_items_speed_yaw_loiter_delay_roi_turns_and_the_hold_at_the_end():
    from quad_sitl.loop import Simulation
    params = ParamStore()
    params.set("CAM1_TYPE", 1)
    sim = Simulation(params=params, seed=5)
    fc = sim.fc
    assert sim.run_until(lambda s: s.fc.est.gps_ok and s.fc.est.healthy, 60)
    sim.run_for(10.0)
    home = fc.current_location()

    def it(cmd, dn_de=None, alt=0.0, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0):
        xy = loc(home, *dn_de) if dn_de else (x, 0)
        f, c, a, b, cc, d, x_, y_, z = item(cmd, xy, alt, p1, p2, p3, p4)
        return dict(frame=f, command=c, current=0, autocontinue=1, param1=a, param2=b, param3=cc, param4=d,
                    x=x_, y=y_, z=z)
    C_ = M2
    fc.mission.replace([
        it(C_.MAV_CMD_NAV_TAKEOFF, alt=10),                                       # 1
        it(C_.MAV_CMD_DO_CHANGE_SPEED, p1=1, p2=3.0),                             # 2
        it(C_.MAV_CMD_NAV_WAYPOINT, (30, 0), 10),                                 # 3
        it(C_.MAV_CMD_CONDITION_YAW, p1=90, p2=30, p3=1),                         # 4 (runs during 5)
        it(C_.MAV_CMD_NAV_LOITER_TIME, (30, 0), 10, p1=6),                        # 5
        it(C_.MAV_CMD_CONDITION_DELAY, p1=3),                                     # 6 (during 8)
        it(C_.MAV_CMD_DO_DIGICAM_CONTROL, x=1),                                   # 7
        it(C_.MAV_CMD_NAV_WAYPOINT, (30, 20), 10),                                # 8
        it(C_.MAV_CMD_DO_SET_ROI, (0, 0), 0),                                     # 9 (during 10)
        it(C_.MAV_CMD_NAV_WAYPOINT, (10, 20), 10),                                # 10
        it(C_.MAV_CMD_DO_SET_ROI_NONE),                                           # 11
        it(C_.MAV_CMD_NAV_LOITER_TURNS, (10, 30), 10, p1=1, p3=5),                # 12
    ])
    assert fc.set_mode(M.GUIDED)[0] and fc.arm()[0]
    assert fc.set_mode(M.AUTO)[0] and fc.modes[M.AUTO].mission_start(fc)[0]
    starts, rows = {}, []
    n0, e0, _ = fc.location_to_ned(home[0], home[1], 0.0)
    seen = 0
    while sim.time_s < 400 and fc.mission.state != "complete":
        sim.tick()
        for t, c in fc.mission.started[seen:]:
            starts.setdefault(c.index, t * 1e-6)
        seen = len(fc.mission.started)
        est = fc.est
        rows.append((sim.time_s, fc.mission.current_seq, math.hypot(est.vn, est.ve), est.yaw,
                     est.pn - n0, est.pe - e0))
    assert fc.mission.state == "complete" and fc.armed and fc.mode_num == M.AUTO
    leg3 = [r for r in rows if r[1] == 3]
    assert 2.7 < max(r[2] for r in leg3) < 3.3                          # DO_CHANGE_SPEED 3 m/s
    loiter = [r for r in rows if r[1] == 5]
    assert starts[8] - starts[5] >= 6.0                                  # LOITER_TIME 6 s (plus the yaw)
    late = [math.degrees(r[3]) for r in loiter[len(loiter) // 2:]]
    assert abs(sum(late) / len(late) - 90.0) < 4.0 and max(abs(y - 90.0) for y in late) < 15.0   # CONDITION_YAW
    shot = fc.camera.shots[0]
    assert abs(shot.time_us * 1e-6 - starts[8] - 3.0) < 0.01            # CONDITION_DELAY 3 s then the shot
    end10 = [r for r in rows if r[1] == 10][-1]
    to_roi = math.atan2(-end10[5], -end10[4])
    assert abs(math.remainder(end10[3] - to_roi, 2 * math.pi)) < math.radians(10)   # faces the ROI
    turns = [r for r in rows if r[1] == 12 and r[0] > starts[12] + 8.0]
    radii = [math.hypot(r[4] - 10.0, r[5] - 30.0) for r in turns[len(turns) // 2:]]
    assert 4.0 < min(radii) and max(radii) < 6.0, (min(radii), max(radii))       # circling r = 5 m
    ang = [math.atan2(r[5] - 30.0, r[4] - 10.0) for r in turns]
    swept = sum(abs(math.remainder(b - a, 2 * math.pi)) for a, b in zip(ang, ang[1:]))
    assert swept > 1.6 * math.pi                                        # about a full turn
    # mission complete, not landed: it holds where it stopped (ModeAuto::exit_mission -> loiter)
    sim.run_for(1.0)
    p0 = (fc.est.pn, fc.est.pe)
    sim.run_for(5.0)
    assert fc.mode_num == M.AUTO and fc.armed and math.hypot(fc.est.pn - p0[0], fc.est.pe - p0[1]) < 0.5
    assert abs(fc.est.alt_m - 10.0) < 1.0


def test_mission_set_current_and_do_land_start_over_mavlink(st):
    c, home = ready_client(st)
    items = [item(M2.MAV_CMD_NAV_TAKEOFF, alt=6),
             item(M2.MAV_CMD_NAV_LOITER_UNLIM, loc(home, 0, 0), 6),            # 2: would hold forever
             item(M2.MAV_CMD_NAV_WAYPOINT, loc(home, 40, 0), 6),               # 3: skipped by set current
             item(M2.MAV_CMD_NAV_WAYPOINT, loc(home, 0, 8), 6),                # 4
             item(M2.MAV_CMD_NAV_LOITER_UNLIM, loc(home, 0, 8), 6),            # 5: holds
             item(M2.MAV_CMD_DO_LAND_START),                                   # 6
             item(M2.MAV_CMD_NAV_LAND, loc(home, 6, 8))]                       # 7
    assert upload(c, items).type == M2.MAV_MISSION_ACCEPTED
    assert command(c, M2.MAV_CMD_DO_SET_MODE, 1, M.GUIDED).result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.fc.arm()[0], 30)
    assert command(c, M2.MAV_CMD_MISSION_START).result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.fc.mission.current_seq == 2 and s.altitude_m() > 5.0, 60)
    c.mav.mission_set_current_send(1, 1, 4)
    assert wait_msg(c, "MISSION_CURRENT", 5, lambda m: m.seq == 4) is not None
    assert st.wait_until(lambda s: s.fc.mission.current_seq == 5, 60)
    assert wait_msg(c, "MISSION_ITEM_REACHED", 10, lambda m: m.seq == 4) is not None
    ack = command(c, M2.MAV_CMD_DO_LAND_START)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert wait_msg(c, "STATUSTEXT", 5, lambda m: m.text == "Landing sequence start")
    assert wait_msg(c, "MISSION_CURRENT", 5, lambda m: m.seq == 7) is not None
    assert st.wait_until(lambda s: not s.fc.armed, 90)
    with st.lock:
        fc = st.sim.fc
        n, e, _ = fc.location_to_ned(*(v * 1e-7 for v in loc(home, 6, 8)), 0.0)
        assert math.hypot(fc.est.pn - n, fc.est.pe - e) < 1.5
        assert fc.mission.last_reached == 4                                # item 3 was never flown


def test_mission_reached_expectation_pass_and_fail():
    from quad_sitl.scenario.expectations import REGISTRY, Sample
    from quad_sitl.scenario.schema import check

    def run(item, by_s, reached_at):
        spec = {"kind": "mission_reached", "item": item} | ({} if by_s is None else {"by_s": by_s})
        e = REGISTRY["mission_reached"](check(spec, REGISTRY["mission_reached"].keys, "expect[0]", "test"))
        for i in range(100):
            t = i * 1.0
            e.observe(Sample(t, 10.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, True, False,
                             mission_reached=3 if t >= reached_at else 2))
        return e.result()
    assert run(3, 60.0, 40.0).passed and run(3, 60.0, 40.0).measured == 40.0
    assert not run(3, 30.0, 40.0).passed                     # too late
    assert not run(4, None, 40.0).passed                     # never reached
