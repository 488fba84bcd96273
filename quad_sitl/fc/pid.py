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

The arithmetic is ``pid_kernel.pid_update`` (compiled; plain Python under QUAD_SITL_NO_JIT=1);
``Pid`` is its Python face on one block of a kernel state array. The same class serves the
rate controllers and the PSC controllers (use ``update_error`` for error-only input).
"""

from __future__ import annotations

from quad_sitl.fc import pid_kernel as pk

# PIDR/PIDP/PIDY Flags bits (AP_Logger Write_PID)
FLAG_LIMIT = 1
FLAG_PD_SUM_LIMIT = 2
FLAG_RESET = 4
FLAG_I_TERM_SET = 8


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


class _InfoField:
    """One value of a PID's info block (Python float out); the kernel that runs the PID writes it."""

    def __init__(self, k: int):
        self.k = k

    def __get__(self, obj, cls=None):
        return self if obj is None else float(obj.state[obj.base + self.k])


class PidInfo:
    """AP_PIDInfo, the values a PIDx log message records: a view of the PID's info block in its
    kernel state (``state[base:base + INFO_SIZE]``, ``pid_kernel.INFO_FIELDS`` order), so the
    kernel's writes are published without a copy; the flags are the kernel's bit mask. The
    flight logger's pack kernel reads the block through ``state`` and ``base``."""

    __slots__ = ("state", "base")

    def __init__(self, state, base: int):
        self.state, self.base = state, base

    target, actual, error = _InfoField(pk.I_TARGET), _InfoField(pk.I_ACTUAL), _InfoField(pk.I_ERROR)
    P, I, D = _InfoField(pk.I_P), _InfoField(pk.I_I), _InfoField(pk.I_D)
    FF, DFF, Dmod = _InfoField(pk.I_FF), _InfoField(pk.I_DFF), _InfoField(pk.I_DMOD)
    slew_rate, flag_bits = _InfoField(pk.I_SLEW), _InfoField(pk.I_FLAGS)
    flags = property(lambda s: int(s.flag_bits))
    limit = property(lambda s: bool(int(s.flag_bits) & FLAG_LIMIT))
    PD_limit = property(lambda s: bool(int(s.flag_bits) & FLAG_PD_SUM_LIMIT))
    reset = property(lambda s: bool(int(s.flag_bits) & FLAG_RESET))
    I_term_set = property(lambda s: bool(int(s.flag_bits) & FLAG_I_TERM_SET))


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


class Pid(_PidGains):
    """AC_PID whose state is a block of a kernel state array (``pid_kernel`` layout: ``base``
    the PID block, ``info_base`` its log values), updated by ``pid_kernel.pid_update``. Without
    a ``state`` it owns a small array of its own. Gains may be given as keywords."""

    kp, ki, kd, kff = _Field(pk.KP), _Field(pk.KI), _Field(pk.KD), _Field(pk.KFF)
    kdff, kpdmax, slew_max, slew_tau = _Field(pk.KDFF), _Field(pk.PDMAX), _Field(pk.SMAX), _Field(pk.STAU)
    filt_t_hz, filt_e_hz, filt_d_hz = _Field(pk.FLTT, True), _Field(pk.FLTE, True), _Field(pk.FLTD, True)
    target, error = _Field(pk.TARGET), _Field(pk.ERROR)

    def __init__(self, state=None, base: int = 0, info_base: int = pk.PID_SIZE, *, kp=0.0, ki=0.0, kd=0.0,
                 ff=0.0, imax=0.0, filt_t_hz=0.0, filt_e_hz=0.0, filt_d_hz=0.0, slew_max=0.0, slew_tau=1.0,
                 kdff=0.0, pdmax=0.0):
        if state is None:
            state = pk.new_state(pk.PID_SIZE + pk.INFO_SIZE)
        self._s, self._b, self._ib = state, base, info_base
        pk.init_block(state, base, info_base)
        self.info = PidInfo(state, info_base)
        self.kp, self.ki, self.kd, self.kff, self.imax = float(kp), float(ki), float(kd), float(ff), float(imax)
        self.filt_t_hz, self.filt_e_hz, self.filt_d_hz = float(filt_t_hz), float(filt_e_hz), float(filt_d_hz)
        self.slew_max, self.slew_tau, self.kdff, self.kpdmax = float(slew_max), float(slew_tau), float(kdff), \
            float(pdmax)

    @property
    def imax(self) -> float:
        return float(self._s[self._b + pk.IMAX])

    @imax.setter
    def imax(self, value: float) -> None:
        self._s[self._b + pk.IMAX] = abs(value)

    def update_all(self, target: float, measurement: float, dt: float, limit: bool = False,
                   pd_scale: float = 1.0, i_scale: float = 1.0) -> float:
        return pk.pid_update(self._s, self._b, self._ib, float(target), float(measurement), float(dt),
                             bool(limit), float(pd_scale), float(i_scale))

    def update_error(self, error: float, dt: float, limit: bool = False) -> float:
        """Error-only input (target 0): as AC_PID::update_error."""
        out = self.update_all(0.0, -error, dt, limit)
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
