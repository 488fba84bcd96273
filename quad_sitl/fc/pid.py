"""PID controller with the behaviour of ArduPilot's AC_PID (libraries/AC_PID/AC_PID.cpp).

``update_all(target, measurement, dt, limit)``:
  target  <- LPF(target, FLTT)            (first call after a reset: taken as is)
  error   <- LPF(target - measurement, FLTE)
  deriv   <- LPF(d(error)/dt, FLTD)
  I       += KI * error * dt  unless ``limit`` is set and that would grow |I|; |I| <= IMAX
  P, D    = KP*error, KD*deriv, both scaled by the slew-limiter modifier (SMAX) and pd_scale,
            then limited in sum to PDMX (if > 0)
  FF, DFF = KFF*target, KDFF*d(target)/dt
  output  = P + I + D + FF + DFF

ArduPilot returns P+I+D from update_all and hands FF+DFF to the mixer separately
(``motors.set_roll_ff``); the mixer adds both, so returning the sum is equivalent.

The same class serves the PSC controllers (use ``update_error`` for error-only input).
"""

from __future__ import annotations

import math

from quad_sitl.fc import pid_kernel as pk
from quad_sitl.fc.control_math import lowpass_alpha

# PIDR/PIDP/PIDY Flags bits (AP_Logger Write_PID)
FLAG_LIMIT = 1
FLAG_PD_SUM_LIMIT = 2
FLAG_RESET = 4
FLAG_I_TERM_SET = 8

_SLEW_N_EVENTS = 2        # SlewLimiter: exceedance events for one oscillation cycle
_SLEW_WINDOW_S = 0.3      # SlewLimiter WINDOW_MS
_SLEW_FILT_HZ = 10.0      # SlewLimiter slew-rate filter


class PidInfo:
    """AP_PIDInfo: the values a PIDx log message records."""

    __slots__ = ("target", "actual", "error", "P", "I", "D", "FF", "DFF", "Dmod", "slew_rate",
                 "limit", "PD_limit", "reset", "I_term_set")

    def __init__(self):
        self.target = self.actual = self.error = 0.0
        self.P = self.I = self.D = self.FF = self.DFF = 0.0
        self.Dmod = 1.0
        self.slew_rate = 0.0
        self.limit = self.PD_limit = self.reset = self.I_term_set = False

    @property
    def flags(self) -> int:
        return ((FLAG_LIMIT if self.limit else 0) | (FLAG_PD_SUM_LIMIT if self.PD_limit else 0)
                | (FLAG_RESET if self.reset else 0) | (FLAG_I_TERM_SET if self.I_term_set else 0))


class SlewLimiter:
    """Gain modifier (0.1..1) that keeps the P+D output slew rate below ``slew_rate_max``
    once it oscillates (ArduPilot Filter/SlewLimiter). Time is accumulated sim time."""

    def __init__(self, slew_rate_max: float = 0.0, slew_rate_tau: float = 1.0):
        self.slew_rate_max = slew_rate_max
        self.slew_rate_tau = slew_rate_tau
        self.reset()

    def reset(self):
        self._t = 0.0
        self._filt = 0.0
        self._last = 0.0
        self._pos_ev = [-1e9] * _SLEW_N_EVENTS
        self._neg_ev = [-1e9] * _SLEW_N_EVENTS
        self._pos_i = self._neg_i = 0
        self._pos_stored = self._neg_stored = False
        self._max_pos = self._max_neg = 0.0
        self._max_pos_t = self._max_neg_t = 0.0
        self._osc = 0.0

    def modifier(self, sample: float, dt: float) -> float:
        smax = self.slew_rate_max
        if smax <= 0.0 or dt <= 0.0:
            return 1.0
        self._t += dt
        now = self._t
        self._filt += lowpass_alpha(dt, _SLEW_FILT_HZ) * ((sample - self._last) / dt - self._filt)
        rate = self._filt
        self._last = sample
        tau = self.slew_rate_tau if self.slew_rate_tau > 0.0 else 1.0
        decay = min(dt, tau) / tau
        if not self._pos_stored and rate > smax:
            self._pos_ev[self._pos_i % _SLEW_N_EVENTS] = now
            self._pos_i += 1
            self._pos_stored, self._neg_stored = True, False
        if not self._neg_stored and rate < -smax:
            self._neg_ev[self._neg_i % _SLEW_N_EVENTS] = now
            self._neg_i += 1
            self._neg_stored, self._pos_stored = True, False
        oldest = min(now, min(self._pos_ev), min(self._neg_ev))
        if rate > self._max_pos:
            self._max_pos, self._max_pos_t = min(rate, 10.0 * smax), now
        elif now - self._max_pos_t > _SLEW_WINDOW_S:
            self._max_pos *= 1.0 - decay
        if rate < -self._max_neg:
            self._max_neg, self._max_neg_t = min(-rate, 10.0 * smax), now
        elif now - self._max_neg_t > _SLEW_WINDOW_S:
            self._max_neg *= 1.0 - decay
        decayed = 0.5 * (self._max_pos + self._max_neg)
        late = now - oldest - (_SLEW_N_EVENTS + 1) * _SLEW_WINDOW_S
        if late > 0.0:
            decayed *= math.exp(-late / tau)
        attack = min(2.0 * decay, 1.0)
        self._osc = min((1.0 - attack) * self._osc + attack * decayed, decayed)
        return smax / self._osc if self._osc > smax else 1.0

    @property
    def slew_rate(self) -> float:
        return self._filt


