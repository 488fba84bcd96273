"""The per-tick numeric core of PosControlXY in compiled kernels.

``update_xy``: bounded position error -> 2D sqrt controller -> velocity PID (AC_PID_2D) -> accel
limited to the lean-angle limit (along-track sacrificed first) -> roll and pitch through the yaw.
``input_vel_accel_xy``: the kinematic path moved forward (not into an accel limit), then the
desired accel shaped toward a requested velocity within the accel and jerk limits.
``vel_step``: both in one call. The controller state, the limits, the path (pos_target,
vel_desired, accel_desired) and the lean-angle outputs live in the float64 array ``s`` (layout
below); PosControlXY's attributes read and write them there.

Bit-identical to the plain-Python PosControlXY it replaced (tests/test_pos_xy_kernel.py,
tests/test_fc_golden.py): the same operations in the same order, Python's min/max written out
(``b if b < a else a``), and ``hypot`` below instead of libm's, because CPython's math.hypot is
its own correctly rounded algorithm and differs from libm in the last bit about once in 200 calls.
"""

from __future__ import annotations

import math

from quad_sitl import jit
from quad_sitl.fc.motors_kernel import new_state  # noqa: F401 (re-export)
from quad_sitl.fc.pid_kernel import _lowpass_alpha
from quad_sitl.fc.pos_z_kernel import _inv_sqrt_controller, _sqrt_controller

GRAVITY_CMSS = 980.665
SPLIT = 134217729.0                    # 2**27 + 1: Veltkamp's split into two 26-bit halves
DBL_MIN = 2.2250738585072014e-308

# --- layout of the state ``s`` ----------------------------------------------------------------
DT, KP_POS, CORR_SPEED, CORR_ACCEL, ERROR_MAX, PSC_ANGLE_MAX, ACCEL_MAX, JERK_MAX = range(8)
VEL_TARGET, ACCEL_TARGET, POS_ERROR, LIMIT = 8, 10, 12, 14       # (north, east) pairs
P = 16                                                           # the velocity PID's block
KP, KI, KD, KFF, IMAX, FLT_E, FLT_D, PID_DT, AE, AD = range(P, P + 10)
EX, EY, DX, DY, IX, IY, RESET = range(P + 10, P + 17)            # filtered error, derivative, I
POS_TARGET, VEL_DESIRED, ACCEL_DESIRED = P + 17, P + 19, P + 21   # the path (north, east) pairs
ROLL, PITCH = P + 23, P + 24                                     # lean-angle targets (rad)
SIZE = P + 25


def _square_error(x, hi):
    """The exact rounding error of hi = x*x (Dekker's product with Veltkamp's split)."""
    t = SPLIT * x
    xh = t - (t - x)
    xl = x - xh
    return ((xh * xh - hi) + 2.0 * xh * xl) + xl * xl


def hypot(x, y):
    """math.hypot(x, y) to the last bit: CPython's vector_norm (power-of-two scaling, exact
    squares, compensated sum, one differential correction of the square root)."""
    x = -x if x < 0.0 else x
    y = -y if y < 0.0 else y
    m = 0.0
    if x > m:
        m = x
    if y > m:
        m = y
    if m == math.inf:
        return m
    if x != x or y != y:
        return math.nan
    if m == 0.0:
        return m
    e = math.frexp(m)[1]
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    if e < -1023:                          # 2**-e would overflow: divide by the max instead
        x /= m
        y /= m
        x = x * x
        t = csum + x
        frac1 += (csum - t) + x
        csum = t
        y = y * y
        t = csum + y
        frac1 += (csum - t) + y
        csum = t
        return m * math.sqrt(csum - 1.0 + frac1)
    scale = math.ldexp(1.0, -e)
    x *= scale
    y *= scale
    # exact squares, summed with compensation (csum >= 1 > each square)
    hi = x * x
    t = csum + hi
    frac2 += (csum - t) + hi
    csum = t
    frac1 += _square_error(x, hi)
    hi = y * y
    t = csum + hi
    frac2 += (csum - t) + hi
    csum = t
    frac1 += _square_error(y, hi)
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    # the residual sum - h^2, for one Newton step on the square root
    hi = -h * h
    t = csum + hi
    frac2 += (csum - t) + hi
    csum = t
    frac1 += -_square_error(h, h * h)
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


