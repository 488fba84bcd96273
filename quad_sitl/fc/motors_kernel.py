"""The per-tick numeric core of MotorsMatrix.output in one compiled kernel.

``output_step`` runs, in AP_MotorsMulticopter::output order: throttle filter -> battery
compensation (lift_max) -> spool logic -> mixer (sets the limit flags) -> failed-motor
filter -> thrust linearisation -> PWM. The persistent state and the parameters live in one
float64 array ``s`` (indices below) that the kernel updates in place; the inputs the other
FC components write as plain attributes come in as arguments, and what they read comes back
in one tuple (Python floats, ints and bools), which MotorsMatrix stores on itself.

These are the only implementation of the mixer, the spool logic and the thrust linearisation
(MotorsMatrix.thrust_to_actuator / actuator_to_thrust call the helpers here). Without numba
the state is a list of Python floats (``new_state``): the same functions run as plain Python
(QUAD_SITL_NO_JIT=1) with the same results, and nothing they return is a numpy scalar
(tests/test_fc_golden.py, tests/test_motors_kernel.py).
"""

from __future__ import annotations

import math


from quad_sitl import jit
from quad_sitl.fc import control_math
from quad_sitl.fc import pid_kernel as pk
from quad_sitl.fc import telemetry

NUM_MOTORS = 4                 # every frame in motors.FRAMES is a quad
BATT_VOLT_FILT_HZ = 0.5        # the battery-voltage filter of the compensation

# spool states (motors.SpoolState / DesiredSpoolState)
_SD, _GI, _SU, _TU, _SDN = 0, 1, 2, 3, 4
_WANT_SD, _WANT_TU = 0, 2

# --- layout of the state array -------------------------------------------------------------
# parameters (written by MotorsMatrix._refresh)
SPIN_ARM, SPIN_MIN, SPIN_MAX, EXPO, VBAT_MAX, VBAT_MIN = 0, 1, 2, 3, 4, 5
PWM_MIN, PWM_MAX, YAW_HEADROOM, SPOOL_TIME, SPOOL_DN_TIME = 6, 7, 8, 9, 10
SAFE_TIME, SAFE_DISARM, SLEW_UP_TIME, SLEW_DN_TIME, TH_LIMIT = 11, 12, 13, 14, 15
ROLL_F, PITCH_F, YAW_F = 16, 20, 24                      # 4 mixer factors each
# state
THR_FILTER, SPOOL, SPIN_UP, THR_THRUST_MAX, SAFE_TIMER = 28, 29, 30, 31, 32
LIFT_MAX, BATT_FILT, BOOST, BALANCED = 33, 34, 35, 36
RPYT, ACTUATOR, THRUST_FILT = 37, 41, 45                 # 4 per motor each
SIZE = 49


new_state = jit.new_state


def _update_lift_max(s, voltage_v, dt):
    """Battery-voltage compensation: the 0.5 Hz filtered V/Vmax and the lift available at full
    throttle (off, both 1, when MOT_BAT_VOLT_MAX <= 0, MIN >= MAX or V < MIN/4)."""
    vmax = s[VBAT_MAX]
    vmin = s[VBAT_MIN]
    if vmax <= 0.0 or vmin >= vmax or voltage_v < 0.25 * vmin:
        s[BATT_FILT] = 1.0
        s[LIFT_MAX] = 1.0
        return
    v06 = 0.6 * vmax
    if v06 > vmin:                                       # max(vmin, 0.6 * vmax)
        vmin = v06
    v = vmin if voltage_v < vmin else vmax if voltage_v > vmax else voltage_v
    f = s[BATT_FILT]
    f += _lowpass_alpha(dt, BATT_VOLT_FILT_HZ) * (v / vmax - f)
    s[BATT_FILT] = f
    a = s[EXPO]
    s[LIFT_MAX] = f * (1.0 - a) + a * f * f


