"""COMMAND_LONG, COMMAND_INT and the SET_MODE message, as ArduCopter's GCS_MAVLINK handlers.

Every command gets exactly one COMMAND_ACK (to the sender's sysid/compid); SET_MODE gets one
too with ``command`` = 11, as ArduPilot does. A command the vehicle refuses is answered DENIED
(bad arguments, wrong state for it) or FAILED (it was tried and did not work) plus a
STATUSTEXT with the reason, unless the flight controller already queued one (its
"PreArm: ..." and "Mode change to X failed: ..." texts); an unknown command gets UNSUPPORTED.
A handler that raises is answered FAILED and counted in ``server.handler_errors``.

Arguments: COMMAND_LONG param1..7; COMMAND_INT param1..4, x, y (degE7), z with ``frame``.
Locations of COMMAND_LONG are degrees with the altitude AMSL (MAV_FRAME_GLOBAL, the frame
ArduPilot converts COMMAND_LONG locations to); COMMAND_INT honours GLOBAL(_INT) and
GLOBAL_RELATIVE_ALT(_INT); terrain frames are DENIED. NAV_TAKEOFF altitudes are above home.

Navigation goes through the FC and its mode objects: NAV_TAKEOFF ``fc.mode.start_takeoff(fc,
alt_m, must_navigate)`` (armed and landed, in any mode that has it: GUIDED, LOITER, POSHOLD, and
ALT_HOLD when param3 says the pilot may navigate; as the 4.5.7 binary: FAILED otherwise), DO_REPOSITION
``fc.modes[GUIDED].set_destination_global(fc, lat, lon, alt_rel_m)`` (after switching to GUIDED
when the change-mode flag is set, as ArduCopter), DO_CHANGE_SPEED ``fc.change_speed(m_s)`` (speed
types 0/1; 2 and 3, climb and descent, ``fc.mode.set_speed_up/down``: GUIDED's WP legs; FAILED
in a mode without them, as the 4.5.7 binary in ALT_HOLD),
DO_SET_HOME ``fc.set_home(lat, lon, alt_amsl_m)`` / ``fc.set_home_to_current()``; each returns
(ok, reason) or a bool. Whatever the FC lacks or refuses is FAILED with a STATUSTEXT naming it.
NAV_LAND, NAV_RETURN_TO_LAUNCH and NAV_LOITER_UNLIM are mode changes (LAND, RTL, LOITER);
MISSION_START is AUTO plus auto-armed and the mission (re)started (``fc.modes[AUTO].mission_start``);
DO_LAND_START jumps the mission to the nearest DO_LAND_START item and flies it in AUTO. The reboot, calibration and motor-test commands are in preflight.py
(the calibrations themselves in calibration.py); CONDITION_YAW, RUN_PREARM_CHECKS,
DO_AUX_FUNCTION, DO_SET_SERVO and DO_PAUSE_CONTINUE in flight_commands.py.
"""

from __future__ import annotations

import math
import traceback
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.link.protocols.base import Protocol
from quad_sitl.link.protocols.flight_commands import FlightCommands
from quad_sitl.link.protocols.preflight import PreflightCommands, Refused, as_int  # noqa: F401 (re-exported)

C = mavlink2
ACCEPTED, DENIED, UNSUPPORTED, FAILED = (C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_DENIED, C.MAV_RESULT_UNSUPPORTED,
                                         C.MAV_RESULT_FAILED)
