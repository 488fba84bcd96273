"""ALT_HOLD (ArduCopter/mode_althold.cpp): sticks set lean angles and yaw rate as in
STABILIZE; the throttle stick sets a climb rate (THR_DZ dead band around mid stick,
PILOT_SPEED_UP / PILOT_SPEED_DN at the ends) that PosControlZ follows.

State machine (Mode::get_alt_hold_state): MotorStopped -> Landed_Ground_Idle ->
Landed_Pre_Takeoff -> Takeoff (throttle ramp until lift-off) -> Flying.
"""

from __future__ import annotations

from mavlink_defs import modes as M
from quad_sitl.fc.modes.base import AltHoldState, Mode
from quad_sitl.fc.motors import DesiredSpoolState


class AltHold(Mode):
    number = M.ALT_HOLD
    name = M.MODES[M.ALT_HOLD]

    def __init__(self):
        super().__init__()
        self.state = AltHoldState.MOTOR_STOPPED

    def load_run_params(self, p) -> None:
        self.p_speed_up = float(p.get("PILOT_SPEED_UP"))
        self.p_accel_z = float(p.get("PILOT_ACCEL_Z"))

    def _limits(self, fc) -> None:
        self.check_run_params(fc)
        fc.pos_z.set_max_speed_accel_z(-self.pilot_speed_dn(fc), self.p_speed_up, self.p_accel_z)

    def init(self, fc, ignore_checks: bool) -> bool:
        if not fc.pos_z.is_active_z():
            fc.pos_z.init_z_controller()
        self._limits(fc)
        fc.attitude.rate_y_tc = float(fc.params.get("PILOT_Y_RATE_TC"))
        return True

    def run(self, fc) -> None:
        att, rc, pz, p = fc.attitude, fc.rc, fc.pos_z, fc.params
        self._limits(fc)
        roll, pitch = rc.get_pilot_desired_lean_angles(att.lean_angle_max_rad(),
                                                       att.get_althold_lean_angle_max_rad())
        yaw_rate = rc.get_pilot_desired_yaw_rate()
        climb = rc.get_pilot_desired_climb_rate()
        lo, hi = -self.pilot_speed_dn(fc), self.p_speed_up     # min(max(climb, lo), hi)
        climb = lo if lo > climb else climb
        climb = hi if hi < climb else climb
        st = self.state = self.get_alt_hold_state(fc, climb)
        if st == AltHoldState.MOTOR_STOPPED:
            att.reset_rate_controller_I_terms()
            att.reset_yaw_target_and_rate(False)
            pz.relax_z_controller(0.0)           # throttle decays to zero
        elif st in (AltHoldState.LANDED_GROUND_IDLE, AltHoldState.LANDED_PRE_TAKEOFF):
            if st == AltHoldState.LANDED_GROUND_IDLE:
                att.reset_yaw_target_and_rate()
            att.reset_rate_controller_I_terms_smoothly()
            pz.relax_z_controller(0.0)
        elif st == AltHoldState.TAKEOFF:
            if not self.takeoff.running:
                self.takeoff.start(fc, min(max(float(p.get("PILOT_TKOFF_ALT")), 0.0), 1000.0))
            self.takeoff.do_pilot_takeoff(fc, climb)
        else:
            fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
            pz.set_pos_target_z_from_climb_rate_cm(climb)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(roll, pitch, yaw_rate)
        pz.update_z_controller()
