"""Real ArduCopter 4.5.7 SITL logs of the thesis frame: the test set of `model init`/`diagnose`.

    python tools/make_sitl_logset.py            # makes (or reuses) every flight, prints the paths
    python tools/make_sitl_logset.py null_a wind

Each flight runs ../shared/ardupilot-sitl/arducopter (instance 8, TCP 5840; $QUAD_SITL_SITL_INSTANCE
changes it) with
thesis_f450.json in a private temp dir and flies, through pymavlink in GUIDED: take-off
to 8 m, hover, doublets on roll, pitch, yaw and climb rate (SET_ATTITUDE_TARGET), forward
flight out and back, hover, LAND. ArduPilot's own physics, so the vehicle is "another
vehicle" to quad_sitl's models. The flights differ only in SIM_ parameters:

    null_a, null_b  nothing injected (null_b: other doublet timing, other noise draws)
    wind            3 m/s steady wind from the north-east (SIM_WIND_T 1: no height scaling)
    weak_motor      motor 1 gives 80 % of its thrust (SIM_ENGINE_FAIL 0, SIM_ENGINE_MUL 0.8)
    long            null_a's manoeuvres eight times (~10 minutes), made only when asked (benchmark)
    vibration       rotor-rate vibration (SIM_VIB_MOT_MAX 130 Hz: ~83 Hz at hover, where quad_sitl
                    models expect ~57 Hz; SIM_ACC1_RND 3 m/s^2 amplitude; ESC telemetry RPM follows it)
    vibration_batch the same with IMU records at 25 Hz (LOG_BITMASK without IMU_FAST) and the IMU
                    batch sampler on (INS_LOG_BAT_MASK 1: ISBH/ISBD, raw 1 kHz accel and gyro bursts)

Logs are cached under $QUAD_SITL_SITL_LOGS (default $TMPDIR/quad_sitl_sitl_logs), each
named by a key of what makes it (params, its spec, the flight plan's code), so a changed
flight makes a new log and tests reuse them otherwise. A log whose logger dropped IMU
records (a loaded machine) is flown again. Nothing is written into the repository.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
from sitl_process import AP_COMMON, AP_HOME, ap_available, ap_flight, ap_instance, ap_log_cache  # noqa: E402

INSTANCE = ap_instance(8)
SPEEDUP = 4
HOME = AP_HOME
COMMON = AP_COMMON
FLIGHTS = {
    "null_a": {"seed": 1, "params": {}},
    "null_b": {"seed": 2, "params": {}},
    "wind": {"seed": 3, "params": {"SIM_WIND_SPD": 3.0, "SIM_WIND_DIR": 45.0, "SIM_WIND_T": 1}},
    "weak_motor": {"seed": 4, "params": {"SIM_ENGINE_FAIL": 0, "SIM_ENGINE_MUL": 0.8}},
    "vibration": {"seed": 5, "params": {"SIM_VIB_MOT_MAX": 130.0, "SIM_ACC1_RND": 3.0}},
    # the same vibration with the IMU records at 25 Hz (no IMU_FAST bit): only the batch sampler holds the line
    # (its logger drops 7-12 % of the 25 Hz IMU records on this loaded machine; the flight is for the
    # batch sampler, whose short batches the vibration fit leaves out)
    "vibration_batch": {"seed": 7, "params": {"SIM_VIB_MOT_MAX": 130.0, "SIM_ACC1_RND": 3.0, "LOG_BITMASK": 133119,
                                              "INS_LOG_BAT_MASK": 1, "INS_LOG_BAT_OPT": 0}, "max_drop": 0.15},
    # the benchmark's 10-minute log (tools/bench_model_init.py): the manoeuvres eight times over
    "long": {"seed": 6, "params": {}, "repeat": 8, "only_on_request": True},
}


available = ap_available
cache_dir = ap_log_cache


def flight_key(name: str) -> str:
    """What makes a flight: the common params, its own spec, the flight plan's code."""
    import json

    src = Path(__file__).read_text()
    plan = src[src.index("# --- the flight"):src.index("def make(")]
    text = json.dumps([COMMON, FLIGHTS[name], SPEEDUP, HOME], sort_keys=True) + plan
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def log_path(name: str) -> Path:
    return cache_dir() / f"{name}-{flight_key(name)}.bin"


MAX_DROP_SHARE = 0.002   # IMU intervals longer than 1.5 samples: the logger dropped records
TRIES = 3


