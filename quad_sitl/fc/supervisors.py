"""The supervisors of the flight controller's tick (ArduCopter motors.cpp, radio.cpp,
events.cpp, crash_check.cpp).

A mixin of ``FlightController`` (controller.py): the methods use its state (``rc``, ``arming``,
``attitude``, ``motors``, ``land``, ``est``, ``mode`` ...). Each check tests its usual outcome
(nothing to do, a timer reset) first. Parameters they read every tick are cached by
``FlightController._load_cfg``.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from mavlink_defs.log_formats import LogErrorSubsystem
from quad_sitl.fc.arming import SEV_CRITICAL, SEV_WARNING
from quad_sitl.fc.control_math import RAD2DEG
from quad_sitl.fc.land_detector import LARGE_ANGLE_ERROR_DEG, LARGE_ANGLE_REQUEST_DEG

SEV_EMERGENCY = 0
CRASH_TRIGGER_S = 2.0          # CRASH_CHECK_TRIGGER_SEC
CRASH_ANGLE_DEVIATION_DEG = 30.0
CRASH_ANGLE_MIN_DEG = 15.0
CRASH_ACCEL_MAX = 3.0          # m/s^2
LAND_CHECK_ACCEL_MOVING = 3.0  # m/s^2
STICK_ARM_S = 2.0              # ARM_DELAY / DISARM_DELAY of arm_motors_check (20 x 0.1 s)
FS_OPTION_CONTINUE_IF_LANDING = 8
# Copter::FailsafeAction (the values of BATT_FS_LOW_ACT / BATT_FS_CRT_ACT)
FS_ACT_NONE, FS_ACT_LAND, FS_ACT_RTL, FS_ACT_SMARTRTL_OR_RTL, FS_ACT_SMARTRTL_OR_LAND, FS_ACT_TERMINATE, \
    FS_ACT_AUTO_LAND_START_OR_RTL, FS_ACT_BRAKE_OR_LAND = range(8)
# FS_THR_ENABLE -> action (failsafe_radio_on_event); 2 (continue mission) is RTL outside AUTO
FS_THR_ACTIONS = {0: FS_ACT_NONE, 1: FS_ACT_RTL, 2: FS_ACT_RTL, 3: FS_ACT_LAND, 4: FS_ACT_SMARTRTL_OR_RTL,
                  5: FS_ACT_SMARTRTL_OR_LAND, 6: FS_ACT_AUTO_LAND_START_OR_RTL, 7: FS_ACT_BRAKE_OR_LAND}
ERR_OCCURRED, ERR_RESOLVED, ERR_CRASH = 1, 0, 1
FLT_EPSILON = 1.1920929e-07  # cm/s: the climb target must be exactly zero to learn the hover throttle
HOVER_LEARN_MAX_TILT = math.radians(5.0)


class Supervisors:
    __slots__ = ()

    # --- supervisors ---------------------------------------------------------------------------------
    def _update_auto_armed(self) -> None:
        """Copter::update_auto_armed: set once armed with the throttle up; cleared on disarm,
        and by a zero throttle in a manual-throttle mode (not in radio failsafe)."""
        armed, rc = self.arming.armed, self.rc
        if self.auto_armed:
            if not armed or (self.mode.has_manual_throttle and rc.throttle_zero and not self.failsafe_radio):
                self.auto_armed = False
        elif armed and not rc.throttle_zero:
            self.auto_armed = True

    def _update_throttle_mix(self, lean_deg: float, err_deg: float, acc_len: float) -> None:
        """Copter::update_throttle_mix: favour attitude on the ground and while manoeuvring."""
        att, mode = self.attitude, self.mode
        if not self.arming.armed or self.land.land_complete:
            att.set_throttle_mix_min()
        elif mode.has_manual_throttle:
            if self.rc.throttle_in <= 0:
                att.set_throttle_mix_min()
            else:
                att.set_throttle_mix_man()
        else:
            pz = self.pos_z
            if ((lean_deg > LARGE_ANGLE_REQUEST_DEG and not mode.is_landing) or err_deg > LARGE_ANGLE_ERROR_DEG
                    or acc_len > LAND_CHECK_ACCEL_MOVING or pz.vel_desired >= 0.0):
                att.set_throttle_mix_max(pz.vel_z_control_ratio)
            else:
                att.set_throttle_mix_min()

    def _update_throttle_hover(self) -> None:
        """Copter::update_throttle_hover: learn the hover throttle in level, steady flight with a
        zero climb target, armed and flying in an altitude-controlled mode."""
        if not self.arming.armed or self.land.land_complete or self.mode.has_manual_throttle:
            return
        # (abs(x) < c written as -c < x < c; the climb target is tested as a float32 is_zero)
        vel_desired = self.pos_z.vel_desired
        if vel_desired >= FLT_EPSILON or vel_desired <= -FLT_EPSILON:
            return
        est, motors, tilt = self.est, self.motors, HOVER_LEARN_MAX_TILT
        if (motors.get_throttle() > 0.0 and -0.6 < est.climb_m_s < 0.6
                and -tilt < est.roll < tilt and -tilt < est.pitch < tilt):
            motors.update_throttle_hover(self.dt)

    def _stick_arming(self, dt: float) -> None:
        """arm_motors_check: throttle down + full right yaw 2 s arms, full left 2 s disarms
        (called while the throttle is down and the yaw stick beyond 4000 of 4500)."""
        rudder = self._arming_rudder
        rc = self.rc
        yaw = rc.yaw_in
        if rudder == 0 or rc.no_input():
            self._stick_arm_t = 0.0
            return
        if yaw < 0 and (rudder != 2 or (not self.mode.has_manual_throttle and not self.land_complete)):
            self._stick_arm_t = 0.0
            return
        before = self._stick_arm_t
        self._stick_arm_t += dt
        if before < STICK_ARM_S <= self._stick_arm_t:   # fire once per stick hold
            if yaw > 0 and not self.armed:
                if not self.arm(False, "rc")[0]:
                    self._stick_arm_t = 0.0              # retry after another 2 s, as ArduPilot
            elif yaw < 0 and self.armed:
                self.disarm(False, "rc")

    def _should_disarm_on_failsafe(self) -> bool:
        if self.mode.number in (M.STABILIZE, M.ACRO):
            return self.rc.throttle_zero or self.land_complete
        return self.land_complete

    def _failsafe_land(self, reason: str) -> None:
        """set_mode_land_with_pause."""
        if self.set_mode(M.LAND, reason=reason)[0]:
            self.modes[M.LAND].set_land_pause(True)

    def _failsafe_action(self, action: int, reason: str) -> None:
        """Copter::do_failsafe_action. RTL needs a position estimate and a home (set_mode
        refuses it otherwise) and falls back to LAND; SmartRTL needs its path (else RTL or LAND,
        with ArduCopter's texts); AUTO is not emulated, so its action takes the RTL fallback."""
        if action == FS_ACT_NONE:
            return
        # (LAND while already in LAND: the pause ends at once, 4 s after the landing began)
        if action in (FS_ACT_SMARTRTL_OR_RTL, FS_ACT_SMARTRTL_OR_LAND):
            if self.set_mode(M.SMART_RTL, reason=reason)[0]:
                return
            then_rtl = action == FS_ACT_SMARTRTL_OR_RTL
            self.messages.append((SEV_WARNING, "SmartRTL Unavailable, Trying RTL Mode" if then_rtl
                                  else "SmartRTL Unavailable, Using Land Mode"))
            action = FS_ACT_RTL if then_rtl else FS_ACT_LAND
        if action == FS_ACT_TERMINATE:
            self.disarm(True, reason)
        elif action in (FS_ACT_RTL, FS_ACT_AUTO_LAND_START_OR_RTL):
            if not self.set_mode(M.RTL, reason=reason)[0]:
                self._failsafe_land(reason)
        elif action == FS_ACT_BRAKE_OR_LAND:
            if not self.set_mode(M.BRAKE, reason=reason)[0]:
                self.messages.append((SEV_WARNING, "Trying Land Mode"))
                self._failsafe_land(reason)
        else:                                   # LAND, unknown
            self._failsafe_land(reason)

    def _radio_failsafe_changed(self) -> None:
        """The radio failsafe (rc.failsafe) set or cleared since the last tick: act on it."""
        fs = self.rc.failsafe
        self.failsafe_radio = fs
        sub = int(LogErrorSubsystem.FAILSAFE_RADIO)
        if not fs:
            self.errors.append((sub, ERR_RESOLVED))
            self.messages.append((SEV_WARNING, "Radio Failsafe Cleared"))
            return
        self.errors.append((sub, ERR_OCCURRED))
        if not self.armed:
            return
        enable = int(self.params.get("FS_THR_ENABLE"))
        action = FS_THR_ACTIONS.get(enable, FS_ACT_LAND)
        if self._should_disarm_on_failsafe():
            self.messages.append((SEV_WARNING, "Radio Failsafe - Disarming"))
            self.disarm(True, "radio_failsafe")
            return
        if self.mode.is_landing and self.failsafe_battery:
            self.messages.append((SEV_WARNING, "Radio + Battery Failsafe - Continuing Landing"))
            action = FS_ACT_LAND
        elif self.mode.is_landing and int(self.params.get("FS_OPTIONS")) & FS_OPTION_CONTINUE_IF_LANDING:
            self.messages.append((SEV_WARNING, "Radio Failsafe - Continuing Landing"))
            action = FS_ACT_LAND
        else:
            self.messages.append((SEV_WARNING, "Radio Failsafe"))
        self._failsafe_action(action, "radio_failsafe")

    def _battery_failsafe_check(self, dt: float) -> None:
        """AP_BattMonitor low/critical voltage for BATT_LOW_TIMER s, or less than BATT_LOW_MAH /
        BATT_CRT_MAH remaining of BATT_CAPACITY (at once) -> BATT_FS_*_ACT (while armed)."""
        p = self.params
        # (at or above both thresholds both timers are zero: the usual case, tested first)
        if ((self.batt_voltage_v >= self._batt_fs_volt and self.batt_consumed_mah <= self._batt_fs_used_mah)
                or not self.arming.armed or self._batt_monitor == 0 or self.failsafe_battery == 2):
            self._batt_low_t = self._batt_crt_t = 0.0
            return
        v, timer = self.batt_voltage_v, self._batt_low_timer
        low, crt = self._batt_low_volt, self._batt_crt_volt
        self._batt_low_t = self._batt_low_t + dt if low > 0.0 and v < low else 0.0
        self._batt_crt_t = self._batt_crt_t + dt if crt > 0.0 and v < crt else 0.0
        low_cap, crt_cap = self.battery_capacity_low()
        level = 2 if self._batt_crt_t > timer or crt_cap else 1 if self._batt_low_t > timer or low_cap else 0
        if level <= self.failsafe_battery:
            return
        self.failsafe_battery = level
        kind = "critical" if level == 2 else "low"
        self.messages.append((SEV_CRITICAL, f"Battery 1 is {kind} {v:.2f}V used "
                              f"{self.batt_consumed_mah:.0f} mAh"))
        self.errors.append((int(LogErrorSubsystem.FAILSAFE_BATT), ERR_OCCURRED))
        action = int(p.get("BATT_FS_CRT_ACT" if level == 2 else "BATT_FS_LOW_ACT"))
        if self._should_disarm_on_failsafe():
            self.messages.append((SEV_WARNING, "Battery Failsafe - Disarming"))
            self.disarm(True, "battery_failsafe")
            return
        if (self.mode.is_landing and action != FS_ACT_NONE
                and int(p.get("FS_OPTIONS")) & FS_OPTION_CONTINUE_IF_LANDING):
            self.messages.append((SEV_WARNING, "Battery Failsafe - Continuing Landing"))
            action = FS_ACT_LAND
        else:
            self.messages.append((SEV_WARNING, "Battery Failsafe"))
        self._failsafe_action(action, "battery_failsafe")

    def battery_capacity_low(self) -> tuple[bool, bool]:
        """(low, critical): less than BATT_LOW_MAH / BATT_CRT_MAH left of BATT_CAPACITY (a
        monitor with current, BATT_MONITOR 4)."""
        if self._batt_monitor != 4:
            return False, False
        left = self._batt_capacity_mah - self.batt_consumed_mah
        return (0.0 < self._batt_low_mah and left < self._batt_low_mah,
                0.0 < self._batt_crt_mah and left < self._batt_crt_mah)

    def _crash_check(self, dt: float, err_deg: float | None = None, acc_len: float | None = None) -> None:
        """Lean > 15 deg, attitude error > 30 deg, not accelerating, for 2 s -> disarm.
        ``err_deg``, ``acc_len``: this tick's attitude error and filtered accel if known."""
        if ((err_deg is not None and err_deg <= CRASH_ANGLE_DEVIATION_DEG) or not self.arming.armed
                or self.land.land_complete or self._fs_crash_check == 0 or self.mode.number in (M.ACRO, M.FLIP)):
            self._crash_t = 0.0
            return
        acc = self.land.accel_filt_length if acc_len is None else acc_len
        if not acc >= CRASH_ACCEL_MAX:         # (the lean is only needed when not accelerating)
            c = math.cos(self.est.roll) * math.cos(self.est.pitch)
            c = c if c < 1.0 else 1.0
            lean = math.acos(c if c > -1.0 else -1.0) * RAD2DEG
        if acc >= CRASH_ACCEL_MAX or lean <= CRASH_ANGLE_MIN_DEG:
            self._crash_t = 0.0
            return
        err = self.attitude.get_att_error_angle_rad() * RAD2DEG if err_deg is None else err_deg
        if err <= CRASH_ANGLE_DEVIATION_DEG:
            self._crash_t = 0.0
            return
        self._crash_t += dt
        if self._crash_t >= CRASH_TRIGGER_S:
            self._crash_t = 0.0
            self.errors.append((int(LogErrorSubsystem.CRASH_CHECK), ERR_CRASH))
            self.messages.append((SEV_EMERGENCY, f"Crash: Disarming: AngErr={err:.0f}>"
                                  f"{CRASH_ANGLE_DEVIATION_DEG:.0f}, Accel={acc:.1f}<{CRASH_ACCEL_MAX:.1f}"))
            self.disarm(True, "crash")
