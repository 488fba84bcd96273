"""First-order motor lag: the rotor speed follows the ESC command with time constant tau."""

from __future__ import annotations

import math

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


def lag_step(omega_prev, omega_cmd, alpha):
    """One step of the lag, exact for a command held over the step (floats or arrays); also
    the compiled plant kernel's lag (quad_sitl.sim.plant_jit)."""
    return omega_prev + alpha * (omega_cmd - omega_prev)


@register
class MotorLag(Effect):
    name = "motor_lag"
    params = (EffectParam("tau_s", "s", 0.04, 0.002, 0.5, "rotor speed time constant"),)
    channels = ("gyr_dot_x", "gyr_dot_y", "gyr_dot_z", "acc_z")
    excited_by = "fast roll/pitch doublets or chirps (RCOU and IMU well above 50 Hz)"
    confused_with = ("inertia error", "pure time delay")
    doc = "d(omega)/dt = (omega_cmd - omega) / tau, exact discretisation per step"

    def reset(self):
        # filtered rotor speeds; None until the first step starts them at the command.
        # The compiled plant keeps them in its own array and hands them back here.
        self.state_rad_s = None
        self._dt = -1.0
        self._alpha = 1.0

    def lag_alpha(self, dt_s):
        """Compiled form of the omega hook: the weight of lag_step for a step of dt_s."""
        if dt_s != self._dt:
            self._dt = dt_s
            self._alpha = 1.0 - math.exp(-dt_s / self.tau_s)
        return self._alpha

    def omega(self, s, omega_rad_s, dt_s):
        if self.state_rad_s is None:
            self.state_rad_s = list(omega_rad_s)
            return
        a = self.lag_alpha(dt_s)
        state = self.state_rad_s
        for i in range(4):
            # rebind, never +=: in analysis mode the items are numpy arrays owned by the caller
            w = lag_step(state[i], omega_rad_s[i], a)
            state[i] = w
            omega_rad_s[i] = w
