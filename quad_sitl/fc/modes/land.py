"""LAND (ArduCopter/mode_land.cpp; Mode::land_run_horizontal_control / land_run_vertical_control).

Descent rate: above LAND_ALT_LOW the sqrt controller aims at LAND_ALT_LOW, capped by
LAND_SPEED_HIGH (or WPNAV_SPEED_DN when 0); below it, LAND_SPEED. Once the land detector
says "maybe" (or below LAND_ALT_LOW) the position controller may push the throttle to the
lower limit so the land detector can confirm. Landed + ground idle -> disarm.
Horizontal: with a position estimate at entry (ArduPilot's control_position) the XY
position controller holds the position (WPNAV_SPEED / WPNAV_ACCEL limits, target softened
once "maybe" landed); with LAND_REPOSITION the roll/pitch sticks ask for a velocity up to
WPNAV_ACCEL / 2 cm/s (body frame turned to NE, then the square stick range mapped onto a circle).
Without a position estimate (or once it is lost) the sticks set lean angles with
LAND_REPOSITION, else the vehicle levels. Yaw stick always. High throttle leaves for
ALT_HOLD if PILOT_THR_BHV bit 2 is set. ``land_pause`` (set by failsafes) holds altitude
for 4 s first.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from mavlink_defs.params import group
from quad_sitl.fc.control_math import sqrt_controller
from quad_sitl.fc.modes.base import Mode
from quad_sitl.fc.motors import DesiredSpoolState, SpoolState
from quad_sitl.fc.wpnav import SPEED_MIN

LAND_WITH_DELAY_S = 4.0        # LAND_WITH_DELAY_MS
LAND_CANCEL_TRIGGER_THR = 700  # throttle control_in that cancels a landing
THR_BEHAVE_HIGH_THROTTLE_CANCELS_LAND = 2


class Land(Mode):
    number = M.LAND
    name = M.MODES[M.LAND]
    allows_arming = False
    is_landing = True
    RUN_PARAMS = group("PILOT_THR_BHV", "LAND_REPOSITION", "LAND_ALT_LOW", "LAND_SPEED", "WPNAV_ACCEL")

    def __init__(self):
        super().__init__()
        self.land_pause = False
        self.start_s = 0.0
        self.descent_cms = 0.0
        self.control_position = False    # horizontal position held (GPS at entry)

    def set_land_pause(self, b: bool) -> None:
        self.land_pause = b

    def init(self, fc, ignore_checks: bool) -> bool:
        p, pz = fc.params, fc.pos_z
        if not pz.is_active_z():
            pz.init_z_controller()
        pz.set_max_speed_accel_z(-float(p.get("WPNAV_SPEED_DN")), float(p.get("WPNAV_SPEED_UP")),
                                 float(p.get("WPNAV_ACCEL_Z")))
        self.start_s = fc.time_s
        self.land_pause = False
        fc.attitude.rate_y_tc = float(p.get("PILOT_Y_RATE_TC"))
        self.control_position = fc.est.gps_ok
        if self.control_position:
            px = fc.pos_xy
            speed = max(float(p.get("WPNAV_SPEED")), SPEED_MIN)
            accel = float(p.get("WPNAV_ACCEL"))
            px.set_max_speed_accel_xy(speed, accel)
            px.set_correction_speed_accel_xy(speed, accel)
            if not px.is_active_xy():
                px.init_xy_controller()
        return True

    def load_run_params(self) -> None:
        p = self.params
        self.p_thr_bhv = int(p.get("PILOT_THR_BHV"))
        self.p_reposition = int(p.get("LAND_REPOSITION"))
        self.p_alt_low = float(p.get("LAND_ALT_LOW"))
        self.p_speed_high = float(p.get("LAND_SPEED_HIGH"))
        self.p_speed = float(p.get("LAND_SPEED"))
        self.p_repo_speed = float(p.get("WPNAV_ACCEL")) * 0.5   # cm/s at full stick (GPS)

    def run(self, fc) -> None:
        att, rc, m = fc.attitude, fc.rc, fc.motors
        if self.control_position and not fc.est.gps_ok:
            self.control_position = False        # position lost: level, as without GPS
        roll = pitch = vn = ve = 0.0
        if not rc.failsafe:
            if (self.p_thr_bhv & THR_BEHAVE_HIGH_THROTTLE_CANCELS_LAND
                    and rc.throttle_in > LAND_CANCEL_TRIGGER_THR):
                fc.set_mode(M.ALT_HOLD, reason="throttle_land_escape")
                return
            if self.p_reposition:
                if self.control_position:
                    vn, ve = self.pilot_velocity_ne(fc, self.p_repo_speed)
                else:
                    roll, pitch = rc.pilot_lean_angles(att)
        yaw_rate = rc.get_pilot_desired_yaw_rate()
        if fc.land_complete and m.spool_state == SpoolState.GROUND_IDLE:
            fc.disarm(force=True, reason="landed")
        if self.is_disarmed_or_landed(fc):
            self.make_safe_ground_handling(fc)
            if self.control_position:
                fc.pos_xy.relax_velocity_controller_xy()
            return
        m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        if self.land_pause and fc.time_s - self.start_s >= LAND_WITH_DELAY_S:
            self.land_pause = False
        if self.control_position:                # land_run_horizontal_control
            px = fc.pos_xy
            if fc.land_complete_maybe:
                px.soften_for_landing_xy()
            px.vel_step(vn, ve, 0.0, 0.0, True, fc.time_s)
            roll, pitch = px.roll, px.pitch
        self.land_run_vertical_control(fc, self.land_pause)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(roll, pitch, yaw_rate)

    @staticmethod
    def pilot_velocity_ne(fc, vel_max: float):
        """Mode::get_pilot_desired_velocity: roll/pitch sticks -> NE velocity (cm/s). As
        ArduCopter, the body-frame stick vector is turned to NE first, then the square stick
        range is mapped onto a circle of radius vel_max."""
        rc = fc.rc
        fwd, right = -rc.pitch, rc.roll           # pitch stick back (positive) = backwards
        if fwd == 0.0 and right == 0.0:
            return 0.0, 0.0
        cy, sy = math.cos(fc.est.yaw), math.sin(fc.est.yaw)
        vn, ve = fwd * cy - right * sy, fwd * sy + right * cy
        k = vel_max * max(abs(vn), abs(ve)) / math.hypot(vn, ve)
        return vn * k, ve * k

    def land_run_vertical_control(self, fc, pause: bool, alt_cm: float | None = None) -> float:
        """Mode::land_run_vertical_control (LAND, RTL's and AUTO's final descent): the descent
        rate (cm/s, returned) from the height ``alt_cm`` above the ground (no rangefinder or
        terrain: the height above home; default the estimator's height above its origin)."""
        pz = fc.pos_z
        rate, ignore_limit = 0.0, False
        if not pause:
            alt_low = max(self.p_alt_low, 100.0)
            if alt_cm is None:
                alt_cm = fc.est.alt_m * 100.0
            ignore_limit = alt_low > alt_cm or fc.land_complete_maybe
            high = self.p_speed_high
            v_max = -high if high > 0.0 else pz.speed_down
            land_speed = abs(self.p_speed)
            v_max = min(v_max, -land_speed)   # never slower than LAND_SPEED up high
            rate = sqrt_controller(alt_low - alt_cm, pz.kp_pos, pz.max_accel_z_cmss, fc.dt)
            rate = min(max(rate, v_max), -land_speed)
        self.descent_cms = rate
        pz.climb_rate_step(rate, ignore_limit)     # land_at_climb_rate_cm, update_z_controller
        return rate
