"""ESC and motor: PWM to steady-state rotor speed, and rotor thrust/torque ~ omega^2.

Steady state (no lag; the motor_lag effect adds the first-order response):
  c   = (pwm - pwm_min) / (pwm_max - pwm_min), clipped to [0, 1]
  c'  = (c - cmd_min) / (1 - cmd_min), clipped to [0, 1]       (ESC dead band)
  T/Tmax = (1 - e) c' + e c'^2                                  (thrust curve, expo e)
  omega = omega_max * sqrt(T/Tmax),  T = k_T omega^2,  Q = k_Q omega^2
"""

from __future__ import annotations

import math

# ArduPilot Quad X (AP_MotorsMatrix): angle from nose (deg, clockwise seen from above)
# and spin: +1 = CCW seen from above (yaw factor +1), -1 = CW. Motor order 1..4.
FRAME_MOTORS = {
    "quad_x": ((45.0, 1), (-135.0, 1), (-45.0, -1), (135.0, -1)),
    "quad_plus": ((90.0, 1), (-90.0, 1), (0.0, -1), (180.0, -1)),
}


def rotor_geometry(frame: str, arm_length_m: float):
    """(x_m, y_m, spin_dir) tuples of the rotors in motor order."""
    motors = FRAME_MOTORS[frame]
    xs = tuple(arm_length_m * math.cos(math.radians(a)) for a, _ in motors)
    ys = tuple(arm_length_m * math.sin(math.radians(a)) for a, _ in motors)
    return xs, ys, tuple(float(d) for _, d in motors)


def esc_omega_cmd(pwm_us, pwm_min_us, inv_range, cmd_min, inv_live, expo, omega_max):
    """The ESC map above (commanded rotor speed, rad/s). This module's functions are plain:
    Plant.step calls them, plant_jit compiles the same source."""
    c = (pwm_us - pwm_min_us) * inv_range
    c = (c - cmd_min) * inv_live
    if c <= 0.0:
        return 0.0
    if c > 1.0:
        c = 1.0
    return omega_max * math.sqrt((1.0 - expo) * c + expo * c * c)


def rotor_thrust_torque(kt, kq, omega_rad_s):
    """The base rotor model: thrust (N) and drag torque (N.m) of one rotor."""
    return kt * omega_rad_s * omega_rad_s, kq * omega_rad_s * omega_rad_s


def rotor_wrench(t0, t1, t2, t3, q0, q1, q2, q3, geo, o):
    """Body force z (N) and moments x, y, z (N.m) of the four rotors' thrusts ``t`` and drag
    torques ``q``: thrust along -z body, arm moments, spin-direction torques. ``geo[o:o+12]``
    holds the rotors' x (m), y (m) and spin direction, 4 each (rotor_geometry)."""
    fz = -(t0 + t1 + t2 + t3)
    mx = -(geo[o + 4] * t0 + geo[o + 5] * t1 + geo[o + 6] * t2 + geo[o + 7] * t3)
    my = geo[o] * t0 + geo[o + 1] * t1 + geo[o + 2] * t2 + geo[o + 3] * t3
    mz = geo[o + 8] * q0 + geo[o + 9] * q1 + geo[o + 10] * q2 + geo[o + 11] * q3
    return fz, mx, my, mz


class Esc:
    """PWM -> commanded rotor speed for all four motors."""

    def __init__(self, pwm_min_us, pwm_max_us, cmd_min, thrust_expo, omega_max_rad_s):
        self.pwm_min_us = pwm_min_us
        self.inv_range = 1.0 / (pwm_max_us - pwm_min_us)
        self.cmd_min = cmd_min
        self.inv_live = 1.0 / (1.0 - cmd_min)
        self.expo = thrust_expo
        self.omega_max = omega_max_rad_s

    def omega_cmd(self, pwm_us: float) -> float:
        return esc_omega_cmd(pwm_us, self.pwm_min_us, self.inv_range, self.cmd_min, self.inv_live,
                             self.expo, self.omega_max)
