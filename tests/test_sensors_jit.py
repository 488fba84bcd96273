"""The sensor kernels (imu_jit, sensors_jit): the one-call path equals noise -> effects ->
filters step by step, the slow sensors keep their rates and calibrations, and the compiled
kernels equal the plain-Python ones (QUAD_SITL_NO_JIT=1), bit for bit."""

from __future__ import annotations

import math

import pytest
from jit_script import run_json

from quad_sitl import jit
from quad_sitl.loop import Simulation
from quad_sitl.sim import sensors_jit as sj
from quad_sitl.sim.sensors import SensorSuite


class _NoOpImu:
    """An IMU effect that changes nothing: it only sends the suite down the step-by-step path."""

    def imu(self, s, acc, gyro):
        pass


class _PlantWithImuEffect:
    def __init__(self, plant):
        self._plant = plant
        self._fx = [_NoOpImu()]

    def imu_effects(self):
        return self._fx

    def __getattr__(self, name):
        return getattr(self._plant, name)


@pytest.mark.parametrize("filters", [(20, 20), (0, 30), (0, 0)])
def test_one_call_path_matches_step_by_step(filters):
    sim = Simulation(seed=11)
    sim.params.set("INS_GYRO_FILTER", filters[0])
    sim.params.set("INS_ACCEL_FILTER", filters[1])
    fused = SensorSuite(sim.vehicle, sim.params, 77)
    split = SensorSuite(sim.vehicle, sim.params, 77)
    wrapped = _PlantWithImuEffect(sim.plant)
    sim.set_mode("STABILIZE")
    sim.arm(force=True)
    sim.set_rc(3, 1800)
    sim.set_rc(1, 1650)
    moved = set()
    for _ in range(1200):
        sim.tick()
        a = repr(fused.sample(sim.time_us, sim.plant))
        b = repr(split.sample(sim.time_us, wrapped))
        assert a == b
        moved.add(round(fused.frame.gyro_x, 6))
    assert len(moved) > 100        # the rates moved: the filters saw a real signal


KERNEL_SCRIPT = """
import json, math
from quad_sitl import jit
from quad_sitl.sim import imu_jit, plant_jit
k = imu_jit.new_state()
truth, dev = jit.new_state(plant_jit.OUT_SIZE), jit.new_state(12)
R, SF = imu_jit.O_RATE, plant_jit.O_SF
k[imu_jit.GYRO_BIAS:imu_jit.GYRO_BIAS + 3] = (0.01, -0.02, 0.003)
k[imu_jit.ACC_BIAS:imu_jit.ACC_BIAS + 3] = (0.1, 0.05, -0.2)
k[imu_jit.GYRO_SIGMA], k[imu_jit.ACC_SIGMA] = 0.0017, 0.3
k[imu_jit.GYRO_ON], k[imu_jit.ACC_ON] = 1.0, 1.0
k[imu_jit.GYRO_COEF:imu_jit.GYRO_COEF + 5] = (0.02, 0.04, 0.02, -1.56, 0.64)
k[imu_jit.ACC_COEF:imu_jit.ACC_COEF + 5] = (0.05, 0.1, 0.05, -1.14, 0.41)
k[imu_jit.NOTCH_FS], k[imu_jit.NOTCH_A], k[imu_jit.NOTCH_Q] = 400.0, 0.1, 1.2
k[imu_jit.NOTCH_SPREAD], k[imu_jit.NOTCH_COMPOSITE], k[imu_jit.NOTCH_HARMONICS] = 0.02, 3.0, 5.0
rows = []
for n in range(500):
    t = n * 0.0025
    dev[:] = [math.sin(7.1 * t + i) for i in range(6)] * 2
    k[imu_jit.DEV_AT] = 0.0
    if n % 2 == 0 and n >= 100:        # the harmonic notch moving with a rotor speed
        rows.append(imu_jit.notch_update(k, 30.0 + 0.1 * n, 45.0 - 0.05 * n, 70.0, 0.0, 1 + n % 4))
    truth[R:R + 3], truth[SF:SF + 3] = (math.sin(3 * t), 0.2 * math.cos(t), 0.1), (0.5 * t, -0.3, -9.8)
    out = imu_jit.sample(k, dev, truth)
    if n % 3 == 0:
        truth[R:R + 3], truth[SF:SF + 3] = (0.3, 0.2, 0.1), (0.0, 0.0, -9.8)
        out = imu_jit.filters(k, *imu_jit.noise(k, dev, truth))
    assert k[imu_jit.DEV_AT] == 6.0 * (1 + (n % 3 == 0))
    assert all(type(x) is float for x in out)
    rows.append(repr(out))
print(json.dumps(rows))
"""


def _kernel_rows(no_jit: bool):
    return run_json(KERNEL_SCRIPT, no_jit)


@pytest.mark.skipif(not jit.available(), reason="numba not importable")
def test_kernels_compiled_match_plain_python():
    compiled, plain = _kernel_rows(False), _kernel_rows(True)
    assert len(compiled) == 700 and len(set(compiled)) > 400
    first = next((i for i, (x, y) in enumerate(zip(compiled, plain)) if x != y), None)
    assert first is None, f"row {first}: {compiled[first]} != {plain[first]}"


