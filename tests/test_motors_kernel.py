"""The compiled motor output kernel (quad_sitl.fc.motors_kernel): bit-identical to the same
source run as plain Python (QUAD_SITL_NO_JIT=1), and consistent with its thrust linearisation."""

from __future__ import annotations

import hashlib
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from quad_sitl import jit
from quad_sitl.fc.motors import MotorsMatrix, SpoolState
from quad_sitl.params.store import ParamStore

CASES = ({}, {"MOT_BAT_VOLT_MAX": 12.6, "MOT_BAT_VOLT_MIN": 9.9}, {"MOT_THST_EXPO": 0.0},
         {"MOT_SLEW_UP_TIME": 0.2, "MOT_SLEW_DN_TIME": 0.1, "MOT_SAFE_DISARM": 1, "MOT_SPOOL_TIM_DN": 0.3})
FIELDS = ("_throttle_filter", "_throttle_out", "_throttle_thrust_max", "spool_state", "_spool_desired",
          "limit_roll_pitch", "limit_yaw", "limit_throttle_lower", "limit_throttle_upper", "thrust_balanced",
          "thrust_rpyt_out", "actuator", "_thrust_filt", "pwm")


def drive(seed: int, overrides: dict, ticks: int = 3000):
    """A random but recorded (seeded) input sequence: arming, spool requests, sticks, battery sag.
    Returns the repr of every tick's outputs and the spool states seen."""
    rng = random.Random(seed)
    p = ParamStore()
    for k, v in overrides.items():
        p.set(k, v)
    m = MotorsMatrix(p)
    volts, rows, seen = 12.4, [], set()
    for i in range(ticks):
        if i % 600 == 5:
            m.armed = True
            m.set_desired_spool_state(2)
        if rng.random() < 0.004:
            m.set_desired_spool_state(rng.choice((0, 1, 2)))
        m.set_roll(rng.uniform(-1.0, 1.0) * (rng.random() < 0.7))
        m.set_pitch(rng.gauss(0.0, 0.3))
        m.set_yaw(rng.gauss(0.0, 0.4))
        m.set_throttle(rng.uniform(-0.1, 1.1))
        m.set_throttle_avg_max(rng.uniform(-0.1, 1.1))
        m.set_throttle_filter_cutoff(rng.choice((0.0, 2.0)))
        volts += rng.gauss(0.0, 0.05)
        pwm = m.output(volts, 0.0025)
        seen.add(m.spool_state)
        rows.append(repr((pwm, [getattr(m, f) for f in FIELDS], m.lift_max, m.bat_volt_filt)))
    return rows, seen


def series(seed: int = 7, n: int = 500):
    """mix_series over random logged-looking inputs (the log rebuild's use)."""
    import numpy as np

    r = np.random.default_rng(seed)
    m = MotorsMatrix(ParamStore())
    return m.mix_series(r.normal(0, 0.2, n), r.normal(0, 0.2, n), r.normal(0, 0.3, n), r.uniform(0, 1, n),
                        r.uniform(0, 1, n), np.ones(n), r.uniform(0.8, 1.0, n), r.uniform(0.85, 1.0, n),
                        r.uniform(0.85, 1.1, n))


def digest() -> str:
    h = hashlib.sha256()
    for seed, case in enumerate(CASES):
        rows, _ = drive(seed, case)
        h.update("\n".join(rows).encode())
    h.update(series().tobytes())
    return h.hexdigest()


def test_sequence_visits_every_spool_state_and_stays_python_floats():
    rows, seen = drive(0, CASES[0])
    assert seen == {0, 1, 2, 3, 4}
    assert "np." not in "".join(rows)                      # no numpy scalar leaks out


def digest_without_jit(test_module: str) -> str:
    """``test_module.digest()`` computed in a subprocess with QUAD_SITL_NO_JIT=1 (plain Python)."""
    env = dict(os.environ, QUAD_SITL_NO_JIT="1")
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            f"import {test_module} as t; print(t.digest())")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip()


@pytest.mark.skipif(not jit.available(), reason="numba not available")
def test_compiled_kernel_matches_plain_python():
    assert digest_without_jit("test_motors_kernel") == digest()


def _armed_with_compensation() -> MotorsMatrix:
    p = ParamStore()
    p.set("MOT_BAT_VOLT_MAX", 12.6)
    p.set("MOT_BAT_VOLT_MIN", 9.9)
    m = MotorsMatrix(p)
    m.armed = True
    m.set_desired_spool_state(2)
    return m


def test_actuator_and_pwm_follow_the_thrust_linearisation():
    m = _armed_with_compensation()
    m.set_throttle(0.45)
    m.set_throttle_avg_max(0.45)
    m.set_roll(0.05)
    m.set_yaw(-0.03)
    for _ in range(800):
        pwm = m.output(11.1, 0.0025)
    assert m.spool_state == SpoolState.THROTTLE_UNLIMITED
    assert 0.85 < m.bat_volt_filt < 0.95 and m.lift_max < 1.0
    want = [m.thrust_to_actuator(t) for t in m.thrust_rpyt_out]
    assert repr(m.actuator) == repr(want)
    assert repr(pwm) == repr([1000.0 + 1000.0 * a for a in want])
    assert sum(m.thrust_rpyt_out) == pytest.approx(4 * 0.45 / m.lift_max, rel=1e-12)


def test_mix_series_is_the_output_stage_in_throttle_unlimited():
    """The log rebuild (mix_series) runs the same mixer and linearisation as output()."""
    import numpy as np

    m = _armed_with_compensation()
    rows = []
    for k, (roll, pitch, yaw, thr) in enumerate(((0.05, -0.1, 0.2, 0.45), (-0.3, 0.2, -0.4, 0.6),
                                                  (0.0, 0.0, 0.9, 0.3))):
        m.set_roll(roll)
        m.set_pitch(pitch)
        m.set_yaw(yaw)
        m.set_throttle(thr)
        m.set_throttle_avg_max(0.5)
        for _ in range(800 if k == 0 else 1):
            pwm = m.output(11.1, 0.0025)
        assert m.spool_state == SpoolState.THROTTLE_UNLIMITED
        rows.append((roll, pitch, yaw, m.get_throttle(), 0.5, m.get_throttle_thrust_max(), m.lift_max,
                     m.bat_volt_filt, pwm))
    cols = [np.array([r[i] for r in rows]) for i in range(8)]
    out = m.mix_series(*cols)
    assert out.tolist() == [r[8] for r in rows]
    # density compensation: every input scaled by 1 / ratio
    dense = m.mix_series(*cols, air_density_ratio=np.full(3, 0.9))
    scaled = m.mix_series(*[c / 0.9 for c in cols[:6]], *cols[6:])
    assert np.array_equal(dense, scaled) and not np.array_equal(dense, out)
