"""BRAKE (ArduCopter/mode_brake.cpp): stop as quickly as possible and hold. Needs GPS.

On entry the horizontal limits are the current ground speed and BRAKE_MODE_DECEL_RATE
(750 cm/s^2; the lean-angle limit, 30 deg = 566 cm/s^2 by default, usually binds first), the
vertical ones 250 cm/s and 750 cm/s^2. Each tick the position controller shapes the velocity
to zero (jerk PSC_JERK_XY) and holds the altitude (climb rate 0). Pilot sticks are ignored.
``set_timeout(fc, s)`` leaves for LOITER (else ALT_HOLD) after s seconds (0 = never), as the
BRAKE timeout of ArduPilot. Not armable.
"""

from __future__ import annotations

from mavlink_defs import modes as M
from quad_sitl.fc.modes.nav_base import NavMode
from quad_sitl.fc.motors import DesiredSpoolState

DECEL_RATE = 750.0       # cm/s^2: BRAKE_MODE_DECEL_RATE
SPEED_Z = 250.0          # cm/s: BRAKE_MODE_SPEED_Z


class Brake(NavMode):
    number = M.BRAKE
    name = M.MODES[M.BRAKE]
    allows_arming = False

    def __init__(self):
        super().__init__()
        self.timeout_s = 0.0
        self.start_s = 0.0

    def init(self, fc, ignore_checks: bool) -> bool:
        px, pz, est = fc.pos_xy, fc.pos_z, fc.est
        speed = max((est.vn * est.vn + est.ve * est.ve) ** 0.5 * 100.0, 1.0)
        px.set_max_speed_accel_xy(speed, DECEL_RATE)
        px.set_correction_speed_accel_xy(speed, DECEL_RATE)
        if not px.is_active_xy():
            px.init_xy_controller_stopping_point()
        pz.set_max_speed_accel_z(-SPEED_Z, SPEED_Z, DECEL_RATE)
        if not pz.is_active_z():
            pz.init_z_controller()
        self.capture_yaw(fc)
        self.timeout_s = 0.0
        return True

    def set_timeout(self, fc, seconds: float) -> None:
        self.timeout_s = max(float(seconds), 0.0)
        self.start_s = fc.time_s

    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            fc.pos_z.relax_z_controller(0.0)
            return
        px, pz = fc.pos_xy, fc.pos_z
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        if fc.land_complete_maybe:
            px.soften_for_landing_xy()
        px.vel_step(0.0, 0.0, 0.0, 0.0, True, fc.time_s)
        fc.attitude.input_euler_angle_roll_pitch_euler_rate_yaw(px.roll, px.pitch, 0.0)
        pz.set_pos_target_z_from_climb_rate_cm(0.0)
        pz.update_z_controller()
        if self.timeout_s > 0.0 and fc.time_s - self.start_s >= self.timeout_s:
            if not fc.set_mode(M.LOITER, reason="brake_timeout")[0]:
                fc.set_mode(M.ALT_HOLD, reason="brake_timeout")
