"""MAVProxy 1.8.x, headless, against the emulator: a whole ground-station session.

The emulator (Simulation with a DataFlash logger + MavlinkServer on tcpin) runs in this
process; MAVProxy is a subprocess on TCP loopback. Two ways of running it headless:

* ``--non-interactive --cmd=...``: no shell at all; with ``set param_ftp False`` it fetches the
  whole table by PARAM_REQUEST_LIST and saves it to mav.parm, which must equal the store.
  (The MAVFTP fetch, ``log list`` and byte-exact download are tests/test_link_files.py's.)
* commands on stdin (no console, map or GUI modules): param fetch, param set and read back,
  mode GUIDED, arm throttle, takeoff 5, mode LAND, wait for the disarm, log list, log download
  of this flight; then DFReader reads the download (ATT, IMU, MODE GUIDED->LAND, ARM).
Truth (mode, armed, altitude) is read from the sim.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs_harness import SimThread
from mavproxy_harness import MAVProxy
from mavlink_defs import modes as M

MODULES = "param,ftp,log,mode,arm,cmdlong,wp,misc"


@pytest.fixture
def emu(tmp_path):
    st = SimThread(["tcpin:127.0.0.1:0"], speedup=4.0, state_dir=tmp_path / "state", log_dir=tmp_path / "logs")
    yield st
    st.close()


def test_non_interactive_param_fetch_by_param_protocol(emu, tmp_path):
    mp = MAVProxy(emu.port(), tmp_path, MODULES, "--cmd=set param_ftp False", interactive=False)
    try:
        mp.expect(rf"Received {emu.params.count} parameters$", 40)
        saved = mp.expect(r"Saved (\d+) parameters to (.+)$", 10)
    finally:
        mp.close()
    assert int(saved.group(1)) == emu.params.count
    path = Path(saved.group(2).strip())
    path = path if path.is_absolute() else tmp_path / path
    values = {}
    for line in path.read_text().splitlines():
        name, value = line.split()[:2]
        values[name] = float(value)
    assert set(values) == set(emu.params)
    for name in emu.params:
        assert values[name] == pytest.approx(emu.params.values_as_float(name), rel=1e-6, abs=1e-6), name
    assert emu.server.protocol("params").stats["lists"] >= 1


def test_session_fetch_set_guided_takeoff_land_and_log_download(emu, tmp_path):
    from pymavlink import DFReader

    st = emu
    mp = MAVProxy(st.port(), tmp_path, MODULES)
    try:
        mp.expect("online system 1", 30)
        mp.send("param fetch")
        mp.expect(rf"Received {st.params.count} parameters", 40)
        mp.send("param set ATC_RAT_RLL_P 0.16")
        assert st.wait_until(lambda s: abs(s.params.get("ATC_RAT_RLL_P") - 0.16) < 1e-6, 20)
        for attempt in range(5):          # MAVProxy's cache changes only when the PARAM_VALUE echo arrives
            mp.send("param show ATC_RAT_RLL_P")
            try:
                mp.expect(r"ATC_RAT_RLL_P\s+0\.1(6|59999)", 4)           # float32 as shown
                break
            except AssertionError:
                if attempt == 4:
                    raise
        assert st.wait_until(lambda s: s.fc.est.healthy and s.fc.est.gps_ok, 30)
        mp.send("mode GUIDED")
        assert st.wait_until(lambda s: s.fc.mode_num == M.GUIDED, 20)
        for _ in range(10):                                   # the estimator may still settle
            mp.send("arm throttle")
            if st.wait_until(lambda s: s.fc.armed, 4):
                break
        assert st.sim.fc.armed
        mp.send("takeoff 5")
        assert st.wait_until(lambda s: s.altitude_m() > 4.5, 40), st.sim.altitude_m()
        mp.send("mode LAND")
        assert st.wait_until(lambda s: s.fc.mode_num == M.LAND, 20)
        assert st.wait_until(lambda s: not s.fc.armed, 90), st.sim.altitude_m()
        mp.expect("DISARMED", 20)
        st.wait_sim(1.0)
        mp.send("log list")
        m = mp.expect(r"Log (\d+)\s+numLogs (\d+)", 20)
        log_id = int(m.group(2))
        mp.send(f"log download {log_id} {tmp_path / 'x.bin'}")
        mp.expect("Finished downloading", 120)
    finally:
        mp.close()
    log = DFReader.DFReader_binary(str(tmp_path / "x.bin"))
    counts, modes, arms = {}, [], []
    while True:
        rec = log.recv_msg()
        if rec is None:
            break
        t = rec.get_type()
        counts[t] = counts.get(t, 0) + 1
        if t == "MODE":
            modes.append(int(rec.ModeNum))
        elif t == "ARM":
            arms.append(int(rec.ArmState))
    assert sum(counts.values()) > 5000 and counts.get("ATT", 0) > 100 and counts.get("IMU", 0) > 100, counts
    assert M.GUIDED in modes and M.LAND in modes and modes.index(M.GUIDED) < modes.index(M.LAND)
    assert 1 in arms and arms[-1] == 0
