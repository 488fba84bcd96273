"""STABILIZE (ArduCopter/mode_stabilize.cpp): sticks set lean angles (ANGLE_MAX at full
stick) and the yaw rate; the throttle stick sets the throttle directly, with the mid-stick
curve that puts MOT_THST_HOVER at mid stick, and angle boost."""

from __future__ import annotations

from mavlink_defs import modes as M
from mavlink_defs.params import group
from quad_sitl.fc.modes.base import Mode


class Stabilize(Mode):
    number = M.STABILIZE
    name = M.MODES[M.STABILIZE]
    has_manual_throttle = True
    RUN_PARAMS = group("PILOT_THR_FILT")

    def init(self, fc, ignore_checks: bool) -> bool:
        fc.attitude.rate_y_tc = float(fc.params.get("PILOT_Y_RATE_TC"))
        return True

    def load_run_params(self) -> None:
        self.p_thr_filt = float(self.params.get("PILOT_THR_FILT"))

    def run(self, fc) -> None:
        att, rc = fc.attitude, fc.rc
        amax = att.lean_angle_max_rad()
        roll, pitch = rc.get_pilot_desired_lean_angles(amax, amax)
        yaw_rate = rc.get_pilot_desired_yaw_rate()
        thr = rc.get_pilot_desired_throttle(fc.motors.get_throttle_hover())
        thr = self.manual_spool_and_resets(fc, thr)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(roll, pitch, yaw_rate)
        att.set_throttle_out(thr, True, self.p_thr_filt)
