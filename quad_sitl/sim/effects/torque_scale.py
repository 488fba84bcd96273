"""Torque scale: every rotor's drag torque times (1 + scale) (torque-coefficient error)."""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class TorqueScale(Effect):
    name = "torque_scale"
    params = (EffectParam("scale", "-", 0.0, -0.5, 0.5, "fractional drag-torque error of all rotors"),)
    channels = ("gyr_dot_z",)
    excited_by = "yaw steps and yaw spins (yaw authority), hover (yaw trim)"
    confused_with = ("yaw inertia error", "battery_sag")
    doc = "Q_i *= (1 + scale) for all rotors; the thrust is unchanged"

    def rotor_gain(self, s):
        """(thrust, torque) factor of every rotor; also the compiled plant's form (its
        thrust factor 1.0 leaves the thrust bit-for-bit unchanged)."""
        k = 1.0 + self.scale
        return 1.0, k

    def rotor(self, s, thrust_n, torque_nm):
        _, k = self.rotor_gain(s)
        torque_nm[0] = torque_nm[0] * k
        torque_nm[1] = torque_nm[1] * k
        torque_nm[2] = torque_nm[2] * k
        torque_nm[3] = torque_nm[3] * k
