"""AUTO (ArduCopter/mode_auto.cpp): fly the stored mission (fc.mission, quad_sitl/fc/mission.py).

Entry: refused while armed without a mission ("Mode change to AUTO failed: init failed"); armed
on the ground with a first command that is not a TAKEOFF it is accepted and waits on the
ground, as 4.5.7 SITL (later ArduCopters refuse it).
Not armable ("Arm: AUTO mode not armable"); arm in GUIDED/LOITER/STABILIZE, then AUTO, and
raise the throttle or send MISSION_START (auto-armed) so the takeoff starts. The mission
starts (MIS_RESTART 1) or resumes (0) once a position estimate exists.

Sub-modes (the running navigation command):
  TAKEOFF  NAV_TAKEOFF: Mode::auto_takeoff_run to the altitude (above home), position held
  WP       NAV_WAYPOINT / NAV_SPLINE_WAYPOINT (flown as a straight WPNav leg), NAV_LOITER_TIME /
           NAV_LOITER_UNLIM / DO_LAND_START's location: a WPNav leg, then hold; reached inside
           WPNAV_RADIUS (param2, the acceptance radius, is not used by Copter 4.5), then the
           delay / loiter time (param1 s) runs; "Reached command #N" when done
  CIRCLE   NAV_LOITER_TURNS: fly to the edge, then param1 turns of radius param3 m (negative
           = counter-clockwise) at |CIRCLE_RATE|, limited to WPNAV_SPEED (a simpler circle than the
           CIRCLE mode's AC_Circle: no angular acceleration ramp)
  LAND     NAV_LAND: fly to the location (if given) at the current altitude, then descend as
           LAND; on touchdown disarm (the mission stays at the LAND item)
  RTL      NAV_RETURN_TO_LAUNCH: the RTL mode's state machine; done once landed
  LOITER   after the last item (not landed): hold at the stopping point
Do commands: DO_CHANGE_SPEED (param2 m/s), DO_SET_ROI (face the location; 0,0 = no ROI; 4.5.7
refuses DO_SET_ROI_LOCATION / DO_SET_ROI_NONE in missions), CONDITION_YAW (param1 deg, param2 deg/s, param3 -1 ccw / 1 cw,
param4 1 relative), CONDITION_DELAY (param1 s), DO_DIGICAM_CONTROL (param5 = 1 shoots),
DO_SET_CAM_TRIGG_DIST (param1 m, param3 = 1 also shoots now), DO_LAND_START (a marker).
Yaw: the ROI, else a CONDITION_YAW target (until the next waypoint), else WP_YAW_BEHAVIOR.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.fc.control_math import wrap_pi
from quad_sitl.fc.mission import AMSL_FRAMES, COMPLETE, RUNNING
from quad_sitl.fc.modes.nav_base import NavMode
from quad_sitl.fc.motors import DesiredSpoolState, SpoolState

C = mavlink2
SEV_INFO = C.MAV_SEVERITY_INFO
TAKEOFF, WP, CIRCLE, LAND, RTL, LOITER = "takeoff", "wp", "circle", "land", "rtl", "loiter"
YAW_REACHED_RAD = math.radians(2.0)     # ModeAuto::verify_yaw: within 2 deg
LOITER_CMDS = (C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LOITER_UNLIM)
WP_CMDS = (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_SPLINE_WAYPOINT)


class Auto(NavMode):
    number = M.AUTO
    name = M.MODES[M.AUTO]
    allows_arming = False

    def __init__(self):
        super().__init__()
        self.fc = None
        self.sub = LOITER
        self.waiting_to_start = True
        self.is_landing = False          # instance flag: True while landing (controller reads it)
        self.hold_s = 0.0                # s: param1 delay / loiter time of the current item
        self.reached_s = None            # sim time the destination was reached
        self.takeoff_done = False
        self.roi_neu = None              # (n, e, u) cm
        self.yaw_fixed = None            # rad, CONDITION_YAW target
        self.yaw_now = None              # rad, the slewed CONDITION_YAW target
        self.yaw_rate = 0.0              # rad/s; 0 = ATC_SLEW_YAW
        self.cond_yaw = 0.0              # rad, the running CONDITION_YAW's target
        self.delay_end_s = 0.0
        self.circle = None               # (centre n, e, u, radius cm, dir, total rad)
        self.circle_angle = self.circle_start = 0.0
        self._was_armed = False
        self._land_descending = False

    # --- entry and exit ------------------------------------------------------------------------
    def init(self, fc, ignore_checks: bool) -> bool:
        ms = fc.mission
        if not ms.present and not ignore_checks:
            return False
        self.fc = fc
        self.sub, self.waiting_to_start = LOITER, True
        self.is_landing = False
        self.roi_neu = self.yaw_fixed = None
        self._was_armed = fc.armed
        fc.wpnav.wp_and_spline_init()
        self.capture_yaw(fc)
        return True

    def exit(self, fc) -> None:
        super().exit(fc)
        if fc.mission.state == RUNNING:
            fc.mission.stop()
        if self.sub == RTL:
            fc.modes[M.RTL].exit(fc)
        self.is_landing = False

    def is_taking_off(self, fc) -> bool:
        return self.sub == TAKEOFF and not self.takeoff_done

    def mission_start(self, fc):
        """MAV_CMD_MISSION_START: AUTO, auto-armed, the mission started unless it runs."""
        ok, why = fc.set_mode(M.AUTO, reason="gcs")
        if not ok:
            return False, why
        fc.auto_armed = fc.armed
        if fc.mission.state != RUNNING and not self.waiting_to_start:
            fc.mission.start_or_resume(int(fc.params.get("MIS_RESTART")) == 1)
        return True, ""

    def set_speed(self, fc, speed_m_s: float) -> None:
        fc.wpnav.set_speed_xy(float(speed_m_s) * 100.0)

    # --- the tick ---------------------------------------------------------------------------------
    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        ms = fc.mission
        if self._was_armed and not fc.armed:
            ms.reset()                            # as AP_Arming_Copter::disarm
        self._was_armed = fc.armed
        if self.waiting_to_start:
            if fc.est.gps_ok:                     # an origin: start or resume the mission
                ms.start_or_resume(int(fc.params.get("MIS_RESTART")) == 1)
                self.waiting_to_start = False
        else:
            ms.update(self, fc.time_us)
        if fc.mode is not self:
            return                                # the mission ended in a mode change
        sub = self.sub
        if sub == TAKEOFF:
            if self.auto_takeoff_run(fc, self._yaw(fc)):
                self.takeoff_done = True
        elif sub == RTL:
            fc.modes[M.RTL].run(fc)
        elif sub == LAND:
            self._land_run(fc)
        elif sub == CIRCLE:
            self._circle_run(fc)
        else:
            self._wp_run(fc)

    def _wp_run(self, fc) -> None:
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            fc.wpnav.wp_and_spline_init()
            return
        px, pz = fc.pos_xy, fc.pos_z
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        fc.wpnav.update_wpnav()
        px.update_xy_controller(fc.time_s)
        self.attitude_from_pos(fc, self._yaw(fc))
        pz.update_z_controller()

    def _circle_run(self, fc) -> None:
        if self.circle is None or self.circle_angle == 0.0 and not fc.wpnav.reached_wp_destination():
            self._wp_run(fc)                      # still flying to the edge
            return
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            return
        n, e, u, r, direction, _ = self.circle
        rate = min(math.radians(abs(float(fc.params.get("CIRCLE_RATE")))), fc.wpnav.speed_xy_cms / r) if r > 0.0 else 0.0
        self.circle_angle += rate * fc.dt
        a = self.circle_start + direction * self.circle_angle
        px, pz = fc.pos_xy, fc.pos_z
        v = rate * r * direction
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        px.set_pos_vel_accel_xy(n + r * math.cos(a), e + r * math.sin(a), -v * math.sin(a), v * math.cos(a),
                                -rate * rate * r * math.cos(a), -rate * rate * r * math.sin(a))
        pz.pos_target, pz.vel_desired, pz.accel_desired = u, 0.0, 0.0
        px.update_xy_controller(fc.time_s)
        self.attitude_from_pos(fc, self._yaw(fc) if self.roi_neu or self.yaw_fixed is not None
                               else wrap_pi(a + math.pi))   # face the centre, as AC_Circle
        pz.update_z_controller()

    def _land_run(self, fc) -> None:
        if not self._land_descending:
            self._wp_run(fc)
            if fc.wpnav.reached_wp_destination():
                self._land_descending = True
                self.is_landing = True
                self.capture_yaw(fc)
            return
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            return
        self.land_hold_position(fc, self._yaw(fc))
        fc.modes[M.LAND].land_run_vertical_control(fc, False)

    def nav_controller_info(self, fc):
        """NAV_CONTROLLER_OUTPUT's target_bearing (deg), wp_dist (m, horizontal) and xtrack_error (m):
        the WPNav leg's destination while one is flown, else zeros (as ModeAuto::wp_distance)."""
        wp = fc.wpnav
        if self.sub not in (WP, CIRCLE, LAND) or not wp.active:
            return 0.0, 0.0, 0.0
        d = wp.destination
        dist = math.hypot(d[0] - fc.est.pn * 100.0, d[1] - fc.est.pe * 100.0) * 0.01
        return math.degrees(wp.bearing_to_destination_rad()) % 360.0, dist, wp.crosstrack_error_cm() * 0.01

    # --- yaw ---------------------------------------------------------------------------------------
    def _yaw(self, fc) -> float:
        if self.roi_neu is not None:
            n, e, _ = self.roi_neu
            dn, de = n - fc.est.pn * 100.0, e - fc.est.pe * 100.0
            if math.hypot(dn, de) > 100.0:         # keep the heading inside 1 m of the ROI
                self.yaw_hold = math.atan2(de, dn)
            return self.yaw_hold
        if self.yaw_fixed is not None:
            if self.yaw_rate > 0.0:
                step = self.yaw_rate * fc.dt
                err = wrap_pi(self.yaw_fixed - self.yaw_now)
                self.yaw_now = self.yaw_fixed if abs(err) <= step else wrap_pi(self.yaw_now + math.copysign(step, err))
            else:
                self.yaw_now = self.yaw_fixed
            self.yaw_hold = self.yaw_now
            return self.yaw_now
        if self.sub in (WP, CIRCLE) and self.reached_s is None:
            return self.auto_yaw(fc)
        return self.yaw_hold

    # --- locations ----------------------------------------------------------------------------------
    def _target_neu(self, fc, cmd, default):
        """The command's location as NEU cm (estimator origin); 0,0 = default's n, e; alt 0 =
        default's altitude (ModeAuto::loc_from_cmd)."""
        if cmd.has_latlon:
            n, e, _ = fc.location_to_ned(cmd.x * 1e-7, cmd.y * 1e-7, 0.0)
            n, e = n * 100.0, e * 100.0
        else:
            n, e = default[0], default[1]
        if cmd.z == 0.0:
            u = default[2]
        elif cmd.frame in AMSL_FRAMES:
            u = (cmd.z - fc.est.home_alt_m) * 100.0
        else:
            u = self.home_neu_cm(fc)[2] + cmd.z * 100.0
        return n, e, u

    def _default_location(self, fc):
        wp = fc.wpnav
        if wp.active and wp.reached_wp_destination():
            return wp.destination
        return fc.est.pn * 100.0, fc.est.pe * 100.0, fc.est.alt_m * 100.0

    def _fly_to(self, fc, dest, fast: bool = False) -> None:
        fc.wpnav.set_wp_destination_neu_cm(*dest, fast=fast)
        self.reached_s = None

    # --- the mission handler (AP_Mission callbacks) ----------------------------------------------------
    def start_command(self, cmd) -> bool:
        fc = self.fc
        c = cmd.id
        if c == C.MAV_CMD_NAV_TAKEOFF:
            here = fc.est.alt_m * 100.0
            u = self._target_neu(fc, cmd, (0.0, 0.0, here))[2]
            self.sub, self.takeoff_done = TAKEOFF, False
            self.auto_takeoff_start(fc, max(u, here))
        elif c in WP_CMDS or c in LOITER_CMDS:
            if self.sub == RTL:
                fc.modes[M.RTL].exit(fc)
            dest = self._target_neu(fc, cmd, self._default_location(fc))
            fast = c in WP_CMDS and cmd.p1 <= 0.0 and fc.mission.has_nav_after(cmd.index)
            self._fly_to(fc, dest, fast)
            self.sub = WP
            self.hold_s = -1.0 if c == C.MAV_CMD_NAV_LOITER_UNLIM else max(cmd.p1, 0.0)
            if self.yaw_fixed is not None and int(fc.params.get("WP_YAW_BEHAVIOR")) != 0:
                self.yaw_fixed = None             # a new waypoint takes the yaw back
        elif c == C.MAV_CMD_NAV_LOITER_TURNS:
            centre = self._target_neu(fc, cmd, self._default_location(fc))
            r = abs(cmd.p3) * 100.0
            here = (fc.est.pn * 100.0, fc.est.pe * 100.0)
            start = math.atan2(here[1] - centre[1], here[0] - centre[0]) if r > 0.0 else 0.0
            self.circle = (centre[0], centre[1], centre[2], r, -1.0 if cmd.p3 < 0.0 else 1.0,
                           max(cmd.p1, 0.0) * 2.0 * math.pi)
            self.circle_start, self.circle_angle = start, 0.0
            self._fly_to(fc, (centre[0] + r * math.cos(start), centre[1] + r * math.sin(start), centre[2]))
            self.sub = CIRCLE
        elif c == C.MAV_CMD_NAV_LAND:
            here = self._default_location(fc)
            if cmd.has_latlon:
                dest = self._target_neu(fc, cmd, here)
                self._fly_to(fc, (dest[0], dest[1], fc.est.alt_m * 100.0))
                self._land_descending = False
            else:
                self._land_descending = True
                self._start_descent(fc)
            self.sub = LAND
            self.is_landing = self._land_descending
        elif c == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            rtl = fc.modes[M.RTL]
            rtl.init(fc, True)
            self.sub = RTL
        elif c == C.MAV_CMD_CONDITION_DELAY:
            self.delay_end_s = fc.time_s + max(cmd.p1, 0.0)
        elif c == C.MAV_CMD_CONDITION_YAW:
            now = fc.attitude.get_att_target_euler_rad()[2]
            ang = math.radians(cmd.p1)
            if cmd.p4 != 0.0:
                ang = now + (-ang if cmd.p3 < 0.0 else ang)
            self.yaw_fixed = self.cond_yaw = wrap_pi(ang)
            self.yaw_now = now
            self.yaw_rate = math.radians(max(cmd.p2, 0.0))
        elif c == C.MAV_CMD_DO_CHANGE_SPEED:
            if cmd.p2 > 0.0:
                self.set_speed(fc, cmd.p2)
        elif c == C.MAV_CMD_DO_SET_ROI:
            self.roi_neu = self._target_neu(fc, cmd, (0.0, 0.0, 0.0)) if cmd.has_latlon else None
        elif c == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if int(cmd.x) == 1:
                fc.camera.take_picture(fc)
        elif c == C.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
            fc.camera.set_trigger_distance(cmd.p1)
            if int(cmd.p3) == 1:
                fc.camera.take_picture(fc)
        return True

    def _start_descent(self, fc) -> None:
        px = fc.pos_xy
        p = fc.params
        speed, accel = fc.wpnav.speed_xy_cms, float(p.get("WPNAV_ACCEL"))
        px.set_max_speed_accel_xy(speed, accel)
        px.set_correction_speed_accel_xy(speed, accel)
        if not px.is_active_xy():
            px.init_xy_controller()
        self.capture_yaw(fc)

    def verify_command(self, cmd) -> bool:
        fc = self.fc
        c = cmd.id
        if c == C.MAV_CMD_NAV_TAKEOFF:
            return self.takeoff_done
        if c in WP_CMDS or c in LOITER_CMDS:
            return self._verify_wp(fc, cmd)
        if c == C.MAV_CMD_NAV_LOITER_TURNS:
            return self.circle is not None and self.circle_angle >= self.circle[5]   # (no text: verify_circle)
        if c == C.MAV_CMD_NAV_LAND:
            if self.is_landing and fc.land_complete and fc.motors.spool_state == SpoolState.GROUND_IDLE \
                    and fc.armed:
                fc.disarm(force=True, reason="landed")   # the mission stays at this item
            return False
        if c == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            rtl = fc.modes[M.RTL]
            self.is_landing = rtl.is_landing
            return rtl.is_landing and (fc.land_complete or not fc.armed)
        if c == C.MAV_CMD_CONDITION_DELAY:
            return fc.time_s >= self.delay_end_s
        if c == C.MAV_CMD_CONDITION_YAW:
            if self.yaw_fixed is None:            # a waypoint took the yaw back: fixed again
                self.yaw_fixed = self.cond_yaw    # (ModeAuto::verify_yaw)
                self.yaw_now = fc.attitude.get_att_target_euler_rad()[2]
            return self.yaw_now == self.yaw_fixed and abs(wrap_pi(fc.est.yaw - self.yaw_fixed)) <= YAW_REACHED_RAD
        return True                               # do commands act at once

    def _verify_wp(self, fc, cmd) -> bool:
        if not fc.wpnav.reached_wp_destination():
            return False
        if self.reached_s is None:
            self.reached_s = fc.time_s
        if self.hold_s < 0.0:
            return False                          # LOITER_UNLIM
        if int(fc.time_s - self.reached_s) < self.hold_s:
            return False                          # whole seconds, as (millis() - t) / 1000
        fc.messages.append((SEV_INFO, f"Reached command #{cmd.index}"))
        return True

    def mission_complete(self) -> None:
        """ModeAuto::exit_mission: hold position if flying, else disarm."""
        fc = self.fc
        if not fc.land_complete:
            if self.sub == RTL:
                fc.modes[M.RTL].exit(fc)
            self.sub = LOITER
            self.is_landing = False
            wp = fc.wpnav
            wp.wp_and_spline_init()
            self.reached_s = 0.0
            self.capture_yaw(fc)
        elif fc.armed:
            fc.disarm(force=True, reason="mission_exit")

    @property
    def complete(self) -> bool:
        return self.fc is not None and self.fc.mission.state == COMPLETE
