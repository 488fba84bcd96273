"""Tether: the thesis' indoor rig of ropes and sliding rods (thesis 3.2.3, Fig. 3.2.10, ch. 8).

The vehicle was tuned tied by ropes to a metal frame; the ropes "contribute to great
disturbances that unbalance the vehicle" and "limit its maximum height" (ch. 8, item 6 and
future work 1). Model, in the NED world frame, rope attached at the CG (no moment):

  horizontal spring-damper toward the anchor:
      F_n = -k_xy (p_n - anchor_n) - c_xy v_n,    F_e = -k_xy (p_e - anchor_e) - c_xy v_e
  vertical limit: when the height -p_d exceeds the free line length L0 the rope pulls down
      F_d = max(0, k_z (-p_d - L0) - c_z v_d)   if -p_d > L0, else 0   (a rope cannot push)

and the body force is R^T F (R = body->NED of the snapshot). Compared with ArduPilot's
SIM_Tether (spring/damper only once the whole line is taut) this keeps the always-on
horizontal restoring force of the thesis' elastic ropes.
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class Tether(Effect):
    name = "tether"
    params = (
        EffectParam("k_xy_n_m", "N/m", 2.0, 0.0, 100.0, "horizontal spring constant toward the anchor"),
        EffectParam("c_xy_n_s_m", "N.s/m", 0.5, 0.0, 20.0, "horizontal damping of the ropes"),
        EffectParam("anchor_n_m", "m", 0.0, -100.0, 100.0, "anchor north of the origin"),
        EffectParam("anchor_e_m", "m", 0.0, -100.0, 100.0, "anchor east of the origin"),
        EffectParam("line_length_m", "m", 1.5, 0.1, 50.0, "free line length: height at which the rope goes taut"),
        EffectParam("k_z_n_m", "N/m", 50.0, 0.0, 1000.0, "vertical spring constant once taut"),
        EffectParam("c_z_n_s_m", "N.s/m", 2.0, 0.0, 100.0, "vertical damping once taut"),
    )
    channels = ("acc_x", "acc_y", "acc_z")
    excited_by = "position steps away from the anchor and climbs above the free line length"
    confused_with = ("wind", "rotor_drag", "GPS position drift")
    doc = ("F_ne = -k_xy (p - anchor) - c_xy v; F_d = max(0, k_z (h - L0) - c_z v_d) for h > L0; "
           "F_body = R^T F_ned (thesis 3.2.3 rope rig; cf. ArduPilot SIM_Tether)")

    def wrench(self, s):
        xp = s.xp
        kxy, cxy = self.k_xy_n_m, self.c_xy_n_s_m
        fn = -kxy * (s.pn - self.anchor_n_m) - cxy * s.vn
        fe = -kxy * (s.pe - self.anchor_e_m) - cxy * s.ve
        ext = -s.pd - self.line_length_m
        fd = xp.where(ext > 0.0, xp.maximum(self.k_z_n_m * ext - self.c_z_n_s_m * s.vd, 0.0), 0.0)
        return (s.r11 * fn + s.r21 * fe + s.r31 * fd,
                s.r12 * fn + s.r22 * fe + s.r32 * fd,
                s.r13 * fn + s.r23 * fe + s.r33 * fd,
                0.0, 0.0, 0.0)
