"""The per-tick numeric core of PosControlZ: compiled kernels over its float64 state ``s``.

``input_vel_accel``: the kinematic path moved forward and its acceleration shaped toward the
requested climb rate (accel and jerk limits). ``update_z``: position error (bounded by the speed
limits) -> sqrt controller -> velocity PID -> accel PID -> throttle, the vertical-controller
health ratio. ``climb_path`` is the path step of a climb rate (or a landing descent),
``climb_rate_step`` it and ``update_z`` in one call (a mode flying a climb rate, 400 Hz).
The path (POS_TARGET, VEL_DESIRED, ACCEL_DESIRED), the limits and the targets live in ``s``
(PosControlZ's attributes read and write them there). The two PIDs are AC_PID blocks in
``pid_kernel``'s layout (slew limiter included) in ``s``, run by ``pid_kernel.pid_update``;
``quad_sitl.fc.pid.Pid`` objects on the same blocks give them their gains and resets.
Tests: tests/test_fc_golden.py, tests/test_pos_z_kernel.py.
"""

from __future__ import annotations

from quad_sitl import jit
from quad_sitl.fc import control_math
from quad_sitl.fc import pid_kernel as pk
from quad_sitl.fc.motors import THST_HOVER_MAX, THST_HOVER_MIN
from quad_sitl.fc.pid_kernel import new_state  # noqa: F401 (re-export)

# --- the controller, then the two PID blocks and their info blocks (pid_kernel layout) ------
KP_POS, DT, POS_ERROR, VEL_TARGET, LIMIT_Z, VEL_Z_RATIO = range(6)
# the kinematic path and the controller's limits and outputs (cm, cm/s, cm/s^2, up positive)
POS_TARGET, VEL_DESIRED, ACCEL_DESIRED, ACCEL_TARGET, SPEED_UP, SPEED_DOWN, ACCEL_MAX, JERK_MAX, THROTTLE_OUT = \
    range(6, 15)
V = 15                     # velocity PID block
A = V + pk.PID_SIZE        # acceleration PID block
V_INFO = A + pk.PID_SIZE
A_INFO = V_INFO + pk.INFO_SIZE
SIZE = A_INFO + pk.INFO_SIZE
ACCEL_DOWN_MAX = 750.0     # cm/s^2: the downward acceleration limit never exceeds this


def _shape_vel_accel(vel_input, accel_input, vel, accel, accel_min, accel_max, jerk_max, dt, limit_total):
    """New desired acceleration moving ``vel`` toward ``vel_input`` within the accel and
    jerk limits (AP_Math shape_vel_accel)."""
    if not (accel_min < 0.0 < accel_max) or jerk_max <= 0.0:
        return accel
    err = vel_input - vel
    kpa = jerk_max / accel_max if err > 0.0 else jerk_max / -accel_min
    a = _sqrt_controller(err, kpa, jerk_max, dt)
    a = accel_min if a < accel_min else accel_max if a > accel_max else a
    a += accel_input
    if limit_total:
        a = accel_min if a < accel_min else accel_max if a > accel_max else a
    da = a - accel
    step = jerk_max * dt
    da = -step if da < -step else step if da > step else da
    return accel + da


def _input_vel_accel(s, vel_input, accel_input, limit_output):
    """update_pos_vel_accel (the path moves forward, not into a throttle limit), then
    shape_vel_accel toward ``vel_input``; the path is in ``s``."""
    dt = s[DT]
    lim = s[LIMIT_Z]
    accel_desired = s[ACCEL_DESIRED]
    vel_desired = s[VEL_DESIRED]
    dv = accel_desired * dt
    if not (dv * lim > 0.0 and s[V + pk.ERROR] * lim > 0.0):
        vel_desired += dv
    dp = vel_desired * dt + 0.5 * accel_desired * dt * dt
    if not (dp * lim > 0.0 and s[POS_ERROR] * lim > 0.0):
        s[POS_TARGET] += dp
    accel_max = s[ACCEL_MAX]
    amin = -min(accel_max, ACCEL_DOWN_MAX)
    s[VEL_DESIRED] = vel_desired
    s[ACCEL_DESIRED] = _shape_vel_accel(vel_input, accel_input, vel_desired, accel_desired, amin, accel_max,
                                        s[JERK_MAX], dt, limit_output)


