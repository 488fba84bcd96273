"""Per-motor thrust mismatch and motor failure.

Mismatch (rotor hook): T_i *= (1 + eps_i), i = 1..4 in ArduPilot motor order. Only the
thrust is scaled (a prop/motor that lifts a few per cent more or less at the same speed);
the drag torque keeps k_Q omega^2. sysid.md: eps ~ +-2-5 %.

Failure (omega hook): motor ``fail_motor`` (1..4, 0 = none; rounded to the nearest whole
number) runs at omega * sqrt(fail_factor), so its thrust AND drag torque are multiplied by
fail_factor (0 = dead motor, omega 0). Acting on the speed keeps everything that reads
the rotor speed (gyroscopic, rotor drag, battery draw, vibration) consistent. If
motor_lag comes before this effect in the effect list the failure is instantaneous; if
it comes after, the failed motor spins down with the lag.
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class MotorMismatch(Effect):
    name = "motor_mismatch"
    params = (
        EffectParam("eps1", "-", 0.0, -0.5, 0.5, "motor 1 (front right) thrust error fraction"),
        EffectParam("eps2", "-", 0.0, -0.5, 0.5, "motor 2 (rear left) thrust error fraction"),
        EffectParam("eps3", "-", 0.0, -0.5, 0.5, "motor 3 (front left) thrust error fraction"),
        EffectParam("eps4", "-", 0.0, -0.5, 0.5, "motor 4 (rear right) thrust error fraction"),
        EffectParam("fail_motor", "-", 0.0, 0.0, 4.0, "failed motor number 1..4, 0 = none (rounded)"),
        EffectParam("fail_factor", "-", 0.0, 0.0, 1.0, "thrust (and torque) multiplier of the failed motor"),
    )
    channels = ("gyr_dot_x", "gyr_dot_y", "gyr_dot_z", "acc_z")
    excited_by = "hover and yaw spins (each motor's share changes); a failure shows at once in RCOU spread"
    confused_with = ("cg_offset", "thrust_scale", "motor or frame tilt")
    doc = "T_i *= (1 + eps_i); failed motor: omega *= sqrt(fail_factor) so T and Q scale by fail_factor"

    def omega(self, s, omega_rad_s, dt_s):
        m = int(round(self.fail_motor))
        if 1 <= m <= 4:
            omega_rad_s[m - 1] = omega_rad_s[m - 1] * self.fail_factor ** 0.5

    def rotor(self, s, thrust_n, torque_nm):
        thrust_n[0] = thrust_n[0] * (1.0 + self.eps1)
        thrust_n[1] = thrust_n[1] * (1.0 + self.eps2)
        thrust_n[2] = thrust_n[2] * (1.0 + self.eps3)
        thrust_n[3] = thrust_n[3] * (1.0 + self.eps4)
