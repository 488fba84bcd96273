"""The compiled Z controller kernel (quad_sitl.fc.pos_z_kernel, its PIDs pid_kernel's, slew
limiter included): a seeded, recorded drive of PosControlZ, compiled against the same source
run as plain Python (QUAD_SITL_NO_JIT=1)."""

from __future__ import annotations

import ast
import hashlib
import random

import pytest
from test_motors_kernel import digest_without_jit

from quad_sitl import jit
from quad_sitl.fc.pos_z import PosControlZ
from quad_sitl.params.store import ParamStore

INFO = ("target", "actual", "error", "P", "I", "D", "FF", "DFF", "limit", "PD_limit", "reset", "I_term_set",
        "flags")


class _Est:
    alt_m = climb_m_s = accel_ef_z = 0.0


class _Motors:
    limit_throttle_lower = limit_throttle_upper = False
    _throttle_hover = 0.35

    def get_throttle_hover(self):
        return self._throttle_hover


class _Att:
    thr = 0.35

    def set_throttle_out(self, thr, boost, hz):
        self.thr = thr

    def get_throttle_in(self):
        return self.thr


def drive(seed: int, smax: float = 0.0, ticks: int = 3000):
    """A seeded, recorded input sequence through PosControlZ: the repr of every tick's outputs,
    and the controller."""
    rng = random.Random(seed)
    p = ParamStore()
    p.set("PSC_ACCZ_SMAX", smax)
    z, est, mot = PosControlZ(p, 0.0025), _Est(), _Motors()
    z.bind(est, mot, _Att())
    rows = []
    for i in range(ticks):
        z.now_s = i * 0.0025 + (0.3 if i > ticks // 2 else 0.0)       # one inactive gap: re-init
        est.alt_m, est.climb_m_s, est.accel_ef_z = rng.gauss(10.0, 2.0), rng.gauss(0.0, 1.0), rng.gauss(0.0, 2.0)
        mot.limit_throttle_lower, mot.limit_throttle_upper = rng.random() < 0.1, rng.random() < 0.1
        z.set_pos_target_z_from_climb_rate_cm(rng.choice((0.0, rng.uniform(-250.0, 250.0))))
        thr = z.update_z_controller()
        info = z.accel_pid.info
        rows.append(repr((thr, z.pos_target, z.vel_desired, z.accel_target, z.vel_target, z.limit_z,
                          z.vel_z_control_ratio, [getattr(info, f) for f in INFO], info.Dmod, info.slew_rate)))
    return rows, z


def digest() -> str:
    h = hashlib.sha256()
    for seed, smax in enumerate((0.0, 0.0, 40.0)):
        h.update("\n".join(drive(seed, smax)[0]).encode())
    return h.hexdigest()


def test_outputs_are_python_floats_and_the_slew_limiter_acts():
    for smax in (0.0, 40.0):
        rows, z = drive(0, smax)
        assert "np." not in "".join(rows)
        assert (z.accel_pid.info.slew_rate != 0.0) == (smax > 0.0)      # the slew limiter ran
        assert (min(ast.literal_eval(r)[-2] for r in rows) < 1.0) == (smax > 0.0)   # and cut P+D (Dmod)
        assert 0.0 < z.vel_z_control_ratio <= 1.0 and abs(z.throttle_out - 0.35) < 0.5


@pytest.mark.skipif(not jit.available(), reason="numba not available")
def test_compiled_kernel_matches_plain_python():
    assert digest_without_jit("test_pos_z_kernel") == digest()
