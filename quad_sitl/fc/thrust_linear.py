"""Thrust linearisation and battery-voltage compensation (ArduPilot
libraries/AP_Motors/AP_Motors_Thrust_Linearization.cpp).

The flight controller assumes each motor's thrust, as a fraction of the full-battery maximum,
follows ``T = (1 - a) u + a u^2`` with ``u = throttle * V/Vmax`` and ``a = MOT_THST_EXPO``,
where the throttle spans MOT_SPIN_MIN..MOT_SPIN_MAX of the output range:

  actuator = spin_min + (spin_max - spin_min) * throttle,   PWM = PWM_MIN + actuator * range
  throttle = ((a - 1) + sqrt((1 - a)^2 + 4 a lift_max thrust)) / (2 a) / (V/Vmax)
  lift_max = (V/Vmax)(1 - a) + a (V/Vmax)^2   (the thrust available at full throttle)

V/Vmax is the battery voltage, clamped to [MOT_BAT_VOLT_MIN (>= 0.6 MAX), MOT_BAT_VOLT_MAX],
divided by MOT_BAT_VOLT_MAX and low-pass filtered at 0.5 Hz. Compensation is off
(ratio 1, lift_max 1) when MOT_BAT_VOLT_MAX <= 0, MIN >= MAX or the voltage is below
a quarter of MIN.

MotorsMatrix.output runs the same arithmetic compiled (quad_sitl.fc.motors_kernel) and mirrors
``lift_max`` and ``batt_voltage_filt`` here after every tick; these methods serve the other
callers (and tests/test_motors_kernel.py checks the two agree bit for bit).
"""

from __future__ import annotations

import math

from quad_sitl.fc.control_math import lowpass_alpha

BATT_VOLT_FILT_HZ = 0.5
_sqrt = math.sqrt


class ThrustLinearization:
    def __init__(self, expo=0.65, spin_min=0.15, spin_max=0.95, batt_voltage_max=0.0,
                 batt_voltage_min=0.0):
        self.expo = expo
        self.spin_min = spin_min
        self.spin_max = spin_max
        self.batt_voltage_max = batt_voltage_max
        self.batt_voltage_min = batt_voltage_min
        self.lift_max = 1.0
        self.batt_voltage_filt = 1.0       # filtered V / MOT_BAT_VOLT_MAX (MOTB.BatVolt)
        self._filt_dt = -1.0
        self._filt_alpha = 1.0

    def configure(self, expo, spin_min, spin_max, batt_voltage_max, batt_voltage_min) -> None:
        self.expo = max(-1.0, min(1.0, expo))
        self.spin_min, self.spin_max = spin_min, spin_max
        self.batt_voltage_max, self.batt_voltage_min = batt_voltage_max, batt_voltage_min

    # --- voltage compensation ------------------------------------------------------------
    def update_lift_max_from_batt_voltage(self, voltage_v: float, dt: float) -> None:
        vmax = self.batt_voltage_max
        vmin = self.batt_voltage_min
        if vmax <= 0.0 or vmin >= vmax or voltage_v < 0.25 * vmin:
            self.batt_voltage_filt = 1.0
            self.lift_max = 1.0
            return
        vmin = max(vmin, 0.6 * vmax)
        v = vmin if voltage_v < vmin else vmax if voltage_v > vmax else voltage_v
        if dt != self._filt_dt:
            self._filt_dt = dt
            self._filt_alpha = lowpass_alpha(dt, BATT_VOLT_FILT_HZ)
        f = self.batt_voltage_filt
        f += self._filt_alpha * (v / vmax - f)
        self.batt_voltage_filt = f
        a = self.expo
        self.lift_max = f * (1.0 - a) + a * f * f

    def reset_battery_filter(self, voltage_v: float | None = None) -> None:
        """Start the 0.5 Hz filter at ``voltage_v`` (e.g. at boot) instead of full battery."""
        vmax = self.batt_voltage_max
        if voltage_v is None or vmax <= 0.0 or self.batt_voltage_min >= vmax:
            self.batt_voltage_filt = 1.0
            self.lift_max = 1.0
            return
        vmin = max(self.batt_voltage_min, 0.6 * vmax)
        f = min(max(voltage_v, vmin), vmax) / vmax
        self.batt_voltage_filt = f
        self.lift_max = f * (1.0 - self.expo) + self.expo * f * f

    def get_compensation_gain(self) -> float:
        """1/lift_max: scales the mixer inputs so attitude gains hold as the battery sags."""
        return 1.0 / self.lift_max if self.lift_max > 0.0 else 1.0

    # --- thrust <-> throttle <-> actuator ----------------------------------------------------
    def apply_thrust_curve_and_volt_scaling(self, thrust: float) -> float:
        f = self.batt_voltage_filt
        scale = 1.0 / f if f > 0.0 else 1.0
        a = self.expo
        if a == 0.0:
            return self.lift_max * thrust * scale
        r = (1.0 - a) * (1.0 - a) + 4.0 * a * self.lift_max * thrust
        t = ((a - 1.0) + (math.sqrt(r) if r > 0.0 else 0.0)) / (2.0 * a) * scale
        return 0.0 if t < 0.0 else 1.0 if t > 1.0 else t

    def remove_thrust_curve_and_volt_scaling(self, throttle: float) -> float:
        f = self.batt_voltage_filt
        scale = 1.0 / f if f > 0.0 else 1.0
        a = self.expo
        if a == 0.0:
            return throttle / (self.lift_max * scale)
        u = (throttle / scale) * 2.0 * a - (a - 1.0)
        t = (u * u - (1.0 - a) * (1.0 - a)) / (4.0 * a * self.lift_max)
        return 0.0 if t < 0.0 else 1.0 if t > 1.0 else t

    def thrust_to_actuator_list(self, thrusts) -> list:
        """``[thrust_to_actuator(t) for t in thrusts]`` with the per-call constants hoisted out
        of the loop (same arithmetic, same order): the mixer calls it every 400 Hz tick."""
        f = self.batt_voltage_filt
        scale = 1.0 / f if f > 0.0 else 1.0
        a, lift = self.expo, self.lift_max
        smin = self.spin_min
        span = self.spin_max - self.spin_min
        out = []
        if a == 0.0:
            for t in thrusts:
                t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
                out.append(smin + span * (lift * t * scale))
            return out
        c, k, am1, a2 = (1.0 - a) * (1.0 - a), 4.0 * a * lift, a - 1.0, 2.0 * a
        for t in thrusts:
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
            r = c + k * t
            u = (am1 + (_sqrt(r) if r > 0.0 else 0.0)) / a2 * scale
            out.append(smin + span * (0.0 if u < 0.0 else 1.0 if u > 1.0 else u))
        return out

    def thrust_to_actuator(self, thrust: float) -> float:
        thrust = 0.0 if thrust < 0.0 else 1.0 if thrust > 1.0 else thrust
        return self.spin_min + (self.spin_max - self.spin_min) * self.apply_thrust_curve_and_volt_scaling(thrust)

    def actuator_to_thrust(self, actuator: float) -> float:
        t = self.remove_thrust_curve_and_volt_scaling(
            (actuator - self.spin_min) / (self.spin_max - self.spin_min))
        return 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