def _spool_logic(s, armed, interlock, want, dt):
    """AP_MotorsMulticopter::output_logic; returns (desired spool state, limit flags rp, yaw,
    throttle lower, throttle upper)."""
    if armed:
        if s[SAFE_DISARM] != 0.0 and s[SAFE_TIMER] < s[SAFE_TIME]:
            s[SAFE_TIMER] += dt
        else:
            s[SAFE_TIMER] = s[SAFE_TIME]
    else:
        s[SAFE_TIMER] = 0.0
    if not armed or not interlock:
        want = _WANT_SD
        s[SPOOL] = _SD
    step = dt / s[SPOOL_TIME]
    step_dn = dt / s[SPOOL_DN_TIME]
    st = s[SPOOL]
    if st == _SD or st == _GI:
        s[THR_THRUST_MAX] = 0.0
        s[BOOST] = 0.0
        if st == _SD:
            if want != _WANT_SD and s[SAFE_TIMER] >= s[SAFE_TIME]:
                s[SPOOL] = _GI
                return want, True, True, True, True
            s[SPIN_UP] = 0.0
        elif want == _WANT_SD:
            s[SPIN_UP] -= step_dn
            if s[SPIN_UP] <= 0.0:
                s[SPIN_UP] = 0.0
                s[SPOOL] = _SD
        elif want == _WANT_TU:
            s[SPIN_UP] += step
            if s[SPIN_UP] >= 1.0:
                s[SPIN_UP] = 1.0
                s[SPOOL] = _SU
        else:
            smin = s[SPIN_MIN]
            ratio = s[SPIN_ARM] / smin if smin > 0.0 else 0.0
            d = ratio - s[SPIN_UP]                       # max(-step, min(step, d))
            d = step if step < d else d
            s[SPIN_UP] += -step if -step > d else d
        return want, True, True, True, True
    s[SPIN_UP] = 1.0
    lim = s[TH_LIMIT]
    if st == _SU:
        if want != _WANT_TU:
            s[SPOOL] = _SDN
        else:
            s[THR_THRUST_MAX] += step
            f = s[THR_FILTER]
            if s[THR_THRUST_MAX] >= (lim if lim < f else f):       # min(filter, lim)
                s[THR_THRUST_MAX] = lim
                s[SPOOL] = _TU
    elif st == _TU:
        if want != _WANT_TU:
            s[SPOOL] = _SDN
        else:
            s[THR_THRUST_MAX] = lim
    elif want == _WANT_TU:                               # SPOOLING_DOWN
        s[SPOOL] = _SU
    else:
        m = s[THR_THRUST_MAX] - step_dn
        if m <= 0.0:
            m = 0.0
        if m >= lim:
            m = lim
        elif m == 0.0:
            s[SPOOL] = _GI
        s[THR_THRUST_MAX] = m
    return want, False, False, False, False


def _mix(s, roll_in, pitch_in, yaw_in, thr_filter, avg_max_in, thr_max_in, lift, lim_rp, lim_yaw,
         lim_lo, lim_hi):
    """AP_MotorsMatrix::output_armed_stabilizing: roll/pitch first, then as much yaw as fits (at
    least MOT_YAW_HEADROOM), RPY scaled down when it cannot fit, throttle moved to give RPY the
    room it needs. Writes s[RPYT..]; returns (throttle_out, the four limit flags)."""
    comp = _compensation_gain(lift)
    roll = roll_in * comp
    pitch = pitch_in * comp
    yaw = yaw_in * comp
    thr = thr_filter * comp
    avg_max = avg_max_in * comp
    thr_max = thr_max_in * comp
    if thr <= 0.0:
        thr = 0.0
        lim_lo = True
    if thr >= thr_max:
        thr = thr_max
        lim_hi = True
    avg_max = thr if avg_max < thr else thr_max if avg_max > thr_max else avg_max
    best = 0.5 if avg_max > 0.5 else avg_max
    yaw_allowed = 1.0
    for i in range(NUM_MOTORS):
        o = roll * s[ROLL_F + i] + pitch * s[PITCH_F + i]
        s[RPYT + i] = o
        y = s[YAW_F + i]
        if y != 0.0:
            room = 1.0 - (best + o) if yaw * y > 0.0 else best + o
            room = (room if room > 0.0 else 0.0) / abs(y)
            if room < yaw_allowed:
                yaw_allowed = room
    if yaw_allowed < s[YAW_HEADROOM]:
        yaw_allowed = s[YAW_HEADROOM]
    if yaw > yaw_allowed:
        yaw = yaw_allowed
        lim_yaw = True
    elif yaw < -yaw_allowed:
        yaw = -yaw_allowed
        lim_yaw = True
    lo = 1.0
    hi = -1.0
    for i in range(NUM_MOTORS):
        o = s[RPYT + i] + yaw * s[YAW_F + i]
        s[RPYT + i] = o
        if o < lo:
            lo = o
        if o > hi:
            hi = o
    scale = 1.0
    if hi - lo > 1.0:
        scale = 1.0 / (hi - lo)
    if avg_max + lo < 0.0:
        x = -avg_max / lo                                # min(scale, x)
        if x < scale:
            scale = x
    hi *= scale
    lo *= scale
    best = -lo
    adj = thr - best
    if scale < 1.0:
        lim_rp = lim_yaw = True
        if adj > 0.0:
            lim_hi = True
        adj = 0.0
    elif adj < 0.0:
        adj = 0.0
    elif adj > 1.0 - (best + hi):
        adj = 1.0 - (best + hi)
        lim_hi = True
    base = best + adj
    for i in range(NUM_MOTORS):
        s[RPYT + i] = base + scale * s[RPYT + i]
    return base / comp, lim_rp, lim_yaw, lim_lo, lim_hi


