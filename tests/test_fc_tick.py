"""The FC tick's fast paths give the same numbers as the general code they stand for."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from quad_sitl import jit
from quad_sitl.fc import estimator_kernel as ek
from quad_sitl.fc.land_detector import accel_filter_step
from quad_sitl.fc.rc_input import RcInput, rc_input_to_roll_pitch
from quad_sitl.params.store import ParamStore


def _accel_inputs(n: int = 2000):
    rng = random.Random(3)
    rows = []
    for _ in range(n):
        q = [rng.gauss(0.0, 1.0) for _ in range(4)]
        k = 1.0 / math.sqrt(sum(x * x for x in q))
        rows.append([x * k for x in q] + [rng.gauss(0.0, 3.0), rng.gauss(0.0, 3.0), rng.gauss(-9.8, 3.0)])
    return rows


@pytest.mark.skipif(not jit.available(), reason="numba not available")
def test_estimator_step_with_the_land_accel_filter_compiled_equals_python():
    """The estimator's step and the land detector's filter in one compiled call: every output
    and both states bit-equal to the plain-Python run of the same source."""
    rng = random.Random(5)
    st_jit, st_py = ek.new_state(40.33, -3.77), ek.new_state(40.33, -3.77)
    f_jit, f_py = np.zeros(3), np.zeros(3)
    for i, (q0, q1, q2, q3, ax, ay, az) in enumerate(_accel_inputs(1200)):
        args = (0.0062, 0.0025, 2500 * i, rng.gauss(0.0, 0.3), rng.gauss(0.0, 0.3), rng.gauss(0.0, 0.3),
                ax, ay, az, 0.2 + q1 * 0.01, q2 * 0.01, 0.4, i % 8 == 0, 1.5 + q3)
        a = ek.step_and_accel_lpf(st_jit, f_jit, *args)
        b = ek.step_and_accel_lpf.py_func(st_py, f_py, *args)
        assert len(a) == 22 and type(a[-1]) is float
        assert repr(a) == repr(tuple(type(x)(y) for x, y in zip(a, b))), i
        assert f_jit.tolist() == f_py.tolist() and np.array_equal(st_jit, st_py), i
    assert 0.5 < a[-1] < 20.0                 # the filter followed the random accelerations


def test_accel_filter_kernel_is_the_rotation_and_lowpass():
    f = np.zeros(3)
    ref = [0.0, 0.0, 0.0]
    for q0, q1, q2, q3, ax, ay, az in _accel_inputs(300):
        got = accel_filter_step(f, 0.25, q0, q1, q2, q3, ax, ay, az)
        # body -> NED with the rotation matrix of q, plus gravity, then a first-order lowpass
        r = ((1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
             (2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)),
             (2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)))
        e = [sum(r[i][j] * v for j, v in enumerate((ax, ay, az))) for i in range(3)]
        e[2] += 9.80665
        ref = [x + 0.25 * (y - x) for x, y in zip(ref, e)]
        assert f.tolist() == pytest.approx(ref, rel=1e-12, abs=1e-12)
        assert got == pytest.approx(math.sqrt(sum(x * x for x in ref)), rel=1e-12)


class _Att:
    def __init__(self, amax, alim):
        self.amax, self.alim, self.limit_asked = amax, alim, 0

    def lean_angle_max_rad(self):
        return self.amax

    def get_althold_lean_angle_max_rad(self):
        self.limit_asked += 1
        return self.alim


def test_pilot_lean_angles_equal_rc_input_to_roll_pitch_with_a_moving_limit():
    """ALT_HOLD's case: ANGLE_MAX fixed, the sticks held, the lean limit new every tick."""
    rng = random.Random(11)
    rc = RcInput(ParamStore())
    free = 0
    for i in range(4000):
        if i % 50 == 0:
            sticks = [rng.choice((1500, 1560, 1440, rng.randint(1000, 2000))) for _ in range(2)]
            rc.read(sticks + [1500, 1500] + [1000] * 12, 0.0025, False)
        amax = math.radians((30.0, 45.0, 8.0)[(i // 1000) % 3])
        att = _Att(amax, math.radians(rng.uniform(0.0, 60.0)))
        asked = att.limit_asked
        got = rc.pilot_lean_angles(att)
        free += att.limit_asked == asked
        want = rc_input_to_roll_pitch(rc.roll, rc.pitch, math.degrees(amax), math.degrees(att.alim))
        assert repr(got) == repr(want), i
        assert repr(rc.get_pilot_desired_lean_angles(amax, att.alim)) == repr(want), i
    assert 0 < free < 4000          # both the early out and the limited path were taken


def test_land_detector_triggers_follow_dt():
    from quad_sitl.fc.land_detector import LandDetector
    ld = LandDetector(0.0025)
    assert (ld._trigger_ticks, ld._trigger_ticks_idle, ld._maybe_ticks) == (1.0 / 0.0025, 0.5 / 0.0025,
                                                                            0.2 / 0.0025)
    ld.dt = 0.005
    assert (ld._trigger_ticks, ld._maybe_ticks) == (1.0 / 0.005, 0.2 / 0.005)
    assert ld.accel_alpha == pytest.approx(0.005 / (0.005 + 1.0 / (2.0 * math.pi)))
