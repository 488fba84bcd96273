"""Arming, disarming and auto-disarm as ArduCopter does them (AP_Arming.cpp,
AP_Arming_Copter.cpp, motors.cpp auto_disarm_check).

``arm(fc, force, method)``:
  force  -> only the mandatory checks (AHRS healthy, altitude estimate for non-manual
            throttle modes, position for GPS modes), as MAV_CMD_COMPONENT_ARM_DISARM with
            param2 = 2989 does
  normal -> pre-arm checks (gated by ARMING_CHECK bits) then arm checks (mode armable,
            lean angle, throttle not too high)
A failure returns (False, "PreArm: <why>") and queues the text at severity CRITICAL.
(ArduPilot prefixes the arm-time checks with "Arm: "; we use "PreArm: " for all of them,
as docs/ARCHITECTURE.md asks.)

Calibration state enters the pre-arm checks through ``set_blocker(key, check_bit, text)`` /
``clear_blocker(key)``: a calibration in progress or failed (link/protocols/calibration.py)
refuses arming under its ARMING_CHECK bit ("RC calibrating", "Compass calibration running", ...).
An accelerometer whose INS_ACCOFFS are all exactly zero (or INS_ACCSCAL all zero) was never
calibrated, as AP_InertialSensor::accel_calibrated_ok_all reads them: "3D Accel calibration
needed" under the INS bit (4.5.7 binary: one zero axis passes, scales of exactly 1 pass).

``disarm(fc, force, method)``: from a ground station only when landed unless forced.
``auto_disarm_check(fc, dt)``: DISARM_DELAY seconds after landing with the throttle low.
"""

from __future__ import annotations

import math

from mavlink_defs.log_formats import LogEvent
from mavlink_defs.params import group
from quad_sitl.fc.motors import check_mot_pwm_params

PARAM_GROUP = group("DISARM_DELAY", "PILOT_THR_BHV")    # what the per-tick auto-disarm check reads
# AP_Arming::ArmingChecks bits (ARMING_CHECK)
CHECK_ALL = 1
CHECK_BARO = 2
CHECK_COMPASS = 4
CHECK_GPS = 8
CHECK_INS = 16
CHECK_PARAMETERS = 32
CHECK_RC = 64
CHECK_VOLTAGE = 128
CHECK_BATTERY = 256

# AP_Arming::Method (ARM.Method); keys are the method strings of the FC API
METHODS = {
    "rc": 0, "rudder": 0, "mavlink": 1, "auxswitch": 2, "motortest": 3, "scenario": 4,
    "battery_failsafe": 7, "crash": 12, "landed": 13, "mission_exit": 14, "fence_breach": 15, "radio_failsafe": 16,
    "disarm_delay": 17,
    "unknown": 100,
}
GCS_METHODS = ("mavlink", "scenario")
# disarms the firmware itself decides on: never refused
INTERNAL_METHODS = ("landed", "mission_exit", "disarm_delay", "crash", "radio_failsafe", "battery_failsafe",
                    "motortest", "fence_breach")

SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6