def _check_for_failed_motor(s, alpha):
    """Filtered thrust per motor and the thrust balance (``alpha`` = 1 / (1 + 0.5 / dt))."""
    hi = total = 0.0
    for i in range(NUM_MOTORS):
        f = s[THRUST_FILT + i]
        f = f + alpha * (s[RPYT + i] - f)
        s[THRUST_FILT + i] = f
        total += f
        if f > hi:
            hi = f
    balance = hi * NUM_MOTORS / total if total > 0.1 else 1.0
    # (a four-motor frame never declares itself unbalanced: only the recovery check applies)
    if balance <= 1.25 and s[BALANCED] == 0.0:
        s[BALANCED] = 1.0


def _compensation_gain(lift):
    """1/lift_max: the mixer's inputs scaled so attitude gains hold as the battery sags."""
    return 1.0 / lift if lift > 0.0 else 1.0


def _actuator_to_thrust(s, actuator):
    """The inverse of ``_thrust_to_actuator`` (remove_thrust_curve_and_volt_scaling), clamped 0..1."""
    f = s[BATT_FILT]
    scale = 1.0 / f if f > 0.0 else 1.0
    a = s[EXPO]
    throttle = (actuator - s[SPIN_MIN]) / (s[SPIN_MAX] - s[SPIN_MIN])
    if a == 0.0:
        t = throttle / (s[LIFT_MAX] * scale)
    else:
        u = (throttle / scale) * 2.0 * a - (a - 1.0)
        t = (u * u - (1.0 - a) * (1.0 - a)) / (4.0 * a * s[LIFT_MAX])
    return 0.0 if t < 0.0 else 1.0 if t > 1.0 else t


def _thrust_to_actuator(s, thrust):
    """Thrust demand (clamped 0..1) -> actuator: the inverse thrust curve with the state's expo,
    lift_max and battery filter, spread over MOT_SPIN_MIN..MOT_SPIN_MAX."""
    f = s[BATT_FILT]
    scale = 1.0 / f if f > 0.0 else 1.0
    a = s[EXPO]
    smin = s[SPIN_MIN]
    span = s[SPIN_MAX] - s[SPIN_MIN]
    t = 0.0 if thrust < 0.0 else 1.0 if thrust > 1.0 else thrust
    if a == 0.0:
        return smin + span * (s[LIFT_MAX] * t * scale)
    r = (1.0 - a) * (1.0 - a) + 4.0 * a * s[LIFT_MAX] * t
    u = (a - 1.0 + (math.sqrt(r) if r > 0.0 else 0.0)) / (2.0 * a) * scale
    return smin + span * (0.0 if u < 0.0 else 1.0 if u > 1.0 else u)


def _slew(s, old, new, dt):
    up = 1.0
    if s[SLEW_UP_TIME] > 0.0:
        up = old + dt / s[SLEW_UP_TIME]                  # min(up, 1.0)
        up = 1.0 if 1.0 < up else up
    dn = 0.0
    if s[SLEW_DN_TIME] > 0.0:
        dn = old - dt / s[SLEW_DN_TIME]                  # max(dn, 0.0)
        dn = 0.0 if 0.0 > dn else dn
    return dn if new < dn else up if new > up else new


def _output_to_motors(s, armed, dt):
    """Actuator per motor by spool state (slew-limited if MOT_SLEW_*), then its PWM."""
    st = s[SPOOL]
    slew = s[SLEW_UP_TIME] > 0.0 or s[SLEW_DN_TIME] > 0.0
    for i in range(NUM_MOTORS):
        if st == _SD:
            a = 0.0
        elif st == _GI:
            r = s[SPIN_UP]
            a = (0.0 if r < 0.0 else 1.0 if r > 1.0 else r) * s[SPIN_MIN]
        else:
            a = _thrust_to_actuator(s, s[RPYT + i])
        if slew and st != _SD:
            a = _slew(s, s[ACTUATOR + i], a, dt)
        s[ACTUATOR + i] = a
    lo = s[PWM_MIN]
    if st == _SD:
        v = 0.0 if (s[SAFE_DISARM] != 0.0 and not armed) else lo
        return v, v, v, v
    rng = s[PWM_MAX] - lo
    return (lo + rng * s[ACTUATOR], lo + rng * s[ACTUATOR + 1], lo + rng * s[ACTUATOR + 2],
            lo + rng * s[ACTUATOR + 3])


