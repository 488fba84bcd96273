"""GUIDED (ArduCopter/mode_guided.cpp): the ground station flies the vehicle. Needs GPS.

Sub-modes:
  TAKEOFF   ``start_takeoff(fc, alt_m)`` (armed, landed): throttle ramp on the ground until
            lift-off (as Mode::auto_takeoff_run: TKOFF_SLEW_TIME ramp, lift-off on accel /
            climb / throttle), then a vertical WPNav leg to alt_m above home at
            WPNAV_SPEED_UP / WPNAV_ACCEL_Z, horizontal position held; then holds there.
  WP        ``set_destination_ned`` / ``set_destination_global``: a straight WPNav leg (refused,
            ERR NAVIGATION 5, when the destination is outside an enabled fence)
            (WPNAV_SPEED, _SPEED_UP/_DN, _ACCEL, _ACCEL_Z, _JERK), then position hold at the
            destination. Entering GUIDED in flight holds at the stopping point.
  VELOCITY  ``set_velocity_ned``: jerk-limited velocity following (PSC_JERK_XY/Z, WPNAV
            accelerations), horizontal speed capped at WPNAV_SPEED, vertical at the WPNAV
            climb/descent speeds; stops if no new command for GUIDED_TIMEOUT_S (3 s).
  ANGLE     ``set_angle`` (SET_ATTITUDE_TARGET): attitude or body rates plus a climb rate
            (or a throttle), as ModeGuided::angle_control_run; see the section at the end.
Yaw: an explicit yaw (rad, slewed at ATC_SLEW_YAW) or WP_YAW_BEHAVIOR (face the direction of
travel by default); ``set_yaw_rate`` turns the target yaw at a rate. Positions NED are metres
from the estimator origin (MAV_FRAME_LOCAL_NED); global altitudes are relative to home. On
the ground with no takeoff: idle, as ArduPilot.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from mavlink_defs.log_formats import LogErrorSubsystem
from quad_sitl.fc.modes.nav_base import NavMode
from quad_sitl.fc.control_math import q_to_euler, wrap_pi
from quad_sitl.fc.motors import DesiredSpoolState, SpoolState

GUIDED_TIMEOUT_S = 3.0     # GUID_TIMEOUT default: velocity commands go stale
TAKEOFF, WP, VELOCITY, ANGLE = "takeoff", "wp", "velocity", "angle"
ERR_DEST_OUTSIDE_FENCE = 5   # LogErrorCode of LogErrorSubsystem.NAVIGATION


class Guided(NavMode):
    number = M.GUIDED
    name = M.MODES[M.GUIDED]

    def __init__(self):
        super().__init__()
        self.sub = WP
        self.yaw_fixed = None            # rad, explicit yaw target
        self.vel_cmd = (0.0, 0.0, 0.0)   # cm/s north, east, up
        self.vel_cmd_s = 0.0

    def init(self, fc, ignore_checks: bool) -> bool:
        self.paused = False
        self.capture_yaw(fc)
        self.yaw_fixed = self.yaw_rate = None
        self.yaw_offset = 0.0
        self.takeoff.stop()
        self._start_wp(fc)
        return True

    def _start_wp(self, fc) -> None:
        fc.wpnav.wp_and_spline_init()
        self.sub = WP

    def is_taking_off(self, fc) -> bool:
        return self.sub == TAKEOFF and not self.takeoff_complete

    @property
    def takeoff_complete(self) -> bool:
        return self.sub != TAKEOFF

    # --- commands -------------------------------------------------------------------------------
    def start_takeoff(self, fc, alt_m: float, must_navigate: bool = True) -> bool:
        """Take off to alt_m above home (Mode::do_user_takeoff): armed, landed, above here
        (GUIDED navigates itself: must_navigate does not matter)."""
        if fc.mode is not self or not fc.armed or not fc.land_complete:
            return False
        target = self.home_neu_cm(fc)[2] + float(alt_m) * 100.0
        if not math.isfinite(target) or target <= fc.est.alt_m * 100.0:
            return False
        self.auto_takeoff_start(fc, target)
        self.sub = TAKEOFF
        fc.auto_armed = True
        return True

    def set_destination_ned(self, fc, n_m: float, e_m: float, d_m: float, yaw_rad=None) -> bool:
        """Fly to (n, e, d) m from the estimator origin; optional final yaw (rad)."""
        vals = (float(n_m), float(e_m), float(d_m))
        if fc.mode is not self or not all(math.isfinite(v) for v in vals):
            return False
        # a destination outside the fence is refused (AC_Fence::check_destination_within_fence)
        if not fc.fence.within(fc, vals[0], vals[1], -vals[2] - fc.home_ned()[2]):
            fc.errors.append((int(LogErrorSubsystem.NAVIGATION), ERR_DEST_OUTSIDE_FENCE))
            return False
        if self.sub == TAKEOFF:
            self.takeoff.stop()
        if self.sub != WP:
            self._start_wp(fc)
        self.sub = WP
        self.yaw_fixed = None if yaw_rad is None else float(yaw_rad)
        self.yaw_offset = 0.0              # a new target ends a CONDITION_YAW turn
        fc.wpnav.set_wp_destination_neu_cm(vals[0] * 100.0, vals[1] * 100.0, -vals[2] * 100.0)
        return True

    def set_destination_global(self, fc, lat_deg: float, lon_deg: float, alt_rel_m: float,
                               yaw_rad=None) -> bool:
        """Fly to a location, altitude relative to home."""
        if not all(math.isfinite(float(v)) for v in (lat_deg, lon_deg, alt_rel_m)):
            return False
        n, e, _ = fc.location_to_ned(float(lat_deg), float(lon_deg), 0.0)
        d = -(self.home_neu_cm(fc)[2] * 0.01 + float(alt_rel_m))
        if math.hypot(n, e) > 50000.0:
            return False
        return self.set_destination_ned(fc, n, e, d, yaw_rad)

    def set_velocity_ned(self, fc, vn: float, ve: float, vd: float, yaw_rad=None) -> bool:
        """Follow a velocity (m/s NED) until the next command or GUIDED_TIMEOUT_S."""
        vals = (float(vn), float(ve), float(vd))
        if fc.mode is not self or not all(math.isfinite(v) for v in vals):
            return False
        wp = fc.wpnav
        if self.sub != VELOCITY:
            if self.sub == TAKEOFF:
                self.takeoff.stop()
            self._start_wp(fc)            # limits and controllers as for a WP leg
            self.sub = VELOCITY
        vx, vy = vals[0] * 100.0, vals[1] * 100.0
        h = math.hypot(vx, vy)
        if h > wp.speed_xy_cms:
            vx, vy = vx * wp.speed_xy_cms / h, vy * wp.speed_xy_cms / h
        vz = min(max(-vals[2] * 100.0, -wp.speed_dn), wp.speed_up)
        self.vel_cmd = (vx, vy, vz)
        self.vel_cmd_s = fc.time_s
        self.yaw_fixed = None if yaw_rad is None else float(yaw_rad)
        self.yaw_offset = 0.0              # a new target ends a CONDITION_YAW turn
        return True

    def set_speed(self, fc, speed_m_s: float) -> None:
        """MAV_CMD_DO_CHANGE_SPEED: horizontal WP speed (m/s); a leg in progress adapts."""
        fc.wpnav.set_speed_xy(float(speed_m_s) * 100.0)

    def set_speed_up(self, fc, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED climb speed (m/s) of the WP legs."""
        fc.wpnav.set_speed_z(up_cms=float(speed_m_s) * 100.0)

    def set_speed_down(self, fc, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED descent speed (m/s) of the WP legs."""
        fc.wpnav.set_speed_z(down_cms=float(speed_m_s) * 100.0)

    # --- the tick ---------------------------------------------------------------------------------
    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        if self.paused:
            self._pause_run(fc)
            return
        if self.sub == TAKEOFF:
            self._takeoff_run(fc)
            return
        if self.sub == ANGLE:
            self._angle_run(fc)
            return
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            fc.wpnav.wp_and_spline_init()
            return
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        px, pz = fc.pos_xy, fc.pos_z
        if self.sub == VELOCITY:
            if fc.time_s - self.vel_cmd_s > GUIDED_TIMEOUT_S:
                self.vel_cmd = (0.0, 0.0, 0.0)
            vx, vy, vz = self.vel_cmd
            pz.input_vel_accel_z(vz, 0.0, False)
            px.vel_step(vx, vy, 0.0, 0.0, False, fc.time_s)
        else:
            if fc.land_complete_maybe:
                px.soften_for_landing_xy()
            fc.wpnav.update_wpnav()
            px.update_xy_controller(fc.time_s)
        if self.yaw_rate is not None:
            self._yaw_rate_step(fc)
        if self.yaw_offset != 0.0 and self.yaw_fixed is not None:
            self._fixed_yaw_step(fc)
        yaw = self.auto_yaw(fc) if self.yaw_fixed is None else self.yaw_fixed
        self.attitude_from_pos(fc, yaw)
        pz.update_z_controller()

    # --- DO_PAUSE_CONTINUE (ModeGuided::pause / resume / pause_control_run) -----------------------
    paused = False

    def pause(self, fc) -> bool:
        self.paused = True
        return True

    def resume(self, fc) -> bool:
        self.paused = False
        return True

    def _pause_run(self, fc) -> None:
        """Stop and hold: zero velocity and acceleration targets; the paused navigation resumes later."""
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            return
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        px, pz = fc.pos_xy, fc.pos_z
        pz.input_vel_accel_z(0.0, 0.0, False)
        px.vel_step(0.0, 0.0, 0.0, 0.0, False, fc.time_s)
        self.attitude_from_pos(fc, self.auto_yaw(fc) if self.yaw_fixed is None else self.yaw_fixed)
        pz.update_z_controller()

    def _takeoff_run(self, fc) -> None:
        if self.auto_takeoff_run(fc):
            self.sub = WP                            # takeoff complete: hold at the top

    # --- yaw rate and the ANGLE sub-mode (SET_ATTITUDE_TARGET), ArduCopter mode_guided.cpp ----------
    yaw_rate = None                      # rad/s earth frame (AutoYaw RATE / ANGLE_RATE), None = off
    yaw_rate_s = yaw_turn = 0.0
    ang_att = None                       # (roll, pitch, yaw) rad target; None = body-rate control
    ang_vel = (0.0, 0.0, 0.0)            # rad/s body rates (rate control only)
    ang_climb = ang_thrust = ang_s = 0.0
    ang_use_thrust = False

    def set_yaw_rate(self, fc, rate_rad_s=None) -> None:
        """Turn the target yaw at rate_rad_s (capped at ATC_SLEW_YAW) from the explicit yaw of this
        command, else from where the turn got to (else the current target), until
        GUIDED_TIMEOUT_S after the last call; None stops turning."""
        r = None if rate_rad_s is None else float(rate_rad_s)
        if r is None or not math.isfinite(r):
            self.yaw_rate = None
            return
        self.yaw_offset = 0.0
        if self.yaw_fixed is None:
            self.yaw_fixed = self.yaw_turn if self.yaw_rate is not None \
                else fc.attitude.get_att_target_euler_rad()[2]
        self.yaw_turn, self.yaw_rate, self.yaw_rate_s = self.yaw_fixed, r, fc.time_s

    # --- CONDITION_YAW: AutoYaw FIXED (ArduCopter autoyaw.cpp set_fixed_yaw) -------------------
    yaw_offset = 0.0                     # rad still to turn
    yaw_offset_rate = 0.0                # rad/s

    def set_fixed_yaw(self, fc, angle_deg: float, rate_deg_s: float, direction: int, relative: bool) -> None:
        """Turn to a heading (absolute, or by angle_deg from the present target yaw) at
        rate_deg_s (0 or more than ATC_SLEW_YAW: ATC_SLEW_YAW); an absolute turn goes the short
        way unless direction is -1 (ccw) or +1 (cw)."""
        start = self.yaw_fixed if self.yaw_fixed is not None else fc.attitude.get_att_target_euler_rad()[2]
        angle = math.radians(angle_deg)
        if relative:
            offset = angle * (direction if direction != 0 else 1)
        else:
            offset = wrap_pi(angle - start)
            if direction < 0 < offset:
                offset -= 2.0 * math.pi
            elif direction > 0 > offset:
                offset += 2.0 * math.pi
        slew = fc.attitude.slew_yaw_rads
        self.yaw_offset_rate = slew if rate_deg_s <= 0.0 else min(slew, math.radians(rate_deg_s))
        self.yaw_fixed, self.yaw_offset, self.yaw_rate = start, offset, None

    def _fixed_yaw_step(self, fc) -> None:
        step = max(-self.yaw_offset_rate * fc.dt, min(self.yaw_offset_rate * fc.dt, self.yaw_offset))
        self.yaw_offset -= step
        self.yaw_fixed = wrap_pi(self.yaw_fixed + step)

    def _yaw_rate_step(self, fc) -> None:
        if fc.time_s - self.yaw_rate_s > GUIDED_TIMEOUT_S:
            self.yaw_rate = None                 # stale: hold the yaw reached (AutoYaw HOLD)
            return
        smax = fc.attitude.slew_yaw_rads
        self.yaw_fixed = self.yaw_turn = wrap_pi(self.yaw_fixed + max(-smax, min(smax, self.yaw_rate)) * fc.dt)

    def set_angle(self, fc, q, ang_vel, climb_cms_or_thrust: float, use_thrust: bool) -> bool:
        """ModeGuided::set_angle: attitude quaternion (w, x, y, z; None = rate control with body
        rates ang_vel rad/s), and a climb rate (cm/s) or, with use_thrust, a throttle 0..1."""
        if fc.mode is not self:
            return False
        if self.sub != ANGLE:
            self.angle_control_start(fc)
        self.ang_att = None if q is None else q_to_euler(q)
        self.ang_vel = tuple(float(w) for w in ang_vel)
        self.ang_use_thrust = bool(use_thrust)
        self.ang_thrust = float(climb_cms_or_thrust) if use_thrust else 0.0
        self.ang_climb = 0.0 if use_thrust else float(climb_cms_or_thrust)
        self.ang_s = fc.time_s
        return True

    def angle_control_start(self, fc) -> None:
        """ModeGuided::angle_control_start: the ANGLE sub-mode, WPNav vertical limits."""
        if self.sub == TAKEOFF:
            self.takeoff.stop()
        self.sub = ANGLE
        wp, pz = fc.wpnav, fc.pos_z
        pz.set_max_speed_accel_z(-wp.speed_dn, wp.speed_up, wp.accel_z)
        if not pz.is_active_z():
            pz.init_z_controller()
        self.yaw_fixed = self.yaw_rate = None

    def _angle_run(self, fc) -> None:
        """ModeGuided::angle_control_run. The attitude goes through input_euler_angle_roll_pitch_yaw
        (not input_quaternion: body-rate feedforward with an attitude is not applied)."""
        m, att, pz, wp = fc.motors, fc.attitude, fc.pos_z, fc.wpnav
        climb = 0.0 if self.ang_use_thrust else min(max(self.ang_climb, -wp.speed_dn), wp.speed_up)
        if fc.time_s - self.ang_s > GUIDED_TIMEOUT_S:  # stale: level, hold the altitude
            self.ang_att = (0.0, 0.0, att.get_att_target_euler_rad()[2])
            self.ang_vel, climb = (0.0, 0.0, 0.0), 0.0
            if self.ang_use_thrust:
                pz.init_z_controller()
                self.ang_use_thrust = False
        positive = (self.ang_thrust if self.ang_use_thrust else climb) > 0.0
        if m.armed and positive:
            fc.auto_armed = True
        if not m.armed or not fc.auto_armed or (fc.land_complete and not positive):
            self.make_safe_ground_handling(fc)
            return
        thr_filt = float(fc.params.get("PILOT_THR_FILT"))
        m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        if fc.land_complete:                     # landed, climb asked: spool up, then lift off
            att.input_euler_angle_roll_pitch_euler_rate_yaw(0.0, 0.0, 0.0)
            att.set_throttle_out(0.0, False, thr_filt)
            if m.spool_state == SpoolState.THROTTLE_UNLIMITED:
                fc.set_land_complete(False)
                pz.init_z_controller()
            return
        if self.ang_att is None:
            att.input_rate_bf_roll_pitch_yaw(*self.ang_vel)
        else:
            att.input_euler_angle_roll_pitch_yaw(*self.ang_att, False)
        if self.ang_use_thrust:
            att.set_throttle_out(self.ang_thrust, True, thr_filt)
        else:
            pz.set_pos_target_z_from_climb_rate_cm(climb)
            pz.update_z_controller()
