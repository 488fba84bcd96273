"""The pack kernel (quad_sitl/logs/pack_kernel.py) writes the bytes the struct path writes, from
the layouts it derives from mavlink_defs.log_formats; compiled and plain Python agree; the FC's
telemetry array and PID info views publish Python floats."""

from __future__ import annotations

import math

import pytest
from test_dataflash import DATA_FORMATS, sample_values

from jit_script import run_json
from mavlink_defs import log_formats
from quad_sitl.fc import pid_kernel as pk
from quad_sitl.fc.pid import Pid
from quad_sitl.fc.telemetry import Telemetry
from quad_sitl.logs import pack_kernel
from quad_sitl.logs.dataflash import DataFlashWriter
from quad_sitl.loop import Simulation

# every format with numeric fields only, so every field kind and scale (c C e E L M) is covered
NUMERIC = tuple(f.name for f in DATA_FORMATS if not set(f.fmt) & set(log_formats.STRING_CHARS + "ag"))


def _edge(name: str, values: list, k: int) -> list:
    """Values the struct path has to round or coerce: half-way ints, NaN, out of range."""
    f = log_formats.FORMATS_BY_NAME[name]
    for i, ch in enumerate(f.fmt):
        if i == 0:
            continue
        if ch == "H":
            values[i] = (1500.5, 1501.5, 70000.0 + k, -3.0, math.nan)[(i + k) % 5]
        elif ch == "B":
            values[i] = (2.5, 3.5, 300.0, math.nan)[(i + k) % 4]
        elif ch == "c":
            values[i] = -12.345 + 0.005 * k          # x100 lands near .5: round() half to even
        elif ch == "f":
            values[i] = (math.nan, -0.0, 1e-45, 3.0e38)[(i + k) % 4]
    return values


def test_put_fields_gives_the_bytes_of_write(tmp_path):
    assert {"ATT", "RATE", "PIDR", "IMU", "RCOU", "SIM", "BARO", "GPS", "CMD", "CAM"} <= set(NUMERIC)
    layout = pack_kernel.GroupLayout(NUMERIC)
    formats = log_formats.FORMATS_BY_NAME
    a, b = tmp_path / "a.BIN", tmp_path / "b.BIN"
    with DataFlashWriter(a) as wa, DataFlashWriter(b, flush_bytes=3000) as wb:
        for k in range(30):
            records = [sample_values(formats[n], k) for n in NUMERIC]
            if k % 3 == 1:
                records = [_edge(n, r, k) for n, r in zip(NUMERIC, records)]
            for n, r in zip(NUMERIC, records):
                wa.write(n, *r)
            layout.values[:] = [float(x) for r in records for x in r]
            wb.advance_to(pack_kernel.put_fields(wb.buffer, wb.used, layout.plan))
        assert wa.coerced >= 30                 # the edge values did take the coercing path
    data = a.read_bytes()
    assert len(data) > 30 * layout.length and data == b.read_bytes()


def test_layout_follows_the_declaration(monkeypatch):
    layout = pack_kernel.every_tick_layout()
    sizes = sum(log_formats.record_length(log_formats.FORMATS_BY_NAME[n].fmt) for n in layout.names)
    assert layout.length == sizes == 400
    assert [n for n, _ in layout.labels[:8]] == ["ATT"] * 8
    with pytest.raises(ValueError, match="MSG.Message"):
        pack_kernel.GroupLayout(("ATT", "MSG"))
    att = log_formats.FORMATS_BY_NAME["ATT"]
    monkeypatch.setitem(log_formats.FORMATS_BY_NAME, "ATT",
                        att._replace(labels=att.labels.replace("DesRoll,Roll", "Roll,DesRoll")))
    with pytest.raises(ValueError, match="log format ATT"):
        pack_kernel.every_tick_layout()


FLIGHT = """
import hashlib, json, sys, tempfile
from pathlib import Path
from quad_sitl.logs.flight_logger import FlightLogger
from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore
from quad_sitl.vehicle import load_vehicle
params, vehicle = ParamStore(), load_vehicle(None)
with tempfile.TemporaryDirectory() as tmp:
    sim = Simulation(vehicle, params, seed=3, logger=FlightLogger(Path(tmp), params, vehicle, seed=3))
    sim.run_for(1.2)
    sim.set_mode("ALT_HOLD"); sim.arm(); sim.set_rc(3, 1750); sim.set_rc(1, 1600)
    sim.run_for(1.0)
    sim.close()
    data = sim.logger.path.read_bytes()
print(json.dumps({"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}))
"""


def test_compiled_and_plain_logs_are_byte_identical():
    compiled, plain = run_json(FLIGHT, no_jit=False), run_json(FLIGHT, no_jit=True)
    assert compiled["bytes"] > 800 * 400 and compiled == plain


def test_telemetry_values_are_python_floats_from_their_owners():
    sim = Simulation(seed=4)
    sim.run_for(2.0)
    assert sim.set_mode("ALT_HOLD")[0] and sim.arm()[0]
    sim.set_rc(3, 1750)
    sim.set_rc(1, 1650)
    sim.run_for(1.5)                     # past the spool-up: the throttle rises
    fc = sim.fc
    tel = fc.telemetry
    assert all(type(getattr(tel, n)) is float for n in Telemetry.FIELDS)
    assert (tel.rate_tar_x, tel.rate_tar_y, tel.rate_tar_z) == fc.attitude.rate_target_rad_s
    assert abs(tel.rate_tar_x) > 0.1 and 0.3 < tel.thr_out < 0.9 and tel.rate_out_x != 0.0
    assert tel.thr_out == fc.motors.get_throttle() and tel.acc_z == -fc.est.accel_ef_z
    assert tel.des_alt_m == fc.pos_z.des_alt_m > 0.1
    for info in (tel.pid_roll, tel.pid_pitch, tel.pid_yaw, tel.pid_accz):
        assert type(info.P) is float and type(info.flags) is int
    # the roll PID info is its kernel block, not a copy
    r = tel.pid_roll
    assert r.error == float(r.state[r.base + pk.I_ERROR]) != 0.0


def test_pid_info_is_a_view_of_the_block():
    pid = Pid(kp=0.5, ki=0.1)
    assert pid.info.Dmod == 1.0 and pid.info.P == 0.0       # before the first update, as logged
    out = pid.update_all(1.0, 0.2, 0.0025)
    assert pid.info.P == pytest.approx(0.5 * 0.8) and pid.info.error == pytest.approx(0.8)
    assert out == pytest.approx(pid.info.P + pid.info.I)
    pid.update_error(0.3, 0.0025)
    assert pid.info.target == pid.info.actual == 0.0 and pid.info.error == pytest.approx(0.3)
