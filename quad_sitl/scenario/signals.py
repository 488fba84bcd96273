"""RC signal generators: pure functions of the time since the signal started.

A signal gives a channel's PWM (us) as a function of ``t`` (s, from the moment the
timeline step started it). ``center`` (doublet, chirp, sine) and ``from`` (step, ramp)
are optional: left out, they take the channel's value when the signal starts, so the
signal rides on top of whatever the channel held. After ``duration_s`` a signal holds its
final value (``to`` for step and ramp, ``center`` for the others).

Shapes, for system identification (doublet, chirp) and step tests (step, thesis Ch. 5):
  constant  pwm
  step      from -> to at at_s
  ramp      from -> to linearly over duration_s
  doublet   center + amplitude for width_s, center - amplitude for width_s, then center
  chirp     center + amplitude * sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T))), 0 <= t < T
            (linear sweep: the instantaneous frequency goes from f0 to f1 over T)
  sine      center + amplitude * sin(2 pi f t), 0 <= t < T
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

PWM_MIN_US = 800.0
PWM_MAX_US = 2200.0


@dataclass(frozen=True)
class Signal:
    kind: str
    pwm: float | None = None          # constant
    start: float | None = None        # step, ramp: 'from' in the file
    end: float | None = None          # step, ramp: 'to' in the file
    at_s: float = 0.0                 # step
    center: float | None = None       # doublet, chirp, sine
    amplitude: float = 0.0
    width_s: float = 0.0              # doublet
    f0_hz: float = 0.0                # chirp
    f1_hz: float = 0.0
    freq_hz: float = 0.0              # sine
    duration_s: float = 0.0           # ramp, chirp, sine

    def bind(self, channel_value: float) -> "Signal":
        """Fill a missing ``from``/``center`` with the channel's value at the start."""
        if self.kind in ("step", "ramp") and self.start is None:
            return replace(self, start=float(channel_value))
        if self.kind in ("doublet", "chirp", "sine") and self.center is None:
            return replace(self, center=float(channel_value))
        return self

    def length_s(self) -> float:
        """How long the signal changes; afterwards it holds its final value."""
        if self.kind == "constant":
            return 0.0
        if self.kind == "step":
            return self.at_s
        if self.kind == "doublet":
            return 2.0 * self.width_s
        return self.duration_s

    def value(self, t: float) -> float:
        """PWM (us) at ``t`` seconds after the start; call on a bound signal."""
        return clamp_pwm(_SHAPES[self.kind](self, t))


def clamp_pwm(us: float) -> float:
    return PWM_MIN_US if us < PWM_MIN_US else PWM_MAX_US if us > PWM_MAX_US else us


def constant(s: Signal, t: float) -> float:
    return s.pwm


def step(s: Signal, t: float) -> float:
    return s.start if t < s.at_s else s.end


def ramp(s: Signal, t: float) -> float:
    if t <= 0.0:
        return s.start
    if t >= s.duration_s:
        return s.end
    return s.start + (s.end - s.start) * t / s.duration_s


def doublet(s: Signal, t: float) -> float:
    if 0.0 <= t < s.width_s:
        return s.center + s.amplitude
    if s.width_s <= t < 2.0 * s.width_s:
        return s.center - s.amplitude
    return s.center


def chirp(s: Signal, t: float) -> float:
    if not 0.0 <= t < s.duration_s:
        return s.center
    k = (s.f1_hz - s.f0_hz) / s.duration_s
    return s.center + s.amplitude * math.sin(2.0 * math.pi * (s.f0_hz * t + 0.5 * k * t * t))


def sine(s: Signal, t: float) -> float:
    if not 0.0 <= t < s.duration_s:
        return s.center
    return s.center + s.amplitude * math.sin(2.0 * math.pi * s.freq_hz * t)


_SHAPES = {"constant": constant, "step": step, "ramp": ramp, "doublet": doublet,
           "chirp": chirp, "sine": sine}
KINDS = tuple(_SHAPES)


def from_table(table: dict) -> Signal:
    """A Signal from a validated ``signal = { kind = ..., ... }`` table ('from'/'to' keys)."""
    kw = {k: v for k, v in table.items() if k not in ("kind", "from", "to")}
    return Signal(kind=table["kind"], start=table.get("from"), end=table.get("to"), **kw)