def limit_length(x, y, lim):
    """(x, y) shortened to ``lim`` when longer (lim > 0); returns (x, y, shortened)."""
    n = _hypot(x, y)
    if lim > 0.0 and n > lim:
        k = lim / n
        return x * k, y * k, True
    return x, y, False


def sqrt_controller_xy(ex, ey, p, accel_max, dt):
    """2D sqrt_controller: along the error vector, its length through the scalar controller."""
    n = _hypot(ex, ey)
    if n <= 0.0:
        return 0.0, 0.0
    k = _sqrt_controller(n, p, accel_max, dt) / n
    return ex * k, ey * k


def limit_accel_xy(vx, vy, ax, ay, accel_max):
    """|accel| limited to accel_max keeping the cross-track part first (AP_Math limit_accel_xy).
    Returns (ax, ay, limited)."""
    if accel_max <= 0.0 or ax * ax + ay * ay <= accel_max * accel_max:
        return ax, ay, False
    vn = _hypot(vx, vy)
    if vn <= 0.0:
        return _limit_length(ax, ay, accel_max)
    ux, uy = vx / vn, vy / vn
    along = ux * ax + uy * ay
    cx, cy = ax - ux * along, ay - uy * along
    cx, cy, cut = _limit_length(cx, cy, accel_max)
    if cut:
        along = 0.0
    else:
        room = accel_max * accel_max - cx * cx - cy * cy
        amax_along = math.sqrt(0.0 if 0.0 > room else room)
        along = along if along < amax_along else amax_along
        along = along if along > -amax_along else -amax_along
    return cx + ux * along, cy + uy * along, True


def shape_vel_accel_xy(vx_in, vy_in, ax_in, ay_in, vx, vy, ax, ay, accel_max, jerk_max, dt, limit_total):
    """New desired accel moving (vx, vy) toward the input velocity within the accel and jerk
    limits (AP_Math shape_vel_accel_xy); the accel changes by at most jerk_max*dt."""
    if accel_max <= 0.0 or jerk_max <= 0.0:
        return ax, ay
    tx, ty = _sqrt_controller_xy(vx_in - vx, vy_in - vy, jerk_max / accel_max, jerk_max, dt)
    tx, ty, _ = _limit_accel_xy(vx_in, vy_in, tx, ty, accel_max)
    tx += ax_in
    ty += ay_in
    if limit_total:
        tx, ty, _ = _limit_accel_xy(vx_in, vy_in, tx, ty, accel_max)
    dx, dy, _ = _limit_length(tx - ax, ty - ay, jerk_max * dt)
    return ax + dx, ay + dy


def _pid2d_update(s, tx, ty, mx, my, dt, lx, ly):
    """AC_PID_2D: error and derivative low-pass filtered, FF on the target; the I term may not
    grow in length while pushing into the limit direction (lx, ly), |I| <= IMAX."""
    if dt != s[PID_DT]:
        s[PID_DT] = dt
        s[AE] = _lowpass_alpha(dt, s[FLT_E])
        s[AD] = _lowpass_alpha(dt, s[FLT_D])
    ex, ey = s[EX], s[EY]
    if s[RESET] != 0.0:
        s[RESET] = 0.0
        ex, ey = tx - mx, ty - my
        dx = dy = 0.0
    else:
        ae = s[AE]
        lx_, ly_ = ex, ey
        ex += ae * (tx - mx - ex)
        ey += ae * (ty - my - ey)
        dx, dy = s[DX], s[DY]
        if dt > 0.0:
            ad = s[AD]
            dx += ad * ((ex - lx_) / dt - dx)
            dy += ad * ((ey - ly_) / dt - dy)
    s[EX], s[EY], s[DX], s[DY] = ex, ey, dx, dy
    ki = s[KI]
    dix, diy = ex * ki * dt, ey * ki * dt
    i0x, i0y = s[IX], s[IY]
    n0 = _hypot(i0x, i0y)
    ix, iy = i0x + dix, i0y + diy
    if dix * lx + diy * ly > 0.0:
        ix, iy, _ = _limit_length(ix, iy, n0)
    ix, iy, _ = _limit_length(ix, iy, s[IMAX])
    s[IX], s[IY] = ix, iy
    kp, kd, kff = s[KP], s[KD], s[KFF]
    return ex * kp + ix + dx * kd + tx * kff, ey * kp + iy + dy * kd + ty * kff