SLOW_SCRIPT = """
import json, math
from quad_sitl import jit
from quad_sitl.sim import battery, plant_jit, sensors_jit as sj
s, sdev = sj.new_state(), jit.new_state(sj.SDEV_SIZE)
truth, pack = jit.new_state(plant_jit.OUT_SIZE), jit.new_state(battery.STATE_SIZE)
s[sj.HOME_ALT], s[sj.BARO_SIGMA], s[sj.BARO_DRIFT] = 600.0, 0.0, 0.1
s[sj.MAG_SIGMA], s[sj.MAG_ON], s[sj.MAG_CAL_ON], s[sj.MAG_SCALE] = 0.002, 1.0, 1.0, 1.05
s[sj.MAG_ROT:sj.MAG_ROT + 9] = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)   # yaw 90 deg
s[sj.MAG_OFS:sj.MAG_OFS + 3] = (0.01, -0.02, 0.03)
s[sj.MAG_SOFT:sj.MAG_SOFT + 9] = (1.0, 0.01, 0.0, 0.01, 0.98, 0.0, 0.0, 0.0, 1.02)
s[sj.BATT_CAL_ON] = 1.0
s[sj.BATT_CAL:sj.BATT_CAL + 4] = (11.0, 0.1, 18.0, 0.05)
refills = {sj.REFILL_BARO: (sj.BARO_I, sj.BARO_DEV, sj.BARO_DEV_N), sj.REFILL_MAG: (sj.MAG_I, sj.MAG_DEV, sj.MAG_DEV_N),
           sj.REFILL_BATT: (sj.BATT_I, sj.BATT_DEV, sj.BATT_DEV_N)}
def refill(n_block, bit):
    at, start, n = refills[bit]
    sdev[start:start + n] = [math.sin(0.37 * (j + n_block * n) + bit) for j in range(n)]
    s[at] = 0.0
for bit in refills:
    refill(0, bit)
blocks, rows = {bit: 0 for bit in refills}, []
for n in range(1000):
    t_us = n * 2500
    truth[plant_jit.O_BODY + 2] = -0.004 * n
    yaw = 0.003 * n
    truth[plant_jit.O_ROT:plant_jit.O_ROT + 9] = (math.cos(yaw), -math.sin(yaw), 0.0, math.sin(yaw), math.cos(yaw), 0.0,
                                                  0.0, 0.0, 1.0)
    pack[battery.VOLTAGE_V], pack[battery.CURRENT_A] = 12.4 - 1e-4 * n, 8.0 + 0.01 * n
    done = sj.slow(s, sdev, truth, pack, t_us)
    for bit in refills:
        if done & bit:
            blocks[bit] += 1
            refill(blocks[bit], bit)
    if done:
        rows.append([n, done, repr([float(x) for x in s])])
print(json.dumps(rows))
"""


def test_slow_sensor_kernel_rates_refills_and_readings():
    rows = run_json(SLOW_SCRIPT, no_jit=not jit.available())
    done = [r[1] for r in rows]
    count = lambda bit: sum(1 for d in done if d & bit)  # noqa: E731
    # 2.5 s of ticks: baro at 50 Hz, compass at 100 Hz, battery at 10 Hz, all on their grids from t = 0
    assert (count(sj.NEW_BARO), count(sj.NEW_MAG), count(sj.NEW_BATT)) == (125, 250, 25)
    assert [r[0] for r in rows if r[1] & sj.NEW_BARO][:3] == [0, 8, 16]
    # a block lasts a second of samples: 50 baro, 100 compass (3 each), 10 battery (2 each)
    assert (count(sj.REFILL_BARO), count(sj.REFILL_MAG), count(sj.REFILL_BATT)) == (2, 2, 2)
    assert [r[0] for r in rows if r[1] & sj.REFILL_BATT] == [360, 760]
    last = eval(rows[-1][2])   # noqa: S307 - our own repr of a list of floats
    # baro without noise: the climb (0.004 m a tick) plus the drift, from the first sample's reference
    n_last_baro = max(r[0] for r in rows if r[1] & sj.NEW_BARO)
    assert last[sj.BARO_ALT] == pytest.approx(0.004 * n_last_baro + 0.1 * n_last_baro * 0.0025, abs=1e-9)
    assert last[sj.BARO_ALT_AMSL] == pytest.approx(600.0 + last[sj.BARO_ALT], abs=1e-9)
    # the battery monitor's calibration: (pin - offset) x multiplier, within the noise of 0.01 V, 0.05 A
    v_true = 12.4 - 1e-4 * 960
    assert last[sj.BATT_V] == pytest.approx((v_true / 10.1 - 0.1) * 11.0, abs=0.05 * 11.0 / 10.1)
    # the compass: the raw field's length is the earth field's, give or take the noise
    raw = last[sj.MAG_RAW:sj.MAG_RAW + 3]
    assert math.sqrt(sum(x * x for x in raw)) == pytest.approx(math.sqrt(sum(x * x for x in sj.EARTH_FIELD_G)), abs=0.01)


@pytest.mark.skipif(not jit.available(), reason="numba not importable")
def test_slow_sensor_kernel_compiled_matches_plain_python():
    compiled, plain = run_json(SLOW_SCRIPT, False), run_json(SLOW_SCRIPT, True)
    assert len(compiled) == len(plain) == 250          # a row per compass sample (100 Hz)
    first = next((i for i, (x, y) in enumerate(zip(compiled, plain)) if x != y), None)
    assert first is None, f"row {first}: {compiled[first]} != {plain[first]}"