class _PidGains:
    """``load(params, prefix)`` (re)reads ``<prefix>P``, ``I``, ``D``, ``FF``, ``IMAX``, ``FLTT``,
    ``FLTE``, ``FLTD``, ``SMAX``, ``D_FF``, ``PDMX`` from a ParamStore; names the store does not
    know take ``defaults[name]``, else keep the current gain."""

    def load(self, params, prefix: str, defaults: dict | None = None) -> None:
        d = defaults or {}

        def g(k, fallback):
            v = params.get(prefix + k, None)
            return float(d.get(k, fallback) if v is None else v)

        self.kp, self.ki, self.kd = g("P", self.kp), g("I", self.ki), g("D", self.kd)
        self.kff, self.imax = g("FF", self.kff), abs(g("IMAX", self.imax))
        self.filt_t_hz, self.filt_e_hz = g("FLTT", self.filt_t_hz), g("FLTE", self.filt_e_hz)
        self.filt_d_hz = g("FLTD", self.filt_d_hz)
        self.slew_max = g("SMAX", self.slew_max)
        self.kdff, self.kpdmax = g("D_FF", self.kdff), g("PDMX", self.kpdmax)


class Pid(_PidGains):
    """AC_PID in Python. Gains are plain attributes (``load`` reads them from params)."""

    def __init__(self, kp=0.0, ki=0.0, kd=0.0, ff=0.0, imax=0.0, filt_t_hz=0.0, filt_e_hz=0.0,
                 filt_d_hz=0.0, slew_max=0.0, slew_tau=1.0, kdff=0.0, pdmax=0.0):
        self.kp, self.ki, self.kd, self.kff = kp, ki, kd, ff
        self.imax = abs(imax)
        self._ft, self._fe, self._fd = filt_t_hz, filt_e_hz, filt_d_hz
        self.kdff, self.kpdmax = kdff, pdmax
        self.slew = SlewLimiter(slew_max, slew_tau)
        self.info = PidInfo()
        self._target = self._error = self._derivative = self._target_derivative = 0.0
        self._integrator = 0.0
        self._reset_filter = True
        self._i_set = False
        self._alpha_dt = -1.0
        self._at = self._ae = self._ad = 1.0

    # filter cut-offs (Hz); setting one recomputes the filter coefficients on the next update
    filt_t_hz = property(lambda s: s._ft, lambda s, v: s._set_filt("_ft", v))
    filt_e_hz = property(lambda s: s._fe, lambda s, v: s._set_filt("_fe", v))
    filt_d_hz = property(lambda s: s._fd, lambda s, v: s._set_filt("_fd", v))

    def _set_filt(self, name, value):
        setattr(self, name, abs(float(value)))
        self._alpha_dt = -1.0

    @property
    def slew_max(self) -> float:
        return self.slew.slew_rate_max

    @slew_max.setter
    def slew_max(self, value: float) -> None:
        self.slew.slew_rate_max = value

    def _alphas(self, dt: float) -> None:
        self._alpha_dt = dt
        self._at = lowpass_alpha(dt, self._ft)
        self._ae = lowpass_alpha(dt, self._fe)
        self._ad = lowpass_alpha(dt, self._fd)

    # --- the controller ----------------------------------------------------------------------
    def update_all(self, target: float, measurement: float, dt: float, limit: bool = False,
                   pd_scale: float = 1.0, i_scale: float = 1.0) -> float:
        # x - x is 0.0 for a finite x and NaN for +-inf/NaN: math.isfinite without two calls
        if target - target != 0.0 or measurement - measurement != 0.0:
            return 0.0
        info = self.info
        if self._reset_filter:
            info.reset = True
            self._reset_filter = False
            self._target = t = target
            self._error = err = target - measurement
            self._derivative = self._target_derivative = deriv = tderiv = 0.0
        else:
            info.reset = False
            if dt != self._alpha_dt:
                self._alphas(dt)
            target_last, error_last = self._target, self._error
            self._target = t = target_last + self._at * (target - target_last)
            self._error = err = error_last + self._ae * ((t - measurement) - error_last)
            if dt > 0.0:
                deriv = self._derivative
                self._derivative = deriv = deriv + self._ad * ((err - error_last) / dt - deriv)
                self._target_derivative = tderiv = (t - target_last) / dt
            else:
                deriv, tderiv = self._derivative, self._target_derivative
        # integrator with anti-windup: when limited it may only shrink
        ki = self.ki
        if ki != 0.0 and dt > 0.0:
            i = self._integrator
            if not limit or (i > 0.0 and err < 0.0) or (i < 0.0 and err > 0.0):
                i += err * ki * i_scale * dt
                imax = self.imax
                self._integrator = i = imax if i > imax else -imax if i < -imax else i
        else:
            self._integrator = i = 0.0
        p_out = err * self.kp
        d_out = deriv * self.kd
        slew = self.slew
        if slew.slew_rate_max > 0.0:
            dmod = slew.modifier(info.P + info.D, dt)
            p_out *= dmod
            d_out *= dmod
            info.Dmod, info.slew_rate = dmod, slew._filt
        if pd_scale != 1.0:
            p_out *= pd_scale
            d_out *= pd_scale
        pdmax = self.kpdmax
        info.PD_limit = False
        if pdmax > 0.0:
            s = abs(p_out + d_out)
            if s > pdmax:
                k = pdmax / s
                p_out *= k
                d_out *= k
                info.PD_limit = True
        ff = t * self.kff
        dff = tderiv * self.kdff
        info.target, info.actual, info.error = t, measurement, err
        info.P, info.I, info.D, info.FF, info.DFF = p_out, i, d_out, ff, dff
        info.limit = limit
        info.I_term_set = self._i_set
        self._i_set = False
        return p_out + i + d_out + ff + dff

    def update_error(self, error: float, dt: float, limit: bool = False) -> float:
        """Error-only input (target 0): as AC_PID::update_error."""
        out = self.update_all(0.0, -error, dt, limit)
        self.info.target = self.info.actual = 0.0
        return out

    # --- state access ---------------------------------------------------------------------------
    def reset_I(self) -> None:
        self._integrator = 0.0
        self._i_set = True

    def reset_filter(self) -> None:
        self._reset_filter = True

    def set_integrator(self, value: float) -> None:
        self._integrator = max(-self.imax, min(self.imax, value))
        self._i_set = True

    def relax_integrator(self, value: float, dt: float, time_constant: float) -> None:
        value = max(-self.imax, min(self.imax, value))
        if dt > 0.0:
            self._i_set = True
            self._integrator += (value - self._integrator) * (dt / (dt + time_constant))

    def get_i(self) -> float:
        return self._integrator

    def get_ff(self) -> float:
        return self.info.FF + self.info.DFF

    @property
    def target(self) -> float:
        return self._target

    @property
    def error(self) -> float:
        return self._error


