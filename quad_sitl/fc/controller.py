"""The flight controller: ArduCopter's fast loop and the small supervisors around it.

``update(time_us, frame, rc_channels)`` per 400 Hz tick, in this order:
  estimator -> RC read (radio failsafe, mode switch, stick arming) -> auto-armed flag ->
  flight mode run (attitude targets, throttle; PosControlZ in altitude modes) ->
  rate controller -> motors.output (PWM) -> land detector -> throttle mix -> hover learning
  -> crash check -> battery failsafe -> fence check (25 Hz, fence.py) -> SmartRTL path (3 Hz)
  -> auto-disarm -> telemetry -> servo outputs
and returns the PWMs of outputs 1..4, the simulated motors' wires (SERVOn_FUNCTION maps the
motor PWMs onto them; by default motor n on output n, servo_out.py). The supervisors (failsafes, crash check,
stick arming) are in supervisors.py; each tests its usual outcome (nothing to do) first.

``messages`` (severity, text), ``events`` (EV ids), ``mode_changes`` (mode, ModeReason),
``errors`` (ERR subsystem, code) and ``arm_records`` (ARM log rows) are appended to and left
for the logger/link to drain (clear them; do not rebind).
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from mavlink_defs.params import group
from quad_sitl.fc.arming import SEV_INFO, SEV_WARNING, Arming
from quad_sitl.fc.attitude import AttitudeControl
from quad_sitl.fc.camera import Camera
from quad_sitl.fc.estimator import Estimator
from quad_sitl.fc.fence import Fence
from quad_sitl.fc.land_detector import LandDetector
from quad_sitl.fc.mission import Mission
from quad_sitl.fc.modes import REGISTRY
from quad_sitl.fc.motor_test import MotorTest
from quad_sitl.fc.motors import MotorsMatrix
from quad_sitl.fc.pos_z import PosControlZ
from quad_sitl.fc.rc_input import RcInput
from quad_sitl.fc.servo_out import ServoOutputs
from quad_sitl.fc.smart_rtl_path import SmartRTLPath
from quad_sitl.fc.supervisors import Supervisors
from quad_sitl.fc.telemetry import BARO_ALT_M, Telemetry
from quad_sitl.geo import ne_from_latlon

PARAM_GROUP = group("ARMING_RUDDER", "FS_CRASH_CHECK", "BATT_")    # what _load_cfg reads


class FlightController(Supervisors):
    # CPython 3.11 keeps more than 30 instance attributes in a plain dict (slower loads and
    # stores); the attributes set in __init__ are slots. __dict__ stays for anything else.
    __slots__ = ("params", "dt", "est", "rc", "motors", "attitude", "pos_z", "land", "arming", "messages",
                 "events", "mode_changes", "errors", "arm_records", "telemetry", "time_us", "time_s", "servo",
                 "auto_armed", "failsafe_radio", "failsafe_battery", "batt_voltage_v", "batt_consumed_mah",
                 "_batt_low_t", "_batt_crt_t", "_crash_t", "_stick_arm_t", "_motor_test",
                 "_arming_rudder", "_fs_crash_check", "_batt_monitor", "_batt_low_timer", "_batt_low_volt",
                 "_batt_crt_volt", "_batt_fs_volt", "_batt_capacity_mah", "_batt_low_mah", "_batt_crt_mah",
                 "_batt_fs_used_mah", "modes", "mode", "mode_reason", "fence", "srtl_path", "frame", "__dict__")

    def __init__(self, params, home=(0.0, 0.0, 0.0), frame: str | None = None):
        self.params = params
        rate = float(params.get("SCHED_LOOP_RATE"))
        self.dt = dt = 1.0 / rate
        if frame is None:
            frame = "quad_plus" if int(params.get("FRAME_TYPE")) == 0 else "quad_x"
        self.est = Estimator(params, home[0], home[1], home[2])
        self.rc = RcInput(params)
        self.motors = MotorsMatrix(params, frame, rate)
        self.attitude = AttitudeControl(params, dt, self.motors)
        self.pos_z = PosControlZ(params, dt)
        self.pos_z.bind(self.est, self.motors, self.attitude)
        self.land = LandDetector(dt)
        self.arming = Arming(params)
        self.servo = ServoOutputs(params)
        self.fence = Fence(params)
        self.srtl_path = SmartRTLPath(params)
        self.messages: list[tuple[int, str]] = []
        self.events: list[int] = []
        self.mode_changes: list[tuple[int, int]] = []
        self.errors: list[tuple[int, int]] = []
        self.arm_records = self.arming.records
        self.mission = Mission(self.messages)       # the stored mission (AUTO executes it)
        self.camera = Camera(params)
        self.telemetry = Telemetry(self.attitude, self.motors, self.pos_z, self.est)
        self.motors.publish_telemetry_to(self.telemetry.values)
        self.time_us = 0
        self.time_s = 0.0
        self.frame = None
        self.auto_armed = False
        self.failsafe_radio = False
        self.failsafe_battery = 0          # 0 none, 1 low, 2 critical
        self.batt_voltage_v = 0.0
        self.batt_consumed_mah = 0.0
        self._batt_low_t = self._batt_crt_t = 0.0
        self._crash_t = 0.0
        self._stick_arm_t = 0.0
        self._motor_test = MotorTest(self.motors.num_motors)
        self._load_cfg()
        params.subscribe_group(PARAM_GROUP, self._load_cfg)
        self.modes = {n: cls() for n, cls in REGISTRY.items()}
        for mode in self.modes.values():
            mode.bind_params(params)
        self.mode = self.modes[M.STABILIZE]
        self.mode.init(self, True)
        self.mode_reason = M.MODE_REASONS["initialised"]    # ModeReason of the current mode
        self.mode_changes.append((M.STABILIZE, self.mode_reason))

    def _load_cfg(self) -> None:
        """Parameters the per-tick supervisors read, cached (again whenever one of them changes)."""
        p = self.params
        self._arming_rudder = int(p.get("ARMING_RUDDER"))
        self._fs_crash_check = int(p.get("FS_CRASH_CHECK"))
        self._batt_monitor = int(p.get("BATT_MONITOR"))
        self._batt_low_timer = float(p.get("BATT_LOW_TIMER"))
        self._batt_low_volt = float(p.get("BATT_LOW_VOLT"))
        self._batt_crt_volt = float(p.get("BATT_CRT_VOLT"))
        # at or above this voltage neither failsafe timer runs (-inf: both disabled)
        self._batt_fs_volt = max(v if v > 0.0 else -math.inf for v in (self._batt_low_volt, self._batt_crt_volt))
        # remaining-capacity failsafes (AP_BattMonitor, a monitor with current): above this many
        # mAh used one may trigger (inf: both off)
        self._batt_capacity_mah = float(p.get("BATT_CAPACITY"))
        self._batt_low_mah, self._batt_crt_mah = float(p.get("BATT_LOW_MAH")), float(p.get("BATT_CRT_MAH"))
        fs_mah = max(self._batt_low_mah, self._batt_crt_mah)
        self._batt_fs_used_mah = self._batt_capacity_mah - fs_mah if fs_mah > 0.0 and self._batt_monitor == 4 \
            else math.inf

    # --- state ------------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self.arming.armed

    @property
    def mode_num(self) -> int:
        return self.mode.number

    @property
    def mode_name(self) -> str:
        return self.mode.name

    @property
    def land_complete(self) -> bool:
        return self.land.land_complete

    @property
    def land_complete_maybe(self) -> bool:
        return self.land.land_complete_maybe

    def set_land_complete(self, b: bool) -> None:
        self.land.set_land_complete(b)

    # --- commands ------------------------------------------------------------------------------------
    def arm(self, force: bool = False, method: str = "rc"):
        if self._motor_test.active and not self.armed:
            return False, "PreArm: Motor test running"
        ok, reason = self.arming.arm(self, force, method)
        if ok and not self.motors.armed:
            self.motors.armed = True
            self._crash_t = 0.0
            if not self.home_locked:
                self.srtl_path.set_home(self)       # (with set_home_to_current_location)
            self._home_on_arming()
        self._drain()
        return ok, reason

    def disarm(self, force: bool = False, reason: str = "mavlink"):
        ok, why = self.arming.disarm(self, force, reason)
        if ok and self.motors.armed:
            self.motors.armed = False
            self.motors.save_learned_hover()
            self.auto_armed = False
            self.land.set_land_complete(True)
            for mode in self.modes.values():
                mode.on_disarm(self, mode is self.mode)
        self._drain()
        return ok, why

    def set_mode(self, mode, reason: str = "gcs"):
        """ArduCopter Copter::set_mode: number or name; (ok, reason text)."""
        if isinstance(mode, str):
            num = M.BY_NAME.get(mode.strip().upper().replace(" ", "_"))
            if num is None:
                return False, f"No such mode {mode}"
        else:
            num = int(mode)
        if num == self.mode.number:
            return True, ""
        new = self.modes.get(num)
        if new is None:
            text = f"No such mode {num}" if num not in M.MODES or num in M.NOT_BUILT else \
                f"Mode change to {M.MODES[num]} failed: not implemented"
            self.messages.append((SEV_WARNING, text))
            return False, text
        ignore_checks = not self.armed      # anything goes while disarmed; arming checks later
        why = None
        if not ignore_checks and new.requires_gps and not self.est.gps_ok:
            why = "requires position"
        elif not ignore_checks and not self.est.healthy and self.mode.has_manual_throttle \
                and not new.has_manual_throttle:
            why = "need alt estimate"
        elif not new.init(self, ignore_checks):
            why = "init failed"
        if why:
            text = f"Mode change to {new.display_name or new.name} failed: {why}"
            self.messages.append((SEV_WARNING, text))
            return False, text
        self.mode.exit(self)
        self.mode = new
        self.mode_reason = M.MODE_REASONS.get(reason, 0)
        self.mode_changes.append((num, self.mode_reason))
        self.fence.manual_recovery_start(self.time_s)   # any mode change while breached
        return True, ""

    def motor_test(self, seq: int, throttle_pct: float, duration_s: float, count: int = 1):
        """MAV_CMD_DO_MOTOR_TEST (test order seq 1..4, percent throttle, ``count`` motors in turn);
        the caller checks the vehicle is landed. Armed or not, as 4.5.7 (fc/motor_test.py)."""
        if not 1 <= int(seq) <= self.motors.num_motors:
            return False, "Motor Test: invalid motor"
        if duration_s <= 0.0:
            self._motor_test.stop()
            return True, ""
        self._motor_test.start(seq, throttle_pct, duration_s, count, self.armed, self.time_s)
        return True, ""

    @property
    def motor_test_active(self) -> bool:
        return self._motor_test.active

    # --- the tick --------------------------------------------------------------------------------------
    def update(self, time_us: int, frame, rc_channels) -> list:
        """One 400 Hz tick, in ArduCopter's fast-loop order; returns the PWMs of outputs 1..4.
        The steps that are rarely due test their guard here, one comparison each."""
        acc_len = self._read_sensors(time_us, frame)        # clock, estimator (+ land accel LPF), battery, AHRS
        self._read_radio(rc_channels)                       # RC, radio failsafe, mode switch, stick arming
        self.attitude.landed_gain_reduction(self.land.land_complete)
        self.mode.run(self)                                 # attitude targets, throttle (PosControlZ)
        if self.camera.trigger_dist_m > 0.0:
            self.camera.update(self)                        # distance-triggered camera shots
        pwm = self._run_rate_and_motors()                   # rate PIDs, mixer, linearisation, PWM
        lean_deg, err_deg = self.attitude.target_lean_and_error_deg()
        self.land.update(self, lean_deg, err_deg, acc_len)
        self._update_throttle_mix(lean_deg, err_deg, acc_len)
        self._update_throttle_hover()
        self._crash_check(self.dt, err_deg, acc_len)
        self._battery_failsafe_check(self.dt)
        if time_us >= self.fence.next_check_us:             # Copter::fence_check, 25 Hz
            self.fence.run(self)
        if time_us >= self.srtl_path.next_update_us:        # SmartRTL path, 3 Hz
            self.srtl_path.update(self, self.armed and self.mode.number != M.SMART_RTL)
        self.arming.auto_disarm_check(self, self.dt)
        if self.arming.messages or self.arming.events or self.land.events:
            self._drain()                                   # arming and land detector messages, events
        self._update_telemetry(frame)
        return self.servo.output(pwm, rc_channels)          # SRV_Channels: motors onto outputs 1..4

    def _read_sensors(self, time_us: int, frame) -> float:
        """Returns the land detector's filtered earth-frame acceleration (m/s^2), which the
        estimator's compiled step updates at the new attitude."""
        self.time_us = time_us
        self.frame = frame                  # this tick's SensorFrame (the camera's shots read it)
        self.time_s = self.pos_z.now_s = time_us * 1e-6
        px = self.__dict__.get("_pos_xy")
        if px is not None:
            px.now_s = self.time_s          # the clock pos_xy's readers would set (once a tick)
        est = self.est
        land = self.land
        acc_len = est.update(frame, self.dt, land.accel_filt, land.accel_alpha)
        self.batt_voltage_v = frame.batt_voltage_v
        self.batt_consumed_mah = frame.batt_consumed_mah
        self.attitude.update_ahrs_from(est)
        return acc_len

    def _read_radio(self, rc_channels) -> None:
        """radio.cpp read_radio, the radio failsafe, the mode switch, stick arming, auto-armed."""
        rc = self.rc
        rc.read(rc_channels, self.dt, self.arming.armed)
        if rc.failsafe != self.failsafe_radio:
            self._radio_failsafe_changed()
        pos = rc.read_mode_switch()
        if pos is not None:
            self.set_mode(int(self.params.get(f"FLTMODE{pos + 1}")), reason="rc")
        if rc.throttle_in <= 0 and not -4000 <= rc.yaw_in <= 4000:   # throttle down, yaw at one end
            self._stick_arming(self.dt)
        else:
            self._stick_arm_t = 0.0
        self._update_auto_armed()

    def _run_rate_and_motors(self) -> list:
        """Rate controller, then motors.output (or the motor test's outputs)."""
        est, motors = self.est, self.motors
        pwm = self.attitude.rate_controller_and_output(est.gyro_x, est.gyro_y, est.gyro_z, motors,
                                                       self.batt_voltage_v, self.dt)
        if self._motor_test.active:
            out, ended = self._motor_test.step(self.time_s, self.arming.armed)
            if out is not None:
                pwm = motors.motor_test(*out)
            elif ended:
                self._motor_test_stop()
        return pwm

    def _motor_test_stop(self) -> None:
        """motor_test_stop: the motors off, an armed vehicle disarmed (silently, as 4.5.7)."""
        self.messages.append((SEV_INFO, "finished motor test"))
        if self.armed:
            self.disarm(force=True, reason="motortest")

    def _update_telemetry(self, frame) -> None:
        """The 400 Hz values Python computes into the telemetry array (the rate-and-output kernel
        wrote its own; the rest is read from the components when asked)."""
        values = self.telemetry.values
        self.attitude.fill_telemetry(values)
        self.pos_z.fill_telemetry(values)
        values[BARO_ALT_M] = frame.baro_alt_m

    def _drain(self) -> None:
        am, ev = self.arming, self.events
        if am.messages:
            self.messages.extend(am.messages)
            am.messages.clear()
        if am.events:
            ev.extend(am.events)
            am.events.clear()
        if self.land.events:
            ev.extend(self.land.events)
            self.land.events.clear()

    # --- home and navigation (AP_AHRS home, AC_PosControl XY, AC_WPNav, GUIDED commands) -----------
    # Home is (lat_deg, lon_deg, alt_m AMSL). Until set it follows the first position fix; arming
    # moves it to the current location unless it was locked by set_home(..., lock=True).
    @property
    def home(self):
        h = self.__dict__.get("_home")
        if h is None and self.est.gps_ok:
            h = self._home = self.current_location()
        return h

    @property
    def home_locked(self) -> bool:
        return self.__dict__.get("_home_locked", False)

    def current_location(self):
        """(lat_deg, lon_deg, alt_m AMSL) of the estimate."""
        est = self.est
        return (est.lat_deg, est.lon_deg, est.home_alt_m + est.alt_m)

    def set_home(self, lat_deg: float, lon_deg: float, alt_m: float, lock: bool = True):
        """MAV_CMD_DO_SET_HOME (explicit location); (ok, reason). Refused more than 50 km from
        the estimator origin, as ArduPilot refuses a home far from the EKF origin."""
        vals = (float(lat_deg), float(lon_deg), float(alt_m))
        if not all(math.isfinite(v) for v in vals) or abs(vals[0]) > 90.0 or abs(vals[1]) > 180.0:
            return False, "invalid home location"
        n, e, _ = self.location_to_ned(*vals)
        if math.hypot(n, e) > 50000.0:
            return False, "home too far from EKF origin"
        self._home = vals
        self._home_locked = bool(lock)
        return True, ""

    def set_home_to_current(self, lock: bool = True):
        """MAV_CMD_DO_SET_HOME with param1 = 1; needs a position estimate."""
        if not self.est.gps_ok:
            return False, "no position estimate"
        return self.set_home(*self.current_location(), lock=lock)

    def _home_on_arming(self) -> None:
        if self.est.gps_ok and not self.home_locked:
            self._home = self.current_location()

    def location_to_ned(self, lat_deg: float, lon_deg: float, alt_m: float):
        """(n, e, d) m of a location from the estimator origin (the frame of est.pn/pe/pd)."""
        est = self.est
        n, e = ne_from_latlon(est.home_lat_deg, est.home_lon_deg, lat_deg, lon_deg)
        return n, e, -(alt_m - est.home_alt_m)

    def home_ned(self):
        """Home from the estimator origin (n, e, d) m; the origin itself while home is unset."""
        h = self.home
        return (0.0, 0.0, 0.0) if h is None else self.location_to_ned(*h)

    @property
    def pos_xy(self):
        """The horizontal position controller shared by the navigation modes (made on first use)."""
        c = self.__dict__.get("_pos_xy")
        if c is None:
            from quad_sitl.fc.pos_xy import PosControlXY
            c = self._pos_xy = PosControlXY(self.params, self.dt)
            c.bind(self.est, self.attitude)
            c.now_s = self.time_s           # then kept by _read_sensors
        return c

    @property
    def wpnav(self):
        c = self.__dict__.get("_wpnav")
        if c is None:
            from quad_sitl.fc.wpnav import WPNav
            c = self._wpnav = WPNav(self.params, self.dt, self.pos_xy, self.pos_z)
        return c

    def _guided(self):
        if self.mode.number != M.GUIDED:
            return None, "not in GUIDED"
        return self.mode, ""

    def guided_takeoff(self, alt_m: float):
        """MAV_CMD_NAV_TAKEOFF: GUIDED, armed and landed; climb to alt_m above home."""
        g, why = self._guided()
        if g is None:
            return False, why
        return (True, "") if g.start_takeoff(self, alt_m) else (False, "takeoff refused")

    def guided_goto_global(self, lat_deg: float, lon_deg: float, alt_rel_m: float, yaw_rad=None):
        """SET_POSITION_TARGET_GLOBAL_INT / MAV_CMD_DO_REPOSITION target (alt above home)."""
        g, why = self._guided()
        if g is None:
            return False, why
        ok = g.set_destination_global(self, lat_deg, lon_deg, alt_rel_m, yaw_rad)
        return (True, "") if ok else (False, "destination refused")

    def guided_goto_ned(self, n_m: float, e_m: float, d_m: float, yaw_rad=None):
        """SET_POSITION_TARGET_LOCAL_NED position target (MAV_FRAME_LOCAL_NED: from the origin)."""
        g, why = self._guided()
        if g is None:
            return False, why
        ok = g.set_destination_ned(self, n_m, e_m, d_m, yaw_rad)
        return (True, "") if ok else (False, "destination refused")

    def guided_velocity_ned(self, vn: float, ve: float, vd: float):
        g, why = self._guided()
        if g is None:
            return False, why
        g.set_velocity_ned(self, vn, ve, vd)
        return True, ""

    def reposition_global(self, lat_deg: float, lon_deg: float, alt_rel_m: float, yaw_rad=None):
        """MAV_CMD_DO_REPOSITION with the change-mode flag: GUIDED (armed, flying) then go."""
        if self.mode.number != M.GUIDED:
            if not self.armed or self.land_complete:
                return False, "not flying"
            ok, why = self.set_mode(M.GUIDED, reason="gcs")
            if not ok:
                return False, why
        return self.guided_goto_global(lat_deg, lon_deg, alt_rel_m, yaw_rad)

    def change_speed(self, speed_m_s: float):
        """MAV_CMD_DO_CHANGE_SPEED (ground speed) in GUIDED and RTL."""
        f = getattr(self.mode, "set_speed", None)
        if f is None or not speed_m_s or float(speed_m_s) <= 0.0:
            return False, f"speed change not supported in {self.mode.name}"
        f(self, float(speed_m_s))
        return True, ""

