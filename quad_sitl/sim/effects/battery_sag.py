"""Battery voltage sag: rotor speed scales with the loaded pack voltage.

The base model's thrust coefficients hold at v_ref_v. At a fixed ESC command the motor
speed is proportional to the voltage, so thrust and torque scale with (V / v_ref)^2.
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class BatterySag(Effect):
    name = "battery_sag"
    params = (EffectParam("v_ref_v", "V", 12.6, 3.0, 60.0, "voltage at which the base thrust map holds"),)
    channels = ("acc_z", "gyr_dot_z")
    excited_by = "long hover and climbs (voltage falls and dips under current steps)"
    confused_with = ("thrust_scale",)
    doc = "T and Q multiplied by (V_batt / v_ref)^2"

    def rotor_gain(self, s):
        """(thrust, torque) factor of every rotor; also the compiled plant's form."""
        k = s.voltage_v / self.v_ref_v
        k = k * k
        return k, k

    def rotor(self, s, thrust_n, torque_nm):
        kt, kq = self.rotor_gain(s)
        for i in range(4):
            # rebind, never *=: in analysis mode the items are shared numpy arrays
            thrust_n[i] = thrust_n[i] * kt
            torque_nm[i] = torque_nm[i] * kq