def drop_share(path: Path) -> float:
    """Share of the 400 Hz IMU intervals that are gaps (DataFlash drops on a loaded machine)."""
    import numpy as np

    from quad_sitl.analysis.logdata import load_log

    t = load_log(path).raw["IMU"]["t_s"]
    d = np.diff(t)
    return float(np.mean(d > 1.5 * np.median(d))) if len(d) else 1.0


# --- the flight ---------------------------------------------------------------------------------
class Flight:
    """One pymavlink client on the SITL, with sim time from the autopilot's time_boot_ms."""

    def __init__(self, conn):
        self.m = conn
        self.t_s = 0.0
        self.last = {}

    def pump(self, timeout=0.05):
        msg = self.m.recv_match(blocking=True, timeout=timeout)
        while msg is not None:
            tb = getattr(msg, "time_boot_ms", None)
            if tb is not None and msg.get_type() in ("ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME"):
                self.t_s = max(self.t_s, tb * 1e-3)
            self.last[msg.get_type()] = msg
            if msg.get_type() == "STATUSTEXT":
                self.last.setdefault("_text", []).append(msg.text)
            msg = self.m.recv_match(blocking=False)

    def wait(self, dt_s, each=None):
        """Wait dt_s of sim time, calling each(t_rel) at ~20 Hz of sim time."""
        t0 = self.t_s
        nxt = t0
        while self.t_s - t0 < dt_s:
            if each is not None and self.t_s >= nxt:
                each(self.t_s - t0)
                nxt = self.t_s + 0.05
            self.pump(0.01)

    def until(self, cond, timeout_s, what):
        t0 = self.t_s
        w0 = time.monotonic()
        while not cond():
            self.pump(0.05)
            # sim time decides; the wall-clock guard only catches a stalled SITL (a loaded
            # machine runs it well below --speedup)
            if self.t_s - t0 > timeout_s or time.monotonic() - w0 > 20 * timeout_s + 60:
                raise RuntimeError(f"SITL: timed out waiting for {what}; last texts {self.last.get('_text', [])[-5:]}")

    def set_param(self, name, value):
        from pymavlink import mavutil

        self.m.mav.param_set_send(self.m.target_system, self.m.target_component, name.encode(),
                                  float(value), mavutil.mavlink.MAV_PARAM_TYPE_REAL32)

    def mode(self, name):
        mode_id = self.m.mode_mapping()[name]
        self.m.set_mode(mode_id)
        self.until(lambda: self.last.get("HEARTBEAT") is not None
                   and self.last["HEARTBEAT"].custom_mode == mode_id, 10, f"mode {name}")

    def attitude(self, roll_deg=0.0, pitch_deg=0.0, yaw_deg=None, climb=0.5):
        """SET_ATTITUDE_TARGET: angles (yaw absolute), thrust = climb-rate demand (0.5 = hold)."""
        from pymavlink import mavutil

        if yaw_deg is None:
            yaw_deg = self.yaw0
        r, p, y = (math.radians(a) / 2 for a in (roll_deg, pitch_deg, yaw_deg))
        q = [math.cos(r) * math.cos(p) * math.cos(y) + math.sin(r) * math.sin(p) * math.sin(y),
             math.sin(r) * math.cos(p) * math.cos(y) - math.cos(r) * math.sin(p) * math.sin(y),
             math.cos(r) * math.sin(p) * math.cos(y) + math.sin(r) * math.cos(p) * math.sin(y),
             math.cos(r) * math.cos(p) * math.sin(y) - math.sin(r) * math.sin(p) * math.cos(y)]
        self.m.mav.set_attitude_target_send(0, self.m.target_system, self.m.target_component,
                                            0b00000111, q, 0.0, 0.0, 0.0, climb)
        _ = mavutil


def _doublet(amp, half_s, t):
    return amp if t < half_s else -amp if t < 2 * half_s else 0.0


