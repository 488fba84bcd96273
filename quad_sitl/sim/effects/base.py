"""The uniform interface every physical effect implements.

An effect is a small class: identity as class data (name, params, channels, excited_by,
confused_with) and physics in one to three hooks. The plant calls only the hooks an
effect overrides, so an effect that is off costs nothing and there is no switch on
effect kinds in the hot loop.

The same hook code serves the 1200 Hz simulation (plain floats, ``s.xp`` is
``FLOAT_MATH``) and the analysis tools (numpy arrays, one row per log sample, ``s.xp``
is ``ARRAY_MATH``). Write formulas with operators and ``s.xp`` functions only.

Hooks (all optional):
  omega(s, omega_rad_s, dt_s)  -> None: change rotor speeds in place (lag, failure).
  rotor(s, thrust_n, torque_nm) -> None: change per-rotor thrust and drag torque in place.
  wind(s)                       -> (wn, we, wd) m/s: air velocity in NED, summed over effects.
  wrench(s)                     -> (fx, fy, fz, mx, my, mz): extra body-frame FRD force (N)
                                   and moment (N.m) about the centre of gravity.
  imu(s, acc, gyro)             -> None: add to measured specific force (m/s^2) and rate
                                   (rad/s) in place; sensor-only effects (vibration).

``s`` is a PlantSnapshot (see quad_sitl.sim.snapshot) with the current state.

Compiled forms (optional): when every plant hook of every active effect has one, the plant
runs all physics substeps of a control tick in one numba kernel (quad_sitl.sim.plant_jit).
A compiled form restates the hook with numbers the kernel applies; the hook itself must be
written on top of it, so the two cannot drift apart:
  lag_alpha(dt_s)  -> alpha: the omega hook is omega <- motor_lag.lag_step(prev, cmd, alpha)
                      per rotor, the first step starting at the command (at most one such effect).
  rotor_gain(s)    -> (k_thrust, k_torque): the rotor hook multiplies every rotor's thrust and
                      torque by these, which may depend only on what is constant over a tick.
  drag_coeffs()    -> (c_lin, c_xy, c_z): the wrench hook is drag_force(c_lin, c_xy, c_z,
                      sum(omega), ua, va, wa) with no moment (at most MAX_DRAG such effects).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


def drag_force(c_lin, c_xy, c_z, w_sum, ua, va, wa):
    """Body-frame drag (N) of a linear rotor term -c_lin sum(omega) v_a (x, y) and a quadratic
    term -c |v_a| v_a per axis (c_xy on x, y; c_z on z); floats or numpy arrays."""
    lin = -c_lin * w_sum
    return (lin * ua - c_xy * abs(ua) * ua, lin * va - c_xy * abs(va) * va, -c_z * abs(wa) * wa)


class EffectParam(NamedTuple):
    name: str
    units: str
    default: float
    lo: float
    hi: float
    doc: str


class _FloatMath:
    """Scalar namespace with the same names as _ArrayMath."""

    sqrt = staticmethod(math.sqrt)
    exp = staticmethod(math.exp)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    atan2 = staticmethod(math.atan2)
    abs = staticmethod(abs)
    minimum = staticmethod(min)
    maximum = staticmethod(max)

    @staticmethod
    def where(cond, a, b):
        return a if cond else b

    @staticmethod
    def clip(x, lo, hi):
        return lo if x < lo else hi if x > hi else x


class _ArrayMath:
    sqrt = staticmethod(np.sqrt)
    exp = staticmethod(np.exp)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    atan2 = staticmethod(np.arctan2)
    abs = staticmethod(np.abs)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    where = staticmethod(np.where)
    clip = staticmethod(np.clip)


FLOAT_MATH = _FloatMath()
ARRAY_MATH = _ArrayMath()

HOOKS = ("omega", "rotor", "wind", "wrench", "imu")
CHANNELS = ("acc_x", "acc_y", "acc_z", "gyr_dot_x", "gyr_dot_y", "gyr_dot_z")


class Effect:
    name: str = ""
    params: tuple[EffectParam, ...] = ()
    channels: tuple[str, ...] = ()
    excited_by: str = ""
    confused_with: tuple[str, ...] = ()
    doc: str = ""

    def __init__(self, rng=None, **values: float):
        """``rng`` is a ``random.Random`` for effects with randomness (wind, vibration)."""
        self.rng = rng
        known = {p.name for p in self.params}
        for key in values:
            if key not in known:
                raise KeyError(f"{self.name}: unknown parameter {key!r}")
        for p in self.params:
            setattr(self, p.name, float(values.get(p.name, p.default)))
        self.reset()

    def reset(self) -> None:
        """Clear internal state (lag filters, turbulence) for a new run."""

    def param_values(self) -> dict[str, float]:
        return {p.name: getattr(self, p.name) for p in self.params}

    # compiled forms of the omega and rotor hooks (see the module doc); None = none
    lag_alpha = None
    rotor_gain = None
    drag_coeffs = None

    @classmethod
    def hooks(cls) -> tuple[str, ...]:
        return tuple(h for h in HOOKS if getattr(cls, h) is not getattr(Effect, h))

    @classmethod
    def compiled(cls) -> bool:
        """True if every plant hook it overrides has a compiled form (imu hooks run in the
        sensors, never in the plant)."""
        forms = {"omega": cls.lag_alpha, "rotor": cls.rotor_gain, "wrench": cls.drag_coeffs, "imu": True}
        return all(forms.get(h) is not None for h in cls.hooks())

    # Default hooks do nothing; the plant never calls a hook that is not overridden.
    def omega(self, s, omega_rad_s, dt_s):  # pragma: no cover - never called
        return None

    def rotor(self, s, thrust_n, torque_nm):  # pragma: no cover
        return None

    def wind(self, s):  # pragma: no cover
        return (0.0, 0.0, 0.0)

    def wrench(self, s):  # pragma: no cover
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def imu(self, s, acc, gyro):  # pragma: no cover
        return None
