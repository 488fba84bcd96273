"""RTL (ArduCopter/mode_rtl.cpp): return to home and land. Needs GPS and a home.

  STARTING      path from the stopping point: return altitude = max(RTL_ALT (min 30 cm; 0 =
                current), current + RTL_CLIMB_MIN), limited near home by the cone
                RTL_CONE_SLOPE (not below current + 2.5 m), never below the current altitude
  INITIAL_CLIMB vertical WPNav leg to the return altitude (a "fast" waypoint), yaw held
  RETURN_HOME   WPNav leg to home at RTL_SPEED (0 = WPNAV_SPEED); reached inside WPNAV_RADIUS.
                Yaw: WP_YAW_BEHAVIOR 1 faces home, 0 and 2 hold
  LOITER_AT_HOME hold over home for RTL_LOIT_TIME ms
  FINAL_DESCENT RTL_ALT_FINAL > 0: descend to it over home and hold there
  LAND          (RTL_ALT_FINAL = 0) position held over home (velocity shaped to zero, target
                softened once the land detector says "maybe"); vertical as LAND
                (Mode::land_run_vertical_control, height above home): LAND_SPEED_HIGH /
                WPNAV_SPEED_DN above LAND_ALT_LOW, LAND_SPEED below; disarms on landing
Not armable. On the ground (landed) the mode idles. Pilot repositioning while landing
(LAND_REPOSITION) and the throttle land-cancel are not emulated in RTL.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from quad_sitl.fc.modes.nav_base import NavMode
from quad_sitl.fc.motors import DesiredSpoolState, SpoolState

RTL_ALT_MIN = 30.0            # cm
ABS_MIN_CLIMB = 250.0         # cm: RTL_ABS_MIN_CLIMB
MIN_CONE_SLOPE = 0.5          # RTL_MIN_CONE_SLOPE
STARTING, INITIAL_CLIMB, RETURN_HOME, LOITER_AT_HOME, FINAL_DESCENT, LAND = (
    "starting", "initial_climb", "return_home", "loiter_at_home", "final_descent", "land")


class RTL(NavMode):
    number = M.RTL
    name = M.MODES[M.RTL]
    allows_arming = False

    def __init__(self):
        super().__init__()
        self.state = STARTING
        self.state_complete = True
        self.return_target = (0.0, 0.0, 0.0)     # NEU cm, estimator-origin frame
        self.loiter_start_s = 0.0
        self.is_landing = False                  # instance flag: True in LAND (controller reads it)
        self.descent_cms = 0.0

    def _speed(self, fc):
        s = float(fc.params.get("RTL_SPEED"))
        return s if s > 0.0 else None

    def init(self, fc, ignore_checks: bool) -> bool:
        if not ignore_checks and fc.home is None:
            return False
        fc.wpnav.wp_and_spline_init(self._speed(fc))
        self.state, self.state_complete = STARTING, True
        self.is_landing = False
        self.capture_yaw(fc)
        return True

    def exit(self, fc) -> None:
        super().exit(fc)
        self.is_landing = False

    def set_speed(self, fc, speed_m_s: float) -> None:
        fc.wpnav.set_speed_xy(float(speed_m_s) * 100.0)

    # --- path --------------------------------------------------------------------------------------
    def _build_path(self, fc) -> None:
        p, wp = fc.params, fc.wpnav
        home_n, home_e, home_u = self.home_neu_cm(fc)
        origin = wp.stopping_point()
        curr_alt = origin[2] - home_u                   # above home
        rtl_alt = float(p.get("RTL_ALT"))
        target = max(rtl_alt, RTL_ALT_MIN) if rtl_alt > 0.0 else curr_alt
        target = max(target, curr_alt + max(float(p.get("RTL_CLIMB_MIN")), 0.0))
        dist = math.hypot(origin[0] - home_n, origin[1] - home_e)
        slope = float(p.get("RTL_CONE_SLOPE"))
        if slope >= MIN_CONE_SLOPE:
            target = max(curr_alt, min(target, max(dist * slope, curr_alt + ABS_MIN_CLIMB)))
        target = max(target, curr_alt)
        self.return_target = (home_n, home_e, home_u + target)
        self.climb_target = (origin[0], origin[1], home_u + target)

    def _advance(self, fc) -> None:
        wp, p = fc.wpnav, fc.params
        st = self.state
        if st == STARTING:
            self._build_path(fc)
            wp.set_wp_destination_neu_cm(*self.climb_target, fast=True)
            self.state = INITIAL_CLIMB
        elif st == INITIAL_CLIMB:
            wp.set_wp_destination_neu_cm(*self.return_target)
            self.state = RETURN_HOME
        elif st == RETURN_HOME:
            self.loiter_start_s = fc.time_s
            self.state = LOITER_AT_HOME
        elif st == LOITER_AT_HOME:
            final = float(p.get("RTL_ALT_FINAL"))
            if final > 0.0 and not fc.failsafe_radio:
                n, e, _ = self.return_target
                wp.set_wp_destination_neu_cm(n, e, self.home_neu_cm(fc)[2] + final)
                self.state = FINAL_DESCENT
            else:
                self.start_land(fc)
        self.state_complete = False

    def start_land(self, fc) -> None:
        """Into the LAND stage: controllers running at WPNav limits, yaw held, landing flag."""
        wp, px, pz = fc.wpnav, fc.pos_xy, fc.pos_z
        px.set_max_speed_accel_xy(wp.speed_xy, wp.accel_xy)
        px.set_correction_speed_accel_xy(wp.speed_xy, wp.accel_xy)
        if not px.is_active_xy():
            px.init_xy_controller()
        if not pz.is_active_z():
            pz.init_z_controller()
        self.capture_yaw(fc)
        self.state = LAND
        self.is_landing = True

    # --- the tick ----------------------------------------------------------------------------------
    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        if self.state_complete and self.state not in (FINAL_DESCENT, LAND):
            self._advance(fc)
        if self.state == LAND:
            self._land_run(fc)
            return
        if not self.fly_wpnav(fc, self.state == RETURN_HOME):
            return
        if self.state in (INITIAL_CLIMB, RETURN_HOME):
            self.state_complete = fc.wpnav.reached_wp_destination()
        elif self.state == LOITER_AT_HOME:
            loit_s = max(float(fc.params.get("RTL_LOIT_TIME")), 0.0) * 0.001
            self.state_complete = fc.time_s - self.loiter_start_s >= loit_s

    def fly_wpnav(self, fc, auto_yaw: bool) -> bool:
        """One tick along the WPNav leg (idle on the ground); False when on the ground. Yaw:
        WP_YAW_BEHAVIOR's (``auto_yaw``) or held."""
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            return False
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        fc.wpnav.update_wpnav()
        fc.pos_xy.update_xy_controller(fc.time_s)
        self.attitude_from_pos(fc, self.auto_yaw(fc, rtl=True) if auto_yaw else self.yaw_hold)
        fc.pos_z.update_z_controller()
        return True

    def _land_run(self, fc) -> None:
        m = fc.motors
        self.state_complete = fc.land_complete
        if fc.land_complete and m.spool_state == SpoolState.GROUND_IDLE:
            fc.disarm(force=True, reason="landed")
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            return
        self.land_hold_position(fc, self.yaw_hold)
        # vertical: Mode::land_run_vertical_control on the height above home
        self.descent_cms = fc.modes[M.LAND].land_run_vertical_control(fc, False, self.alt_above_home_cm(fc))
