"""LOITER (ArduCopter/mode_loiter.cpp with AC_Loiter). Needs GPS.

Roll/pitch sticks ask for a lean angle (up to LOIT_ANG_MAX, 0 = 2/3 of PSC_ANGLE_MAX or
ANGLE_MAX), turned into a desired acceleration g*tan(angle) in the current heading. The
desired velocity integrates a predicted acceleration (the attitude response to the stick,
ATC_INPUT_TC shaping) minus a drag term a_max * v / LOIT_SPEED, so full stick settles at
LOIT_SPEED; with the sticks centred, braking starts after LOIT_BRK_DELAY at up to
LOIT_BRK_ACCEL with jerk LOIT_BRK_JERK (sqrt controller, gain PSC_VELXY_P / 2). The
position target integrates the desired velocity; the position error is corrected at up to
200 cm/s and LOIT_ACC_MAX, and bounded to 2 m (LOITER_POS_CORRECTION_MAX).
Throttle stick: climb rate as ALT_HOLD (THR_DZ, PILOT_SPEED_UP/DN, PILOT_ACCEL_Z); the same
ground / pilot-takeoff state machine. Yaw stick: yaw rate.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from mavlink_defs.params import group
from quad_sitl import jit
from quad_sitl.fc import loiter_kernel as K
from quad_sitl.fc.modes.base import AltHoldState
from quad_sitl.fc.modes.nav_base import NavMode

VEL_CORRECTION_MAX = 200.0     # cm/s: LOITER_VEL_CORRECTION_MAX
POS_CORRECTION_MAX = 200.0     # cm: LOITER_POS_CORRECTION_MAX
SPEED_MIN = 20.0               # cm/s: LOITER_SPEED_MIN
ACTIVE_TIMEOUT_S = 0.2


class Loiter(NavMode):
    number = M.LOITER
    name = M.MODES[M.LOITER]
    RUN_PARAMS = NavMode.RUN_PARAMS | group("LOIT_", "PILOT_SPEED_UP", "PILOT_ACCEL_Z", "PILOT_TKOFF_ALT")

    def __init__(self):
        super().__init__()
        self.state = AltHoldState.MOTOR_STOPPED
        self._s = jit.new_state(K.SIZE)      # AC_Loiter's state and parameters (loiter_kernel)
        self._reset_nav()

    def load_run_params(self) -> None:
        super().load_run_params()
        p = self.params
        # (LOIT_SPEED (at least SPEED_MIN), ACC_MAX, BRK_ACCEL, BRK_JERK, BRK_DELAY, ANG_MAX)
        self.loit_params = (max(float(p.get("LOIT_SPEED")), SPEED_MIN), float(p.get("LOIT_ACC_MAX")),
                            float(p.get("LOIT_BRK_ACCEL")), float(p.get("LOIT_BRK_JERK")),
                            float(p.get("LOIT_BRK_DELAY")), float(p.get("LOIT_ANG_MAX")))
        self.p_speed_up = float(p.get("PILOT_SPEED_UP"))
        self.p_accel_z = float(p.get("PILOT_ACCEL_Z"))
        self.p_tkoff_alt = min(max(float(p.get("PILOT_TKOFF_ALT")), 0.0), 1000.0)
        self._limits_dn = None          # set_max_speed_accel_z again
        s, lp = self._s, self.loit_params
        s[K.SPEED_MAX], s[K.BRK_ACCEL], s[K.BRK_JERK], s[K.BRK_DELAY] = lp[0], lp[2], lp[3], lp[4]

    def _reset_nav(self) -> None:
        """Desired and predicted accel, predicted attitude, braking: zero (brake time 0)."""
        self._s[:K.SPEED_MAX] = [0.0] * K.SPEED_MAX

    # --- AC_Loiter --------------------------------------------------------------------------------
    def angle_max_rad(self, fc) -> float:
        """AC_Loiter::get_angle_max_cd."""
        psc = fc.pos_xy.lean_angle_max_rad()
        ang = self.loit_params[5]
        if ang <= 0.0:
            return min(fc.attitude.lean_angle_max_rad(), psc) * (2.0 / 3.0)
        return min(math.radians(ang), psc)

    def init_target(self, fc) -> None:
        """AC_Loiter::init_target: targets from the current position and velocity (a running
        controller's acceleration decays), predicted accel and attitude from its targets."""
        px = fc.pos_xy
        acc = self.loit_params[1]
        px.set_max_speed_accel_xy(VEL_CORRECTION_MAX, acc)
        px.set_correction_speed_accel_xy(VEL_CORRECTION_MAX, acc, POS_CORRECTION_MAX)
        px.relax_velocity_controller_xy()
        self._reset_nav()
        s = self._s
        s[K.PREDICTED_ACCEL:K.PREDICTED_ACCEL + 2] = px.accel_target
        s[K.PRED_ANGLE], s[K.PRED_ANGLE + 1] = px.roll, px.pitch
        s[K.BRAKE_T] = fc.time_s

    def set_pilot_desired_acceleration(self, fc, roll: float, pitch: float) -> None:
        """The sticks' desired accel and the predicted attitude response (loiter_kernel.pilot_accel)."""
        K.pilot_accel(self._s, fc.attitude.kernel_state, roll, pitch, fc.est.yaw, fc.dt)

    def clear_pilot_desired_acceleration(self, fc) -> None:
        self.set_pilot_desired_acceleration(fc, 0.0, 0.0)
        self._s[K.DESIRED_ACCEL] = self._s[K.DESIRED_ACCEL + 1] = 0.0

    def loiter_update(self, fc) -> None:
        """AC_Loiter::calc_desired_velocity (loiter_kernel.desired_velocity) then the position controller."""
        px = fc.pos_xy
        K.desired_velocity(self._s, px.kernel_state, fc.time_s, self.angle_max_rad(fc), fc.dt)
        px.update_xy_controller(fc.time_s)

    # --- the mode ---------------------------------------------------------------------------------
    def start_takeoff(self, fc, alt_m: float, must_navigate: bool = True) -> bool:
        """NAV_TAKEOFF: the pilot takeoff to alt_m (POSHOLD inherits it)."""
        return self.do_user_takeoff(fc, alt_m)

    def init(self, fc, ignore_checks: bool) -> bool:
        self.init_target(fc)
        if not fc.pos_z.is_active_z():
            fc.pos_z.init_z_controller()
        self._limits_dn = None            # other modes set other limits: set ours again
        self.pilot_z_limits(fc)
        fc.attitude.rate_y_tc = float(fc.params.get("PILOT_Y_RATE_TC"))
        return True

    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        att, rc, pz, px = fc.attitude, fc.rc, fc.pos_z, fc.pos_xy
        self.pilot_z_limits(fc)
        yaw_rate = climb = 0.0
        if not rc.failsafe:
            roll, pitch = rc.get_pilot_desired_lean_angles(self.pilot_angle_max_rad(fc),
                                                           att.get_althold_lean_angle_max_rad())
            self.pilot_xy(fc, roll, pitch)
            yaw_rate = rc.get_pilot_desired_yaw_rate()
            climb = rc.get_pilot_desired_climb_rate()
            climb = min(max(climb, -self.pilot_speed_dn(fc)), self.p_speed_up)
        else:
            self.pilot_xy(fc, None, None)
        if fc.land_complete_maybe:
            px.soften_for_landing_xy()
        st = self.state = self.get_alt_hold_state(fc, climb)
        if st == AltHoldState.MOTOR_STOPPED:
            att.reset_rate_controller_I_terms()
            att.reset_yaw_target_and_rate()
            pz.relax_z_controller(0.0)
            self.init_target(fc)
        elif st in (AltHoldState.LANDED_GROUND_IDLE, AltHoldState.LANDED_PRE_TAKEOFF):
            if st == AltHoldState.LANDED_GROUND_IDLE:
                att.reset_yaw_target_and_rate()
            att.reset_rate_controller_I_terms_smoothly()
            self.init_target(fc)
            pz.relax_z_controller(0.0)
        elif st == AltHoldState.TAKEOFF:
            if not self.takeoff.running:
                self.takeoff.start(fc, self.p_tkoff_alt)
            self.takeoff.do_pilot_takeoff(fc, climb)
            self.xy_update(fc)
        else:                               # flying (get_alt_hold_state asked for THROTTLE_UNLIMITED)
            self.xy_update(fc)
            roll, pitch = self.lean_angles(fc)
            att.input_euler_angle_roll_pitch_euler_rate_yaw(roll, pitch, yaw_rate)
            pz.climb_rate_step(climb)       # the z path to the climb rate, then the controller
            return
        roll, pitch = self.lean_angles(fc)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(roll, pitch, yaw_rate)
        pz.update_z_controller()

    # --- the horizontal part (POSHOLD replaces these) ------------------------------------------
    def pilot_angle_max_rad(self, fc) -> float:
        return self.angle_max_rad(fc)

    def pilot_xy(self, fc, roll, pitch) -> None:
        """The pilot's lean angles (rad; None in radio failsafe), every tick."""
        if roll is None:
            self.clear_pilot_desired_acceleration(fc)
        else:
            self.set_pilot_desired_acceleration(fc, roll, pitch)

    def xy_update(self, fc) -> None:
        """Flying or taking off: run the horizontal controller."""
        self.loiter_update(fc)

    def lean_angles(self, fc):
        """(roll, pitch) rad for the attitude controller."""
        px = fc.pos_xy
        return px.roll, px.pitch