class Arming:
    def __init__(self, params):
        self.params = params
        self.armed = False
        self.last_method = "unknown"
        self.messages: list[tuple[int, str]] = []
        self.events: list[int] = []
        # ARM log records: (arm_state, arming_checks, forced, method_id)
        self.records: list[tuple[int, int, int, int]] = []
        self._disarm_timer = 0.0
        self._blockers: dict[str, tuple[int, str]] = {}    # key -> (ARMING_CHECK bit, reason)
        self._load_disarm_params()
        params.subscribe_group(PARAM_GROUP, self._load_disarm_params)

    def _load_disarm_params(self) -> None:
        self._delay = min(max(float(self.params.get("DISARM_DELAY")), 0.0), 127.0)
        self._thr_bhv = int(self.params.get("PILOT_THR_BHV"))

    def set_blocker(self, key: str, check_bit: int, text: str) -> None:
        """Refuse arming with ``text`` while ``key`` is set and ARMING_CHECK has ``check_bit``."""
        self._blockers[key] = (check_bit, text)

    def clear_blocker(self, key: str) -> None:
        self._blockers.pop(key, None)

    def _check(self, bit: int) -> bool:
        checks = int(self.params.get("ARMING_CHECK"))
        return bool(checks & CHECK_ALL) or bool(checks & bit)

    # --- the checks: each returns None (pass) or the failure text -----------------------------
    def mandatory_checks(self, fc):
        if not fc.est.healthy:
            return "AHRS not healthy"
        why = self._gps_checks(fc)
        if why:
            return why
        if not fc.mode.has_manual_throttle and not fc.est.healthy:
            return "Need Alt Estimate"
        return None

    def pre_arm_checks(self, fc):
        p = self.params
        if not fc.est.healthy:
            return "AHRS not healthy"
        if self._check(CHECK_INS):
            if not self._accel_calibrated():
                return "3D Accel calibration needed"
            r = fc.est
            if not (math.isfinite(r.roll) and math.isfinite(r.pitch)):
                return "EKF attitude is bad"
        for bit, text in self._blockers.values():
            if self._check(bit):
                return text
        if self._check(CHECK_RC):
            why = self._rc_checks(fc)
            if why:
                return why
        if self._check(CHECK_BATTERY):
            why = self._battery_checks(fc)
            if why:
                return why
        if self._check(CHECK_PARAMETERS):
            why = self._parameter_checks()
            if why:
                return why
        if self._check(CHECK_GPS):
            why = self._gps_checks(fc)
            if why:
                return why
        if int(p.get("ARMING_CHECK")) != 0:
            why = fc.fence.pre_arm_check(fc)
            if why:
                return why
        if int(p.get("FS_THR_ENABLE")) != 0 and self._check(CHECK_RC):
            if not fc.rc.has_seen_rc:
                return "RC not found"
            if fc.rc.throttle_pwm < float(p.get("FS_THR_VALUE")):
                return "Throttle below failsafe"
        return None

    def _accel_calibrated(self) -> bool:
        """Exactly-zero offsets (or scales) on all three axes: the calibration was never saved."""
        p = self.params
        return not (all(p.get(f"INS_ACCOFFS_{ax}") == 0.0 for ax in "XYZ")
                    or all(p.get(f"INS_ACCSCAL_{ax}") == 0.0 for ax in "XYZ"))

    @staticmethod
    def _gps_checks(fc):
        """AP_Arming_Copter::mandatory_gps_checks: a GPS mode, or a circle/polygon fence, needs a
        position estimate."""
        if fc.est.gps_ok:
            return None
        if fc.mode.requires_gps:
            return "Need Position Estimate"
        if fc.fence.requires_position():
            return "Fence enabled, need position estimate"
        return None

    def _rc_checks(self, fc):
        p = self.params
        for n in (fc.rc.ch_roll.n, fc.rc.ch_pitch.n, fc.rc.ch_thr.n, fc.rc.ch_yaw.n):
            lo, trim, hi = p.get(f"RC{n}_MIN"), p.get(f"RC{n}_TRIM"), p.get(f"RC{n}_MAX")
            if lo > 1300:
                return f"RC{n}_MIN is greater than 1300"
            if hi < 1700:
                return f"RC{n}_MAX is less than 1700"
            if trim < lo:
                return f"RC{n}_TRIM is lower than MIN"
            if trim > hi:
                return f"RC{n}_TRIM is greater than MAX"
        return None

    def _battery_checks(self, fc):
        p = self.params
        if int(p.get("BATT_MONITOR")) == 0:
            return None
        v = fc.batt_voltage_v
        arm_v = float(p.get("BATT_ARM_VOLT"))
        if arm_v > 0.0 and v < arm_v:
            return "Battery 1 below minimum arming voltage"
        arm_mah = float(p.get("BATT_ARM_MAH"))
        if arm_mah > 0.0 and int(p.get("BATT_MONITOR")) == 4 and \
                float(p.get("BATT_CAPACITY")) - fc.batt_consumed_mah < arm_mah:
            return "Battery 1 below minimum arming capacity"
        low_cap, crt_cap = fc.battery_capacity_low()
        low_v = float(p.get("BATT_LOW_VOLT"))
        if fc.failsafe_battery or (low_v > 0.0 and v < low_v):
            return "Battery 1 low voltage failsafe"
        if low_cap:
            return "Battery 1 low capacity failsafe"
        crt_v = float(p.get("BATT_CRT_VOLT"))
        if crt_v > 0.0 and v < crt_v:
            return "Battery 1 critical voltage failsafe"
        if crt_cap:
            return "Battery 1 critical capacity failsafe"
        low_mah, crt_mah = float(p.get("BATT_LOW_MAH")), float(p.get("BATT_CRT_MAH"))
        if low_mah > 0.0 and crt_mah > 0.0 and low_mah < crt_mah:
            return "Battery 1 capacity failsafe critical >= low"
        return None

    def _parameter_checks(self):
        p = self.params
        if int(p.get("FS_THR_ENABLE")) != 0:
            fs = float(p.get("FS_THR_VALUE"))
            thr_min = float(p.get(f"RC{int(p.get('RCMAP_THROTTLE'))}_MIN"))
            if thr_min <= fs + 10.0 or fs < 910.0:
                return "Check FS_THR_VALUE"
        am = float(p.get("ANGLE_MAX"))
        if am < 1000.0 or am > 8000.0:
            return "Check ANGLE_MAX"
        if float(p.get("PILOT_SPEED_UP")) <= 0.0:
            return "Check PILOT_SPEED_UP"
        for ax in ("RLL", "PIT"):
            if float(p.get("ACRO_BAL_" + ("ROLL" if ax == "RLL" else "PITCH"))) > float(p.get(f"ATC_ANG_{ax}_P")):
                return "Check ACRO_BAL_" + ("ROLL" if ax == "RLL" else "PITCH")
        for ax in ("RLL", "PIT", "YAW"):
            if float(p.get(f"ATC_ANG_{ax}_P")) <= 0.0:
                return f"Bad parameter: ATC_ANG_{ax}_P must be > 0"
        for name in ("PSC_POSZ_P", "PSC_VELZ_P", "PSC_ACCZ_P", "PSC_ACCZ_I"):
            if float(p.get(name)) <= 0.0:
                return f"Bad parameter: {name} must be > 0"
        if not check_mot_pwm_params(float(p.get("MOT_PWM_MIN")), float(p.get("MOT_PWM_MAX"))):
            return "Motors: Check MOT_PWM_MIN and MOT_PWM_MAX"
        return None

    def arm_checks(self, fc, method: str):
        if not fc.est.healthy:
            return "AHRS not healthy"
        if not fc.mode.allows_arming:
            return f"{fc.mode.name} mode not armable"
        if int(self.params.get("ARMING_CHECK")) == 0:
            return None
        if self._check(CHECK_INS):
            c = math.cos(fc.est.roll) * math.cos(fc.est.pitch)
            lean_cd = math.degrees(math.acos(max(-1.0, min(1.0, c)))) * 100.0
            if lean_cd > float(self.params.get("ANGLE_MAX")):
                return "Leaning"
        if self._check(CHECK_RC):
            # above the top of the mid-stick dead band is always too high; manual modes need zero
            if fc.rc.get_pilot_desired_climb_rate() > 0.0:
                return "Throttle too high"
            if fc.mode.has_manual_throttle and fc.rc.throttle_in > 0:
                return "Throttle too high"
        return None

    # --- arm / disarm ---------------------------------------------------------------------------
    def arm(self, fc, force: bool = False, method: str = "rc"):
        if self.armed:
            return True, "already armed"
        if force:
            why = self.mandatory_checks(fc)
        else:
            why = self.pre_arm_checks(fc) or self.arm_checks(fc, method)
        if why:
            text = "PreArm: " + why
            self.messages.append((SEV_CRITICAL, text))
            return False, text
        self.armed = True
        self.last_method = method
        self._disarm_timer = 0.0
        if not force and int(self.params.get("ARMING_CHECK")) == 0:
            self.messages.append((SEV_WARNING, "Warning: Arming Checks Disabled"))
        self.messages.append((SEV_INFO, "Arming motors"))
        self.events.append(int(LogEvent.ARMED))
        self.records.append((1, int(self.params.get("ARMING_CHECK")), int(bool(force)),
                             METHODS.get(method, 100)))
        return True, ""

    def disarm(self, fc, force: bool = False, method: str = "mavlink"):
        if not self.armed:
            return True, "already disarmed"
        if not force and method not in INTERNAL_METHODS and not fc.land_complete:
            # ArduCopter ignores a GCS disarm in flight (the command is answered FAILED);
            # the rudder stick may disarm in flight only in manual-throttle modes
            if method not in ("rc", "rudder") or not fc.mode.has_manual_throttle:
                return False, "Disarm refused: vehicle is flying"
        self.armed = False
        self.last_method = method
        if method != "motortest":       # motor_test_stop turns the motors off without the text
            self.messages.append((SEV_INFO, "Disarming motors"))
        self.events.append(int(LogEvent.DISARMED))
        self.records.append((0, int(self.params.get("ARMING_CHECK")), int(bool(force)),
                             METHODS.get(method, 100)))
        return True, ""

    def auto_disarm_check(self, fc, dt: float) -> bool:
        """Disarm after DISARM_DELAY s landed with the throttle low; True when it disarmed."""
        if not fc.land.land_complete:           # flying: the usual case
            self._disarm_timer = 0.0
            return False
        delay = self._delay
        if not self.armed or delay == 0.0:
            self._disarm_timer = 0.0
            return False
        rc = fc.rc
        if fc.mode.has_manual_throttle or not (self._thr_bhv & 1):
            thr_low = rc.throttle_zero
        else:   # sprung throttle stick: anything up to the top of the dead band counts as low
            thr_low = rc.throttle_in <= rc.throttle_mid + rc.thr_dz
        if not thr_low or not fc.land_complete:
            self._disarm_timer = 0.0
            return False
        self._disarm_timer += dt
        if self._disarm_timer >= delay - 1e-9:
            self._disarm_timer = 0.0
            ok, _ = fc.disarm(force=True, reason="disarm_delay")
            return ok
        return False
