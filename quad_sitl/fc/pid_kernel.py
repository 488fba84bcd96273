"""The AC_PID update and its slew limiter as a numba kernel on a float64 state array.

Each PID owns a block of ``PID_SIZE`` floats (gains, filter and integrator state, slew-limiter
state) at ``base`` and a block of ``INFO_SIZE`` floats at ``info`` holding what a PIDx log
record shows (``INFO_FIELDS`` order; the flags as a float bit mask). ``pid_update`` is the
arithmetic of ``quad_sitl.fc.pid.Pid.update_all`` in the same order (tests compare the two
bit for bit); ``rate_controller`` runs the three rate PIDs of the attitude controller in one
call. Booleans are stored as 0.0/1.0. Everything jitted lives in this one file, because
numba's cache does not notice edits to jitted callees in other files.
"""

from __future__ import annotations

import math

from quad_sitl import jit

TWO_PI = 2.0 * math.pi

# --- layout of a PID block (offsets from its base) ---------------------------------------------
KP, KI, KD, KFF, IMAX, FLTT, FLTE, FLTD, KDFF, PDMAX, SMAX, STAU = range(12)
TARGET, ERROR, DERIV, TDERIV, INTEG, RESET_FILT, I_SET, ALPHA_DT, ALPHA_T, ALPHA_E, ALPHA_D = range(12, 23)
SL_T, SL_FILT, SL_LAST, SL_POS_EV, SL_NEG_EV = 23, 24, 25, 26, 28      # events: 2 slots each
SL_POS_I, SL_NEG_I, SL_POS_STORED, SL_NEG_STORED = 30, 31, 32, 33
SL_MAX_POS, SL_MAX_NEG, SL_MAX_POS_T, SL_MAX_NEG_T, SL_OSC = 34, 35, 36, 37, 38
PID_SIZE = 39
INFO_FIELDS = ("target", "actual", "error", "P", "I", "D", "FF", "DFF", "Dmod", "slew_rate", "flag_bits")
I_TARGET, I_ACTUAL, I_ERROR, I_P, I_I, I_D, I_FF, I_DFF, I_DMOD, I_SLEW, I_FLAGS = range(11)
INFO_SIZE = 11
FLAG_LIMIT, FLAG_PD_SUM_LIMIT, FLAG_RESET, FLAG_I_TERM_SET = 1.0, 2.0, 4.0, 8.0

SLEW_N_EVENTS = 2         # SlewLimiter: exceedance events for one oscillation cycle
SLEW_WINDOW_S = 0.3       # SlewLimiter WINDOW_MS
SLEW_FILT_HZ = 10.0       # SlewLimiter slew-rate filter

# the rate-controller state: three PID blocks, then their three info blocks (contiguous, so
# one slice reads all the log values), then the landed PD gain scales and dt
RATE_PID_BASES = (0, PID_SIZE, 2 * PID_SIZE)
RATE_INFO = 3 * PID_SIZE
RATE_PD_SCALE = RATE_INFO + 3 * INFO_SIZE
RATE_DT = RATE_PD_SCALE + 3
RATE_STATE_SIZE = RATE_DT + 1


def lowpass_alpha(dt: float, cutoff_hz: float) -> float:
    """ArduPilot calc_lowpass_alpha_dt: dt / (dt + 1/(2 pi fc)); 1 (no filter) if fc or dt <= 0."""
    if dt <= 0.0 or cutoff_hz <= 0.0:
        return 1.0
    rc = 1.0 / (TWO_PI * cutoff_hz)
    return dt / (dt + rc)


_lowpass_alpha = jit.kernel(lowpass_alpha)


def init_block(s, base: int, info: int) -> None:
    """A fresh PID: no gains, filters to reset on the first update, no slew events."""
    for k in range(PID_SIZE):
        s[base + k] = 0.0
    for k in range(INFO_SIZE):
        s[info + k] = 0.0
    s[base + STAU] = 1.0
    s[base + RESET_FILT] = 1.0
    s[base + ALPHA_DT] = -1.0
    s[base + ALPHA_T] = s[base + ALPHA_E] = s[base + ALPHA_D] = 1.0
    for k in range(SLEW_N_EVENTS):
        s[base + SL_POS_EV + k] = -1e9
        s[base + SL_NEG_EV + k] = -1e9
    s[info + I_DMOD] = 1.0


