"""IMU vibration from unbalanced propellers (thesis ch. 8 items 1 and 3: hard IMU mounting,
"slightly unbalanced" blades), or a shake locked to the rotor speed.

A sensor effect (``imu`` hook): it adds to the measured specific force and rate, not to
the dynamics. Each rotor adds a line at 1P (omega_i / 2 pi Hz, ~53 Hz at hover) with
amplitude a_i = (omega_i / omega_ref)^p per rotor (p = amp_exponent: 2 for an imbalance,
whose force grows with omega^2; 0 for a fixed amplitude):

    acc_x += A sum a_i sin(phi_i + R pi/2)
    acc_y += A sum a_i sin(phi_i + R (1 + spin_dir_i) pi/2)
    acc_z += Z A sum a_i sin(phi_i)
    gyro  += G sum a_i (u_y sin(phi_i), -u_x sin(phi_i), Z (u_x f_y - u_y f_x))

A = accel_amp_m_s2, G = gyro_amp_rad_s (per rotor at omega_ref), Z = z_ratio (0.3 by default:
a prop imbalance shakes mostly in the rotor plane; a hard or tilted mount can shake along z),
(u_x, u_y) the unit vector to rotor i, (f_x, f_y) its in-plane unit force. R = rotating: 1 is
a force turning with the prop (x = cos, y = -spin_dir sin: CCW seen from above turns x -> -y
in FRD), 0 a shake along one body direction (the same sine on x and y); x and y are
R pi/2 apart, so their correlation is cos(R pi/2) and each axis keeps its power.
ArduPilot SITL's SIM_VIB_MOT_MAX (AP_InertialSensor_SITL::generate_accel) is R = 0, p = 0,
Z = 1, freq_jitter 0.12: the same sin(phase) on x, y and z per motor, amplitude SIM_ACC1_RND,
each sample's phase step scaled by (1 + 0.12 u), u uniform in [-1, 1].

The phases phi_i integrate omega_i (times 1 + freq_jitter u per sample) over the snapshot
time s.t_s and start at random values from ``self.rng`` (random.Random(0) if None): a seed
gives the same signal.

It shows in the IMU spectrum (a line at 1P that moves with the rotor speed), not in the
low-pass acceleration residual. In analysis (array) mode the hook does nothing: the phases
are not in the snapshot, and the low-pass signal has no vibration content
(analysis.vibration_fit.fit_vibration tracks them from the rotor speed instead). 2P (blade passing) and
structural modes are not modelled.
"""

from __future__ import annotations

import math
import random

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import FLOAT_MATH, Effect, EffectParam

_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi


@register
class Vibration(Effect):
    name = "vibration"
    params = (
        EffectParam("accel_amp_m_s2", "m/s^2", 3.0, 0.0, 100.0, "1P accelerometer amplitude per rotor at omega_ref"),
        EffectParam("gyro_amp_rad_s", "rad/s", 0.05, 0.0, 5.0, "1P gyro amplitude per rotor at omega_ref"),
        EffectParam("omega_ref_rad_s", "rad/s", 330.0, 50.0, 3000.0, "rotor speed at which the amplitudes hold"),
        EffectParam("z_ratio", "-", 0.3, 0.0, 10.0, "vertical (and yaw) 1P amplitude per unit in-plane amplitude"),
        EffectParam("rotating", "-", 1.0, 0.0, 1.0, "x-y phase in quarter turns: 1 a force turning with the prop, "
                    "0 one shake direction (the same sine on x and y)"),
        EffectParam("amp_exponent", "-", 2.0, 0.0, 4.0, "amplitude grows as (omega/omega_ref)^this (2: imbalance, 0: fixed)"),
        EffectParam("freq_jitter", "-", 0.0, 0.0, 0.5, "each sample's phase step times (1 + this u), u uniform in "
                    "[-1, 1] (ArduPilot SITL: 0.12)"),
    )
    channels = ("acc_x", "acc_y", "acc_z")
    excited_by = "any flight with spinning rotors; seen in the IMU spectrum at 1P = omega/2pi, not in the low-pass"
    confused_with = ("structural resonance", "IMU sensor noise")
    doc = ("sensor-only: acc += A (omega_i/omega_ref)^p (sin(phi_i + R pi/2), sin(phi_i + R (1 + s_i) pi/2), "
           "Z sin phi_i), phi_i = int omega_i dt")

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
        inv_ref, expo, rot, jit = 1.0 / self.omega_ref_rad_s, self.amp_exponent, self.rotating, self.freq_jitter
        sin = math.sin
        ax = ay = az = gx = gy = gz = 0.0
        for i in range(4):
            wi = w[i]
            step = wi * dt
            if jit > 0.0:
                step *= 1.0 + jit * self.rng.uniform(-1.0, 1.0)
            p = ph[i] + step
            if p >= _TWO_PI:
                p %= _TWO_PI
            ph[i] = p
            # the default exponent as a product (pow could differ in the last bit); a stopped rotor adds nothing
            a = wi * wi * inv_ref2 if expo == 2.0 else ((wi * inv_ref) ** expo if wi > 0.0 else 0.0)
            sn = a * sin(p)
            fx, fy = a * sin(p + rot * _HALF_PI), a * sin(p + rot * (1.0 + dirs[i]) * _HALF_PI)
            ax += fx
            ay += fy
            az += sn
            rx, ry = xs[i], ys[i]
            rn = math.sqrt(rx * rx + ry * ry)
            if rn > 0.0:
                rx, ry = rx / rn, ry / rn
            gx += ry * sn
            gy -= rx * sn
            gz += rx * fy - ry * fx
        amp, gamp, zr = self.accel_amp_m_s2, self.gyro_amp_rad_s, self.z_ratio
        acc[0] = acc[0] + amp * ax
        acc[1] = acc[1] + amp * ay
        acc[2] = acc[2] + amp * zr * az
        gyro[0] = gyro[0] + gamp * gx
        gyro[1] = gyro[1] + gamp * gy
        gyro[2] = gyro[2] + gamp * zr * gz
        return None