def _bound_pos_error(s, curr_alt, pos_target, speed_up, speed_down, accel_max):
    """The position error, bounded so the sqrt controller never asks beyond the speed limits;
    returns (error, position target moved to the bound)."""
    kp = s[KP_POS]
    err = pos_target - curr_alt
    emax = _inv_sqrt_controller(speed_up, kp, accel_max)
    emin = -_inv_sqrt_controller(-speed_down, kp, accel_max)
    if emax > 0.0 and err > emax:
        err = emax
        pos_target = curr_alt + err
    elif emin < 0.0 and err < emin:
        err = emin
        pos_target = curr_alt + err
    s[POS_ERROR] = err
    return err, pos_target


def _update_z(s, alt_m, climb_m_s, accel_ef_z, hover, lim_lo, lim_hi):
    """Position -> velocity -> acceleration -> throttle (THROTTLE_OUT, returned); the position
    target may move to the error bound; the PIDs' log values are in their info blocks."""
    dt = s[DT]
    speed_down, accel_max = s[SPEED_DOWN], s[ACCEL_MAX]
    err, s[POS_TARGET] = _bound_pos_error(s, alt_m * 100.0, s[POS_TARGET], s[SPEED_UP], speed_down, accel_max)
    vel_target = _sqrt_controller(err, s[KP_POS], accel_max, dt) + s[VEL_DESIRED]
    s[VEL_TARGET] = vel_target
    limit = lim_lo or lim_hi
    accel_target = pk.pid_update(s, V, V_INFO, vel_target, climb_m_s * 100.0, dt, limit, 1.0, 1.0) \
        + s[ACCEL_DESIRED]
    s[ACCEL_TARGET] = accel_target
    # get_throttle_hover(); the accel I term must always be able to cancel the hover throttle
    hover = THST_HOVER_MIN if hover < THST_HOVER_MIN else THST_HOVER_MAX if hover > THST_HOVER_MAX else hover
    if hover * 1000.0 > s[A + pk.IMAX]:
        s[A + pk.IMAX] = hover * 1000.0
    thr = pk.pid_update(s, A, A_INFO, accel_target, -accel_ef_z * 100.0, dt, limit, 1.0, 1.0) * 0.001 + hover
    s[LIMIT_Z] = 1.0 if lim_hi else -1.0 if lim_lo else 0.0
    r = s[VEL_Z_RATIO] + dt * 0.1 * (0.5 - s[V + pk.ERROR] / abs(speed_down))
    s[VEL_Z_RATIO] = 0.0 if r < 0.0 else 2.0 if r > 2.0 else r
    s[THROTTLE_OUT] = thr
    return thr


def _climb_path(s, climb_cms, ignore_descent_limit):
    """set_pos_target_U_from_climb_rate_cm; land_at_climb_rate_cm with ``ignore_descent_limit``
    (the path keeps descending at the lower throttle limit, so the throttle can reach zero and
    the land detector trigger)."""
    _input_vel_accel(s, climb_cms, 0.0, True)
    if ignore_descent_limit and s[LIMIT_Z] < 0.0:
        s[LIMIT_Z] = 0.0


def _climb_rate_step(s, climb_cms, ignore_descent_limit, alt_m, climb_m_s, accel_ef_z, hover, lim_lo, lim_hi):
    """climb_path then update_z_controller: the throttle."""
    _climb_path(s, climb_cms, ignore_descent_limit)
    return _update_z(s, alt_m, climb_m_s, accel_ef_z, hover, lim_lo, lim_hi)


# compiled bottom-up: a kernel calls only kernels
_sqrt_controller = jit.kernel(control_math.sqrt_controller)
_inv_sqrt_controller = jit.kernel(control_math.inv_sqrt_controller)
_bound_pos_error = jit.kernel(_bound_pos_error)
_shape_vel_accel = jit.kernel(_shape_vel_accel)
update_z = _update_z = jit.kernel(_update_z)
input_vel_accel = _input_vel_accel = jit.kernel(_input_vel_accel)
climb_path = _climb_path = jit.kernel(_climb_path)
climb_rate_step = jit.kernel(_climb_rate_step)
