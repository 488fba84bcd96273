"""In-flight commands of the commands unit: CONDITION_YAW and RUN_PREARM_CHECKS.

A mixin of ``commands.Commands`` (it uses ``self.fc``, ``self.say`` and ``Refused``), as
ArduCopter's GCS_Mavlink.cpp / GCS_Common.cpp handle them:

* MAV_CMD_CONDITION_YAW: param1 heading 0..360 deg, param2 rate deg/s (0 = ATC_SLEW_YAW),
  param3 direction (-1 ccw, 1 cw, 0 shortest), param4 0 absolute / 1 relative. Out of those
  ranges: FAILED. Else ACCEPTED in any mode (ArduCopter sets its shared AutoYaw); only GUIDED
  turns (``fc.modes[GUIDED].set_fixed_yaw``).
* MAV_CMD_RUN_PREARM_CHECKS: TEMPORARILY_REJECTED while armed; else the pre-arm checks run and
  a failure is reported as "PreArm: <reason>" (MAV_SEVERITY_CRITICAL); ACCEPTED either way.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.link.protocols.preflight import Refused, as_int

C = mavlink2
ACCEPTED, FAILED, TEMPORARILY_REJECTED = C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_FAILED, C.MAV_RESULT_TEMPORARILY_REJECTED


class FlightCommands:
    def condition_yaw(self, link, k) -> int:
        if not (0.0 <= k.p1 <= 360.0 and k.p4 in (0.0, 1.0)):
            raise Refused(FAILED, f"Condition yaw: heading {k.p1:g} deg (0..360) or param4 {k.p4:g} (0 or 1) refused")
        fc = self.fc
        if fc.mode_num == M.GUIDED:
            fc.modes[M.GUIDED].set_fixed_yaw(fc, float(k.p1), float(k.p2), as_int(k.p3), k.p4 == 1.0)
        return ACCEPTED

    def run_prearm_checks(self, link, k) -> int:
        fc = self.fc
        if fc.armed:
            return TEMPORARILY_REJECTED
        why = fc.arming.pre_arm_checks(fc)
        if why:
            self.say(f"PreArm: {why}", C.MAV_SEVERITY_CRITICAL)
        return ACCEPTED
