"""A short real ArduCopter 4.5.7 SITL log with the rates real users have: RATE/IMU/ATT at 400 Hz,
RCOU at 10 Hz, ESC telemetry at 100 Hz (LOG_BITMASK 395263, SIM_ESC_TELEM 1).

    python tools/sitl_rate_log.py [OUT.bin] [NAME=VALUE ...]    # extra params, e.g. MOT_PWM_MIN=0

Runs ../shared/ardupilot-sitl/arducopter (instance 6, TCP 5820; $QUAD_SITL_SITL_INSTANCE changes
it) with thesis_f450.json in a private temp dir at --speedup 6 (tools/sitl_process.ap_flight) and
flies it with RC overrides through pymavlink: ALT_HOLD, arm, climb for
3 s, hover, roll, pitch and yaw stick doublets, hover, LAND. About 30 s of flight (~15 s wall
here). The log is cached under $QUAD_SITL_SITL_LOGS (default $TMPDIR/quad_sitl_sitl_logs) keyed
by this file's content and the extra params; nothing is written into the repository.
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
from sitl_process import AP_COMMON, ap_available, ap_flight, ap_instance, ap_log_cache  # noqa: E402

INSTANCE = ap_instance(6)
SPEEDUP = 6
COMMON = dict(AP_COMMON, FLTMODE1=2, FLTMODE6=9)     # mode switch ch5: ALT_HOLD / LAND
available = ap_available


def cache_path(extra: dict) -> Path:
    key = hashlib.sha256(Path(__file__).read_bytes() + repr(sorted(extra.items())).encode()).hexdigest()[:12]
    return ap_log_cache() / f"rate_{key}.bin"


class _Pilot:
    """RC overrides at ~25 Hz of sim time; sim time from the autopilot's time_boot_ms."""

    def __init__(self, conn):
        self.m = conn
        self.t_s = 0.0
        self.rc = [1500, 1500, 1000, 1500, 1000, 0, 0, 0]
        self.texts: list[str] = []
        self.armed = False
        self._sent = -1.0

    def pump(self):
        from pymavlink import mavutil

        msg = self.m.recv_match(blocking=True, timeout=0.02)
        while msg is not None:
            tb = getattr(msg, "time_boot_ms", None)
            if tb is not None:
                self.t_s = max(self.t_s, tb * 1e-3)
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                self.armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text)
            msg = self.m.recv_match(blocking=False)
        if self.t_s - self._sent >= 0.04:
            self._sent = self.t_s
            self.m.mav.rc_channels_override_send(self.m.target_system, self.m.target_component, *self.rc)

    def hold(self, dt_s, **sticks):
        """Sticks (ch1..ch5 as roll, pitch, thr, yaw, mode) for dt_s of sim time."""
        for k, v in sticks.items():
            self.rc[("roll", "pitch", "thr", "yaw", "mode").index(k)] = v
        t0, w0 = self.t_s, time.monotonic()
        while self.t_s - t0 < dt_s:
            self.pump()
            if time.monotonic() - w0 > 4.0 * dt_s / SPEEDUP + 30.0:
                raise RuntimeError(f"SITL stalled; last texts {self.texts[-5:]}")

    def doublet(self, stick: str, amp: int, half_s: float):
        self.hold(half_s, **{stick: 1500 + amp})
        self.hold(half_s, **{stick: 1500 - amp})
        self.hold(1.5, **{stick: 1500})


def _fly(p: _Pilot) -> None:
    p.hold(20.0)                                   # boot: gyro cal, EKF, pre-arm (~24 s)
    w0 = time.monotonic()
    while not p.armed:                             # arm: yaw right, throttle down
        p.hold(1.0, yaw=2000, thr=1000)
        if time.monotonic() - w0 > 90.0:
            raise RuntimeError(f"SITL would not arm; last texts {p.texts[-5:]}")
    p.hold(0.5, yaw=1500)
    p.hold(3.0, thr=1800)                          # climb
    p.hold(4.0, thr=1500)                          # hover
    for stick, amp in (("roll", 150), ("pitch", 150), ("yaw", 300), ("roll", -120), ("pitch", -120)):
        p.doublet(stick, amp, 0.4)
    p.hold(3.0)
    p.hold(2.0, mode=1900)                         # LAND
    w0 = time.monotonic()
    while p.armed:
        p.hold(1.0)
        if time.monotonic() - w0 > 60.0:
            raise RuntimeError("SITL did not land and disarm")
    p.hold(1.0)


def make(out: Path, extra: dict | None = None) -> Path:
    return ap_flight(out, dict(COMMON, **(extra or {})), lambda conn: _fly(_Pilot(conn)),
                     instance=INSTANCE, speedup=SPEEDUP, stream_hz=10, name="rate")


def rate_log(extra: dict | None = None) -> Path:
    """The cached log for these extra params, made when missing."""
    path = cache_path(extra or {})
    return path if path.exists() else make(path, extra)


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    why = available()
    if why:
        print(f"error: {why}", file=sys.stderr)
        return 2
    out = Path(args[0]) if args and "=" not in args[0] else None
    extra = {}
    for a in args[1 if out else 0:]:
        name, _, value = a.partition("=")
        try:
            extra[name] = float(value)
        except ValueError:
            print(f"error: {a}: expected NAME=NUMBER", file=sys.stderr)
            return 2
    t0 = time.monotonic()
    path = make(out, extra) if out else rate_log(extra)
    print(f"{path} ({time.monotonic() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
