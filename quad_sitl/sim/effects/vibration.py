"""IMU vibration from unbalanced propellers (thesis ch. 8 items 1 and 3: hard IMU mounting,
"slightly unbalanced" blades).

A sensor effect (``imu`` hook): it adds to the measured specific force and rate, not to
the dynamics. Each rotor's imbalance is a force turning with the prop at 1P
(omega_i / 2 pi Hz, ~53 Hz at hover), with amplitude a_i = (omega_i / omega_ref)^2 per rotor:

    acc_x += A sum a_i cos(phi_i)
    acc_y += A sum -spin_dir_i a_i sin(phi_i)        (CCW seen from above turns x -> -y in FRD)
    acc_z += Z A sum a_i sin(phi_i)                   (the vertical 1P part, Z = z_ratio)
    gyro  += G sum a_i (u_y sin(phi_i), -u_x sin(phi_i), Z (u_x f_y - u_y f_x))

A = accel_amp_m_s2, G = gyro_amp_rad_s (per rotor at omega_ref), Z = z_ratio (0.3 by default:
a prop imbalance shakes mostly in the rotor plane; a hard or tilted mount can shake along z),
(u_x, u_y) the unit vector to rotor i, (f_x, f_y) its unit in-plane force. The phases
phi_i integrate omega_i over the snapshot time s.t_s and start at random values from
``self.rng`` (random.Random(0) if None): a seed gives the same signal.

It shows in the IMU spectrum (a peak at 1P that moves with the rotor speed), not in the
low-pass acceleration residual. In analysis (array) mode the hook does nothing: the phases
cannot be reconstructed and the low-pass signal has no vibration content. 2P (blade
passing) and structural modes are not modelled.
"""

from __future__ import annotations

import math
import random

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import FLOAT_MATH, Effect, EffectParam

_TWO_PI = 2.0 * math.pi


@register
class Vibration(Effect):
    name = "vibration"
    params = (
        EffectParam("accel_amp_m_s2", "m/s^2", 3.0, 0.0, 100.0, "1P accelerometer amplitude per rotor at omega_ref"),
        EffectParam("gyro_amp_rad_s", "rad/s", 0.05, 0.0, 5.0, "1P gyro amplitude per rotor at omega_ref"),
        EffectParam("omega_ref_rad_s", "rad/s", 330.0, 50.0, 3000.0, "rotor speed at which the amplitudes hold"),
        EffectParam("z_ratio", "-", 0.3, 0.0, 10.0, "vertical (and yaw) 1P amplitude per unit in-plane amplitude"),
    )
    channels = ("acc_x", "acc_y", "acc_z")
    excited_by = "any flight with spinning rotors; seen in the IMU spectrum at 1P = omega/2pi, not in the low-pass"
    confused_with = ("structural resonance", "IMU sensor noise")
    doc = "sensor-only: acc += A (omega_i/omega_ref)^2 (cos phi_i, -s_i sin phi_i, Z sin phi_i), phi_i = int omega_i dt"

    def reset(self):
        if self.rng is None:
            self.rng = random.Random(0)
        u = self.rng.uniform
        self._phase = [u(0.0, _TWO_PI) for _ in range(4)]
        self._t = None

    def imu(self, s, acc, gyro):
        if s.xp is not FLOAT_MATH:
            return None
        t = s.t_s
        tl = self._t
        dt = t - tl if tl is not None and t > tl else 0.0
        self._t = t
        w, dirs, xs, ys = s.omega_rad_s, s.spin_dir, s.rotor_x_m, s.rotor_y_m
        ph = self._phase
        inv_ref2 = 1.0 / (self.omega_ref_rad_s * self.omega_ref_rad_s)
        cos, sin = math.cos, math.sin
        ax = ay = az = gx = gy = gz = 0.0
        for i in range(4):
            wi = w[i]
            p = ph[i] + wi * dt
            if p >= _TWO_PI:
                p %= _TWO_PI
            ph[i] = p
            a = wi * wi * inv_ref2
            c, sn = a * cos(p), a * sin(p)
            fy = -dirs[i] * sn
            ax += c
            ay += fy
            az += sn
            rx, ry = xs[i], ys[i]
            rn = math.sqrt(rx * rx + ry * ry)
            if rn > 0.0:
                rx, ry = rx / rn, ry / rn
            gx += ry * sn
            gy -= rx * sn
            gz += rx * fy - ry * c
        amp, gamp, zr = self.accel_amp_m_s2, self.gyro_amp_rad_s, self.z_ratio
        acc[0] = acc[0] + amp * ax
        acc[1] = acc[1] + amp * ay
        acc[2] = acc[2] + amp * zr * az
        gyro[0] = gyro[0] + gamp * gx
        gyro[1] = gyro[1] + gamp * gy
        gyro[2] = gyro[2] + gamp * zr * gz
        return None
