"""Ground effect: a rotor close to the ground makes more thrust at the same speed.

Cheeseman-Bennett (1955) image-rotor result, applied per rotor ("partial ground effect",
Sanchez-Cuevas, Heredia, Ollero 2017):

    T_i,IGE = T_i / (1 - b_i),   b_i = min(k * (R / (4 z_i))^2, MAX_BRACKET)

z_i is the height of rotor i above flat ground (pd = 0):

    z_i = height_agl_m + rotor_height_m - (r31 * x_i + r32 * y_i)

height_agl_m is the height of the body origin (0 when the vehicle rests on its gear),
rotor_height_m the rotor plane's height above the ground when landed, and the last term
the rotor's down offset in NED from the attitude (nose up raises the front rotors). The
rotor is taken in the body x-y plane of the origin, and z is the vertical height, not
the distance along the tilted shaft (at 20 deg tilt the difference is 6 %).

The bracket is clamped at MAX_BRACKET = 0.6 (thrust x 2.5 at most) because the formula
diverges as z -> 0 and is only validated for z/R >~ 0.5. Drag torque is left unchanged
(at fixed speed the induced power falls slightly in ground effect; not modelled).

Magnitudes for the 11-inch prop (R = 0.1397 m, k = 1): z = R -> +6.7 %, z = 2R -> +1.6 %,
landed (z = 0.10 m) -> +13.9 %.
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class GroundEffect(Effect):
    name = "ground_effect"
    params = (
        EffectParam("k", "-", 1.0, 0.0, 5.0,
                    "gain on the Cheeseman-Bennett term (1 = theory; multirotors often show more)"),
        EffectParam("rotor_height_m", "m", 0.10, 0.0, 0.5,
                    "rotor plane height above the ground when the vehicle rests on its gear"),
    )
    channels = ("acc_z",)
    excited_by = "hover and slow descents at 0.1-0.6 m AGL, landings and take-offs (needs true height)"
    confused_with = ("battery_sag", "thrust_scale", "baro pressure error near ground")
    doc = ("T_i *= 1/(1 - min(k (R/(4 z_i))^2, 0.6)), z_i = height_agl + rotor_height - (r31 x_i + r32 y_i); "
           "Cheeseman & Bennett 1955, per rotor (Sanchez-Cuevas et al. 2017)")

    MAX_BRACKET = 0.6
    MIN_HEIGHT_M = 1e-3

    def rotor(self, s, thrust_n, torque_nm):
        xp = s.xp
        h = s.height_agl_m + self.rotor_height_m
        quarter_r = 0.25 * s.radius_m
        c = self.k * quarter_r * quarter_r
        xs, ys = s.rotor_x_m, s.rotor_y_m
        r31, r32 = s.r31, s.r32
        bmax, zmin = self.MAX_BRACKET, self.MIN_HEIGHT_M
        for i in range(4):
            z = xp.maximum(h - (r31 * xs[i] + r32 * ys[i]), zmin)
            b = xp.minimum(c / (z * z), bmax)
            thrust_n[i] = thrust_n[i] / (1.0 - b)
