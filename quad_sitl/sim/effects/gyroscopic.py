"""Propeller gyroscopic moment: the spinning rotors resist changes of their axis.

Derivation (body FRD, rotors spinning about the body z axis):
  Rotor i has angular momentum h_i = J_r * omega_i along its spin axis. spin_dir = +1 is
  counter-clockwise seen from above; by the right-hand rule that angular velocity points
  toward the viewer above, i.e. along -z (up) in FRD. So
      h = (0, 0, h_z),   h_z = -J_r * sum_i(spin_dir_i * omega_i) = -J_r * Omega_net.
  (Consistent with the plant: a CCW rotor's drag reaction yaws the body +z, clockwise
  seen from above.) Euler's equation for body + rotors, with h constant in the body:
      I dw/dt + w x (I w) + w x h = M_ext   ->   extra moment on the body  M = -w x h.
  With w = (p, q, r):  w x h = (q h_z, -p h_z, 0), hence
      M_x = -q h_z = +J_r * Omega_net * q,    M_y = p h_z = -J_r * Omega_net * p,    M_z = 0.
  Check: net momentum up, pitch up (q > 0) tilts h aft, so the rotor needs a torque along
  -x to precess; the reaction on the body is +x (roll right). The thesis (4.1.2) writes
  the same terms as J theta_dot Omega_r and J phi_dot Omega_r; sysid.md section 2 writes
  -J_r (w x e_z) sum(s_i Omega_i) with s_i along +z, the same thing.

Omitted: the yaw reaction -dh_z/dt = J_r sum(spin_dir_i d(omega_i)/dt) (it needs the rotor
acceleration, a derivative of a log channel in the analysis; it adds to the drag torque
term, which the torque coefficient largely absorbs), and the rotor's own inertia about
x/y (tiny).

Default J_r = 5.1e-5 kg.m^2: the vehicle file's rotor inertia (7.8 g prop as a 0.279 m
rod); the effect is standalone, so it carries its own value.
"""

from __future__ import annotations

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import Effect, EffectParam


@register
class Gyroscopic(Effect):
    name = "gyroscopic"
    params = (
        EffectParam("j_r_kgm2", "kg.m^2", 5.1e-5, 0.0, 1e-3, "rotor + prop inertia about the shaft"),
    )
    channels = ("gyr_dot_x", "gyr_dot_y")
    excited_by = "fast roll/pitch rates while the rotor speeds are yaw-unbalanced (combined yaw + roll/pitch)"
    confused_with = ("inertia cross-products", "body gyroscopic term error")
    doc = "M = -w x h, h_z = -J_r sum(spin_dir_i omega_i): M_x = J_r Omega_net q, M_y = -J_r Omega_net p"

    def wrench(self, s):
        w, d = s.omega_rad_s, s.spin_dir
        jn = self.j_r_kgm2 * (d[0] * w[0] + d[1] * w[1] + d[2] * w[2] + d[3] * w[3])
        return (0.0, 0.0, 0.0, jn * s.q, -jn * s.p, 0.0)