def accel_to_lean(ax, ay, yaw):
    """accel_to_lean_angles: NE accel (cm/s^2) -> (roll, pitch) through the yaw."""
    sy, cy = math.sin(yaw), math.cos(yaw)
    fwd, right = ax * cy + ay * sy, -ax * sy + ay * cy
    pitch = math.atan(-fwd / GRAVITY_CMSS)
    return math.atan(right * math.cos(pitch) / GRAVITY_CMSS), pitch


def lean_angles_to_accel_xy(roll, pitch, yaw):
    """NE acceleration (cm/s^2) that the lean angles give at 1 g vertical thrust."""
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    d = cr * cp
    k = GRAVITY_CMSS / (0.1 if 0.1 > d else d)
    return k * (-cy * sp * cr - sy * sr), k * (-sy * sp * cr + cy * sr)


def accel_limit_cmss(s, althold_lean_max, angle_max):
    """g*tan of the smaller of the alt-hold lean limit and PSC_ANGLE_MAX (0: ANGLE_MAX)."""
    psc = s[PSC_ANGLE_MAX]
    lean_max = (psc if psc < angle_max else angle_max) if psc > 0.0 else angle_max
    return GRAVITY_CMSS * math.tan(lean_max if lean_max < althold_lean_max else althold_lean_max)


def _update_xy(s, pn, pe, vn, ve, yaw, althold_lean_max, angle_max, external_limit):
    """Position -> velocity -> acceleration -> lean angles (ROLL, PITCH); the position target
    is pulled back to the bounded error."""
    dt = s[DT]
    ptx, pty = s[POS_TARGET], s[POS_TARGET + 1]
    vdx, vdy = s[VEL_DESIRED], s[VEL_DESIRED + 1]
    adx, ady = s[ACCEL_DESIRED], s[ACCEL_DESIRED + 1]
    px, py = pn * 100.0, pe * 100.0
    # position: bounded error, target pulled back to it
    ex, ey = ptx - px, pty - py
    kp_pos, corr_accel = s[KP_POS], s[CORR_ACCEL]
    emax = _inv_sqrt_controller(s[CORR_SPEED], kp_pos, corr_accel)
    error_max = s[ERROR_MAX]
    if error_max > 0.0:
        emax = error_max if error_max < emax else emax
    ex, ey, cut = _limit_length(ex, ey, emax)
    if cut:
        s[POS_TARGET], s[POS_TARGET + 1] = px + ex, py + ey
    s[POS_ERROR], s[POS_ERROR + 1] = ex, ey
    cx, cy = _sqrt_controller_xy(ex, ey, kp_pos, corr_accel, dt)
    tvx, tvy = cx + vdx, cy + vdy
    s[VEL_TARGET], s[VEL_TARGET + 1] = tvx, tvy
    # velocity; soften_for_landing_xy: any direction counts as limited, the I term may only shrink
    if external_limit:
        lx, ly = s[EX], s[EY]
    else:
        lx, ly = s[LIMIT], s[LIMIT + 1]
    ox, oy = _pid2d_update(s, tvx, tvy, vn * 100.0, ve * 100.0, dt, lx, ly)
    ax, ay = ox + adx, oy + ady
    # acceleration: lean-angle limit, then lean angles through the current yaw
    lim_x, lim_y = ax, ay
    ax, ay, limited = _limit_accel_xy(vdx, vdy, ax, ay, _accel_limit_cmss(s, althold_lean_max, angle_max))
    if limited:
        s[LIMIT], s[LIMIT + 1] = lim_x, lim_y
    else:
        s[LIMIT], s[LIMIT + 1] = 0.0, 0.0
    s[ACCEL_TARGET], s[ACCEL_TARGET + 1] = ax, ay
    s[ROLL], s[PITCH] = _accel_to_lean(ax, ay, yaw)