def _slew_modifier(s, b, sample, dt):
    """SlewLimiter.modifier: gain modifier (0.1..1) from the P+D output slew rate."""
    smax = s[b + SMAX]
    if smax <= 0.0 or dt <= 0.0:
        return 1.0
    now = s[b + SL_T] + dt
    s[b + SL_T] = now
    filt = s[b + SL_FILT]
    filt += _lowpass_alpha(dt, SLEW_FILT_HZ) * ((sample - s[b + SL_LAST]) / dt - filt)
    s[b + SL_FILT] = rate = filt
    s[b + SL_LAST] = sample
    tau = s[b + STAU] if s[b + STAU] > 0.0 else 1.0
    decay = (tau if tau < dt else dt) / tau                   # min(dt, tau) / tau
    if s[b + SL_POS_STORED] == 0.0 and rate > smax:
        n = s[b + SL_POS_I]
        s[b + SL_POS_EV + int(n) % SLEW_N_EVENTS] = now
        s[b + SL_POS_I] = n + 1.0
        s[b + SL_POS_STORED], s[b + SL_NEG_STORED] = 1.0, 0.0
    if s[b + SL_NEG_STORED] == 0.0 and rate < -smax:
        n = s[b + SL_NEG_I]
        s[b + SL_NEG_EV + int(n) % SLEW_N_EVENTS] = now
        s[b + SL_NEG_I] = n + 1.0
        s[b + SL_NEG_STORED], s[b + SL_POS_STORED] = 1.0, 0.0
    oldest = now                                              # min(now, min(pos), min(neg))
    for k in range(SLEW_N_EVENTS):
        x = s[b + SL_POS_EV + k]
        oldest = x if x < oldest else oldest
    for k in range(SLEW_N_EVENTS):
        x = s[b + SL_NEG_EV + k]
        oldest = x if x < oldest else oldest
    cap = 10.0 * smax
    if rate > s[b + SL_MAX_POS]:
        s[b + SL_MAX_POS], s[b + SL_MAX_POS_T] = (cap if cap < rate else rate), now
    elif now - s[b + SL_MAX_POS_T] > SLEW_WINDOW_S:
        s[b + SL_MAX_POS] *= 1.0 - decay
    if rate < -s[b + SL_MAX_NEG]:
        s[b + SL_MAX_NEG], s[b + SL_MAX_NEG_T] = (cap if cap < -rate else -rate), now
    elif now - s[b + SL_MAX_NEG_T] > SLEW_WINDOW_S:
        s[b + SL_MAX_NEG] *= 1.0 - decay
    decayed = 0.5 * (s[b + SL_MAX_POS] + s[b + SL_MAX_NEG])
    late = now - oldest - (SLEW_N_EVENTS + 1) * SLEW_WINDOW_S
    if late > 0.0:
        decayed *= math.exp(-late / tau)
    attack = 2.0 * decay
    attack = 1.0 if 1.0 < attack else attack
    osc = (1.0 - attack) * s[b + SL_OSC] + attack * decayed
    s[b + SL_OSC] = osc = decayed if decayed < osc else osc
    return smax / osc if osc > smax else 1.0


slew_modifier = jit.kernel(_slew_modifier)


def _pid_update(s, b, info, target, measurement, dt, limit, pd_scale, i_scale):
    """Pid.update_all on the block at ``b``; the log values go to ``info``."""
    # x - x is 0.0 for a finite x and NaN for +-inf/NaN
    if target - target != 0.0 or measurement - measurement != 0.0:
        return 0.0
    if s[b + RESET_FILT] != 0.0:
        reset = FLAG_RESET
        s[b + RESET_FILT] = 0.0
        s[b + TARGET] = t = target
        s[b + ERROR] = err = target - measurement
        s[b + DERIV] = s[b + TDERIV] = deriv = tderiv = 0.0
    else:
        reset = 0.0
        if dt != s[b + ALPHA_DT]:
            s[b + ALPHA_DT] = dt
            s[b + ALPHA_T] = _lowpass_alpha(dt, s[b + FLTT])
            s[b + ALPHA_E] = _lowpass_alpha(dt, s[b + FLTE])
            s[b + ALPHA_D] = _lowpass_alpha(dt, s[b + FLTD])
        target_last, error_last = s[b + TARGET], s[b + ERROR]
        s[b + TARGET] = t = target_last + s[b + ALPHA_T] * (target - target_last)
        s[b + ERROR] = err = error_last + s[b + ALPHA_E] * ((t - measurement) - error_last)
        if dt > 0.0:
            deriv = s[b + DERIV]
            s[b + DERIV] = deriv = deriv + s[b + ALPHA_D] * ((err - error_last) / dt - deriv)
            s[b + TDERIV] = tderiv = (t - target_last) / dt
        else:
            deriv, tderiv = s[b + DERIV], s[b + TDERIV]
    # integrator with anti-windup: when limited it may only shrink
    ki = s[b + KI]
    if ki != 0.0 and dt > 0.0:
        i = s[b + INTEG]
        if not limit or (i > 0.0 and err < 0.0) or (i < 0.0 and err > 0.0):
            i += err * ki * i_scale * dt
            imax = s[b + IMAX]
            s[b + INTEG] = i = imax if i > imax else -imax if i < -imax else i
    else:
        s[b + INTEG] = i = 0.0
    p_out = err * s[b + KP]
    d_out = deriv * s[b + KD]
    if s[b + SMAX] > 0.0:
        dmod = slew_modifier(s, b, s[info + I_P] + s[info + I_D], dt)
        p_out *= dmod
        d_out *= dmod
        s[info + I_DMOD], s[info + I_SLEW] = dmod, s[b + SL_FILT]
    if pd_scale != 1.0:
        p_out *= pd_scale
        d_out *= pd_scale
    pdmax = s[b + PDMAX]
    pd_limit = 0.0
    if pdmax > 0.0:
        x = abs(p_out + d_out)
        if x > pdmax:
            k = pdmax / x
            p_out *= k
            d_out *= k
            pd_limit = FLAG_PD_SUM_LIMIT
    ff = t * s[b + KFF]
    dff = tderiv * s[b + KDFF]
    s[info + I_TARGET], s[info + I_ACTUAL], s[info + I_ERROR] = t, measurement, err
    s[info + I_P], s[info + I_I], s[info + I_D], s[info + I_FF], s[info + I_DFF] = p_out, i, d_out, ff, dff
    s[info + I_FLAGS] = ((FLAG_LIMIT if limit else 0.0) + pd_limit + reset
                         + (FLAG_I_TERM_SET if s[b + I_SET] != 0.0 else 0.0))
    s[b + I_SET] = 0.0
    return p_out + i + d_out + ff + dff


