"""Rigid body: the one RK4 (rigid_body.rk4_step) compiled and plain give the same floats; RK4
conserves what it should."""

import math

import pytest
from jit_script import run_json

from quad_sitl import jit
from quad_sitl.sim.rigid_body import RigidBody, euler_from_quat, quat_from_euler

M, IXX, IYY, IZZ, G = 0.957, 0.0142, 0.0137, 0.0195, 9.80665
INIT = [1.0, 2.0, -3.0, 0.5, -0.2, 0.1, *quat_from_euler(0.3, -0.2, 1.0), 0.5, -1.0, 2.0]

TRAJECTORY = f"""
import json
from quad_sitl.sim.rigid_body import RigidBody
b = RigidBody({M}, {IXX}, {IYY}, {IZZ}, {G})
b.state = {INIT!r}
rows = []
for n in range(2400):
    rows.append(repr(b.step(1 / 1200, 0.3, -0.2, -9.0 - 0.001 * (n % 7), 0.01, -0.02, 0.005 * (n % 3))))
print(json.dumps(rows))
"""


@pytest.mark.skipif(not jit.available(), reason="numba not importable")
def test_compiled_rk4_matches_plain_python():
    compiled, plain = run_json(TRAJECTORY, False), run_json(TRAJECTORY, True)
    assert compiled == plain
    assert "np." not in compiled[-1] and compiled[-1] != compiled[0]


def test_free_fall_is_exact():
    # With no force the vehicle falls at g: pd(t) = pd0 + g t^2 / 2 (RK4 is exact for this).
    b = RigidBody(M, IXX, IYY, IZZ, G)
    for _ in range(1200):
        b.step(1 / 1200, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert b.state[2] == pytest.approx(0.5 * G, rel=1e-9)
    assert b.state[5] == pytest.approx(G, rel=1e-9)


def test_torque_free_spin_conserves_energy_and_momentum():
    b = RigidBody(M, IXX, IYY, IZZ, G)
    b.state = [0.0] * 6 + [1.0, 0.0, 0.0, 0.0] + [0.3, 4.0, 0.2]

    def energy_momentum(s):
        p, q, r = s[10:13]
        return 0.5 * (IXX * p * p + IYY * q * q + IZZ * r * r), math.sqrt(
            (IXX * p) ** 2 + (IYY * q) ** 2 + (IZZ * r) ** 2)

    e0, h0 = energy_momentum(b.state)
    for _ in range(12000):
        b.step(1 / 1200, 0.0, 0.0, -M * G, 0.0, 0.0, 0.0)
    e1, h1 = energy_momentum(b.state)
    assert e1 == pytest.approx(e0, rel=1e-6)
    assert h1 == pytest.approx(h0, rel=1e-6)
    assert sum(x * x for x in b.state[6:10]) == pytest.approx(1.0, abs=1e-12)


def test_constant_yaw_torque_spins_up_as_expected():
    b = RigidBody(M, IXX, IYY, IZZ, G)
    mz = 0.01
    for _ in range(600):  # 0.5 s
        b.step(1 / 1200, 0.0, 0.0, -M * G, 0.0, 0.0, mz)
    r = b.state[12]
    assert r == pytest.approx(mz / IZZ * 0.5, rel=1e-9)
    _, _, yaw = euler_from_quat(*b.state[6:10])
    assert yaw == pytest.approx(0.5 * mz / IZZ * 0.25, rel=1e-6)