def _output_step(s, armed, interlock, want, roll_in, pitch_in, yaw_in, throttle_in, throttle_avg_max,
                 throttle_filter_hz, voltage_v, dt):
    """One tick of MotorsMatrix.output. Returns (pwm1..4, throttle_filter, throttle_out,
    throttle_thrust_max, spool_state, desired spool state, limit_roll_pitch, limit_yaw,
    limit_throttle_lower, limit_throttle_upper, lift_max, batt_voltage_filt, thrust_balanced)."""
    if armed:
        f = s[THR_FILTER]
        f += _lowpass_alpha(dt, throttle_filter_hz) * (throttle_in - f)
        s[THR_FILTER] = 0.0 if f < 0.0 else 1.0 if f > 1.0 else f
    else:
        s[THR_FILTER] = 0.0
    _update_lift_max(s, voltage_v, dt)
    want, lrp, lyaw, llo, lhi = _spool_logic(s, armed, interlock, want, dt)
    thr_out, lrp, lyaw, llo, lhi = _mix(s, roll_in, pitch_in, yaw_in, s[THR_FILTER], throttle_avg_max,
                                        s[THR_THRUST_MAX], s[LIFT_MAX], lrp, lyaw, llo, lhi)
    _check_for_failed_motor(s, 1.0 / (1.0 + 0.5 / dt))
    p0, p1, p2, p3 = _output_to_motors(s, armed, dt)
    return (p0, p1, p2, p3, s[THR_FILTER], thr_out, s[THR_THRUST_MAX], int(s[SPOOL]), want, lrp, lyaw,
            llo, lhi, s[LIFT_MAX], s[BATT_FILT], s[BALANCED] != 0.0)


def _rate_and_output(rate_s, s, tel, target_x, target_y, target_z, gyro_x, gyro_y, gyro_z, limit_rp,
                     limit_yaw, ff_scalar, armed, interlock, want, throttle_in, throttle_avg_max,
                     throttle_filter_hz, voltage_v, dt):
    """The fast loop's inner chain in one call: the rate PIDs (``pid_kernel.rate_controller`` on
    the attitude controller's ``rate_s``, held by last tick's limit flags), then ``output_step``
    on their outputs; the targets, outputs and throttle go into the telemetry array ``tel``.
    Returns ((roll, pitch, yaw), output_step's tuple)."""
    rpy = pk.rate_controller(rate_s, target_x, target_y, target_z, gyro_x, gyro_y, gyro_z, limit_rp, limit_yaw,
                             ff_scalar)
    out = output_step(s, armed, interlock, want, rpy[0], rpy[1], rpy[2], throttle_in, throttle_avg_max,
                      throttle_filter_hz, voltage_v, dt)
    telemetry.put_rate_loop(tel, target_x, target_y, target_z, rpy[0], rpy[1], rpy[2], s[THR_FILTER])
    return rpy, out


def _mix_series(s, roll, pitch, yaw, throttle, avg_max, thr_max, lift, batt_filt, out):
    """The mixer and the thrust linearisation over a logged series, in THROTTLE_UNLIMITED (the
    state's parameters and mixer factors, one row per sample): PWM per motor into ``out``
    (N, 4). Rebuilds ArduCopter's 400 Hz motor outputs from RATE (ROut, POut, YOut, AOut) and
    MOTB (ThrAvMx, LiftMax, BatVolt) when RCOU is logged at 10 Hz."""
    lo = s[PWM_MIN]
    rng = s[PWM_MAX] - lo
    for n in range(len(roll)):
        s[LIFT_MAX] = lift[n]
        s[BATT_FILT] = batt_filt[n]
        _mix(s, roll[n], pitch[n], yaw[n], throttle[n], avg_max[n], thr_max[n], lift[n], False, False, False,
             False)
        for i in range(NUM_MOTORS):
            out[n, i] = lo + rng * _thrust_to_actuator(s, s[RPYT + i])


# compiled bottom-up: a kernel calls only kernels
_lowpass_alpha = jit.kernel(control_math.lowpass_alpha)
compensation_gain = _compensation_gain = jit.kernel(_compensation_gain)
_update_lift_max = jit.kernel(_update_lift_max)
_spool_logic = jit.kernel(_spool_logic)
mix = _mix = jit.kernel(_mix)
check_for_failed_motor = _check_for_failed_motor = jit.kernel(_check_for_failed_motor)
thrust_to_actuator = _thrust_to_actuator = jit.kernel(_thrust_to_actuator)
actuator_to_thrust = jit.kernel(_actuator_to_thrust)
_slew = jit.kernel(_slew)
_output_to_motors = jit.kernel(_output_to_motors)
output_step = jit.kernel(_output_step)
rate_and_output = jit.kernel(_rate_and_output)
mix_series = jit.kernel(_mix_series)
