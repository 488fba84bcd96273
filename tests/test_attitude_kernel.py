"""The compiled attitude and rate-PID kernels against their references, bit for bit.

* ``Pid`` (state in a kernel array, updated by ``pid_kernel.pid_update``) on recorded input
  sequences: filters, slew limiter, PD limit, anti-windup, resets, integrator set/relax, a dt
  change;
* ``AttitudeControl`` driven through every input entry point, the heading and thrust-error
  branches, feed-forward off, rate limits, landed gain reduction and resets;
both: the compiled kernels (this process) against the same kernels as plain Python (a
subprocess with QUAD_SITL_NO_JIT=1), every value compared by repr.
"""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from quad_sitl import jit
from quad_sitl.fc.pid import Pid

ROOT = Path(__file__).resolve().parents[1]
PID_FIELDS = ("target", "actual", "error", "P", "I", "D", "FF", "DFF", "Dmod", "slew_rate", "flags")
DT = 0.0025


def _pid_step(pid, k, rng):
    """One step of the scripted PID exercise; the values it shows afterwards."""
    dt = DT if k < 1500 else 0.005
    if k == 400:
        pid.reset_filter()
    elif k == 600:
        pid.set_integrator(0.7)
    elif k == 700:
        pid.relax_integrator(-0.2, dt, 0.16)
    elif k == 900:
        pid.reset_I()
    target = math.copysign(1.0, math.sin(2 * math.pi * 4 * k * DT)) + 0.3 * math.sin(k * 0.01)
    measurement = 0.8 * math.sin(2 * math.pi * 3 * k * DT) + rng.gauss(0.0, 0.05)
    if k % 250 == 100:
        measurement = math.inf                     # non-finite input: no update
    if k % 97 == 13:
        out = pid.update_error(target - measurement, dt, limit=k % 3 == 0)
    else:
        out = pid.update_all(target, measurement, dt, limit=(k // 50) % 4 == 1,
                             pd_scale=0.6 if 1000 < k < 1200 else 1.0)
    info = pid.info
    return (out, pid.get_i(), pid.target, pid.error, pid.get_ff(), info.limit, info.PD_limit, info.reset,
            info.I_term_set, *(getattr(info, f) for f in PID_FIELDS))


PID_GAINS = [
    dict(kp=0.135, ki=0.135, kd=0.0036, imax=0.5, filt_t_hz=20.0, filt_d_hz=20.0),
    dict(kp=1.0, ki=2.0, kd=0.01, ff=0.2, imax=0.3, filt_e_hz=2.5, slew_max=2.0, kdff=0.01, pdmax=0.4),
    dict(kp=0.3, ki=0.0, kd=0.02, filt_t_hz=5.0, filt_e_hz=10.0, filt_d_hz=30.0, slew_max=5.0, slew_tau=0.5),
]


def pid_traces() -> list[list[str]]:
    """Per gain set: the repr of the 2000 steps of the scripted PID exercise."""
    out = []
    for gains in PID_GAINS:
        pid, rng = Pid(**gains), random.Random(5)
        out.append([repr(_pid_step(pid, k, rng)) for k in range(2000)])
    return out


@pytest.mark.parametrize("n", range(len(PID_GAINS)))
def test_pid_exercise_runs_every_branch(n):
    pid, rng = Pid(**PID_GAINS[n]), random.Random(5)
    rows = [_pid_step(pid, k, rng) for k in range(2000)]
    assert {r[-1] for r in rows} >= {0, 1, 4, 8}            # limit, reset, I set flags all seen
    dmod = min(r[-3] for r in rows)
    assert (dmod < 0.9) == bool(PID_GAINS[n].get("slew_max"))
    assert any(r[6] for r in rows) == bool(PID_GAINS[n].get("pdmax"))     # PD sum limit
    assert all(type(x) is float for x in rows[-1][:5])


def test_pid_loads_params():
    from quad_sitl.params.store import ParamStore
    p = ParamStore()
    p.set("ATC_RAT_RLL_P", 0.2)
    p.set("ATC_RAT_RLL_SMAX", 3.0)
    pid = Pid()
    pid.load(p, "ATC_RAT_RLL_")
    assert (pid.kp, pid.slew_max, pid.filt_d_hz) == (0.2, 3.0, 20.0)
    pid.load(p, "PSC_VELZ_", {"FLTT": 4.0})          # names the store lacks: the defaults
    assert (pid.kp, pid.imax, pid.filt_t_hz) == (float(p.get("PSC_VELZ_P")), float(p.get("PSC_VELZ_IMAX")), 4.0)
    assert type(pid.kp) is float


# --- the attitude controller, compiled vs plain Python ------------------------------------------
def attitude_trace() -> list[str]:
    """A scripted open-loop run of AttitudeControl through all its entry points: the repr of
    every tick's outputs, the largest thrust error angle, the last motor inputs."""
    from quad_sitl.fc.attitude import AttitudeControl
    from quad_sitl.fc.control_math import q_from_euler
    from quad_sitl.fc.motors import DesiredSpoolState, MotorsMatrix
    from quad_sitl.params.store import ParamStore

    p = ParamStore()
    m = MotorsMatrix(p)
    m.armed = True
    m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
    att = AttitudeControl(p, DT, m)
    att.rate_y_tc = 0.15
    att.rate_rp_tc = 0.1
    out, err_max = [], 0.0
    for k in range(3200):
        t = k * DT
        phase, j = divmod(k, 400)
        if j == 0:                                  # per phase: other params
            p.set("ATC_RATE_FF_ENAB", 0 if phase == 3 else 1)
            p.set("ATC_RATE_R_MAX", 120.0 if phase in (4, 5) else 0.0)
            p.set("ATC_RATE_Y_MAX", 90.0 if phase == 5 else 0.0)
            p.set("ATC_RAT_RLL_SMAX", 20.0 if phase >= 4 else 0.0)
            p.set("ATC_RAT_PIT_PDMX", 0.05 if phase >= 5 else 0.0)
            if phase == 6:
                att.relax_attitude_controllers()
        # a body that lags and sometimes leans far from the target (thrust-error branches)
        lean = 1.3 if phase == 2 and j > 200 else 0.25
        body = q_from_euler(lean * math.sin(2.1 * t), 0.2 * math.cos(1.7 * t), 0.6 * math.sin(0.4 * t) + 3.0 * (k > 2400))
        gyro = (0.8 * math.cos(2.1 * t), -0.3 * math.sin(1.7 * t), 0.24 * math.cos(0.4 * t))
        att.landed_gain_reduction(phase == 1 and j < 300)
        att.rate_controller_and_output(*gyro, m, 11.8, DT)
        att.update_ahrs(body, gyro)
        if phase in (0, 1, 2, 3, 6):
            att.input_euler_angle_roll_pitch_euler_rate_yaw(0.5 * math.sin(3.0 * t), 0.4 * math.cos(2.0 * t),
                                                            1.5 * math.sin(0.7 * t))
        elif phase == 4:
            att.input_rate_bf_roll_pitch_yaw(2.0 * math.sin(4.0 * t), -1.0, 0.8 * math.cos(t))
        else:
            att.input_euler_angle_roll_pitch_yaw(0.3 * math.sin(2.0 * t), 0.2, 2.5 * math.sin(0.5 * t), j % 2 == 0)
        if j == 350:
            att.reset_yaw_target_and_rate()
            att.reset_rate_controller_I_terms_smoothly()
        if k == 2000:
            att.reset_target_and_rate()
        att.set_throttle_out(0.45, True, 2.0)
        pids = tuple(tuple(getattr(pid.info, f) for f in PID_FIELDS) for pid in (att.pid_roll, att.pid_pitch,
                                                                                  att.pid_yaw))
        rpy = m.get_rpy()
        err_max = max(err_max, att.get_att_error_angle_rad())
        out.append(repr((rpy, att.get_att_target_euler_rad(), att.rate_target_rad_s, att.attitude_target,
                         att.euler_rate_target, att.get_att_error_angle_rad(), att.get_thrust_angle_rad(),
                         att.angle_boost, att.get_althold_lean_angle_max_rad(), m.throttle_avg_max,
                         m.get_throttle_in(), att.get_throttle_mix(), pids,
                         [pid.get_i() for pid in (att.pid_roll, att.pid_pitch, att.pid_yaw)])))
    return out, err_max, rpy


@pytest.mark.skipif(not jit.available(), reason="numba not available: nothing compiled to compare")
def test_compiled_attitude_kernels_match_plain_python():
    compiled, err_max, rpy = attitude_trace()
    env = dict(os.environ, QUAD_SITL_NO_JIT="1",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    res = subprocess.run([sys.executable, __file__], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    plain, plain_pids = json.loads(res.stdout)
    assert plain_pids == pid_traces()
    assert len(plain) == len(compiled)
    for k, (a, b) in enumerate(zip(compiled, plain)):
        assert a == b, f"tick {k}:\n compiled {a}\n plain    {b}"
    assert not any("np.float64" in a for a in compiled + plain)
    assert err_max > math.radians(60.0)              # the yaw-follows-gyro branch ran
    assert all(type(x) is float for x in rpy) and any(abs(x) > 1e-3 for x in rpy)


if __name__ == "__main__":
    print(json.dumps([attitude_trace()[0], pid_traces()]))
