"""ArduCopter's land detector (ArduCopter/land_detector.cpp), run every 400 Hz tick.

Landed when, for LAND_DETECTOR_TRIGGER_SEC (1 s; 0.5 s when the motors are not in
THROTTLE_UNLIMITED, i.e. a ground test), all of these hold:
  - motors at the lower limit: throttle lower limit with the mixer favouring attitude
    (throttle-mix at minimum), or spooled down to GROUND_IDLE
  - no large lean request (> 15 deg) and no large attitude error (> 30 deg)
  - not accelerating: |1 Hz low-passed earth-frame acceleration| <= 1 m/s^2
  - vertical speed below 1 m/s
``land_complete_maybe`` is raised after 0.2 s of the same. Disarmed means landed.
While landed, a throttle output above half the hover throttle in THROTTLE_UNLIMITED
clears the flag (unless a mode's takeoff logic is handling it).

The land detector deliberately ignores baro altitude, EKF altitude, gyros and the pilot
throttle (ArduPilot's reasons: ground effect, impacts, uneven ground, slow descents).

Events: LAND_COMPLETE (18), NOT_LANDED (28), LAND_COMPLETE_MAYBE (17) are appended to
``events`` for the flight controller to forward.
"""

from __future__ import annotations

import math

import numpy as np

from mavlink_defs.log_formats import LogEvent
from quad_sitl.fc.control_math import lowpass_alpha
from quad_sitl.fc.motors import SpoolState
from quad_sitl.jit import helper

TRIGGER_S = 1.0              # LAND_DETECTOR_TRIGGER_SEC
MAYBE_TRIGGER_S = 0.2        # LAND_DETECTOR_MAYBE_TRIGGER_SEC
ACCEL_LPF_HZ = 1.0           # LAND_DETECTOR_ACCEL_LPF_CUTOFF
ACCEL_MAX = 1.0              # LAND_DETECTOR_ACCEL_MAX (m/s^2)
VEL_Z_MAX = 1.0              # LAND_DETECTOR_VEL_Z_MAX (m/s)
LARGE_ANGLE_REQUEST_DEG = 15.0   # LAND_CHECK_LARGE_ANGLE_CD
LARGE_ANGLE_ERROR_DEG = 30.0     # LAND_CHECK_ANGLE_ERROR_DEG
GRAVITY = 9.80665
_THROTTLE_UNLIMITED, _GROUND_IDLE = SpoolState.THROTTLE_UNLIMITED, SpoolState.GROUND_IDLE


@helper
def accel_filter_step(f, a, q0, q1, q2, q3, ax, ay, az):
    """Rotate the body specific force to NED, add gravity, low-pass into ``f`` (in place);
    returns the filtered length. Compiled into the estimator's step (estimator_kernel), which
    runs it on the new attitude in the same call."""
    q11, q22, q33 = q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03, q12, q13, q23 = q0 * q1, q0 * q2, q0 * q3, q1 * q2, q1 * q3, q2 * q3
    en = (1 - 2 * (q22 + q33)) * ax + 2 * (q12 - q03) * ay + 2 * (q13 + q02) * az
    ee = 2 * (q12 + q03) * ax + (1 - 2 * (q11 + q33)) * ay + 2 * (q23 - q01) * az
    ed = 2 * (q13 - q02) * ax + 2 * (q23 + q01) * ay + (1 - 2 * (q11 + q22)) * az
    fn = f[0] + a * (en - f[0])
    fe = f[1] + a * (ee - f[1])
    fd = f[2] + a * (ed + GRAVITY - f[2])
    f[0] = fn
    f[1] = fe
    f[2] = fd
    return math.sqrt(fn * fn + fe * fe + fd * fd)


class LandDetector:
    def __init__(self, dt: float):
        self.dt = dt                 # (the property also sets the dt-derived constants)
        self.land_complete = True
        self.land_complete_maybe = True
        self.count = 0               # ticks with all landed criteria met
        # 1 Hz LPF of the earth-frame accel, gravity removed (m/s^2; also the crash check's):
        # kernel state, filtered in the estimator's step (Estimator.update(..., lpf=...))
        self.accel_filt = np.zeros(3)
        self.events: list[int] = []
        # last evaluation, for logs and tests
        self.motor_at_lower_limit = False
        self.accel_stationary = True
        self.descent_rate_low = True

    @property
    def dt(self) -> float:
        return self._dt

    @dt.setter
    def dt(self, dt: float) -> None:
        self._dt = dt
        self.accel_alpha = lowpass_alpha(dt, ACCEL_LPF_HZ)
        # the triggers in ticks (count < trigger_s / dt), per tick in update()
        self._trigger_ticks = TRIGGER_S / dt
        self._trigger_ticks_idle = TRIGGER_S * 0.5 / dt
        self._maybe_ticks = MAYBE_TRIGGER_S / dt

    @property
    def accel_filt_length(self) -> float:
        fn, fe, fd = self.accel_filt.tolist()
        return math.sqrt(fn * fn + fe * fe + fd * fd)

    def set_land_complete(self, b: bool) -> bool:
        """Set the flag; returns True when it changed (an event was queued)."""
        if self.land_complete == b:
            return False
        self.count = 0
        self.land_complete = b
        self.events.append(int(LogEvent.LAND_COMPLETE if b else LogEvent.NOT_LANDED))
        return True

    def _set_maybe(self, b: bool) -> None:
        if self.land_complete_maybe == b:
            return
        if b:
            self.events.append(int(LogEvent.LAND_COMPLETE_MAYBE))
        self.land_complete_maybe = b

    def update(self, fc, lean_request_deg: float, angle_error_deg: float, accel_len: float | None = None) -> bool:
        """One tick of the flight controller ``fc`` (its motors, estimator, mode's takeoff and
        attitude controller's throttle mix, each asked only in the branch that needs it).
        Returns True when land_complete changed this tick. ``accel_len``: this tick's
        ``accel_filt_length`` if the caller has it."""
        motors = fc.motors
        changed = False
        spool = motors.spool_state
        if not motors.armed:
            changed = self.set_land_complete(True)
        elif self.land_complete:
            hover = motors.get_throttle_hover()
            if (motors.get_throttle_out() > max(0.0, hover * 0.5) and spool == _THROTTLE_UNLIMITED
                    and not fc.mode.is_taking_off(fc)):
                changed = self.set_land_complete(False)
        else:
            self.motor_at_lower_limit = lower = ((motors.limit_throttle_lower and fc.attitude.is_throttle_mix_min())
                                                 or spool == _GROUND_IDLE)
            self.accel_stationary = still = \
                (self.accel_filt_length if accel_len is None else accel_len) <= ACCEL_MAX
            c = fc.est.climb_m_s
            self.descent_rate_low = slow = -VEL_Z_MAX < c < VEL_Z_MAX        # abs(c) < VEL_Z_MAX
            if (lower and lean_request_deg <= LARGE_ANGLE_REQUEST_DEG
                    and angle_error_deg <= LARGE_ANGLE_ERROR_DEG and still and slow):
                trigger = self._trigger_ticks if spool == _THROTTLE_UNLIMITED else self._trigger_ticks_idle
                if self.count < trigger:
                    self.count += 1
                else:
                    changed = self.set_land_complete(True)
            elif self.count:
                self.count = 0
            else:               # flying: nothing counted, land_complete_maybe already False
                if self.land_complete_maybe:
                    self._set_maybe(False)
                return False
        maybe = self.land_complete or self.count >= self._maybe_ticks
        if maybe != self.land_complete_maybe:
            self._set_maybe(maybe)
        return changed