class KernelPidInfo:
    """PidInfo of a kernel PID (``ArrayPid``): plain attributes copied from its info block
    after each update (``fill_infos``), the flags kept as the kernel's bit mask."""

    __slots__ = pk.INFO_FIELDS

    def __init__(self):
        self.target = self.actual = self.error = 0.0
        self.P = self.I = self.D = self.FF = self.DFF = 0.0
        self.Dmod = 1.0
        self.slew_rate = self.flag_bits = 0.0

    flags = property(lambda s: int(s.flag_bits))
    limit = property(lambda s: bool(int(s.flag_bits) & FLAG_LIMIT))
    PD_limit = property(lambda s: bool(int(s.flag_bits) & FLAG_PD_SUM_LIMIT))
    reset = property(lambda s: bool(int(s.flag_bits) & FLAG_RESET))
    I_term_set = property(lambda s: bool(int(s.flag_bits) & FLAG_I_TERM_SET))


def fill_infos(values, infos) -> None:
    """Copy consecutive info blocks (a list of Python floats) into their KernelPidInfo objects."""
    k = 0
    for i in infos:
        (i.target, i.actual, i.error, i.P, i.I, i.D, i.FF, i.DFF, i.Dmod, i.slew_rate,
         i.flag_bits) = values[k:k + pk.INFO_SIZE]
        k += pk.INFO_SIZE


