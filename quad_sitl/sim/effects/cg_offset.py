"""Centre-of-gravity offset: the thrust acts about a CG that is not at the geometric centre.

The plant's base wrench takes moments about the geometric centre (rotor positions x_i, y_i).
With the CG at (dx, dy, 0) in the body, the rotor positions relative to the CG are
(x_i - dx, y_i - dy). Thrust T_i acts along -z: with r = (r_x, r_y, 0) and F = (0, 0, -T),
r x F = (-r_y T, r_x T, 0), so  M_x = -sum (y_i - dy) T_i,  M_y = sum (x_i - dx) T_i.
The difference from the base wrench (dx = dy = 0) is

    dM_x = +dy * T_total,   dM_y = -dx * T_total,   dM_z = 0.

CG to the right (dy > 0) gives a right-roll moment: the heavy side drops. The thesis
(ch. 8, item 2) reports "lose clamping wires" of the ESCs making the vehicle non-symmetric
with "downward lurches towards the heavier side"; the default dy = 8 mm is an estimate of
that. sysid.md: 5-10 mm -> 0.05-0.1 N.m at hover (here 0.008 * 9.4 N = 0.075 N.m).
Moments of the drag forces of other effects about the shifted CG and the IMU lever-arm
terms are not included.
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class CgOffset(Effect):
    name = "cg_offset"
    params = (
        EffectParam("dx_m", "m", 0.0, -0.05, 0.05, "CG ahead of the geometric centre (body x, forward)"),
        EffectParam("dy_m", "m", 0.008, -0.05, 0.05, "CG right of the geometric centre (body y, right)"),
    )
    channels = ("gyr_dot_x", "gyr_dot_y")
    excited_by = "hover and climbs at different total thrusts (moment bias proportional to thrust)"
    confused_with = ("motor_mismatch", "motor or frame tilt", "IMU mounting offset")
    doc = "M_x += dy T_total, M_y += -dx T_total (rotor arms measured from the CG)"

    def wrench(self, s):
        t = s.thrust_n
        tt = t[0] + t[1] + t[2] + t[3]
        return (0.0, 0.0, 0.0, self.dy_m * tt, -self.dx_m * tt, 0.0)
