"""The per-tick numeric core of PosControlZ.update_z_controller in one compiled kernel.

Position error (bounded by the speed limits) -> sqrt controller -> velocity PID -> accel PID
-> throttle, the vertical-controller health ratio. The two PIDs are AC_PID (quad_sitl.fc.pid.Pid)
without the slew limiter, their state in blocks of the float64 array ``s``; PosControlZ runs
Pid itself when PSC_ACCZ_SMAX > 0. The arithmetic is Pid.update_all's and control_math's in the
same order (bit-identical; tests/test_fc_golden.py, tests/test_pos_z_kernel.py).
"""

from __future__ import annotations

from quad_sitl import jit
from quad_sitl.fc import control_math
from quad_sitl.fc.motors import THST_HOVER_MAX, THST_HOVER_MIN
from quad_sitl.fc.motors_kernel import _lowpass_alpha, new_state  # noqa: F401 (new_state: re-export)

# --- layout of one PID block (offset V or A) -----------------------------------------------
KP, KI, KD, KFF, KDFF, IMAX, PDMAX, FLT_T, FLT_E, FLT_D = range(10)
TARGET, ERROR, DERIV, TDERIV, INTEG, RESET, I_SET = range(10, 17)
# the PidInfo values of the last update (what PIDA logs)
INFO_TARGET, INFO_ACTUAL, INFO_ERROR, INFO_P, INFO_I, INFO_D, INFO_FF, INFO_DFF = range(17, 25)
INFO_LIMIT, INFO_PD_LIMIT, INFO_RESET, INFO_I_SET = range(25, 29)
PID_SIZE = 29
INFO_FIELDS = (("target", INFO_TARGET), ("actual", INFO_ACTUAL), ("error", INFO_ERROR), ("P", INFO_P),
               ("I", INFO_I), ("D", INFO_D), ("FF", INFO_FF), ("DFF", INFO_DFF), ("limit", INFO_LIMIT),
               ("PD_limit", INFO_PD_LIMIT), ("reset", INFO_RESET), ("I_term_set", INFO_I_SET))
# --- the controller --------------------------------------------------------------------------
KP_POS, DT, POS_ERROR, VEL_TARGET, LIMIT_Z, VEL_Z_RATIO = range(6)
V = 6                      # velocity PID block
A = V + PID_SIZE           # acceleration PID block
SIZE = A + PID_SIZE


def _pid_update(s, o, target, measurement, dt, limit):
    """Pid.update_all(target, measurement, dt, limit) without slew limiter or scales, on the
    block at ``o``."""
    if target - target != 0.0 or measurement - measurement != 0.0:
        return 0.0
    if s[o + RESET] != 0.0:
        s[o + INFO_RESET] = 1.0
        s[o + RESET] = 0.0
        t = target
        err = target - measurement
        s[o + TARGET] = t
        s[o + ERROR] = err
        deriv = tderiv = 0.0
        s[o + DERIV] = s[o + TDERIV] = 0.0
    else:
        s[o + INFO_RESET] = 0.0
        target_last = s[o + TARGET]
        error_last = s[o + ERROR]
        t = target_last + _lowpass_alpha(dt, s[o + FLT_T]) * (target - target_last)
        err = error_last + _lowpass_alpha(dt, s[o + FLT_E]) * ((t - measurement) - error_last)
        s[o + TARGET] = t
        s[o + ERROR] = err
        if dt > 0.0:
            deriv = s[o + DERIV]
            deriv = deriv + _lowpass_alpha(dt, s[o + FLT_D]) * ((err - error_last) / dt - deriv)
            tderiv = (t - target_last) / dt
            s[o + DERIV] = deriv
            s[o + TDERIV] = tderiv
        else:
            deriv = s[o + DERIV]
            tderiv = s[o + TDERIV]
    ki = s[o + KI]
    if ki != 0.0 and dt > 0.0:
        i = s[o + INTEG]
        if not limit or (i > 0.0 and err < 0.0) or (i < 0.0 and err > 0.0):
            i += err * ki * 1.0 * dt                     # (i_scale 1)
            imax = s[o + IMAX]
            i = imax if i > imax else -imax if i < -imax else i
            s[o + INTEG] = i
    else:
        i = 0.0
        s[o + INTEG] = 0.0
    p_out = err * s[o + KP]
    d_out = deriv * s[o + KD]
    pdmax = s[o + PDMAX]
    s[o + INFO_PD_LIMIT] = 0.0
    if pdmax > 0.0:
        pd = abs(p_out + d_out)
        if pd > pdmax:
            k = pdmax / pd
            p_out *= k
            d_out *= k
            s[o + INFO_PD_LIMIT] = 1.0
    ff = t * s[o + KFF]
    dff = tderiv * s[o + KDFF]
    s[o + INFO_TARGET] = t
    s[o + INFO_ACTUAL] = measurement
    s[o + INFO_ERROR] = err
    s[o + INFO_P] = p_out
    s[o + INFO_I] = i
    s[o + INFO_D] = d_out
    s[o + INFO_FF] = ff
    s[o + INFO_DFF] = dff
    s[o + INFO_LIMIT] = 1.0 if limit else 0.0
    s[o + INFO_I_SET] = s[o + I_SET]
    s[o + I_SET] = 0.0
    return p_out + i + d_out + ff + dff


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