def manoeuvres(fl: Flight, seed: int, hold):
    """Hover, doublets on roll, pitch, yaw and climb rate, forward flight out and back (~75 s)."""
    fl.wait(6.0, hold)                                               # hover
    half = 0.4 + 0.1 * (seed % 3)                                    # the doublet timing per flight
    for axis, amp in (("roll", 12.0), ("pitch", 12.0), ("roll", -8.0), ("pitch", -8.0)):
        fl.wait(4 * half + 1.5, lambda t: fl.attitude(**{f"{axis}_deg": _doublet(amp, half, t)}))
    for amp in (45.0, -45.0):                                        # yaw doublets
        fl.wait(5.0, lambda t: fl.attitude(yaw_deg=fl.yaw0 + _doublet(amp, 1.0, t)))
    for c in (0.9, 0.15):                                            # climb / sink doublets
        fl.wait(5.0, lambda t: fl.attitude(climb=c if t < 1.5 else 1.0 - c if t < 3.0 else 0.5))
    for sign in (1.0, -1.0):                                         # forward flight out and back
        fl.wait(10.0, lambda t: fl.attitude(pitch_deg=-sign * (15.0 if t < 5.0 else -15.0 if t < 7.5 else 0.0)))


def fly(fl: Flight, seed: int, repeat: int = 1):
    from pymavlink import mavutil

    fl.until(lambda: "GPS_RAW_INT" in fl.last and fl.last["GPS_RAW_INT"].fix_type >= 3, 60, "a GPS fix")
    fl.mode("GUIDED")
    w0 = time.monotonic()
    while True:     # arming in GUIDED needs the EKF on GPS (~42 s of sim time)
        fl.m.mav.command_long_send(fl.m.target_system, fl.m.target_component,
                                   mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        fl.wait(1.0)
        hb = fl.last.get("HEARTBEAT")
        if hb is not None and hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            break
        if time.monotonic() - w0 > 120:
            raise RuntimeError(f"SITL: would not arm; last texts {fl.last.get('_text', [])[-5:]}")
    fl.m.mav.command_long_send(fl.m.target_system, fl.m.target_component,
                               mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 8.0)
    fl.until(lambda: "GLOBAL_POSITION_INT" in fl.last and fl.last["GLOBAL_POSITION_INT"].relative_alt > 7500,
             30, "take-off to 8 m")
    fl.wait(3.0)
    fl.yaw0 = math.degrees(fl.last["ATTITUDE"].yaw)
    hold = lambda t: fl.attitude()                                   # noqa: E731
    for _ in range(repeat):
        manoeuvres(fl, seed, hold)
    fl.wait(6.0, hold)
    fl.mode("LAND")
    fl.until(lambda: not (fl.last["HEARTBEAT"].base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
             or "Disarming motors" in fl.last.get("_text", []), 90, "landing and disarm")
    fl.wait(1.0)


def make(name: str, out: Path) -> Path:
    spec = FLIGHTS[name]
    return ap_flight(out, dict(COMMON, **spec["params"]), lambda conn: fly(Flight(conn), spec["seed"], spec.get("repeat", 1)),
                     instance=INSTANCE, speedup=SPEEDUP, stream_hz=20, name=name)


def logset(names=None) -> dict[str, Path]:
    """{flight name: log path}, making the flights not cached yet. A log whose logger dropped
    IMU records (a loaded machine) is flown again, up to TRIES times."""
    out = {}
    for name in names or [n for n in FLIGHTS if not FLIGHTS[n].get("only_on_request")]:
        p = log_path(name)
        for _ in range(TRIES if not p.exists() else 0):
            tmp = make(name, p.with_suffix(".try.bin"))
            share = drop_share(tmp)
            if share <= FLIGHTS[name].get("max_drop", MAX_DROP_SHARE):
                os.replace(tmp, p)
                break
            print(f"{name}: the SITL logger dropped {100 * share:.1f} % of the IMU records; flying again",
                  file=sys.stderr)
        if not p.exists():
            raise RuntimeError(f"SITL flight {name}: the logger kept dropping records (machine too loaded)")
        out[name] = p
    return out


def main(argv=None) -> int:
    why = available()
    if why:
        print(f"error: {why}", file=sys.stderr)
        return 2
    names = (argv if argv is not None else sys.argv[1:]) or [n for n in FLIGHTS if not FLIGHTS[n].get("only_on_request")]
    bad = [n for n in names if n not in FLIGHTS]
    if bad:
        print(f"error: unknown flight {bad[0]!r}; expected one of {', '.join(FLIGHTS)}", file=sys.stderr)
        return 2
    for name in names:
        t0 = time.monotonic()
        cached = log_path(name).exists()
        p = logset([name])[name]
        print(f"{name}: {p} ({'cached' if cached else f'made in {time.monotonic() - t0:.0f} s'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
