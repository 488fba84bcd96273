"""ALT_HOLD (ArduCopter/mode_althold.cpp): sticks set lean angles and yaw rate as in
STABILIZE; the throttle stick sets a climb rate (THR_DZ dead band around mid stick,
PILOT_SPEED_UP / PILOT_SPEED_DN at the ends) that PosControlZ follows.

State machine (Mode::get_alt_hold_state): MotorStopped -> Landed_Ground_Idle ->
Landed_Pre_Takeoff -> Takeoff (throttle ramp until lift-off) -> Flying.
"""

from __future__ import annotations

from mavlink_defs import modes as M
from mavlink_defs.params import group
from quad_sitl.fc.modes.base import AltHoldState, Mode


class AltHold(Mode):
    number = M.ALT_HOLD
    name = M.MODES[M.ALT_HOLD]
    RUN_PARAMS = group("PILOT_SPEED_UP", "PILOT_ACCEL_Z", "PILOT_TKOFF_ALT")

    def __init__(self):
        super().__init__()
        self.state = AltHoldState.MOTOR_STOPPED

    def load_run_params(self) -> None:
        p = self.params
        self.p_speed_up = float(p.get("PILOT_SPEED_UP"))
        self.p_accel_z = float(p.get("PILOT_ACCEL_Z"))
        self.p_tkoff_alt = min(max(float(p.get("PILOT_TKOFF_ALT")), 0.0), 1000.0)
        self._limits_dn = None          # set_max_speed_accel_z again

    def start_takeoff(self, fc, alt_m: float, must_navigate: bool = True) -> bool:
        """NAV_TAKEOFF: only when the pilot may navigate (param3 != 0: has_user_takeoff is
        !must_navigate in ArduCopter's ALT_HOLD)."""
        return not must_navigate and self.do_user_takeoff(fc, alt_m)

    def init(self, fc, ignore_checks: bool) -> bool:
        if not fc.pos_z.is_active_z():
            fc.pos_z.init_z_controller()
        self._limits_dn = None            # other modes set other limits: set ours again
        self.pilot_z_limits(fc)
        fc.attitude.rate_y_tc = float(fc.params.get("PILOT_Y_RATE_TC"))
        return True

    def run(self, fc) -> None:
        att, rc, pz = fc.attitude, fc.rc, fc.pos_z
        self.pilot_z_limits(fc)
        roll, pitch = rc.pilot_lean_angles(att)
        yaw_rate = rc.get_pilot_desired_yaw_rate()
        climb = rc.get_pilot_desired_climb_rate()
        lo, hi = -rc.speed_dn, self.p_speed_up             # min(max(climb, lo), hi)
        climb = lo if lo > climb else climb
        climb = hi if hi < climb else climb
        st = self.state = self.get_alt_hold_state(fc, climb)
        if st == AltHoldState.FLYING:       # (get_alt_hold_state asked for THROTTLE_UNLIMITED)
            att.input_euler_angle_roll_pitch_euler_rate_yaw(roll, pitch, yaw_rate)
            pz.climb_rate_step(climb)            # the path to the climb rate, then the controller
            return
        if st == AltHoldState.MOTOR_STOPPED:
            att.reset_rate_controller_I_terms()
            att.reset_yaw_target_and_rate(False)
            pz.relax_z_controller(0.0)           # throttle decays to zero
        elif st == AltHoldState.TAKEOFF:
            if not self.takeoff.running:
                self.takeoff.start(fc, self.p_tkoff_alt)
            self.takeoff.do_pilot_takeoff(fc, climb)
        else:                                    # Landed_Ground_Idle / Landed_Pre_Takeoff
            if st == AltHoldState.LANDED_GROUND_IDLE:
                att.reset_yaw_target_and_rate()
            att.reset_rate_controller_I_terms_smoothly()
            pz.relax_z_controller(0.0)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(roll, pitch, yaw_rate)
        pz.update_z_controller()
