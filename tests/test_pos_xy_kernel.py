"""The compiled XY controller kernel (quad_sitl.fc.pos_xy_kernel): PosControlXY driven through a
seeded, recorded sequence of mode calls gives the same outputs, bit for bit, as the plain-Python
PosControlXY did before it was compiled (its digest recorded below), and the compiled kernel the
same as its source run as plain Python (QUAD_SITL_NO_JIT=1)."""

from __future__ import annotations

import hashlib
import math
import random

import pytest
from test_motors_kernel import digest_without_jit

from quad_sitl import jit
from quad_sitl.fc import pos_xy_kernel as K
from quad_sitl.fc.pos_xy import PosControlXY
from quad_sitl.params.store import ParamStore

# digest() of the plain-Python PosControlXY of commit 88eed00 (before pos_xy_kernel)
PLAIN_PYTHON_DIGEST = "7b613a9b8591d73889cbbdc48d42b8a72493ad16dfac05bc442ebb6759c903af"


class _Est:
    pn = pe = vn = ve = yaw = 0.0


class _Att:
    """The attitude controller's lean-angle limits and targets, as AttitudeControl has them."""
    angle_max_rad = math.radians(30.0)
    _althold_lean_angle_max = 0.0
    euler = (0.0, 0.0, 0.0)

    def lean_angle_max_rad(self):
        return self.angle_max_rad

    def get_althold_lean_angle_max_rad(self):
        return max(self._althold_lean_angle_max, math.radians(10.0))

    def get_att_target_euler_rad(self):
        return self.euler


def _segment_start(rng, px, p, att, seg):
    """What a mode's init does: limits, then a (re)initialisation of the controller."""
    speed, accel = rng.choice((500.0, 1000.0, 50.0)), rng.choice((250.0, 100.0, 500.0))
    px.set_max_speed_accel_xy(speed, accel)
    px.set_correction_speed_accel_xy(speed, accel, rng.choice((0.0, 200.0)))
    att.euler = (rng.gauss(0.0, 0.2), rng.gauss(0.0, 0.2), rng.uniform(-3.0, 3.0))
    att._althold_lean_angle_max = rng.choice((0.0, 0.3, 0.6))
    if seg == 4:
        p.set("PSC_VELXY_P", 1.5)                       # a parameter change reloads the gains
        p.set("PSC_ANGLE_MAX", 20.0)
    how = seg % 3
    if how == 0:
        px.relax_velocity_controller_xy()
    elif how == 1:
        px.init_xy_controller_stopping_point()
    elif not px.is_active_xy():
        px.init_xy_controller()