pid_update = jit.kernel(_pid_update)


def _rate_controller(s, target_x, target_y, target_z, gyro_x, gyro_y, gyro_z, limit_rp, limit_yaw,
                     ff_scalar):
    """The three body-rate PIDs (roll, pitch on ``limit_rp``, yaw on ``limit_yaw``) with the
    landed PD scales; yaw loses the feed-forward share the attitude controller held back."""
    dt = s[RATE_DT]
    roll = pid_update(s, 0, RATE_INFO, target_x, gyro_x, dt, limit_rp, s[RATE_PD_SCALE], 1.0)
    pitch = pid_update(s, PID_SIZE, RATE_INFO + INFO_SIZE, target_y, gyro_y, dt, limit_rp,
                        s[RATE_PD_SCALE + 1], 1.0)
    yi = RATE_INFO + 2 * INFO_SIZE
    yaw = pid_update(s, 2 * PID_SIZE, yi, target_z, gyro_z, dt, limit_yaw, s[RATE_PD_SCALE + 2], 1.0)
    if ff_scalar != 1.0:
        yaw -= (1.0 - ff_scalar) * (s[yi + I_FF] + s[yi + I_DFF])
    return roll, pitch, yaw


rate_controller = jit.kernel(_rate_controller)


def _relax_integrator(s, b, value, dt, time_constant):
    """Pid.relax_integrator: I moves towards ``value`` (clamped to IMAX) with ``time_constant``."""
    imax = s[b + IMAX]
    value = value if value < imax else imax                # max(-imax, min(imax, value))
    value = value if value > -imax else -imax
    if dt > 0.0:
        s[b + I_SET] = 1.0
        s[b + INTEG] += (value - s[b + INTEG]) * (dt / (dt + time_constant))


relax_integrator = jit.kernel(_relax_integrator)


def _relax_rate_integrators(s, value, dt, time_constant):
    for b in range(0, 3 * PID_SIZE, PID_SIZE):
        relax_integrator(s, b, value, dt, time_constant)


relax_rate_integrators = jit.kernel(_relax_rate_integrators)


def _reset_rate_integrators(s):
    for b in range(0, 3 * PID_SIZE, PID_SIZE):
        s[b + INTEG] = 0.0
        s[b + I_SET] = 1.0


reset_rate_integrators = jit.kernel(_reset_rate_integrators)


# --- state arrays (Python side) ----------------------------------------------------------------
new_state = jit.new_state


def read(s, start: int, n: int) -> tuple:
    """s[start:start+n] as a tuple of Python floats."""
    v = s[start:start + n]
    return tuple(v if isinstance(v, list) else v.tolist())


def state_value(i: int):
    """A float attribute kept at ``_s[i]``, the owner's kernel state (the kernels read and
    write it there; Python readers get a Python float)."""
    def put(self, v):
        self._s[i] = v
    return property(lambda self: float(self._s[i]), put)
