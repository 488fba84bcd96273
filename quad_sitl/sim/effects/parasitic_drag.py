"""Parasitic (body) drag: quadratic in airspeed, per body axis.

    F_x = -cd_xy |u_a| u_a,   F_y = -cd_xy |v_a| v_a,   F_z = -cd_z |w_a| w_a   (body FRD, N)

u_a, v_a, w_a are the air-relative body velocities (s.ua, s.va, s.wa; they include the
wind). Each axis is treated on its own (|u_a| u_a, not |v| u_a), the usual per-axis
approximation (uzh-rpg data_driven_mpc: a = -(c v^2 sign(v) + ...)). c_d = 1/2 rho C_D A:
sysid.md section 2 gives 0.01-0.08 kg/m for ~1 kg quads (PX4 SIH 0.01, data_driven_mpc 0.08);
the defaults 0.02 / 0.04 kg/m (the flat frame and props show more area from below) give
2 N / 4 N at 10 m/s.
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam, drag_force


@register
class ParasiticDrag(Effect):
    name = "parasitic_drag"
    params = (
        EffectParam("cd_xy", "kg/m", 0.02, 0.0, 0.5, "horizontal quadratic drag coefficient (1/2 rho C_D A)"),
        EffectParam("cd_z", "kg/m", 0.04, 0.0, 0.5, "vertical quadratic drag coefficient (1/2 rho C_D A)"),
    )
    channels = ("acc_x", "acc_y", "acc_z")
    excited_by = "fast forward flight (> 5 m/s) and fast climbs/descents at several speeds"
    confused_with = ("rotor_drag", "wind")
    doc = "F_i = -c_i |v_a,i| v_a,i per body axis, c = cd_xy (x, y), cd_z (z); 1/2 rho C_D A"

    def drag_coeffs(self):
        return (0.0, self.cd_xy, self.cd_z)

    def wrench(self, s):
        w = s.omega_rad_s
        fx, fy, fz = drag_force(*self.drag_coeffs(), w[0] + w[1] + w[2] + w[3], s.ua, s.va, s.wa)
        return (fx, fy, fz, 0.0, 0.0, 0.0)
