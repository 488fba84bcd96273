"""Sensor calibration over MAVLink, as ArduCopter 4.5.7 runs it in SITL (checked on the binary).

MAV_CMD_PREFLIGHT_CALIBRATION (the commands unit hands it to ``preflight``): refused FAILED while
armed; otherwise, in ArduPilot's order (GCS_MAVLINK::_handle_command_preflight_calibration):
  param1 = 1  gyro: "Initialising ArduPilot", the estimator re-runs its still-vehicle gyro bias
  param3 = 1  baro: "Updating barometer calibration" / "Barometer calibration complete", the
              baro altitude is re-zeroed
  param4      RC calibration flag = param4 > 0 on every call: while set, pre-arm refuses with
              "RC calibrating" (a GCS's radio calibration reads RC_CHANNELS and writes RCn_MIN/MAX/
              TRIM itself, then sends the command with all zeros). Answered UNSUPPORTED, as 4.5.7
  param5 = 1  6-position accel calibration (AP_AccelCal): ACCEPTED, then for each position the
              vehicle sends COMMAND_LONG MAV_CMD_ACCELCAL_VEHICLE_POS(position) every second and,
              the first time only, "Place vehicle level and press any key." (CRITICAL). The GCS
              confirms with COMMAND_LONG ACCELCAL_VEHICLE_POS (ACCEPTED if it is the position asked
              for, else FAILED; prompts stop, as 4.5.7) or a COMMAND_ACK (MAVProxy's "press any
              key"). Each position averages the accelerometer for ACCEL_SAMPLE_S; a position that is
              not ACCEL_MIN_DISTANCE away from the others fails the calibration. Six positions are fitted
              (offset and scale per axis, |(raw - offset) x scale| = g); the fit is saved to
              INS_ACCOFFS / INS_ACCSCAL ("Calibration successful") or the calibration fails
              ("Calibration FAILED": offsets 0, scales 1, and pre-arm refuses with "3D Accel
              calibration needed" under ARMING_CHECK's INS bit, as it reads the zero offsets
              (fc/arming.py), until an accel calibration succeeds). Then
              ACCELCAL_VEHICLE_POS SUCCESS / FAILED is repeated every second, as 4.5.7 does
  param5 = 2  level: AHRS_TRIM_X/Y from the accelerometer, "Trim OK: roll=.. pitch=.. yaw=.."
  param5 = 4  simple accel: offsets from the level vehicle (scale 1), AHRS trim cleared
  other (compass param2, ESC param7, nothing): UNSUPPORTED, as 4.5.7 (no STATUSTEXT)
Compass calibration (AP_Compass / CompassCalibrator): MAV_CMD_DO_START_MAG_CAL (ACCEPTED; autosave
param3), MAV_CMD_DO_ACCEPT_MAG_CAL, MAV_CMD_DO_CANCEL_MAG_CAL. While it runs, pre-arm refuses
("Compass calibration running") and MAG_CAL_PROGRESS goes out in EXTRA3; raw compass samples whose
direction is MAG_MIN_ANGLE_DEG from every accepted one are kept; with MAG_SAMPLES a sphere is
fitted (offsets and radius; the simulated compass has no soft iron, so COMPASS_DIA/ODI are reset to
1/0). MAG_CAL_REPORT (EXTRA3) gives the result; success needs a fitness (RMS residual) under
COMPASS_CAL_FIT and offsets under COMPASS_OFFS_MAX. Saved offsets go to COMPASS_OFS; from the start
of a compass calibration pre-arm asks for a reboot ("Compass calibrated requires reboot"), as 4.5.7.
The accelerometer and compass are read from the sensor frame (corrected values turned back into
raw ones with the parameters in force), so a test moves the vehicle with ``plant.set_state``.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.fc.arming import CHECK_COMPASS, CHECK_RC
from quad_sitl.link.protocols.base import Protocol
from quad_sitl.link.protocols.preflight import Refused
from quad_sitl.sim.sensors import rotation_rows

C = mavlink2
ACCEPTED, UNSUPPORTED, FAILED = C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_UNSUPPORTED, C.MAV_RESULT_FAILED
SEV_CRITICAL, SEV_INFO = C.MAV_SEVERITY_CRITICAL, C.MAV_SEVERITY_INFO
GRAVITY_MSS = 9.80665                       # AP_Math GRAVITY_MSS
POSITION_REQUEST_US = 1_000_000             # AP_ACCELCAL_POSITION_REQUEST_INTERVAL_MS
ACCEL_SAMPLE_S = 0.5                        # averaging time of one accel position
ACCEL_POSITIONS = 6
ACCEL_FIT_TOLERANCE = 0.5                   # m/s^2 RMS (AccelCalibrator started with 0.5)
# AccelCalibrator::accept_sample with 6 samples: g x 2 sin(theta / 2), theta = 45 deg
ACCEL_MIN_DISTANCE = GRAVITY_MSS * 2.0 * math.sin(math.radians(45.0) / 2.0)
ACCEL_OFS_MAX, ACCEL_SCALE_RANGE = 3.5, (0.8, 1.2)     # INS_ACCOFFS / INS_ACCSCAL ranges
TRIM_MAX_DEG = 10.0                         # AP_AHRS: "trim over maximum of 10 degrees"
PROMPTS = {1: "level", 2: "on its LEFT side", 3: "on its RIGHT side", 4: "nose DOWN", 5: "nose UP",
           6: "on its BACK"}
MAG_SAMPLES = 300                           # CompassCalibrator COMPASS_CAL_NUM_SAMPLES
MAG_MIN_ANGLE_DEG = 5.0                     # keeps the samples spread over the sphere
ACCEL_OFS = tuple(f"INS_ACCOFFS_{ax}" for ax in "XYZ")
ACCEL_SCALE = tuple(f"INS_ACCSCAL_{ax}" for ax in "XYZ")


def fit_accel(samples) -> tuple[list[float], list[float], float]:
    """Offsets and scales with |(s - offset) x scale| = g for every sample; and the RMS residual."""
    from scipy.optimize import least_squares     # at the first calibration: not on `run`'s start-up

    s = np.asarray(samples, dtype=float)

    def residual(x):
        return np.linalg.norm((s - x[:3]) * x[3:], axis=1) - GRAVITY_MSS

    r = least_squares(residual, np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0]))
    fitness = float(np.sqrt(np.mean(r.fun ** 2)))
    return [float(v) for v in r.x[:3]], [float(v) for v in r.x[3:]], fitness


def fit_sphere(samples) -> tuple[list[float], float, float]:
    """Centre and radius of the raw field samples (mGauss); and the RMS residual (mGauss)."""
    from scipy.optimize import least_squares

    s = np.asarray(samples, dtype=float)

    def residual(x):
        return np.linalg.norm(s - x[:3], axis=1) - x[3]

    centre0 = s.mean(axis=0)
    r = least_squares(residual, np.append(centre0, np.linalg.norm(s - centre0, axis=1).mean()))
    return [float(v) for v in r.x[:3]], float(r.x[3]), float(np.sqrt(np.mean(r.fun ** 2)))


class Calibration(Protocol):
    name = "calibration"
    handles = ("COMMAND_ACK",)

    def __init__(self, server):
        super().__init__(server)
        self._accel = None          # dict while a 6-position calibration runs or has ended
        self._mag = None            # dict while a compass calibration runs or waits to be accepted
        server.register_message("MAG_CAL_PROGRESS", self._mag_progress)
        server.register_message("MAG_CAL_REPORT", self._mag_report)

    @property
    def fc(self):
        return self.server.fc

    def _params(self):
        return self.server.params

    def _say(self, text: str, severity: int = SEV_CRITICAL) -> None:
        self.server.statustext(severity, text)

    def _raw_accel(self) -> list[float]:
        """The frame's accelerometer (corrected) turned back into the raw reading."""
        f, p = self.server.sim.frame, self._params()
        acc = (f.acc_x, f.acc_y, f.acc_z)
        return [a / float(p.get(s)) + float(p.get(o)) for a, o, s in zip(acc, ACCEL_OFS, ACCEL_SCALE)]

    def _set_all(self, values: dict) -> None:
        p = self._params()
        for name, value in values.items():
            p.set(name, value)

    # --- MAV_CMD_PREFLIGHT_CALIBRATION --------------------------------------------------------
    def preflight(self, link, k) -> int:
        if self.fc.armed:
            raise Refused(FAILED, "Calibration refused: disarm first")
        result = UNSUPPORTED
        if k.p1 == 1.0:
            self._say("Initialising ArduPilot", SEV_INFO)
            self.fc.est.calibrate_gyros()
            result = ACCEPTED
        if k.p3 == 1.0:
            self._say("Updating barometer calibration", SEV_INFO)
            self.server.sim.sensors.recalibrate_baro()
            self._say("Barometer calibration complete", SEV_INFO)
            result = ACCEPTED
        if k.p4 > 0.0:
            self.fc.arming.set_blocker("rc_cal", CHECK_RC, "RC calibrating")
        else:
            self.fc.arming.clear_blocker("rc_cal")
        if k.p5 == 1.0:
            self._say("Initialising ArduPilot", SEV_INFO)
            self._start_accel(link)
            return ACCEPTED
        if k.p5 == 2.0:
            self._say("Initialising ArduPilot", SEV_INFO)
            return self._level()
        if k.p5 == 4.0:
            self._say("Initialising ArduPilot", SEV_INFO)
            return self._simple_accel()
        return result

    def _level(self) -> int:
        f = self.server.sim.frame
        ax, ay, az = f.acc_x, f.acc_y, f.acc_z
        roll, pitch = math.atan2(-ay, -az), math.atan2(ax, math.hypot(ay, az))
        if max(abs(roll), abs(pitch)) > math.radians(TRIM_MAX_DEG):
            raise Refused(FAILED, f"trim over maximum of {TRIM_MAX_DEG:g} degrees")
        self._set_all({"AHRS_TRIM_X": roll, "AHRS_TRIM_Y": pitch, "AHRS_TRIM_Z": 0.0})
        self._say(f"Trim OK: roll={math.degrees(roll):.2f} pitch={math.degrees(pitch):.2f} yaw=0.00", SEV_INFO)
        return ACCEPTED

    def _simple_accel(self) -> int:
        raw = self._raw_accel()
        ofs = [raw[0], raw[1], raw[2] + GRAVITY_MSS]          # level: the reading should be (0, 0, -g)
        if any(abs(o) > ACCEL_OFS_MAX for o in ofs):
            raise Refused(FAILED, "Calibration FAILED")
        values = dict(zip(ACCEL_OFS, ofs))
        values.update({s: 1.0 for s in ACCEL_SCALE})
        values.update({"AHRS_TRIM_X": 0.0, "AHRS_TRIM_Y": 0.0, "AHRS_TRIM_Z": 0.0})
        self._set_all(values)
        return ACCEPTED

    # --- the 6-position accel calibration ------------------------------------------------------
    def _start_accel(self, link) -> None:
        self._accel = {"link": link, "step": 1, "prompted": 0, "snoop": True, "samples": [],
                       "collect": None, "result": None, "next_us": self.server.time_us}

    def accel_position(self, link, k) -> int:
        """MAV_CMD_ACCELCAL_VEHICLE_POS from the GCS: the vehicle is in position ``param1``."""
        a = self._accel
        if a is None or a["result"] is not None or a["collect"] is not None or int(k.p1) != a["step"]:
            return FAILED
        a["snoop"] = False
        self._collect(a)
        return ACCEPTED

    def handle(self, link, msg) -> None:
        """A COMMAND_ACK while the first prompt waits: MAVProxy's 'press any key'."""
        a = self._accel
        if a is not None and a["snoop"] and a["result"] is None and a["collect"] is None:
            self._collect(a)

    def _collect(self, a) -> None:
        a["collect"] = [0.0, 0.0, 0.0, 0, int(round(ACCEL_SAMPLE_S * 1e6 / 2500))]   # sums, n, ticks

    def _accel_tick(self, a, now_us: int) -> None:
        col = a["collect"]
        if col is not None:
            for i, v in enumerate(self._raw_accel()):
                col[i] += v
            col[3] += 1
            if col[3] >= col[4]:
                a["collect"] = None
                self._accept_sample(a, [v / col[3] for v in col[:3]])
        if now_us >= a["next_us"]:
            a["next_us"] = now_us + POSITION_REQUEST_US
            pos = a["step"] if a["result"] is None else a["result"]
            self.server.send(a["link"], a["link"].mav.command_long_encode(
                0, 0, C.MAV_CMD_ACCELCAL_VEHICLE_POS, 0, pos, 0, 0, 0, 0, 0, 0))
        if a["result"] is None and a["snoop"] and a["prompted"] != a["step"]:
            a["prompted"] = a["step"]
            self._say(f"Place vehicle {PROMPTS[a['step']]} and press any key.")

    def _accept_sample(self, a, sample) -> None:
        if any(math.dist(sample, s) < ACCEL_MIN_DISTANCE for s in a["samples"]):
            self._accel_done(a, None)
            return
        a["samples"].append(sample)
        if len(a["samples"]) < ACCEL_POSITIONS:
            a["step"] += 1
            a["next_us"] = self.server.time_us           # ask for the next position now
            return
        ofs, scale, fitness = fit_accel(a["samples"])
        ok = (fitness < ACCEL_FIT_TOLERANCE and all(abs(o) <= ACCEL_OFS_MAX for o in ofs)
              and all(ACCEL_SCALE_RANGE[0] <= s <= ACCEL_SCALE_RANGE[1] for s in scale))
        self._accel_done(a, (ofs, scale) if ok else None)

    def _accel_done(self, a, fit) -> None:
        """Save the fit, or fail: offsets 0 and scales 1 (4.5.7 leaves them so)."""
        ofs, scale = fit if fit is not None else ([0.0] * 3, [1.0] * 3)
        self._set_all({**dict(zip(ACCEL_OFS, ofs)), **dict(zip(ACCEL_SCALE, scale))})
        self._say("Calibration successful" if fit is not None else "Calibration FAILED")
        a["result"] = C.ACCELCAL_VEHICLE_POS_SUCCESS if fit is not None else C.ACCELCAL_VEHICLE_POS_FAILED
        a["collect"] = None
        a["next_us"] = self.server.time_us

    # --- compass calibration -----------------------------------------------------------------------
    def start_mag_cal(self, link, k) -> int:
        if self.fc.armed:
            raise Refused(FAILED, "Compass calibration refused: disarm first")
        self._mag = {"samples": [], "dirs": [], "status": C.MAG_CAL_RUNNING_STEP_ONE, "autosave": k.p3 == 1.0,
                     "attempt": 1, "fit": None, "last_raw": None, "saved": False}
        self.fc.arming.set_blocker("mag_cal", CHECK_COMPASS, "Compass calibration running")
        self.fc.arming.set_blocker("mag_reboot", CHECK_COMPASS, "Compass calibrated requires reboot")
        return ACCEPTED

    def accept_mag_cal(self, link, k) -> int:
        m = self._mag
        if m is not None and m["status"] == C.MAG_CAL_SUCCESS and not m["saved"]:
            self._save_mag(m)
        return ACCEPTED

    def cancel_mag_cal(self, link, k) -> int:
        self._mag = None
        self.fc.arming.clear_blocker("mag_cal")
        return ACCEPTED

    def _mag_tick(self, m) -> None:
        raw = self.server.sim.sensors.mag_raw_g
        if m["status"] not in (C.MAG_CAL_RUNNING_STEP_ONE, C.MAG_CAL_RUNNING_STEP_TWO) or raw is m["last_raw"]:
            return
        m["last_raw"] = raw
        n = math.sqrt(sum(v * v for v in raw))
        if n <= 0.0:
            return
        d = [v / n for v in raw]
        cos_min = math.cos(math.radians(MAG_MIN_ANGLE_DEG))
        if any(sum(a * b for a, b in zip(d, e)) > cos_min for e in m["dirs"]):
            return
        m["dirs"].append(d)
        m["samples"].append([v * 1000.0 for v in raw])           # gauss -> mGauss
        if len(m["samples"]) >= MAG_SAMPLES // 2:
            m["status"] = C.MAG_CAL_RUNNING_STEP_TWO
        if len(m["samples"]) >= MAG_SAMPLES:
            self._finish_mag(m)

    def _finish_mag(self, m) -> None:
        p = self._params()
        centre, radius, fitness = fit_sphere(m["samples"])
        # COMPASS_OFS is added to the raw field after COMPASS_ORIENT turned it (rotate_field)
        orient = int(p.get("COMPASS_ORIENT")) if int(p.get("COMPASS_EXTERNAL")) else 0
        ofs = [-sum(r * c for r, c in zip(row, centre)) for row in rotation_rows(orient)]
        ok = fitness < float(p.get("COMPASS_CAL_FIT")) and max(abs(o) for o in ofs) < float(p.get("COMPASS_OFFS_MAX"))
        m["fit"] = (ofs, radius, fitness)
        m["status"] = C.MAG_CAL_SUCCESS if ok else C.MAG_CAL_FAILED
        self.fc.arming.clear_blocker("mag_cal")
        if ok and m["autosave"]:
            self._save_mag(m)

    def _save_mag(self, m) -> None:
        ofs = m["fit"][0]
        values = {f"COMPASS_OFS_{ax}": o for ax, o in zip("XYZ", ofs)}
        values.update({f"COMPASS_DIA_{ax}": 1.0 for ax in "XYZ"})
        values.update({f"COMPASS_ODI_{ax}": 0.0 for ax in "XYZ"})
        self._set_all(values)
        m["saved"] = True

    def _mag_progress(self, link):
        m = self._mag
        if m is None or m["status"] not in (C.MAG_CAL_RUNNING_STEP_ONE, C.MAG_CAL_RUNNING_STEP_TWO):
            return None
        n = len(m["samples"])
        mask = bytearray(10)
        for d in m["dirs"]:                     # 80 sectors: 8 bands of latitude x 10 of longitude
            band = min(int((math.asin(max(-1.0, min(1.0, d[2]))) / math.pi + 0.5) * 8), 7)
            sector = min(int((math.atan2(d[1], d[0]) / (2 * math.pi) + 0.5) * 10), 9)
            bit = band * 10 + sector
            mask[bit // 8] |= 1 << (bit % 8)
        pct = min(100, int(100 * n / MAG_SAMPLES))
        return link.mav.mag_cal_progress_encode(0, 1, m["status"], m["attempt"], pct, list(mask), 0.0, 0.0, 0.0)

    def _mag_report(self, link):
        m = self._mag
        if m is None or m["fit"] is None:
            return None
        ofs, radius, fitness = m["fit"]
        return link.mav.mag_cal_report_encode(
            0, 1, m["status"], int(m["saved"]), fitness, *ofs, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0,
            0.0, 0, 0, 1.0)

    # --- per tick ----------------------------------------------------------------------------------
    def update(self, now_us: int) -> None:
        if self._accel is not None and self.server.sim.frame is not None:
            self._accel_tick(self._accel, now_us)
        if self._mag is not None and self.server.sim.frame is not None:
            self._mag_tick(self._mag)
