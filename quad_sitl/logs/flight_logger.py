"""The flight logger: taps the tick and writes an ArduCopter-style DataFlash log.

It only reads: the sensor frame, the flight controller's estimate and telemetry, and the
plant's truth (SIM, SIM2, SIMX). Rates follow LOG_BITMASK as ArduCopter does: with
ATTITUDE_FAST, ATT, RATE, PIDx and RCOU are written every 400 Hz tick; with IMU_FAST,
IMU is too. RCIN is written at 50 Hz (ArduCopter: 10 Hz) so that logs can be replayed.
"""

from __future__ import annotations

import math
from pathlib import Path

from quad_sitl import FIRMWARE_STRING
from quad_sitl.geo import latlon_from_ne
from quad_sitl.logs import pack_kernel
from quad_sitl.logs.dataflash import DataFlashWriter, LogDirectory

# LOG_BITMASK bits (ArduCopter defines.h)
ATT_FAST, ATT_MED, GPS_BIT, CTUN_BIT, RCIN_BIT, IMU_BIT = 1 << 0, 1 << 1, 1 << 2, 1 << 4, 1 << 6, 1 << 7
CURRENT_BIT, RCOUT_BIT, PID_BIT, COMPASS_BIT, MOTBATT_BIT, IMU_FAST = 1 << 9, 1 << 10, 1 << 12, 1 << 13, 1 << 17, 1 << 18
CMD_BIT, CAMERA_BIT = 1 << 8, 1 << 15
# mission commands AP_Mission runs itself: no CMD record when they start (4.5.7 SITL log)
NO_CMD_RECORD = frozenset((203, 206))      # DO_DIGICAM_CONTROL, DO_SET_CAM_TRIGG_DIST

TICK_HZ = 400
RAD2DEG = 180.0 / math.pi
# the records written every tick with the default LOG_BITMASK, packed by one kernel call
EVERY_TICK = tuple(pack_kernel.EVERY_TICK_LABELS)


