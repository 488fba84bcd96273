"""First-order motor lag: the rotor speed follows the ESC command with time constant tau."""

from __future__ import annotations

import math

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class MotorLag(Effect):
    name = "motor_lag"
    params = (EffectParam("tau_s", "s", 0.04, 0.002, 0.5, "rotor speed time constant"),)
    channels = ("gyr_dot_x", "gyr_dot_y", "gyr_dot_z", "acc_z")
    excited_by = "fast roll/pitch doublets or chirps (RCOU and IMU well above 50 Hz)"
    confused_with = ("inertia error", "pure time delay")
    doc = "d(omega)/dt = (omega_cmd - omega) / tau, exact discretisation per step"

    def reset(self):
        self._omega = None
        self._dt = -1.0
        self._alpha = 1.0

    def omega(self, s, omega_rad_s, dt_s):
        if self._omega is None:
            self._omega = list(omega_rad_s)
            return
        if dt_s != self._dt:
            self._dt = dt_s
            self._alpha = 1.0 - math.exp(-dt_s / self.tau_s)
        a = self._alpha
        state = self._omega
        for i in range(4):
            # rebind, never +=: in analysis mode the items are numpy arrays owned by the caller
            w = state[i] + a * (omega_rad_s[i] - state[i])
            state[i] = w
            omega_rad_s[i] = w
