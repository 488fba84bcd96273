"""In-flight commands of the commands unit: CONDITION_YAW, RUN_PREARM_CHECKS, DO_AUX_FUNCTION,
DO_SET_SERVO, DO_PAUSE_CONTINUE.

A mixin of ``commands.Commands`` (it uses ``self.fc``, ``self.say`` and ``Refused``), as
ArduCopter's GCS_Mavlink.cpp / GCS_Common.cpp handle them:

* MAV_CMD_CONDITION_YAW: param1 heading 0..360 deg, param2 rate deg/s (0 = ATC_SLEW_YAW),
  param3 direction (-1 ccw, 1 cw, 0 shortest), param4 0 absolute / 1 relative. Out of those
  ranges: FAILED. Else ACCEPTED in any mode (ArduCopter sets its shared AutoYaw); only GUIDED
  turns (``fc.modes[GUIDED].set_fixed_yaw``).
* MAV_CMD_RUN_PREARM_CHECKS: TEMPORARILY_REJECTED while armed; else the pre-arm checks run and
  a failure is reported as "PreArm: <reason>" (MAV_SEVERITY_CRITICAL); ACCEPTED either way.
* MAV_CMD_DO_AUX_FUNCTION (GCS_MAVLINK::handle_do_aux_function): param1 the RCx_OPTION function,
  param2 the switch position 0 low, 1 middle, 2 high (> 2: DENIED). Emulated: the mode
  functions (high: that mode; low or middle while in it: back to the mode switch's mode, as
  RC_Channel_Copter::do_aux_function_change_mode; ACCEPTED even if the mode refuses), ARMDISARM
  (153: high arms, low disarms) and DISARM (81, high). Others FAILED: "Invalid channel option"
  for a number ArduCopter does not know (as the 4.5.7 binary for 9999), "not emulated" else.
* MAV_CMD_DO_SET_SERVO (ServoRelayEvents::do_set_servo): param1 output 1..16, param2 PWM. An
  output with a function (the motors on 1..4, a pass-through) is FAILED "ServoRelayEvent: Channel
  N is already in use" (as the binary for channel 1); one without (SERVOn_FUNCTION 0) is set
  (``fc.servo.set_servo``) and reported in SERVO_OUTPUT_RAW; others FAILED.
* MAV_CMD_DO_PAUSE_CONTINUE (GCS_MAVLINK_Copter::handle_command_pause_continue): param1 0 pauses,
  1 resumes the mode (``fc.mode.pause(fc)`` / ``resume(fc)``: GUIDED stops and holds); a mode
  without it FAILED "Failed to pause" / "Failed to resume" (as the binary in ALT_HOLD); other
  param1 DENIED.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.link.protocols.preflight import Refused, as_int

C = mavlink2
ACCEPTED, FAILED, TEMPORARILY_REJECTED = C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_FAILED, C.MAV_RESULT_TEMPORARILY_REJECTED


# RC_Channel::AUX_FUNC numbers of the mode functions
AUX_MODES = {4: M.RTL, 16: M.AUTO, 18: M.LAND, 33: M.BRAKE, 42: M.SMART_RTL, 52: M.ACRO, 55: M.GUIDED,
             56: M.LOITER, 68: M.STABILIZE, 69: M.POSHOLD, 70: M.ALT_HOLD, 72: M.CIRCLE, 73: M.DRIFT}
AUX_DISARM, AUX_ARMDISARM = 81, 153
AUX_HIGH = 2
SERVO_OUTPUTS = 16
AUX_SCRIPTING = range(300, 308)     # ArduCopter 4.5's AUX_FUNC: 0..180 and SCRIPTING_1..8
AUX_KNOWN_MAX = 180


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

    def aux_function(self, link, k) -> int:
        if not (k.p2 <= 2 and k.p1 <= 65535):
            raise Refused(C.MAV_RESULT_DENIED, f"Aux function: switch position {k.p2:g} (0..2) or function {k.p1:g}")
        fn, pos = as_int(k.p1), as_int(k.p2)
        fc = self.fc
        if fn in AUX_MODES:
            if pos == AUX_HIGH:
                fc.set_mode(AUX_MODES[fn], reason="rc")
            elif fc.mode_num == AUX_MODES[fn]:
                fc.rc.reset_mode_switch()
            return ACCEPTED
        if fn == AUX_ARMDISARM:
            if pos == AUX_HIGH:
                fc.arm(method="auxswitch")
            else:
                fc.disarm(force=True, reason="auxswitch")    # not a GCS disarm: allowed in flight
            return ACCEPTED
        if fn == AUX_DISARM:
            if pos == AUX_HIGH:
                fc.disarm(force=True, reason="auxswitch")
            return ACCEPTED
        if fn > AUX_KNOWN_MAX and fn not in AUX_SCRIPTING:
            raise Refused(FAILED, f"Invalid channel option ({fn})")
        raise Refused(FAILED, f"Aux function {fn} not emulated")

    def set_servo(self, link, k) -> int:
        n, pwm = as_int(k.p1), as_int(k.p2)
        if not 1 <= n <= SERVO_OUTPUTS:
            raise Refused(FAILED, f"ServoRelayEvent: no output {n}")
        if not self.fc.servo.set_servo(n, min(max(pwm, 0), 65535)):
            raise Refused(FAILED, f"ServoRelayEvent: Channel {n} is already in use")
        return ACCEPTED

    def pause_continue(self, link, k) -> int:
        what = as_int(k.p1)
        if what not in (0, 1):
            raise Refused(C.MAV_RESULT_DENIED, f"Pause/continue: param1 {k.p1:g} is neither 0 (pause) nor 1 (resume)")
        fc = self.fc
        fn = getattr(fc.mode, "pause" if what == 0 else "resume", None)
        if fn is None or not fn(fc):
            raise Refused(FAILED, "Failed to pause" if what == 0 else "Failed to resume")
        return ACCEPTED
