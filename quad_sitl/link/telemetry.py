"""Telemetry message builders: sim state -> pymavlink messages, in ArduPilot's units and scalings.

Sources: the flight controller's estimate (``fc.est``) wherever ArduPilot reports its AHRS/EKF;
the sensor frame for raw sensor messages (RAW_IMU, SCALED_PRESSURE, GPS_RAW_INT); the plant's
truth only for SIMSTATE (as SITL does). Each builder is ``f(link) -> msg | None`` (None = not
available, e.g. before the first tick). Integer fields are clamped to their wire type.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.geo import latlon_from_ne
from quad_sitl.link.vehicle_state import (MANUAL_THROTTLE_MODES, fc_position_control, fc_prearm_ok, home, home_ned,
                                          origin)

G = 9.80665
RAD2DEG = 180.0 / math.pi
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
GPS_UNIX_OFFSET_S = 315964800 - 18          # GPS epoch in unix time, minus the leap seconds
INT16_MAX, UINT16_MAX = 32767, 65535
S = mavlink2
SENSORS = (S.MAV_SYS_STATUS_SENSOR_3D_GYRO | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL | S.MAV_SYS_STATUS_SENSOR_3D_MAG
           | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | S.MAV_SYS_STATUS_SENSOR_GPS
           | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | S.MAV_SYS_STATUS_SENSOR_RC_RECEIVER | S.MAV_SYS_STATUS_AHRS | S.MAV_SYS_STATUS_SENSOR_BATTERY
           | S.MAV_SYS_STATUS_PREARM_CHECK)


def clamp_int(x, lo: int, hi: int) -> int:
    try:
        v = int(round(x))
    except (ValueError, OverflowError, TypeError):
        return 0
    return lo if v < lo else hi if v > hi else v


def i16(x) -> int:
    return clamp_int(x, -32768, 32767)


def u16(x) -> int:
    return clamp_int(x, 0, 65535)


def i32(x) -> int:
    return clamp_int(x, -2**31, 2**31 - 1)


def wrap_360(deg: float) -> float:
    return deg % 360.0


def wrap_180(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def heading_deg(rad: float) -> int:
    """0..359 as ArduPilot's (yaw_sensor / 100) % 360 (truncation, never 360)."""
    return int(wrap_360(rad * RAD2DEG)) % 360


def heading_cdeg(rad: float) -> int:
    return int(wrap_360(rad * RAD2DEG) * 100.0) % 36000


def e7(deg: float) -> int:
    return i32(deg * 1e7)


