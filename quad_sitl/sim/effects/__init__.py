"""The effect library: one file per physical effect, all with the interface of base.Effect.

REGISTRY maps the fixed effect names to their classes. Adding an effect is one new file
plus one line here (see docs/effects.md).
"""

from __future__ import annotations

from quad_sitl.sim.effects.base import Effect, EffectParam

REGISTRY: dict[str, type[Effect]] = {}


def register(cls: type[Effect]) -> type[Effect]:
    REGISTRY[cls.name] = cls
    return cls


# Effect modules register themselves on import.
from quad_sitl.sim.effects import (  # noqa: E402,F401
    motor_lag, battery_sag, ground_effect, rotor_drag, parasitic_drag, gyroscopic, cg_offset,
    motor_mismatch, tether, wind, vibration, thrust_scale, torque_scale,
)

__all__ = ["Effect", "EffectParam", "REGISTRY", "register"]