def _update_z(s, alt_m, climb_m_s, accel_ef_z, pos_target, vel_desired, accel_desired, speed_up, speed_down,
              accel_max, hover, lim_lo, lim_hi, run_pids):
    """Position -> velocity -> acceleration -> throttle. Returns (throttle, pos_target,
    accel_target, then the accel PID's info: target, actual, error, P, I, D, FF, DFF, limit,
    PD_limit, reset, I_term_set). ``run_pids`` False: only the position step (PosControlZ
    runs the PIDs with the slew limiter itself)."""
    dt = s[DT]
    err, pos_target = _bound_pos_error(s, alt_m * 100.0, pos_target, speed_up, speed_down, accel_max)
    vel_target = _sqrt_controller(err, s[KP_POS], accel_max, dt) + vel_desired
    s[VEL_TARGET] = vel_target
    thr = accel_target = 0.0
    if run_pids:
        limit = lim_lo or lim_hi
        accel_target = _pid_update(s, V, vel_target, climb_m_s * 100.0, dt, limit) + accel_desired
        # get_throttle_hover(); the accel I term must always be able to cancel the hover throttle
        hover = THST_HOVER_MIN if hover < THST_HOVER_MIN else THST_HOVER_MAX if hover > THST_HOVER_MAX else hover
        if hover * 1000.0 > s[A + IMAX]:
            s[A + IMAX] = hover * 1000.0
        thr = _pid_update(s, A, accel_target, -accel_ef_z * 100.0, dt, limit) * 0.001 + hover
        s[LIMIT_Z] = 1.0 if lim_hi else -1.0 if lim_lo else 0.0
        r = s[VEL_Z_RATIO] + dt * 0.1 * (0.5 - s[V + ERROR] / abs(speed_down))
        s[VEL_Z_RATIO] = 0.0 if r < 0.0 else 2.0 if r > 2.0 else r
    return (thr, pos_target, accel_target, s[A + INFO_TARGET], s[A + INFO_ACTUAL], s[A + INFO_ERROR],
            s[A + INFO_P], s[A + INFO_I], s[A + INFO_D], s[A + INFO_FF], s[A + INFO_DFF], s[A + INFO_LIMIT] != 0.0,
            s[A + INFO_PD_LIMIT] != 0.0, s[A + INFO_RESET] != 0.0, s[A + INFO_I_SET] != 0.0)


# compiled bottom-up: a kernel calls only kernels
_sqrt_controller = jit.kernel(control_math.sqrt_controller)
_inv_sqrt_controller = jit.kernel(control_math.inv_sqrt_controller)
_pid_update = jit.kernel(_pid_update)
_bound_pos_error = jit.kernel(_bound_pos_error)
update_z = jit.kernel(_update_z)
