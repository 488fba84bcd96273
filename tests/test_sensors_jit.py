"""The IMU kernels (imu_jit): the one-call path equals noise -> effects -> filters step by
step, and the compiled kernels equal the plain-Python ones (QUAD_SITL_NO_JIT=1), bit for bit."""

from __future__ import annotations


import pytest
from jit_script import run_json

from quad_sitl import jit
from quad_sitl.loop import Simulation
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