def _every(hz: int) -> int:
    return max(1, TICK_HZ // hz)


class FlightLogger:
    def __init__(self, log_dir, params, vehicle, seed: int = 0, path: Path | None = None):
        self.params = params
        self.dir = LogDirectory(log_dir)
        self.path = Path(path) if path is not None else self.dir.new_log()
        banner = [
            FIRMWARE_STRING,
            "quad_sitl lockstep SITL, seed %d" % seed,
            "Vehicle: %s" % vehicle.name,
            "Frame: QUAD/X" if vehicle.frame == "quad_x" else "Frame: QUAD/PLUS",
        ]
        self.writer = DataFlashWriter(self.path, params=list(params.with_defaults()), messages=banner)
        w = self.writer.writer_for
        self._att, self._rate, self._imu = w("ATT"), w("RATE"), w("IMU")
        self._rcin, self._rcou, self._ctun = w("RCIN"), w("RCOU"), w("CTUN")
        self._pid = {n: w(n) for n in ("PIDR", "PIDP", "PIDY", "PIDA")}
        self._baro, self._gps, self._bat = w("BARO"), w("GPS"), w("BAT")
        self._motb, self._xkf1, self._vibe = w("MOTB"), w("XKF1"), w("VIBE")
        self._mag, self._sim, self._sim2, self._simx = w("MAG"), w("SIM"), w("SIM2"), w("SIMX")
        self._every_tick_plan = pack_kernel.every_tick_layout().plan
        self._pids = None          # (telemetry, rate PIDs' state, accel PID's state) once bound
        self._ticks = 0
        self.vehicle = vehicle
        # Vehicle attributes go through a Python __getattr__: read the hot ones once
        self._home_alt_m = vehicle.home_alt_m
        self._home_lat_deg, self._home_lon_deg = vehicle.home_lat_deg, vehicle.home_lon_deg
        self._refresh_mask()
        self._unsubscribe = params.subscribe(self._on_param)
        self._unsubscribe_mask = params.subscribe_group(("LOG_BITMASK",), self._refresh_mask)

    def _on_param(self, name, value):
        self.writer.write_parm(name, value, self.params.defaults_for(name))

    def _refresh_mask(self):
        m = int(self.params.get("LOG_BITMASK"))
        self.mask = m
        att_every = 1 if m & ATT_FAST else (_every(10) if m & ATT_MED else 0)
        self.att_every = att_every
        self.imu_every = 1 if m & IMU_FAST else (_every(25) if m & IMU_BIT else 0)
        self.rcou_every = att_every if m & RCOUT_BIT else 0
        self.pid_every = att_every if m & PID_BIT else 0
        self._all_every_tick = (att_every, self.imu_every, self.rcou_every, self.pid_every) == (1, 1, 1, 1)

    def tick(self, sim) -> None:
        n = self._ticks
        self._ticks = n + 1
        t = sim.time_us
        fc = sim.fc
        frame = sim.frame
        tel = fc.telemetry
        est = fc.est
        if self._all_every_tick:
            # the default LOG_BITMASK's 400 Hz records (EVERY_TICK) in one compiled call
            pids = self._pids
            if pids is None or pids[0] is not tel:
                pids = self._bind_pids(tel)
            w, pwm = self.writer, sim.servo_out_us
            w.advance_to(pack_kernel.pack_every_tick(
                w.buffer, w.used, self._every_tick_plan, t, tel.values, est.state, pids[1], pids[2], frame.gyro_x, frame.gyro_y, frame.gyro_z, frame.acc_x, frame.acc_y, frame.acc_z, frame.imu_temp_c,
                pwm[0], pwm[1], pwm[2], pwm[3]))
        else:
            self._fast_records(n, t, tel, est, frame, sim)
        if n % 8 == 0:
            if self.mask & RCIN_BIT:
                self._rcin(t, *sim.rc_channels[:14])
            self._truth(sim, t)
        if n % 16 == 0:
            if self.mask & IMU_BIT:
                self._baro(t, 0, frame.baro_alt_m, frame.baro_alt_m + self._home_alt_m,
                           frame.baro_press_pa, frame.baro_temp_c, -est.vd, t // 1000, 0.0,
                           frame.baro_temp_c, 1, frame.baro_press_pa)
            self._xkf1(t, 0, est.roll * RAD2DEG, est.pitch * RAD2DEG, (est.yaw * RAD2DEG) % 360.0,
                       est.vn, est.ve, est.vd, est.vd, est.pn, est.pe, est.pd, 0.0, 0.0, 0.0, 0.0)
        if n % 40 == 0:
            self._ten_hz(sim, fc, frame, tel, t)
        if frame.gps_new and self.mask & GPS_BIT:
            spd = math.hypot(frame.gps_vn, frame.gps_ve)
            crs = (math.degrees(math.atan2(frame.gps_ve, frame.gps_vn))) % 360.0
            self._gps(t, 0, frame.gps_fix, frame.gps_week_ms, frame.gps_week, frame.gps_num_sats,
                      frame.gps_hdop, frame.gps_lat_deg, frame.gps_lon_deg, frame.gps_alt_m, spd, crs,
                      frame.gps_vd, 0.0, 1)
        self.writer.maybe_flush(t)

    def _bind_pids(self, tel):
        """The kernel states of the PID info blocks: the rate PIDs' and the accel PID's, where
        pack_every_tick looks for them."""
        rate = (tel.pid_roll, tel.pid_pitch, tel.pid_yaw)
        if any(i.state is not rate[0].state for i in rate) or \
                tuple(i.base for i in rate) != pack_kernel.RATE_PID_INFOS or tel.pid_accz.base != pack_kernel.zk.A_INFO:
            raise ValueError("flight logger: the PID info blocks are not where pack_every_tick reads them")
        self._pids = (tel, rate[0].state, tel.pid_accz.state)
        return self._pids

    def _fast_records(self, n, t, tel, est, frame, sim):
        """ATT, RATE, PIDx, IMU, RCOU one by one, at the rates a non-default mask asks for."""
        if self.att_every and n % self.att_every == 0:
            self._att(t, tel.des_roll_deg, est.roll * RAD2DEG, tel.des_pitch_deg, est.pitch * RAD2DEG,
                      tel.des_yaw_deg % 360.0, (est.yaw * RAD2DEG) % 360.0, 3)
            self._rate(t, tel.rate_tar_x * RAD2DEG, est.gyro_x * RAD2DEG, tel.rate_out_x,
                       tel.rate_tar_y * RAD2DEG, est.gyro_y * RAD2DEG, tel.rate_out_y,
                       tel.rate_tar_z * RAD2DEG, est.gyro_z * RAD2DEG, tel.rate_out_z,
                       tel.acc_z_des * 100.0, tel.acc_z * 100.0, tel.thr_out, tel.thr_out)
        if self.pid_every and n % self.pid_every == 0:
            for name, pid in (("PIDR", tel.pid_roll), ("PIDP", tel.pid_pitch),
                              ("PIDY", tel.pid_yaw), ("PIDA", tel.pid_accz)):
                self._pid[name](t, pid.target, pid.actual, pid.error, pid.P, pid.I, pid.D, pid.FF,
                                pid.DFF, pid.Dmod, pid.slew_rate, int(pid.flags))
        if self.imu_every and n % self.imu_every == 0:
            self._imu(t, 0, frame.gyro_x, frame.gyro_y, frame.gyro_z, frame.acc_x, frame.acc_y,
                      frame.acc_z, 0, 0, frame.imu_temp_c, 1, 1, 400, 400)
        if self.rcou_every and n % self.rcou_every == 0:
            pwm = sim.servo_out_us
            self._rcou(t, round(pwm[0]), round(pwm[1]), round(pwm[2]), round(pwm[3]), 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)

    def _ten_hz(self, sim, fc, frame, tel, t):
        ms = fc.mission
        if len(ms.started) != self._n_cmd or len(fc.camera.shots) != self._n_cam or ms.version != self._mission_version:
            self._mission_records(fc, t)
        m = self.mask
        if m & CTUN_BIT:
            self._ctun(t, tel.thr_in, tel.angle_boost, tel.thr_out, tel.thr_hover, tel.des_alt_m, tel.alt_m,
                       tel.baro_alt_m, 0.0, 0.0, tel.target_alt_m, int(round(tel.des_climb_m_s * 100.0)),
                       int(round(tel.climb_m_s * 100.0)))
        if m & MOTBATT_BIT:
            self._motb(t, tel.lift_max, tel.bat_volt_filt_v, tel.th_limit, tel.thr_av_max,
                       tel.thr_out_motors, int(tel.fail_flags))
        if m & CURRENT_BIT:
            cap = self.params.get("BATT_CAPACITY")
            used = frame.batt_consumed_mah
            rem = max(0.0, min(100.0, 100.0 * (1.0 - used / cap))) if cap > 0 else 0.0
            r = self.vehicle.internal_resistance_ohm
            self._bat(t, 0, frame.batt_voltage_v, frame.batt_voltage_v + frame.batt_current_a * r,
                      frame.batt_current_a, used, used * frame.batt_voltage_v * 1e-3, 25.0, r,
                      int(rem), 1, 0)
        if m & IMU_BIT:
            self._vibe(t, 0, *sim.sensors.vibration_levels(), 0)
        if m & COMPASS_BIT:
            self._mag(t, 0, int(frame.mag_x * 1000), int(frame.mag_y * 1000), int(frame.mag_z * 1000),
                      0, 0, 0, 0, 0, 0, 1, t)

    def _truth(self, sim, t):
        plant = sim.plant
        s = plant.snap
        roll, pitch, yaw = plant.euler()
        q0, q1, q2, q3 = plant.quaternion
        lat, lon = latlon_from_ne(self._home_lat_deg, self._home_lon_deg, s.pn, s.pe)
        self._sim(t, roll * RAD2DEG, pitch * RAD2DEG, (yaw * RAD2DEG) % 360.0, self._home_alt_m - s.pd,
                  lat, lon, q0, q1, q2, q3)
        airspeed = math.sqrt(s.ua * s.ua + s.va * s.va + s.wa * s.wa)
        self._sim2(t, s.pn, s.pe, s.pd, s.vn, s.ve, s.vd, airspeed)
        w = s.omega_rad_s
        self._simx(t, w[0], w[1], w[2], w[3])

    _n_cmd = _n_cam = 0      # mission commands / camera shots already written
    _mission_version = None  # the stored mission last written whole

    def _mission_records(self, fc, t) -> None:
        """CMD records (LOG_BITMASK CMD), as ArduCopter: the whole stored mission (home as CNum 0)
        at log start and after every change, then every command the vehicle itself starts
        (AP_Mission runs the camera commands without one); CAM for every shot (CAMERA)."""
        w, m, ms = self.writer, self.mask, fc.mission
        shots = fc.camera.shots
        if m & CMD_BIT:
            total = ms.num_commands
            if ms.version != self._mission_version:
                self._mission_version = ms.version
                home = fc.home or (0.0, 0.0, 0.0)      # home unset: zeros, as AP's item 0
                w.write("CMD", t, total, 0, 16, 0.0, 0.0, 0.0, 0.0, home[0], home[1], home[2], 0)
                for i in range(1, total):
                    self._write_cmd(t, total, ms.cmd(i))
            for tc, c in ms.started[self._n_cmd:]:
                if c.id not in NO_CMD_RECORD:
                    self._write_cmd(tc, total, c)
        if m & CAMERA_BIT:
            for s in shots[self._n_cam:]:
                w.write("CAM", s.time_us, 0, s.image, s.gps_week_ms, s.gps_week, s.lat_deg, s.lon_deg, s.alt_amsl_m,
                        s.alt_rel_m, s.gps_alt_m, s.roll_deg, s.pitch_deg, s.yaw_deg)
        self._n_cmd, self._n_cam = len(ms.started), len(shots)

    def _write_cmd(self, t, total, c) -> None:
        self.writer.write("CMD", t, total, c.index, c.id, c.p1, c.p2, c.p3, c.p4, c.x * 1e-7, c.y * 1e-7, c.z,
                          c.frame)

    def fc_events(self, fc, t):
        """Simulation sink: write what the FC queued (MODE, ARM, EV, ERR, MSG) at time t."""
        w = self.writer
        for mode_num, reason in fc.mode_changes:
            w.write_mode(mode_num, reason, t)
        for arm_state, checks, forced, method in fc.arm_records:
            w.write("ARM", t, arm_state, checks, forced, method)
        for ev in fc.events:
            w.write_event(ev, t)
        for sub, code in fc.errors:
            w.write("ERR", t, sub, code)
        for _, text in fc.messages:
            w.write_msg(text, t)

    def close(self) -> None:
        self._unsubscribe()
        self._unsubscribe_mask()
        self.writer.close()