def _input_vel_accel_xy(s, vx_in, vy_in, ax_in, ay_in, limit_output):
    """update_pos_vel_accel_xy (the path moves forward, not further into an accel limit), then
    shape_vel_accel_xy toward the input velocity; the path is in ``s``."""
    dt = s[DT]
    vdx, vdy = s[VEL_DESIRED], s[VEL_DESIRED + 1]
    adx, ady = s[ACCEL_DESIRED], s[ACCEL_DESIRED + 1]
    lx, ly = s[LIMIT], s[LIMIT + 1]
    dpx, dpy = vdx * dt + 0.5 * adx * dt * dt, vdy * dt + 0.5 * ady * dt * dt
    dvx, dvy = adx * dt, ady * dt
    if lx != 0.0 or ly != 0.0:
        n = _hypot(lx, ly)
        ux, uy = lx / n, ly / n
        if dpx * ux + dpy * uy > 0.0 and s[POS_ERROR] * ux + s[POS_ERROR + 1] * uy > 0.0:
            d = dpx * ux + dpy * uy
            dpx, dpy = dpx - ux * d, dpy - uy * d
        if dvx * ux + dvy * uy > 0.0 and s[EX] * ux + s[EY] * uy > 0.0:
            d = dvx * ux + dvy * uy
            dvx, dvy = dvx - ux * d, dvy - uy * d
    s[POS_TARGET] += dpx
    s[POS_TARGET + 1] += dpy
    vdx, vdy = vdx + dvx, vdy + dvy
    s[VEL_DESIRED], s[VEL_DESIRED + 1] = vdx, vdy
    s[ACCEL_DESIRED], s[ACCEL_DESIRED + 1] = _shape_vel_accel_xy(vx_in, vy_in, ax_in, ay_in, vdx, vdy, adx, ady,
                                                                 s[ACCEL_MAX], s[JERK_MAX], dt, limit_output)


def _vel_step(s, vx_in, vy_in, ax_in, ay_in, limit_output, pn, pe, vn, ve, yaw, althold_lean_max, angle_max,
              external_limit):
    """input_vel_accel_xy then update_xy, in one call."""
    _input_vel_accel_xy(s, vx_in, vy_in, ax_in, ay_in, limit_output)
    _update_xy(s, pn, pe, vn, ve, yaw, althold_lean_max, angle_max, external_limit)


# compiled bottom-up: a kernel calls only kernels
_square_error = jit.kernel(_square_error)
_hypot = hypot = jit.kernel(hypot)
_limit_length = limit_length = jit.kernel(limit_length)
_sqrt_controller_xy = sqrt_controller_xy = jit.kernel(sqrt_controller_xy)
_limit_accel_xy = limit_accel_xy = jit.kernel(limit_accel_xy)
_shape_vel_accel_xy = shape_vel_accel_xy = jit.kernel(shape_vel_accel_xy)
_pid2d_update = jit.kernel(_pid2d_update)
_accel_to_lean = jit.kernel(accel_to_lean)      # accel_to_lean stays plain: the Python side's is rare
lean_angles_to_accel_xy = jit.kernel(lean_angles_to_accel_xy)
_accel_limit_cmss = accel_limit_cmss = jit.kernel(accel_limit_cmss)
update_xy = _update_xy = jit.kernel(_update_xy)
input_vel_accel_xy = _input_vel_accel_xy = jit.kernel(_input_vel_accel_xy)
vel_step = jit.kernel(_vel_step)