FORCE_ARM, FORCE_ARM_DISARM = 2989.0, 21196.0       # GCS.h magic_force_arm(_disarm)_value
SEV_CRITICAL, SEV_WARNING = C.MAV_SEVERITY_CRITICAL, C.MAV_SEVERITY_WARNING
REL_FRAMES = (C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
AMSL_FRAMES = (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT)
TEXTS_PER_TICK = 8


class Cmd(NamedTuple):
    command: int
    p1: float
    p2: float
    p3: float
    p4: float
    p5: float          # COMMAND_INT: x (int)
    p6: float          # COMMAND_INT: y (int)
    p7: float          # COMMAND_INT: z
    frame: int | None  # None for COMMAND_LONG
    is_int: bool

    def latlon(self) -> tuple[float, float]:
        if self.is_int:
            return self.p5 * 1e-7, self.p6 * 1e-7
        return float(self.p5), float(self.p6)


def _outcome(result) -> tuple[bool, str]:
    """(ok, reason) from an FC call returning (ok, reason), a bool or None."""
    if isinstance(result, tuple):
        return bool(result[0]), str(result[1]) if len(result) > 1 and result[1] else ""
    return result is not False, ""


class Commands(PreflightCommands, FlightCommands, Protocol):
    name = "commands"
    handles = ("COMMAND_LONG", "COMMAND_INT", "SET_MODE")

    def __init__(self, server):
        super().__init__(server)
        c = C
        self.table = {
            c.MAV_CMD_COMPONENT_ARM_DISARM: self.arm_disarm,
            c.MAV_CMD_DO_SET_MODE: lambda link, k: self.set_mode_common(k.p1, k.p2),
            c.MAV_CMD_NAV_TAKEOFF: self.takeoff,
            c.MAV_CMD_NAV_LAND: lambda link, k: self.mode(M.LAND),
            c.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda link, k: self.mode(M.RTL),
            c.MAV_CMD_NAV_LOITER_UNLIM: lambda link, k: self.mode(M.LOITER),
            c.MAV_CMD_MISSION_START: self.mission_start,
            c.MAV_CMD_DO_LAND_START: self.land_start,
            c.MAV_CMD_DO_SET_HOME: self.set_home,
            c.MAV_CMD_GET_HOME_POSITION: lambda link, k: self.request(link, c.MAVLINK_MSG_ID_HOME_POSITION, 0),
            c.MAV_CMD_REQUEST_MESSAGE: lambda link, k: self.request(link, k.p1, k.p2),
            c.MAV_CMD_SET_MESSAGE_INTERVAL: self.set_interval,
            c.MAV_CMD_GET_MESSAGE_INTERVAL: self.get_interval,
            c.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self.capabilities,
            c.MAV_CMD_DO_SEND_BANNER: self.banner,
            c.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self.reboot,
            c.MAV_CMD_PREFLIGHT_CALIBRATION: self.calibration,
            c.MAV_CMD_ACCELCAL_VEHICLE_POS: lambda link, k: self._calibration_unit().accel_position(link, k),
            c.MAV_CMD_DO_START_MAG_CAL: lambda link, k: self._calibration_unit().start_mag_cal(link, k),
            c.MAV_CMD_DO_ACCEPT_MAG_CAL: lambda link, k: self._calibration_unit().accept_mag_cal(link, k),
            c.MAV_CMD_DO_CANCEL_MAG_CAL: lambda link, k: self._calibration_unit().cancel_mag_cal(link, k),
            c.MAV_CMD_DO_MOTOR_TEST: self.motor_test,
            c.MAV_CMD_DO_CHANGE_SPEED: self.change_speed,
            c.MAV_CMD_DO_REPOSITION: self.reposition,
            c.MAV_CMD_DO_FLIGHTTERMINATION: self.terminate,
            c.MAV_CMD_DO_SET_MISSION_CURRENT: self.mission_current,
            c.MAV_CMD_CONDITION_YAW: self.condition_yaw,
            c.MAV_CMD_RUN_PREARM_CHECKS: self.run_prearm_checks,
            c.MAV_CMD_DO_AUX_FUNCTION: self.aux_function,
            c.MAV_CMD_DO_SET_SERVO: self.set_servo,
            c.MAV_CMD_DO_PAUSE_CONTINUE: self.pause_continue,
            c.MAV_CMD_DO_FENCE_ENABLE: self.fence_enable,
        }
        self.stats = {"commands": 0, "unsupported": 0, "refused": 0, "errors": 0}
        self._texts = 0

    # --- dispatch ------------------------------------------------------------------------------
    def handle(self, link, msg) -> None:
        t = msg.get_type()
        if t == "SET_MODE":
            self._run(link, msg, C.MAVLINK_MSG_ID_SET_MODE,
                      lambda: self.set_mode_common(msg.base_mode, msg.custom_mode))
            return
        if t == "COMMAND_LONG":
            k = Cmd(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                    msg.param7, None, False)
        else:
            k = Cmd(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z,
                    msg.frame, True)
        fn = self.table.get(k.command)
        self._run(link, msg, k.command, (lambda: fn(link, k)) if fn else None)

    def _run(self, link, msg, command: int, call) -> None:
        self.stats["commands"] += 1
        if call is None:
            self.stats["unsupported"] += 1
            result = UNSUPPORTED
        else:
            try:
                result = call()
            except Refused as r:
                self.stats["refused"] += 1
                self.say(r.text)
                result = r.result
            except Exception:
                self.stats["errors"] += 1
                self.server.internal_errors += 1
                self.server.handler_errors.append((link.name, f"command {command}", traceback.format_exc()))
                result = FAILED
        self.server.send(link, link.mav.command_ack_encode(
            command & 0xFFFF, int(result), 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def say(self, text: str, severity: int = SEV_WARNING) -> None:
        """A reason to every link, unless the FC queued that very text this tick; at most
        TEXTS_PER_TICK per tick (a flood of commands still gets every ACK)."""
        if text and not any(t == text for _, t in getattr(self.server.fc, "messages", ()) or ()):
            self._texts += 1
            if self._texts <= TEXTS_PER_TICK:
                self.server.statustext(severity, text)

    @property
    def fc(self):
        return self.server.fc

    def _guided(self, method: str):
        mode = getattr(self.fc, "modes", {}).get(M.GUIDED)
        fn = getattr(mode, method, None)
        if fn is None:
            raise Refused(FAILED, f"GUIDED {method} not available in this firmware")
        return fn

    # --- arming and modes ----------------------------------------------------------------------
    def arm_disarm(self, link, k: Cmd) -> int:
        fc = self.fc
        if k.p1 == 1.0:
            if fc.armed:
                return ACCEPTED
            ok, why = fc.arm(force=k.p2 in (FORCE_ARM, FORCE_ARM_DISARM), method="mavlink")
            if not ok:
                raise Refused(FAILED, why or "Arm: refused")
            return ACCEPTED
        if k.p1 == 0.0:
            if not fc.armed:
                return ACCEPTED
            ok, why = fc.disarm(force=k.p2 == FORCE_ARM_DISARM, reason="mavlink")
            if not ok:
                raise Refused(FAILED, why or "Disarm: refused")
            return ACCEPTED
        raise Refused(UNSUPPORTED, f"Arm/disarm: param1 {k.p1:g} is neither 1 (arm) nor 0 (disarm)")

    def mode(self, number: int) -> int:
        ok, why = self.fc.set_mode(as_int(number), reason="gcs")
        if not ok:
            raise Refused(FAILED, why or f"Mode change to {M.MODES.get(number, number)} failed")
        return ACCEPTED

    def set_mode_common(self, base_mode, custom_mode) -> int:
        """GCS_MAVLINK::_set_mode_common: only custom modes (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)."""
        if not as_int(base_mode) & C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            raise Refused(FAILED, f"Mode change refused: base_mode {as_int(base_mode)} lacks CUSTOM_MODE_ENABLED")
        return self.mode(as_int(custom_mode))

    # --- navigation ----------------------------------------------------------------------------
    def takeoff(self, link, k: Cmd) -> int:
        fc = self.fc
        alt = float(k.p7)
        if k.is_int and k.frame in AMSL_FRAMES:
            alt -= self._home()[2]
        if not math.isfinite(alt) or alt <= 0.0:
            raise Refused(DENIED, f"Takeoff refused: altitude {alt:g} m must be above home")
        if not fc.armed:
            raise Refused(FAILED, "Takeoff refused: not armed")
        if not fc.land_complete:
            raise Refused(FAILED, "Takeoff refused: already flying")
        start = getattr(fc.mode, "start_takeoff", None)
        if start is None:
            raise Refused(FAILED, f"Takeoff refused: {fc.mode_name} has no takeoff")
        ok, why = _outcome(start(fc, alt, must_navigate=k.p3 == 0.0))   # param3: pilot may navigate
        if not ok:
            raise Refused(FAILED, f"Takeoff to {alt:g} m failed" + (f": {why}" if why else ""))
        return ACCEPTED

    def _home(self) -> tuple[float, float, float]:
        from quad_sitl.link.vehicle_state import home
        return home(self.server)

    def _location(self, k: Cmd) -> tuple[float, float, float]:
        """(lat, lon, alt above home) of a location command; lat = lon = 0 means here."""
        lat, lon = k.latlon()
        frame = C.MAV_FRAME_GLOBAL if k.frame is None else k.frame
        if frame not in REL_FRAMES + AMSL_FRAMES:
            raise Refused(DENIED, f"Command {k.command}: frame {frame} not supported (global or relative alt)")
        if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90.0 and abs(lon) <= 180.0):
            raise Refused(DENIED, f"Command {k.command}: bad location {lat:g}, {lon:g}")
        est = self.fc.est
        if lat == 0.0 and lon == 0.0:
            lat, lon = est.lat_deg, est.lon_deg
        alt = float(k.p7)
        if not math.isfinite(alt):
            alt = est.alt_m
        elif frame in AMSL_FRAMES:
            alt -= self._home()[2]
        return lat, lon, alt

    def reposition(self, link, k: Cmd) -> int:
        fc = self.fc
        change_mode = as_int(k.p2) & C.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if fc.mode_num != M.GUIDED and not change_mode:
            raise Refused(DENIED, "Reposition refused: not in GUIDED (set the change-mode flag)")
        lat, lon, alt = self._location(k)
        goto = self._guided("set_destination_global")
        if fc.mode_num != M.GUIDED:
            self.mode(M.GUIDED)
        ok, why = _outcome(goto(fc, lat, lon, alt))
        if not ok:
            raise Refused(FAILED, "Reposition failed: " + (why or "destination refused"))
        if k.p1 > 0.0:
            self._guided("set_speed")(fc, float(k.p1))
        return ACCEPTED

    def change_speed(self, link, k: Cmd) -> int:
        if not k.p2 > 0.0:
            raise Refused(FAILED, f"Change speed refused: speed {k.p2:g} m/s")
        fc = self.fc
        kind = as_int(k.p1)
        if kind in (2, 3):                      # climb / descent speed: the mode's WP legs
            fn = getattr(fc.mode, "set_speed_up" if kind == 2 else "set_speed_down", None)
            if fn is None:
                raise Refused(FAILED, f"Change speed: no {'climb' if kind == 2 else 'descent'} speed in {fc.mode_name}")
            fn(fc, float(k.p2))
            return ACCEPTED
        if kind not in (0, 1):
            raise Refused(FAILED, f"Change speed: speed type {kind} unknown (0/1 ground, 2 climb, 3 descent)")
        if callable(getattr(fc, "change_speed", None)):
            ok, why = _outcome(fc.change_speed(float(k.p2)))
        else:
            fn = getattr(fc.mode, "set_speed", None)
            if fn is None:
                raise Refused(FAILED, f"Change speed: not supported in {fc.mode_name}")
            ok, why = _outcome(fn(fc, float(k.p2)))
        if not ok:
            raise Refused(FAILED, f"Change speed to {k.p2:g} m/s failed" + (f": {why}" if why else ""))
        return ACCEPTED

    def set_home(self, link, k: Cmd) -> int:
        fc = self.fc
        est = fc.est
        setter = getattr(fc, "set_home", None)
        if setter is None:
            raise Refused(FAILED, "SetHome: not supported by this flight controller")
        if k.p1 == 1.0 or (k.p5 == 0 and k.p6 == 0):
            if not getattr(est, "gps_ok", False):
                raise Refused(FAILED, "SetHome: no position estimate yet")
            here = getattr(fc, "set_home_to_current", None)
            if callable(here):
                ok, why = _outcome(here())
            else:
                ok, why = _outcome(setter(est.lat_deg, est.lon_deg, est.home_alt_m + est.alt_m))
        else:
            lat, lon, rel = self._location(k)
            ok, why = _outcome(setter(lat, lon, self._home()[2] + rel))
        if not ok:
            raise Refused(FAILED, "SetHome: " + (why or "refused"))
        return ACCEPTED

    def terminate(self, link, k: Cmd) -> int:
        if k.p1 > 0.5:
            self.fc.disarm(force=True, reason="mavlink")
            self.say("Flight terminated (motors stopped)", SEV_CRITICAL)
        return ACCEPTED

    def mission_start(self, link, k: Cmd) -> int:
        auto = self.fc.modes.get(M.AUTO)
        ok, why = auto.mission_start(self.fc) if auto is not None else (False, "AUTO not available")
        if not ok:
            raise Refused(FAILED, why)
        return ACCEPTED

    def land_start(self, link, k: Cmd) -> int:
        """AP_Mission::jump_to_landing_sequence, then AUTO (Copter's MAV_CMD_DO_LAND_START)."""
        fc = self.fc
        ms = fc.mission
        here = (fc.est.pn, fc.est.pe)
        idx = ms.landing_sequence_start(here, lambda c: fc.location_to_ned(c.x * 1e-7, c.y * 1e-7, 0.0)[:2]) \
            if fc.est.gps_ok else 0
        if idx == 0 or not ms.set_current(idx):
            self.say("Unable to start landing sequence")
            raise Refused(FAILED, "Mode change to AUTO RTL failed: No landing sequence found")
        ok, why = fc.set_mode(M.AUTO, reason="gcs")
        if not ok:
            raise Refused(FAILED, why)
        if ms.state != "running":
            ms.resume()
        self.say("Landing sequence start", C.MAV_SEVERITY_INFO)
        return ACCEPTED

    def fence_enable(self, link, k: Cmd) -> int:
        """GCS_MAVLINK::handle_command_do_fence_enable: 0 off, 1 on (FENCE_ENABLE not saved),
        2 the floor off; anything else FAILED."""
        fence = getattr(self.fc, "fence", None)
        if fence is None:
            return UNSUPPORTED
        action = as_int(k.p1)
        if action in (0, 1):
            fence.enable(action == 1)
        elif action == 2:
            fence.disable_floor()
        else:
            return FAILED
        return ACCEPTED

    def mission_current(self, link, k: Cmd) -> int:
        mission = self.server.protocol("mission")
        if mission is None or not mission.set_current(as_int(k.p1)):
            raise Refused(DENIED, f"Mission: no item {as_int(k.p1)}")
        return ACCEPTED

    # --- messages and identity (reboot, calibration and motor test: preflight.py) -----------------
    def request(self, link, msg_id, param2) -> int:
        streams = self.server.protocol("streams")
        if streams is None:
            return FAILED
        return streams.send_message_now(link, as_int(msg_id), as_int(param2) if math.isfinite(param2) else 0)

    def set_interval(self, link, k: Cmd) -> int:
        streams = self.server.protocol("streams")
        return DENIED if streams is None else streams.set_message_interval(link, as_int(k.p1), as_int(k.p2))

    def get_interval(self, link, k: Cmd) -> int:
        streams = self.server.protocol("streams")
        return ACCEPTED if streams is not None and streams.send_message_interval(link, as_int(k.p1)) else FAILED

    def capabilities(self, link, k: Cmd) -> int:
        ident = self.server.protocol("identity")
        if ident is None or k.p1 != 1.0:
            return FAILED
        ident.send_autopilot_version(link)
        return ACCEPTED

    def banner(self, link, k: Cmd) -> int:
        ident = self.server.protocol("identity")
        if ident is None:
            return FAILED
        ident.send_banner(link)
        return ACCEPTED
