"""Rotor drag (H-force and induced drag): a horizontal force linear in airspeed and rotor speed.

    F_x = -k_d * sum_i(omega_i) * u_a,   F_y = -k_d * sum_i(omega_i) * v_a     (body FRD, N)

u_a, v_a are the air-relative body velocities (s.ua, s.va: they include the wind). Same
form as RotorPy and gym-pybullet-drones; Faessler et al. write it as -D v with D ~ k_d
sum(omega). No vertical component and no moment (the rotor plane is taken at the CG).

Default: sysid.md section 2 gives an effective linear drag of 0.2-0.5 N/(m/s) for a
~1 kg quad (uzh-rpg data_driven_mpc simulator: 0.3 kg/s). At this vehicle's hover
(omega ~ 334 rad/s each, sum ~ 1340 rad/s), k_d = 2.3e-4 gives 0.30 N/(m/s); at
4 x 330 rad/s it is 0.304 N/(m/s).
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam, drag_force


@register
class RotorDrag(Effect):
    name = "rotor_drag"
    params = (
        EffectParam("k_d", "N/(m/s)/(rad/s)", 2.3e-4, 0.0, 2e-3,
                    "drag per unit body airspeed per unit summed rotor speed"),
    )
    channels = ("acc_x", "acc_y")
    excited_by = "steady forward/sideways flight at several speeds, both signs (accelerometer x/y not zero)"
    confused_with = ("parasitic_drag", "wind", "tether")
    doc = "F_xy = -k_d * sum(omega_i) * (u_a, v_a) body frame; RotorPy / Faessler et al. 2018"

    def drag_coeffs(self):
        return (self.k_d, 0.0, 0.0)

    def wrench(self, s):
        w = s.omega_rad_s
        fx, fy, fz = drag_force(*self.drag_coeffs(), w[0] + w[1] + w[2] + w[3], s.ua, s.va, s.wa)
        return (fx, fy, fz, 0.0, 0.0, 0.0)
