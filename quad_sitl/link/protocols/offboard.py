"""Offboard control in GUIDED: SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT and
SET_ATTITUDE_TARGET, as ArduCopter 4.x's GCS_MAVLINK_Copter handlers.

Outside GUIDED every one of them is ignored (no ACK, no text), as ArduCopter does; GUIDED_NOGPS
takes SET_ATTITUDE_TARGET only. An input
ArduCopter rejects (unknown frame, a type_mask combination it has no controller for, NaN or
>1000 m/s velocities, a non-unit quaternion, FORCE_SET with acceleration) re-initialises GUIDED:
the vehicle holds at its stopping point (``mode_guided.init(true)``).

LOCAL_NED: frames LOCAL_NED (metres from the EKF origin, z down from the origin), LOCAL_OFFSET_NED
(offset from the current position), BODY_NED and BODY_OFFSET_NED (offset, x/y rotated by the
heading; velocities rotated too; yaw relative to the current target heading). GLOBAL_INT:
GLOBAL(_INT) altitude AMSL (made relative to ``fc.home``), GLOBAL_RELATIVE_ALT(_INT) above home,
GLOBAL_TERRAIN_ALT(_INT) *treated as above home* (the emulator has no terrain database).

type_mask, as ArduCopter dispatches it: position only -> a WPNav leg (GUIDED
``set_destination_ned``); velocity only -> velocity following (``set_velocity_ned``; stops
GUIDED_TIMEOUT_S after the last message); position + velocity -> *flown as the position target*
(the emulator's GUIDED has no pos-vel-accel trajectory follower: the velocity is not used as a
feed-forward); acceleration fields are *ignored* (dropped from a position or velocity target;
an acceleration-only target is ignored and counted, with one STATUSTEXT); nothing set -> hold.
YAW / YAW_RATE bits: an absolute yaw (rad), a yaw rate (rad/s, GUIDED ``set_yaw_rate``, capped
at ATC_SLEW_YAW, ends after GUIDED_TIMEOUT_S), both (yaw then turning at the rate), or neither
(WP_YAW_BEHAVIOR).

SET_ATTITUDE_TARGET: THROTTLE_IGNORE -> hold; ATTITUDE_IGNORE -> body-rate control (all three
rates or none); else the quaternion, with the rates ignored (not used as feed-forward). thrust:
with GUID_OPTIONS bit 3 (8) unset (the default) 0.5 = hold altitude, 1 = climb at
WPNAV_SPEED_UP, 0 = descend at WPNAV_SPEED_DN, linear between; with bit 3 set, a throttle 0..1.
GUIDED's ANGLE sub-mode flies it; after GUIDED_TIMEOUT_S without one it levels and holds height.

POSITION_TARGET_LOCAL_NED / POSITION_TARGET_GLOBAL_INT are registered with the scheduler (sent on
REQUEST_MESSAGE / SET_MESSAGE_INTERVAL, in GUIDED WP and velocity sub-modes only).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.geo import latlon_from_ne
from quad_sitl.link.protocols.base import Protocol

C = mavlink2
POS_IGNORE, VEL_IGNORE, ACC_IGNORE = 0x007, 0x038, 0x1C0      # POSITION_TARGET_TYPEMASK x/y/z groups
FORCE_SET, YAW_IGNORE, YAW_RATE_IGNORE = 0x200, 0x400, 0x800
LOCAL_FRAMES = (C.MAV_FRAME_LOCAL_NED, C.MAV_FRAME_LOCAL_OFFSET_NED, C.MAV_FRAME_BODY_NED,
                C.MAV_FRAME_BODY_OFFSET_NED)
OFFSET_FRAMES = LOCAL_FRAMES[1:]
BODY_FRAMES = (C.MAV_FRAME_BODY_NED, C.MAV_FRAME_BODY_OFFSET_NED)
AMSL_FRAMES = (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT)
REL_FRAMES = (C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
              C.MAV_FRAME_GLOBAL_TERRAIN_ALT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)   # terrain: as relative
ATT_RATES_IGNORE = 0x07                                       # ATTITUDE_TARGET_TYPEMASK body rates
ATT_THROTTLE_IGNORE, ATT_ATTITUDE_IGNORE = 0x40, 0x80
THRUST_AS_THRUST = 8                                          # GUID_OPTIONS bit 3


def _ignored(mask: int, bits: int) -> bool:
    return bool(mask & bits)


def _sane(vec) -> bool:
    """GCS_MAVLINK_Copter::sane_vel_or_acc_vector: finite and below 1000 (m/s)."""
    return all(math.isfinite(v) and abs(v) <= 1000.0 for v in vec)


class Offboard(Protocol):
    name = "offboard"
    handles = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET")

    def __init__(self, server):
        super().__init__(server)
        self.stats = {"local_ned": 0, "global_int": 0, "attitude": 0, "not_guided": 0, "rejected": 0,
                      "accel_only": 0}
        self._accel_warned = False
        server.register_message("POSITION_TARGET_LOCAL_NED", self._send_local)
        server.register_message("POSITION_TARGET_GLOBAL_INT", self._send_global)

    @property
    def fc(self):
        return self.server.fc

    def _guided(self):
        """The GUIDED (or GUIDED_NOGPS) mode object when it is the current mode, else None."""
        fc = self.fc
        return fc.mode if getattr(fc, "mode_num", None) in (M.GUIDED, M.GUIDED_NOGPS) else None

    def handle(self, link, msg) -> None:
        g = self._guided()
        if g is not None and g.number == M.GUIDED_NOGPS and msg.get_type() != "SET_ATTITUDE_TARGET":
            g = None                            # no position control without GPS
        if g is None:
            self.stats["not_guided"] += 1
            return
        t = msg.get_type()
        if t == "SET_ATTITUDE_TARGET":
            self.stats["attitude"] += 1
            ok = self._attitude(g, msg)
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            self.stats["local_ned"] += 1
            ok = self._local(g, msg)
        else:
            self.stats["global_int"] += 1
            ok = self._global(g, msg)
        if not ok:                              # copter.mode_guided.init(true): hold
            self.stats["rejected"] += 1
            g.init(self.fc, True)

    # --- SET_POSITION_TARGET_* ----------------------------------------------------------------
    def _body_to_ne(self, x: float, y: float):
        """Copter::rotate_body_frame_to_NE with the estimator's heading."""
        c, s = math.cos(self.fc.est.yaw), math.sin(self.fc.est.yaw)
        return x * c - y * s, x * s + y * c

    def _local(self, g, msg) -> bool:
        fc, mask, frame = self.fc, msg.type_mask, msg.coordinate_frame
        if frame not in LOCAL_FRAMES or (_ignored(mask, FORCE_SET) and not _ignored(mask, ACC_IGNORE)):
            return False
        pos = vel = None
        if not _ignored(mask, POS_IGNORE):
            n, e, d = float(msg.x), float(msg.y), float(msg.z)
            if frame in BODY_FRAMES:
                n, e = self._body_to_ne(n, e)
            if frame in OFFSET_FRAMES:
                est = fc.est
                n, e, d = n + est.pn, e + est.pe, d + est.pd
            pos = (n, e, d)
        if not _ignored(mask, VEL_IGNORE):
            vel = (float(msg.vx), float(msg.vy), float(msg.vz))
            if not _sane(vel):
                return False
            if frame in BODY_FRAMES:
                vel = (*self._body_to_ne(vel[0], vel[1]), vel[2])
        return self._dispatch(g, msg, pos, vel, relative_yaw=frame in BODY_FRAMES)

    def _global(self, g, msg) -> bool:
        fc, mask, frame = self.fc, msg.type_mask, msg.coordinate_frame
        if _ignored(mask, FORCE_SET) and not _ignored(mask, ACC_IGNORE):
            return False
        pos = vel = None
        if not _ignored(mask, POS_IGNORE):
            lat, lon, alt = msg.lat_int * 1e-7, msg.lon_int * 1e-7, float(msg.alt)
            if abs(lat) > 90.0 or abs(lon) > 180.0 or not math.isfinite(alt):
                return False
            if frame in AMSL_FRAMES:
                home = fc.home
                if home is None:
                    return False
                alt -= home[2]
            elif frame not in REL_FRAMES:
                return False
            n, e, _ = fc.location_to_ned(lat, lon, 0.0)
            pos = (n, e, fc.home_ned()[2] - alt)                 # down from the EKF origin
        if not _ignored(mask, VEL_IGNORE):
            vel = (float(msg.vx), float(msg.vy), float(msg.vz))
            if not _sane(vel):
                return False
        return self._dispatch(g, msg, pos, vel, relative_yaw=False)

    def _dispatch(self, g, msg, pos, vel, relative_yaw: bool) -> bool:
        fc, mask = self.fc, msg.type_mask
        yaw = None
        if not _ignored(mask, YAW_IGNORE) and math.isfinite(msg.yaw):
            yaw = float(msg.yaw)
            if relative_yaw:
                yaw += fc.attitude.get_att_target_euler_rad()[2]
        rate = None                             # a relative yaw takes no rate (ModeGuided::set_yaw_state)
        if not _ignored(mask, YAW_RATE_IGNORE) and not (relative_yaw and yaw is not None):
            rate = float(msg.yaw_rate)
        if pos is not None:                     # position (+ velocity: flown as the position target)
            ok = g.set_destination_ned(fc, *pos, yaw_rad=yaw)
        elif vel is not None:
            ok = g.set_velocity_ned(fc, *vel, yaw_rad=yaw)
        elif not _ignored(mask, ACC_IGNORE):    # acceleration only: not emulated, ignored
            self.stats["accel_only"] += 1
            if not self._accel_warned:
                self._accel_warned = True
                self.server.statustext(C.MAV_SEVERITY_WARNING, "Guided: acceleration targets not emulated, ignored")
            return True
        else:
            return False
        if ok is False:
            return False
        setter = getattr(g, "set_yaw_rate", None)
        if setter is not None:
            setter(fc, rate)
        return True

    # --- SET_ATTITUDE_TARGET ----------------------------------------------------------------------
    def _attitude(self, g, msg) -> bool:
        fc, mask = self.fc, msg.type_mask
        if _ignored(mask, ATT_THROTTLE_IGNORE) or not hasattr(g, "set_angle"):
            return False
        q = None
        if not _ignored(mask, ATT_ATTITUDE_IGNORE):
            q = tuple(float(v) for v in msg.q)
            if not all(math.isfinite(v) for v in q) or abs(sum(v * v for v in q) - 1.0) >= 1e-3:
                return False                    # Quaternion::is_unit_length
        rates_ignored = mask & ATT_RATES_IGNORE
        if rates_ignored == 0:
            rates = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
            if not all(math.isfinite(w) for w in rates):
                return False
        elif rates_ignored == ATT_RATES_IGNORE:
            rates = (0.0, 0.0, 0.0)
        else:
            return False                        # some rates but not all: ill-defined
        use_thrust = bool(int(fc.params.get("GUID_OPTIONS", 0)) & THRUST_AS_THRUST)
        thrust = float(msg.thrust) if math.isfinite(msg.thrust) else 0.5
        if use_thrust:
            value = min(max(thrust, -1.0), 1.0)
        else:
            thrust = min(max(thrust, 0.0), 1.0)
            p = fc.params
            if thrust > 0.5:
                value = (thrust - 0.5) * 2.0 * abs(float(p.get("WPNAV_SPEED_UP")))
            elif thrust < 0.5:
                value = (0.5 - thrust) * 2.0 * -abs(float(p.get("WPNAV_SPEED_DN")))
            else:
                value = 0.0
        return g.set_angle(fc, q, rates, value, use_thrust) is not False

    # --- replies ----------------------------------------------------------------------------------
    def _send_local(self, link):
        g = self._guided()
        sub = getattr(g, "sub", None)
        t_ms = self.server.boot_time_ms()
        frame = C.MAV_FRAME_LOCAL_NED
        if sub == "wp":
            n, e, u = self.fc.wpnav.destination
            return link.mav.position_target_local_ned_encode(
                t_ms, frame, 0xFF8, n * 0.01, e * 0.01, -u * 0.01, 0, 0, 0, 0, 0, 0, 0, 0)
        if sub == "velocity":
            vn, ve, vu = g.vel_cmd
            return link.mav.position_target_local_ned_encode(
                t_ms, frame, 0xFC7, 0, 0, 0, vn * 0.01, ve * 0.01, -vu * 0.01, 0, 0, 0, 0, 0)
        return None

    def _send_global(self, link):
        g = self._guided()
        if getattr(g, "sub", None) != "wp":
            return None
        fc = self.fc
        n, e, u = fc.wpnav.destination
        est = fc.est
        lat, lon = latlon_from_ne(est.home_lat_deg, est.home_lon_deg, n * 0.01, e * 0.01)
        return link.mav.position_target_global_int_encode(     # as ArduCopter: always AMSL
            self.server.boot_time_ms(), C.MAV_FRAME_GLOBAL_INT, 0xFF8, int(round(lat * 1e7)),
            int(round(lon * 1e7)), est.home_alt_m + u * 0.01, 0, 0, 0, 0, 0, 0, 0, 0)
