"""The preflight commands of the commands unit: reboot, PREFLIGHT_CALIBRATION, DO_MOTOR_TEST.

A mixin of ``commands.Commands`` (it uses ``self.fc``, ``self.server`` and ``self.say``); it
also holds ``Refused`` (a refusal: MAV_RESULT + STATUSTEXT) and ``as_int`` that both use.

* MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: param1 1 (or 3, bootloader) -> ``server.request_reboot()``
  after the ACK (the run loop rebuilds the vehicle from the saved params); refused (FAILED)
  while armed unless param4 is ArduPilot's 20190226; other param1 values UNSUPPORTED.
* MAV_CMD_PREFLIGHT_CALIBRATION, MAV_CMD_ACCELCAL_VEHICLE_POS and the compass calibration
  commands (DO_START/ACCEPT/CANCEL_MAG_CAL): handed to the calibration unit (calibration.py).
* MAV_CMD_DO_MOTOR_TEST (Mission Planner's Motor Test screen): param1 motor in test order
  (1..4, A..D clockwise from front right), param2 throttle type (percent, PWM, pilot stick),
  param3 value, param4 seconds, param5 motor count (a sequence: each next motor after the
  previous one's time, as ArduPilot), landed only, armed or not (fc/motor_test.py).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.fc.motor_test import MOTOR_TEST_TIMEOUT_S

C = mavlink2
ACCEPTED, DENIED, UNSUPPORTED, FAILED = (C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_DENIED, C.MAV_RESULT_UNSUPPORTED,
                                         C.MAV_RESULT_FAILED)
REBOOT_WHILE_ARMED = 20190226.0                     # param4 that allows a reboot while armed
SEV_INFO = C.MAV_SEVERITY_INFO


def as_int(x) -> int:
    """A command parameter as an int; NaN/inf/out of int64 is refused (DENIED)."""
    try:
        v = float(x)
        if not math.isfinite(v) or abs(v) >= 2.0**63:
            raise ValueError
    except (TypeError, ValueError):
        raise Refused(DENIED, f"Command parameter {x} is not a number") from None
    return int(v)


class Refused(Exception):
    """A refusal: MAV_RESULT and the STATUSTEXT reason."""

    def __init__(self, result: int, text: str):
        super().__init__(text)
        self.result, self.text = result, text


class PreflightCommands:
    _texts: int

    def reboot(self, link, k) -> int:
        if k.p1 not in (1.0, 3.0):
            raise Refused(UNSUPPORTED, f"Reboot: param1 {k.p1:g} unsupported (1 = reboot autopilot)")
        if self.fc.armed and k.p4 != REBOOT_WHILE_ARMED:
            raise Refused(FAILED, "Reboot refused: vehicle armed")
        self.say("Rebooting: restarting with the saved parameters", SEV_INFO)
        self.server.request_reboot()
        return ACCEPTED

    def calibration(self, link, k) -> int:
        """MAV_CMD_PREFLIGHT_CALIBRATION: the calibration unit runs it (calibration.py)."""
        return self._calibration_unit().preflight(link, k)

    def _calibration_unit(self):
        unit = self.server.protocol("calibration")
        if unit is None:
            raise Refused(UNSUPPORTED, "Calibration: not available")
        return unit

    def motor_test(self, link, k) -> int:
        """MAV_CMD_DO_MOTOR_TEST: seq (test order 1..4), throttle type, value, timeout, motor count."""
        fc = self.fc
        n = getattr(getattr(fc, "motors", None), "num_motors", 4)
        seq, kind, value, seconds = as_int(k.p1), as_int(k.p2), float(k.p3), float(k.p4)
        count = max(as_int(k.p5), 1)
        if not 1 <= seq <= n:
            raise Refused(DENIED, f"Motor Test: motor {seq} invalid (1..{n})")
        if not (math.isfinite(value) and math.isfinite(seconds)):
            raise Refused(DENIED, "Motor Test: bad throttle or timeout")
        if kind == C.MOTOR_TEST_THROTTLE_PERCENT:
            pct = value
        elif kind == C.MOTOR_TEST_THROTTLE_PWM:
            lo = float(self.server.params.get("MOT_PWM_MIN")) or 1000.0
            hi = float(self.server.params.get("MOT_PWM_MAX")) or 2000.0
            pct = (value - lo) * 100.0 / (hi - lo) if hi > lo else 0.0
        elif kind in (C.MOTOR_TEST_THROTTLE_PILOT, C.MOTOR_TEST_COMPASS_CAL):
            pct = fc.rc.throttle_in / 10.0
        else:
            raise Refused(DENIED, f"Motor Test: throttle type {kind} unknown")
        if not fc.land_complete:
            raise Refused(FAILED, "Motor Test: vehicle not landed")
        pct = min(max(pct, 0.0), 100.0)
        seconds = min(max(seconds, 0.0), MOTOR_TEST_TIMEOUT_S)
        running = fc.motor_test_active
        ok, why = fc.motor_test(seq, pct, seconds, count)
        if not ok:
            raise Refused(FAILED, why or "Motor Test: refused")
        if seconds > 0.0 and not running:
            self.say("starting motor test", SEV_INFO)
        return ACCEPTED

    def update(self, now_us: int) -> None:
        self._texts = 0