class _Field:
    """A float of the PID block as an attribute (Python float out)."""

    def __init__(self, offset: int, filt: bool = False):
        self.k, self.filt = offset, filt

    def __get__(self, obj, cls=None):
        return self if obj is None else float(obj._s[obj._b + self.k])

    def __set__(self, obj, value):
        if self.filt:                      # a new cut-off: coefficients again on the next update
            value = abs(float(value))
            obj._s[obj._b + pk.ALPHA_DT] = -1.0
        obj._s[obj._b + self.k] = value


class ArrayPid(_PidGains):
    """AC_PID whose state is a block of a kernel state array (``pid_kernel`` layout), so the
    compiled ``pid_kernel`` updates it; the same API and arithmetic as ``Pid``. Without a
    ``state`` it owns a small array of its own."""

    kp, ki, kd, kff = _Field(pk.KP), _Field(pk.KI), _Field(pk.KD), _Field(pk.KFF)
    kdff, kpdmax, slew_max = _Field(pk.KDFF), _Field(pk.PDMAX), _Field(pk.SMAX)
    filt_t_hz, filt_e_hz, filt_d_hz = _Field(pk.FLTT, True), _Field(pk.FLTE, True), _Field(pk.FLTD, True)
    target, error = _Field(pk.TARGET), _Field(pk.ERROR)

    def __init__(self, state=None, base: int = 0, info_base: int = pk.PID_SIZE):
        if state is None:
            state = pk.new_state(pk.PID_SIZE + pk.INFO_SIZE)
        self._s, self._b, self._ib = state, base, info_base
        pk.init_block(state, base, info_base)
        self.info = KernelPidInfo()
        self._info_values = pk.slice_reader(state, info_base, info_base + pk.INFO_SIZE)

    @property
    def imax(self) -> float:
        return float(self._s[self._b + pk.IMAX])

    @imax.setter
    def imax(self, value: float) -> None:
        self._s[self._b + pk.IMAX] = abs(value)

    def update_all(self, target: float, measurement: float, dt: float, limit: bool = False,
                   pd_scale: float = 1.0, i_scale: float = 1.0) -> float:
        out = pk.pid_update(self._s, self._b, self._ib, float(target), float(measurement), float(dt),
                            bool(limit), float(pd_scale), float(i_scale))
        fill_infos(self._info_values(), (self.info,))
        return out

    def update_error(self, error: float, dt: float, limit: bool = False) -> float:
        """Error-only input (target 0): as AC_PID::update_error."""
        out = self.update_all(0.0, -error, dt, limit)
        self.info.target = self.info.actual = 0.0
        s, ib = self._s, self._ib
        s[ib + pk.I_TARGET] = s[ib + pk.I_ACTUAL] = 0.0
        return out

    def _set_i(self, value: float) -> None:
        s, b = self._s, self._b
        s[b + pk.INTEG] = value
        s[b + pk.I_SET] = 1.0

    def reset_I(self) -> None:
        self._set_i(0.0)

    def reset_filter(self) -> None:
        self._s[self._b + pk.RESET_FILT] = 1.0

    def set_integrator(self, value: float) -> None:
        imax = self.imax
        self._set_i(max(-imax, min(imax, value)))

    def relax_integrator(self, value: float, dt: float, time_constant: float) -> None:
        pk.relax_integrator(self._s, self._b, float(value), float(dt), float(time_constant))

    def get_i(self) -> float:
        return float(self._s[self._b + pk.INTEG])

    def get_ff(self) -> float:
        return self.info.FF + self.info.DFF
