"""The motor mixer and the failed-motor filter of MotorsMatrix written out for four motors.

Every frame in ``motors.FRAMES`` has four motors, and these two steps run every 400 Hz tick:
written without per-motor loops (and list indexing) they cost about half. They are
``MotorsMatrix.output_armed_stabilizing`` and ``MotorsMatrix._check_for_failed_motor`` with
the same arithmetic in the same order, so the results are bit-identical (tests/test_fc_golden.py
compares them with the loop versions, which other motor counts use). ``m`` is the MotorsMatrix.
"""

from __future__ import annotations


def output_armed_stabilizing_quad(m) -> None:
    """The mixer: roll/pitch first, then as much yaw as fits (at least MOT_YAW_HEADROOM),
    RPY scaled down when it cannot fit, throttle moved to give RPY the room it needs."""
    lift = m.thr_lin.lift_max
    comp = 1.0 / lift if lift > 0.0 else 1.0          # thr_lin.get_compensation_gain()
    roll, pitch, yaw = m._roll_in * comp, m._pitch_in * comp, m._yaw_in * comp
    thr = m._throttle_filter * comp
    avg_max = m._throttle_avg_max * comp
    thr_max = m._throttle_thrust_max * comp
    if thr <= 0.0:
        thr = 0.0
        m.limit_throttle_lower = True
    if thr >= thr_max:
        thr = thr_max
        m.limit_throttle_upper = True
    avg_max = thr if avg_max < thr else thr_max if avg_max > thr_max else avg_max
    best = 0.5 if avg_max > 0.5 else avg_max
    r0, r1, r2, r3 = m.roll_factor
    p0, p1, p2, p3 = m.pitch_factor
    y0, y1, y2, y3 = m.yaw_factor
    o0 = roll * r0 + pitch * p0
    o1 = roll * r1 + pitch * p1
    o2 = roll * r2 + pitch * p2
    o3 = roll * r3 + pitch * p3
    # the yaw each motor leaves room for
    yaw_allowed = 1.0
    if y0 != 0.0:
        room = 1.0 - (best + o0) if yaw * y0 > 0.0 else best + o0
        room = (room if room > 0.0 else 0.0) / abs(y0)
        if room < yaw_allowed:
            yaw_allowed = room
    if y1 != 0.0:
        room = 1.0 - (best + o1) if yaw * y1 > 0.0 else best + o1
        room = (room if room > 0.0 else 0.0) / abs(y1)
        if room < yaw_allowed:
            yaw_allowed = room
    if y2 != 0.0:
        room = 1.0 - (best + o2) if yaw * y2 > 0.0 else best + o2
        room = (room if room > 0.0 else 0.0) / abs(y2)
        if room < yaw_allowed:
            yaw_allowed = room
    if y3 != 0.0:
        room = 1.0 - (best + o3) if yaw * y3 > 0.0 else best + o3
        room = (room if room > 0.0 else 0.0) / abs(y3)
        if room < yaw_allowed:
            yaw_allowed = room
    if yaw_allowed < m.yaw_headroom:
        yaw_allowed = m.yaw_headroom
    if yaw > yaw_allowed:
        yaw = yaw_allowed
        m.limit_yaw = True
    elif yaw < -yaw_allowed:
        yaw = -yaw_allowed
        m.limit_yaw = True
    o0 += yaw * y0
    o1 += yaw * y1
    o2 += yaw * y2
    o3 += yaw * y3
    lo = min(1.0, o0, o1, o2, o3)       # the loop's running "if o < lo" from 1.0, in motor order
    hi = max(-1.0, o0, o1, o2, o3)
    scale = 1.0
    if hi - lo > 1.0:
        scale = 1.0 / (hi - lo)
    if avg_max + lo < 0.0:
        scale = min(scale, -avg_max / lo)
    hi *= scale
    lo *= scale
    best = -lo
    adj = thr - best
    if scale < 1.0:
        m.limit_roll_pitch = m.limit_yaw = True
        if adj > 0.0:
            m.limit_throttle_upper = True
        adj = 0.0
    elif adj < 0.0:
        adj = 0.0
    elif adj > 1.0 - (best + hi):
        adj = 1.0 - (best + hi)
        m.limit_throttle_upper = True
    base = best + adj
    m.thrust_rpyt_out[:] = (base + scale * o0, base + scale * o1, base + scale * o2, base + scale * o3)
    m._throttle_out = base / comp


def check_for_failed_motor_quad(m, alpha: float) -> None:
    """Filtered thrust per motor and the thrust balance (``alpha`` = 1 / (1 + 0.5 / dt))."""
    filt = m._thrust_filt
    t0, t1, t2, t3 = m.thrust_rpyt_out
    f0, f1, f2, f3 = filt
    f0 = f0 + alpha * (t0 - f0)
    f1 = f1 + alpha * (t1 - f1)
    f2 = f2 + alpha * (t2 - f2)
    f3 = f3 + alpha * (t3 - f3)
    filt[:] = (f0, f1, f2, f3)
    total = 0.0 + f0 + f1 + f2 + f3
    hi = max(0.0, f0, f1, f2, f3)
    balance = hi * 4 / total if total > 0.1 else 1.0
    # (a four-motor frame never declares itself unbalanced: only the recovery check applies)
    if balance <= 1.25 and not m.thrust_balanced:
        m.thrust_balanced = True