class Telemetry:
    """Builders for every streamed message, plus the little state some of them need."""

    def __init__(self, server):
        self.server = server
        self._rtc_offset_us = None
        self._prearm = (None, True)      # (time_us checked, result)
        self._esc_count = 0              # ESC telemetry packets sent (ESC_TELEMETRY_1_TO_4.count)

    @property
    def rtc_known(self) -> bool:
        """The GPS has given the date: SYSTEM_TIME carries the Unix time."""
        return self._rtc_offset_us is not None

    def update_rtc(self, now_us: int) -> None:
        """The RTC from the first GPS time seen (the units' update runs every tick: the tick it arrives)."""
        f = self.server.sim.frame
        if f is not None and getattr(f, "gps_week", 0):
            gps_s = f.gps_week * 604800 + f.gps_week_ms / 1000.0
            self._rtc_offset_us = int((gps_s + GPS_UNIX_OFFSET_S) * 1e6) - now_us

    def builders(self) -> dict:
        return {n: getattr(self, n.lower()) for n in (
            "SYS_STATUS", "POWER_STATUS", "MEMINFO", "MISSION_CURRENT", "GPS_RAW_INT", "NAV_CONTROLLER_OUTPUT",
            "FENCE_STATUS",
            "RAW_IMU", "SCALED_IMU2", "SCALED_PRESSURE", "SERVO_OUTPUT_RAW", "RC_CHANNELS", "RC_CHANNELS_RAW",
            "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "SIMSTATE", "AHRS2", "VFR_HUD", "AHRS",
            "SYSTEM_TIME", "BATTERY_STATUS", "EKF_STATUS_REPORT", "VIBRATION", "ESC_TELEMETRY_1_TO_4", "HOME_POSITION",
            "GPS_GLOBAL_ORIGIN", "EXTENDED_SYS_STATE")}

    # --- helpers ----------------------------------------------------------------------------
    @property
    def _est(self):
        return self.server.fc.est

    def _amsl_m(self) -> float:
        return origin(self.server)[2] + self._est.alt_m     # est.alt_m is above the EKF origin

    def _remaining_pct(self, f) -> int:
        try:
            cap = float(self.server.params.get("BATT_CAPACITY"))
        except Exception:
            cap = 0.0
        if cap <= 0:
            return -1
        return clamp_int(100.0 * (1.0 - f.batt_consumed_mah / cap), 0, 100)

    # --- EXTENDED_STATUS --------------------------------------------------------------------
    def sys_status(self, link):
        fc, f = self.server.fc, self.server.sim.frame
        if f is None:
            return None
        now = self.server.time_us
        t, ok = self._prearm
        if t is None or now - t >= 1_000_000 or now < t:
            ok = fc_prearm_ok(fc)
            self._prearm = (now, ok)
        est = fc.est
        mode = int(getattr(fc, "mode_num", 0))
        present = SENSORS
        if self.server.sim.logger is not None:
            present |= S.MAV_SYS_STATUS_LOGGING
        fence = getattr(fc, "fence", None)
        geo_present, geo_enabled, geo_healthy = fence.sys_status() if fence is not None else (False, False, True)
        if geo_present:
            present |= S.MAV_SYS_STATUS_GEOFENCE
        enabled = present if geo_enabled else present & ~S.MAV_SYS_STATUS_GEOFENCE
        if mode in MANUAL_THROTTLE_MODES:
            enabled &= ~S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        if not fc_position_control(fc):
            enabled &= ~S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        if not getattr(fc, "armed", False):
            enabled &= ~S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        # health as GCS_MAVLINK::update_sensor_status_flags: GEOFENCE healthy unless breached
        health = present | S.MAV_SYS_STATUS_GEOFENCE
        if not geo_healthy:
            health &= ~S.MAV_SYS_STATUS_GEOFENCE
        if f.gps_fix < 3:
            health &= ~S.MAV_SYS_STATUS_SENSOR_GPS
        if not est.healthy:
            health &= ~S.MAV_SYS_STATUS_AHRS
        if not ok:
            health &= ~S.MAV_SYS_STATUS_PREARM_CHECK
        if getattr(fc, "failsafe_radio", False):
            health &= ~S.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
        if getattr(fc, "failsafe_battery", False):
            health &= ~S.MAV_SYS_STATUS_SENSOR_BATTERY
        st = link.stats
        total = st.rx_packets + st.rx_errors
        drop = u16(10000.0 * st.rx_errors / total) if total else 0
        load = clamp_int(getattr(self.server, "load_permille", 0), 0, 1000)
        return link.mav.sys_status_encode(
            present, enabled, health, load, u16(f.batt_voltage_v * 1000.0), i16(f.batt_current_a * 100.0),
            self._remaining_pct(f), drop, u16(st.rx_errors), 0, 0, 0, u16(self.server.internal_errors))

    def fence_status(self, link):
        """GCS_MAVLINK::send_fence_status: only while the fence is enabled. No AC_Avoid here, so
        no velocity limiting is ever active (breach_mitigation NONE)."""
        fence = getattr(self.server.fc, "fence", None)
        if fence is None or not fence.enabled:
            return None
        return link.mav.fence_status_encode(int(fence.breaches != 0), u16(fence.breach_count),
                                            fence.mavlink_breach_type(), fence.breach_time_ms & 0xFFFFFFFF,
                                            S.FENCE_MITIGATE_NONE)

    def power_status(self, link):
        return link.mav.power_status_encode(5000, 0, S.MAV_POWER_STATUS_BRICK_VALID)

    def meminfo(self, link):
        return link.mav.meminfo_encode(0, 65535, 131072)

    def mission_current(self, link):
        """As GCS_MAVLINK::send_mission_current (4.5.7 SITL): total = items without home (0 with
        no mission); state NO_MISSION, NOT_STARTED (stopped), ACTIVE (running) or COMPLETE."""
        fc = self.server.fc
        ms = getattr(fc, "mission", None)
        auto = 1 if int(getattr(fc, "mode_num", 0)) == M.AUTO else 0
        if ms is None:
            return link.mav.mission_current_encode(0, 0, S.MISSION_STATE_NO_MISSION, auto)
        if not ms.present:
            state = S.MISSION_STATE_NO_MISSION
        else:
            state = {"running": S.MISSION_STATE_ACTIVE, "complete": S.MISSION_STATE_COMPLETE}.get(
                ms.state, S.MISSION_STATE_NOT_STARTED)
        return link.mav.mission_current_encode(u16(ms.current_seq), u16(ms.num_commands - 1), state, auto)

    def gps_raw_int(self, link):
        f = self.server.sim.frame
        if f is None:
            return None
        fix = f.gps_fix if f.gps_fix else 1
        vel = math.hypot(f.gps_vn, f.gps_ve)
        cog = heading_cdeg(math.atan2(f.gps_ve, f.gps_vn)) if vel > 0.1 else 0
        return link.mav.gps_raw_int_encode(
            f.time_us, fix, e7(f.gps_lat_deg), e7(f.gps_lon_deg), i32(f.gps_alt_m * 1000.0),
            u16(f.gps_hdop * 100.0) if fix >= 2 else UINT16_MAX, UINT16_MAX, u16(vel * 100.0),
            cog, clamp_int(f.gps_num_sats, 0, 255))

    def nav_controller_output(self, link):
        fc = self.server.fc
        tel = getattr(fc, "telemetry", None)
        roll = getattr(tel, "des_roll_deg", 0.0)
        pitch = getattr(tel, "des_pitch_deg", 0.0)
        yaw = getattr(tel, "des_yaw_deg", fc.est.yaw * RAD2DEG)
        des_alt = getattr(tel, "des_alt_m", None)
        alt_err = (des_alt - fc.est.alt_m) if des_alt is not None else 0.0
        nav = getattr(fc.mode, "nav_controller_info", None)      # (bearing deg, distance m, xtrack m)
        bearing, dist, xtrack = nav(fc) if nav is not None else (0.0, 0.0, 0.0)
        return link.mav.nav_controller_output_encode(roll, pitch, i16(wrap_180(yaw)), i16(round(bearing) % 360),
                                                     u16(dist), alt_err, 0.0, xtrack)

    # --- RAW_SENSORS ------------------------------------------------------------------------
    def raw_imu(self, link):
        f = self.server.sim.frame
        if f is None:
            return None
        k = 1000.0 / G
        return link.mav.raw_imu_encode(
            f.time_us, i16(f.acc_x * k), i16(f.acc_y * k), i16(f.acc_z * k),
            i16(f.gyro_x * 1000.0), i16(f.gyro_y * 1000.0), i16(f.gyro_z * 1000.0),
            i16(f.mag_x * 1000.0), i16(f.mag_y * 1000.0), i16(f.mag_z * 1000.0), 0,
            i16(getattr(f, "imu_temp_c", 0.0) * 100.0))

    def scaled_imu2(self, link):
        """Only with a second IMU in the frame (gyro2_x...), as ArduPilot sends it only if present."""
        f = self.server.sim.frame
        if f is None or not hasattr(f, "gyro2_x"):
            return None
        k = 1000.0 / G
        return link.mav.scaled_imu2_encode(
            self.server.boot_time_ms(), i16(f.acc2_x * k), i16(f.acc2_y * k), i16(f.acc2_z * k),
            i16(f.gyro2_x * 1000.0), i16(f.gyro2_y * 1000.0), i16(f.gyro2_z * 1000.0),
            i16(f.mag_x * 1000.0), i16(f.mag_y * 1000.0), i16(f.mag_z * 1000.0))

    def scaled_pressure(self, link):
        f = self.server.sim.frame
        if f is None:
            return None
        return link.mav.scaled_pressure_encode(self.server.boot_time_ms(), f.baro_press_pa / 100.0, 0.0,
                                               i16(f.baro_temp_c * 100.0))

    # --- RC_CHANNELS ------------------------------------------------------------------------
    def servo_output_raw(self, link):
        pwm = [u16(p) for p in self.server.fc.servo.outputs_us()]
        return link.mav.servo_output_raw_encode(self.server.time_us & 0xFFFFFFFF, 0, *pwm)

    def rc_channels(self, link):
        rc = [u16(c) for c in self.server.sim.rc_channels[:16]]
        rc += [0] * (18 - len(rc))
        return link.mav.rc_channels_encode(self.server.boot_time_ms(), 16, *rc, 255)

    def rc_channels_raw(self, link):
        if not link.mavlink1:
            return None                  # ArduPilot sends it on MAVLink1 connections only
        rc = [u16(c) for c in self.server.sim.rc_channels[:8]]
        return link.mav.rc_channels_raw_encode(self.server.boot_time_ms(), 0, *rc, 255)

    # --- POSITION ---------------------------------------------------------------------------
    def global_position_int(self, link):
        e = self._est
        return link.mav.global_position_int_encode(
            self.server.boot_time_ms(), e7(e.lat_deg), e7(e.lon_deg), i32(self._amsl_m() * 1000.0),
            i32((self._amsl_m() - home(self.server)[2]) * 1000.0), i16(e.vn * 100.0), i16(e.ve * 100.0), i16(e.vd * 100.0),
            heading_cdeg(e.yaw))

    def local_position_ned(self, link):
        e = self._est
        return link.mav.local_position_ned_encode(self.server.boot_time_ms(), e.pn, e.pe, e.pd, e.vn, e.ve, e.vd)

    # --- EXTRA1 / EXTRA2 --------------------------------------------------------------------
    def attitude(self, link):
        e = self._est
        return link.mav.attitude_encode(self.server.boot_time_ms(), e.roll, e.pitch, e.yaw,
                                        e.gyro_x, e.gyro_y, e.gyro_z)

    def simstate(self, link):
        plant = self.server.sim.plant
        roll, pitch, yaw = plant.euler()
        ax, ay, az = plant.specific_force
        p, q, r = plant.gyro
        s = plant.snap
        lat0, lon0, _ = origin(self.server)
        lat, lon = latlon_from_ne(lat0, lon0, s.pn, s.pe)
        return link.mav.simstate_encode(roll, pitch, yaw, ax, ay, az, p, q, r, e7(lat), e7(lon))

    def ahrs2(self, link):
        e = self._est
        return link.mav.ahrs2_encode(e.roll, e.pitch, e.yaw, self._amsl_m(), e7(e.lat_deg), e7(e.lon_deg))

    def vfr_hud(self, link):
        fc = self.server.fc
        e = fc.est
        gs = math.hypot(e.vn, e.ve)
        thr = getattr(getattr(fc, "telemetry", None), "thr_out", 0.0) or 0.0
        return link.mav.vfr_hud_encode(gs, gs, heading_deg(e.yaw), i16(thr * 100.0),
                                       self._amsl_m(), -e.vd)

    # --- EXTRA3 -----------------------------------------------------------------------------
    def ahrs(self, link):
        e = self._est
        return link.mav.ahrs_encode(getattr(e, "bias_x", 0.0), getattr(e, "bias_y", 0.0), getattr(e, "bias_z", 0.0),
                                    0.0, 0.0, getattr(e, "error_rp", 0.0), getattr(e, "error_yaw", 0.0))

    def system_time(self, link):
        now = self.server.time_us
        unix = now + self._rtc_offset_us if self._rtc_offset_us is not None else 0
        return link.mav.system_time_encode(max(unix, 0), self.server.boot_time_ms())

    def battery_status(self, link):
        f = self.server.sim.frame
        if f is None:
            return None
        mv = f.batt_voltage_v * 1000.0
        cells = []
        for _ in range(10):
            cells.append(UINT16_MAX if mv < 0.001 else u16(min(mv, 65534.0)))
            mv -= 65534.0
        try:
            low = float(self.server.params.get("BATT_LOW_VOLT"))
        except Exception:
            low = 0.0
        state = S.MAV_BATTERY_CHARGE_STATE_LOW if 0 < low and f.batt_voltage_v < low else S.MAV_BATTERY_CHARGE_STATE_OK
        return link.mav.battery_status_encode(
            0, S.MAV_BATTERY_FUNCTION_ALL, S.MAV_BATTERY_TYPE_LIPO, INT16_MAX, cells,
            i16(f.batt_current_a * 100.0), i32(f.batt_consumed_mah), -1, self._remaining_pct(f), 0, state)

    def ekf_status_report(self, link):
        e = self._est
        if e.healthy:
            flags = S.EKF_ATTITUDE | S.EKF_VELOCITY_VERT | S.EKF_POS_VERT_ABS
            flags |= (S.EKF_VELOCITY_HORIZ | S.EKF_POS_HORIZ_REL | S.EKF_POS_HORIZ_ABS | S.EKF_PRED_POS_HORIZ_REL
                      | S.EKF_PRED_POS_HORIZ_ABS) if e.gps_ok else S.EKF_CONST_POS_MODE
        else:
            flags = S.EKF_UNINITIALIZED
        var = [getattr(e, n, d) for n, d in (("vel_variance", 0.02), ("pos_variance", 0.01),
                                             ("hgt_variance", 0.02), ("mag_variance", 0.01))]
        return link.mav.ekf_status_report_encode(flags, *var, 0.0, 0.0)

    def vibration(self, link):
        """GCS_MAVLINK::send_vibration: the levels the VIBE record logs (ins.get_vibration_levels,
        the sensors' one filter); no accel clipping is simulated, so the counts are 0, as VIBE's."""
        vx, vy, vz = self.server.sim.sensors.vibration_levels()
        return link.mav.vibration_encode(self.server.time_us, vx, vy, vz, 0, 0, 0)

    def esc_telemetry_1_to_4(self, link):
        """The simulated ESCs on outputs 1..4 (SITL's SIM_ESC_TELEM): rpm of each rotor, the pack
        voltage, an equal share of the pack current and charge; no ESC temperature is simulated (0)."""
        f, plant = self.server.sim.frame, self.server.sim.plant
        if f is None:
            return None
        rpm = [u16(w * RAD_S_TO_RPM) for w in plant.snap.omega_rad_s[:4]]
        n = len(rpm)
        self._esc_count = (self._esc_count + 1) & 0xFFFF
        return link.mav.esc_telemetry_1_to_4_encode(
            [0] * n, [u16(f.batt_voltage_v * 100.0)] * n, [u16(f.batt_current_a * 100.0 / n)] * n,
            [u16(f.batt_consumed_mah / n)] * n, rpm, [self._esc_count] * n)

    # --- on request -------------------------------------------------------------------------
    def home_position(self, link):
        lat, lon, alt = home(self.server)
        n, e, d = home_ned(self.server)
        return link.mav.home_position_encode(e7(lat), e7(lon), i32(alt * 1000.0), n, e, d,
                                             [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.server.time_us)

    def gps_global_origin(self, link):
        lat, lon, alt = origin(self.server)
        return link.mav.gps_global_origin_encode(e7(lat), e7(lon), i32(alt * 1000.0), self.server.time_us)

    def extended_sys_state(self, link):
        fc = self.server.fc
        if getattr(fc, "land_complete", True):
            landed = S.MAV_LANDED_STATE_ON_GROUND
        elif int(getattr(fc, "mode_num", 0)) == M.LAND:
            landed = S.MAV_LANDED_STATE_LANDING
        else:
            landed = S.MAV_LANDED_STATE_IN_AIR
        return link.mav.extended_sys_state_encode(S.MAV_VTOL_STATE_UNDEFINED, landed)
