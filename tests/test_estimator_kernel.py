"""The compiled estimator kernel against the same source run as plain Python.

A recorded 8 s flight of the real plant and sensors (motor differentials so it rolls, pitches
and yaws; a GPS outage long enough to time out, then re-acquisition; estimator parameters
changed in flight; a gyro calibration restarted) is fed to the estimator here (numba) and in a
subprocess with QUAD_SITL_NO_JIT=1; every tick's published outputs must agree bit for bit.
The frames go to the subprocess as JSON (exact for floats), since the plant itself is not
bit-exact between the two modes.

    python tests/test_estimator_kernel.py FRAMES.json   # prints the outputs (used by the test)
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest

from quad_sitl import jit
from quad_sitl.fc import estimator_kernel as k
from quad_sitl.fc.estimator import Estimator
from quad_sitl.params.store import ParamStore
from quad_sitl.sim.plant import Plant
from quad_sitl.sim.sensors import SensorSuite
from quad_sitl.vehicle.loader import load_vehicle

DT = 0.0025
VEH = load_vehicle()
HOME = (VEH.home_lat_deg, VEH.home_lon_deg, VEH.home_alt_m)
TICKS = 3200
GPS_OFF, GPS_ON = 1400, 2400  # ticks: outage of 2.5 s (> the 1 s timeout)
CAL_TICK = 2000
# estimator parameter changes in flight (the Estimator reloads on a version change)
PARAM_CHANGES = {1000: {"GPS_DELAY_MS": 150, "AHRS_RP_P": 0.4}, 2800: {"INAV_TC_XY": 1.5}}
FRAME_FIELDS = ("time_us", "gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y",
                "mag_z", "baro_new", "baro_alt_m", "gps_new", "gps_fix", "gps_num_sats", "gps_lat_deg",
                "gps_lon_deg", "gps_vn", "gps_ve", "gps_vd")
OUTPUTS = ("q0", "q1", "q2", "q3", "roll", "pitch", "yaw", "gyro_x", "gyro_y", "gyro_z", "pn", "pe", "pd",
           "vn", "ve", "vd", "alt_m", "climb_m_s", "accel_ef_z", "healthy", "gps_ok", "lat_deg", "lon_deg",
           "bias_x", "bias_y", "bias_z")


def record_flight():
    """Frames (dicts) and the plant's truth (pn, pe, pd, roll, pitch) per tick."""
    store = ParamStore()
    plant = Plant(VEH)
    plant.set_state(pd=-30.0)
    suite = SensorSuite(VEH, store, 5)
    frames, truth = [], []
    for i in range(TICKS):
        if i in (GPS_OFF, GPS_ON):
            store.set("SIM_GPS_DISABLE", 1 if i == GPS_OFF else 0)
        t = i * DT
        d = 4.0 * math.cos(2.0 * (t - 1.5)) if t > 1.5 else 0.0  # bounded tilt, open loop
        plant.set_pwm([1600.0 + d, 1600.0 - d, 1600.0 + 0.5 * d, 1600.0 - 0.5 * d])
        f = suite.sample(i * 2500, plant)
        frames.append({n: getattr(f, n) for n in FRAME_FIELDS})
        for _ in range(3):
            plant.step(DT / 3)
        s = plant.snap
        roll, pitch, _ = plant.euler()
        truth.append((s.pn, s.pe, s.pd, roll, pitch))
    return frames, truth


def run_estimator(frames):
    """repr of the published outputs, every tick."""
    p = ParamStore()
    e = Estimator(p, *HOME)
    out = []
    for i, fd in enumerate(frames):
        for name, value in PARAM_CHANGES.get(i, {}).items():
            p.set(name, value)
        if i == CAL_TICK:
            e.calibrate_gyros()
        e.update(SimpleNamespace(**fd), DT)
        out.append(repr(tuple(getattr(e, n) for n in OUTPUTS)))
    return out


@pytest.fixture(scope="module")
def flight():
    frames, truth = record_flight()
    return frames, truth, run_estimator(frames)


def test_outputs_are_plain_python_values_and_track_the_plant(flight):
    frames, truth, out = flight
    e = dict(zip(OUTPUTS, eval(out[GPS_OFF - 1])))  # repr of floats/bools only: eval is exact
    assert all(type(v) in (float, bool) for v in e.values())
    assert "np." not in "".join(out)
    pn, pe, pd, roll, pitch = truth[GPS_OFF - 1]
    assert max(abs(r) for *_, r, _ in truth) > math.radians(5.0)  # the plant really manoeuvred
    assert e["healthy"] and e["gps_ok"]
    assert abs(e["pn"] - pn) < 1.0 and abs(e["pe"] - pe) < 1.0 and abs(e["pd"] - (pd + 30.0)) < 1.0
    assert abs(math.degrees(e["roll"] - roll)) < 2.0 and abs(math.degrees(e["pitch"] - pitch)) < 2.0
    assert e["alt_m"] == -e["pd"] and e["climb_m_s"] == -e["vd"]
    lost = dict(zip(OUTPUTS, eval(out[GPS_OFF + 600])))
    assert not lost["gps_ok"]  # timed out after 1 s without fixes
    back = dict(zip(OUTPUTS, eval(out[-1])))
    assert back["gps_ok"]


@pytest.mark.skipif(not jit.available(), reason="numba not available: nothing to compare")
def test_compiled_kernel_matches_plain_python_bit_for_bit(flight, tmp_path):
    frames, _, out = flight
    path = tmp_path / "frames.json"
    path.write_text(json.dumps(frames))
    env = dict(os.environ, QUAD_SITL_NO_JIT="1")
    res = subprocess.run([sys.executable, __file__, str(path)], env=env, capture_output=True, text=True,
                         check=True)
    plain = json.loads(res.stdout)
    assert len(plain) == len(out) == TICKS
    first = next((i for i, (a, b) in enumerate(zip(out, plain)) if a != b), None)
    assert first is None, f"tick {first}: numba {out[first]}\n plain {plain[first]}"


@pytest.mark.parametrize("fn", [k._round_half_even, k.round_half_even])
def test_round_half_even_is_pythons_round(fn):
    xs = [0.0, 0.5, 1.5, 2.5, 39.5, 40.0, 40.49999999999999, 40.5, 41.5, 59.999, 1e6 + 0.5, 123.456]
    assert [fn(x) for x in xs] == [int(round(x)) for x in xs]


def test_calibrate_gyros_restarts_the_boot_calibration():
    e = Estimator(ParamStore(), *HOME)
    still = SimpleNamespace(**dict.fromkeys(FRAME_FIELDS, 0.0))
    still.acc_z, still.gyro_x, still.baro_new = -9.80665, 0.01, False
    still.gps_new, still.gps_fix, still.gps_num_sats, still.time_us = False, 0, 0, 0
    for _ in range(500):  # 1.25 s: calibrated, then the bias integrator runs
        e.update(still, DT)
    assert e.bias_x == pytest.approx(0.01, abs=1e-4)
    still.gyro_x = 0.02
    e.calibrate_gyros()
    for _ in range(200):
        e.update(still, DT)
    assert e.bias_x == pytest.approx(0.02, abs=1e-15)  # the mean of the new, constant gyro


if __name__ == "__main__":
    with open(sys.argv[1]) as fh:
        print(json.dumps(run_estimator(json.load(fh))))