def drive(seed: int, ticks: int = 3000, seg_len: int = 250):
    """The repr of every tick's outputs of PosControlXY under a seeded sequence of the calls
    that LOITER/WPNav (set_pos_vel_accel_xy), BRAKE/LAND (input_vel_accel_xy) and GUIDED velocity
    (input_vel_accel_xy without the total limit) make, with landing softening, re-inits, an
    inactive gap and a parameter change."""
    rng = random.Random(seed)
    p = ParamStore()
    px, est, att = PosControlXY(p, 0.0025), _Est(), _Att()
    px.bind(est, att)
    rows = []
    stats = dict(accel_limited=0, max_error_m=0.0)
    vn_in = ve_in = 0.0
    for i in range(ticks):
        now = i * 0.0025 + (0.5 if i >= ticks * 2 // 3 + 100 else 0.0)  # an inactive gap: re-init
        px.now_s = now
        seg = i // seg_len
        est.vn += rng.gauss(0.0, 0.05)
        est.ve += rng.gauss(0.0, 0.05)
        est.vn, est.ve = est.vn * 0.999, est.ve * 0.999
        est.pn += est.vn * 0.0025 + rng.gauss(0.0, 0.002)
        est.pe += est.ve * 0.0025 + rng.gauss(0.0, 0.002)
        est.yaw = math.remainder(est.yaw + rng.gauss(0.0, 0.01), math.tau)
        if i % seg_len == 0:
            _segment_start(rng, px, p, att, seg)
            vn_in, ve_in = rng.gauss(0.0, 400.0), rng.gauss(0.0, 400.0)
        if i % 97 == 0:
            att._althold_lean_angle_max = rng.choice((0.0, 0.3, 0.6))
        if rng.random() < 0.1:
            px.soften_for_landing_xy()
        kind = seg % 3
        if kind == 0:                                   # LOITER / WPNav: the planner sets the path
            vx, vy = px.vel_desired[0] + rng.gauss(0.0, 5.0), px.vel_desired[1] + rng.gauss(0.0, 5.0)
            px.set_pos_vel_accel_xy(px.pos_target[0] + vx * 0.0025 + rng.gauss(0.0, 3.0),
                                    px.pos_target[1] + vy * 0.0025, vx, vy,
                                    rng.gauss(0.0, 100.0), rng.gauss(0.0, 100.0))
        elif kind == 1:                                 # BRAKE / LAND: stop, or pilot repositioning
            px.input_vel_accel_xy(*((0.0, 0.0) if i % 500 < 250 else (vn_in, ve_in)))
        else:                                           # GUIDED velocity
            px.input_vel_accel_xy(vn_in, ve_in, rng.gauss(0.0, 50.0), 0.0, False)
        px.update_xy_controller(now if i % 2 else None)
        pid = px.vel_pid
        row = (px.roll, px.pitch, list(px.pos_target), list(px.vel_desired), list(px.accel_desired),
               list(px.accel_target), list(px.vel_target), list(px.pos_error), list(px.limit),
               pid.ix, pid.iy, pid.ex, pid.ey, px.pos_error_m, px.is_active_xy())
        if i % 50 == 0:
            row += (px.stopping_point_xy(), px.yaw_target(), px.accel_limit_cmss(), px.lean_angle_max_rad(),
                    px.lean_angles_to_accel_xy(*att.euler))
        rows.append(repr(row))
        stats["accel_limited"] += px.limit[0] != 0.0 or px.limit[1] != 0.0
        stats["max_error_m"] = max(stats["max_error_m"], px.pos_error_m)
    return rows, stats


def digest() -> str:
    h = hashlib.sha256()
    for seed in range(3):
        h.update("\n".join(drive(seed)[0]).encode())
    return h.hexdigest()


def test_the_drive_reaches_the_limits_and_outputs_python_floats():
    rows, stats = drive(0)
    assert "np." not in "".join(rows)
    assert 100 < stats["accel_limited"] < 2900 and 1.0 < stats["max_error_m"], stats


def test_matches_the_plain_python_controller():
    assert digest() == PLAIN_PYTHON_DIGEST


@pytest.mark.skipif(not jit.available(), reason="numba not available")
def test_compiled_kernel_matches_plain_python():
    assert digest_without_jit("test_pos_xy_kernel") == digest()


def test_kernel_hypot_is_math_hypot_to_the_last_bit():
    """libm's hypot differs from CPython's in the last bit about once in 200 calls; the kernel's
    own hypot must not (also its plain-Python source)."""
    rng = random.Random(4)
    special = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 1e-310, 2.2250738585072014e-308, 1.7e308]
    pairs = [(x, y) for x in special for y in special]
    for scale in (1.0, 100.0, 1e-3, 1e6, 1e-311, 1e300):
        pairs += [(rng.gauss(0.0, scale), rng.gauss(0.0, scale) * rng.choice((1.0, 1e-3, 1e3)))
                  for _ in range(20000)]
    fns = [K.hypot] + ([K.hypot.py_func] if jit.available() else [])
    for fn in fns:
        bad = [(x, y) for x, y in pairs if repr(fn(x, y)) != repr(math.hypot(x, y))]
        assert bad == [], (fn, bad[:3])
