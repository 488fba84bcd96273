"""Thrust scale: every rotor's thrust times (1 + scale) (thrust-coefficient error)."""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class ThrustScale(Effect):
    name = "thrust_scale"
    params = (EffectParam("scale", "-", 0.0, -0.5, 0.5, "fractional thrust error of all rotors"),)
    channels = ("acc_z", "gyr_dot_x", "gyr_dot_y")
    excited_by = "hover and climbs (hover throttle), roll/pitch steps (control authority)"
    confused_with = ("battery_sag", "ground_effect", "mass error")
    doc = "T_i *= (1 + scale) for all rotors; the drag torque is unchanged"

    def rotor_gain(self, s):
        """(thrust, torque) factor of every rotor; also the compiled plant's form (its
        torque factor 1.0 leaves the torque bit-for-bit unchanged)."""
        k = 1.0 + self.scale
        return k, 1.0

    def rotor(self, s, thrust_n, torque_nm):
        k, _ = self.rotor_gain(s)
        thrust_n[0] = thrust_n[0] * k
        thrust_n[1] = thrust_n[1] * k
        thrust_n[2] = thrust_n[2] * k
        thrust_n[3] = thrust_n[3] * k
