"""Shared behaviour of the modes that fly the horizontal position controller (GUIDED, LOITER,
RTL, BRAKE, POSHOLD). Not a mode itself (no number, so the registry skips it).

  * requires_gps: ``set_mode`` refuses them while armed without a position estimate, and
    arming in them needs one ("PreArm: Need Position Estimate").
  * ``ekf_failsafe(fc)``: the position estimate lost while flying -> FS_EKF_ACTION (1 LAND,
    2 ALT_HOLD), as ArduCopter's EKF failsafe does for modes that need a position; with
    FS_EKF_THRESH 0 (failsafe off) the mode keeps flying on the dead-reckoned estimate.
  * frames: navigation targets are NEU cm relative to the estimator origin (``est.pn, est.pe,
    est.alt_m``); ``home_neu_cm(fc)`` is home in that frame; altitudes "relative to home" add it.
  * yaw: ``auto_yaw(fc, rtl)`` follows WP_YAW_BEHAVIOR (0 hold, 1 face the direction of travel,
    2 the same except in RTL, 3/4 treated as 1).
  * takeoff (GUIDED and AUTO, Mode::auto_takeoff_run): ``auto_takeoff_start(fc, alt_cm)`` then
    ``auto_takeoff_run(fc)`` every tick: throttle ramp on the ground until lift-off, then a
    vertical WPNav leg to the target (NEU cm), position held; True once the leg has ended.
"""

from __future__ import annotations

from mavlink_defs import modes as M
from mavlink_defs.params import group
from quad_sitl.fc.modes.base import Mode
from quad_sitl.fc.motors import DesiredSpoolState

SEV_CRITICAL = 2


class NavMode(Mode):
    requires_gps = True
    RUN_PARAMS = group("WP_YAW_BEHAVIOR")

    def __init__(self):
        super().__init__()
        self.yaw_hold = 0.0          # rad: the heading kept while auto yaw has no direction
        self.takeoff_alt_cm = 0.0    # NEU z target of the takeoff
        self._tk_air = False

    def load_run_params(self) -> None:
        self.wp_yaw_behavior = int(self.params.get("WP_YAW_BEHAVIOR"))

    # --- helpers ----------------------------------------------------------------------------
    @staticmethod
    def ekf_failsafe(fc) -> bool:
        """True when the mode was left because the position estimate is gone."""
        if fc.est.gps_ok or not fc.armed or fc.land_complete:
            return False
        p = fc.params
        if float(p.get("FS_EKF_THRESH")) <= 0.0:
            return False
        target = M.ALT_HOLD if int(p.get("FS_EKF_ACTION")) == 2 else M.LAND
        fc.messages.append((SEV_CRITICAL, f"EKF Failsafe: changed to {M.MODES[target]} Mode"))
        fc.set_mode(target, reason="ekf_failsafe")
        return True

    @staticmethod
    def home_neu_cm(fc):
        n, e, d = fc.home_ned()
        return n * 100.0, e * 100.0, -d * 100.0

    @staticmethod
    def alt_above_home_cm(fc) -> float:
        return fc.est.alt_m * 100.0 + fc.home_ned()[2] * 100.0

    def capture_yaw(self, fc) -> None:
        self.yaw_hold = fc.attitude.get_att_target_euler_rad()[2]

    def auto_yaw(self, fc, rtl: bool = False) -> float:
        """Heading for the attitude controller under WP_YAW_BEHAVIOR."""
        b = self.wp_yaw_behavior
        if b != 0 and not (b == 2 and rtl):
            y = fc.pos_xy.yaw_target()
            if y is not None:
                self.yaw_hold = y
        return self.yaw_hold

    def attitude_from_pos(self, fc, yaw: float) -> None:
        px = fc.pos_xy
        fc.attitude.input_euler_angle_roll_pitch_yaw(px.roll, px.pitch, yaw, True)

    def land_hold_position(self, fc, yaw: float) -> None:
        """Landing with a position estimate: spool up, hold the horizontal position (velocity
        shaped to zero, softened once the land detector says "maybe") and yaw; the caller runs
        the vertical control (Mode::land_run_horizontal_control without repositioning)."""
        px = fc.pos_xy
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        if fc.land_complete_maybe:
            px.soften_for_landing_xy()
        px.vel_step(0.0, 0.0, 0.0, 0.0, True, fc.time_s)
        self.attitude_from_pos(fc, yaw)

    def ground(self, fc) -> None:
        """Disarmed or landed: idle, controllers relaxed, target yaw follows the vehicle."""
        self.make_safe_ground_handling(fc)
        fc.pos_xy.relax_velocity_controller_xy()
        self.capture_yaw(fc)

    # --- takeoff (Mode::auto_takeoff_run) ------------------------------------------------------
    def auto_takeoff_start(self, fc, target_u_cm: float) -> None:
        wp = fc.wpnav
        wp.wp_and_spline_init()
        fc.pos_z.set_max_speed_accel_z(-wp.speed_dn, wp.speed_up, wp.accel_z)
        self.takeoff_alt_cm = target_u_cm
        self.takeoff.start(fc, target_u_cm - fc.pos_z.pos_target)
        self._tk_air = False
        self.capture_yaw(fc)

    def auto_takeoff_run(self, fc, yaw=None) -> bool:
        """One tick of the takeoff; True once the climb leg has ended."""
        if not fc.motors.armed or not fc.auto_armed:
            self.ground(fc)
            return False
        m, px, pz, wp = fc.motors, fc.pos_xy, fc.pos_z, fc.wpnav
        m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        if fc.land_complete and not self._tk_air:
            px.relax_velocity_controller_xy()
            self.takeoff.do_pilot_takeoff(fc, 0.0)   # ramps the throttle, clears land_complete
            fc.attitude.input_euler_angle_roll_pitch_euler_rate_yaw(0.0, 0.0, 0.0)
            self.capture_yaw(fc)
            return False
        if not self._tk_air:                         # lift-off: climb straight up from here
            self._tk_air = True
            self.takeoff.stop()
            wp.wp_and_spline_init()
            n, e, _ = wp.origin
            wp.set_wp_destination_neu_cm(n, e, self.takeoff_alt_cm)
        wp.update_wpnav()
        px.update_xy_controller(fc.time_s)
        self.attitude_from_pos(fc, self.yaw_hold if yaw is None else yaw)
        pz.update_z_controller()
        return wp.path_finished
