"""A short real ArduCopter 4.5.7 SITL log with the rates real users have: RATE/IMU/ATT at 400 Hz,
RCOU at 10 Hz, ESC telemetry at 100 Hz (LOG_BITMASK 395263, SIM_ESC_TELEM 1).

    python tools/sitl_rate_log.py [OUT.bin] [NAME=VALUE ...]    # extra params, e.g. MOT_PWM_MIN=0

Runs ../shared/ardupilot-sitl/arducopter (instance 6, TCP 5820) with thesis_f450.json in a private
temp dir at --speedup 6 and flies it with RC overrides through pymavlink: ALT_HOLD, arm, climb for
3 s, hover, roll, pitch and yaw stick doublets, hover, LAND. About 30 s of flight (~15 s wall
here). The log is cached under $QUAD_SITL_SITL_LOGS (default $TMPDIR/quad_sitl_sitl_logs) keyed
by this file's content and the extra params; nothing is written into the repository.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SITL_DIR = REPO.parent / "shared" / "ardupilot-sitl"
BINARY = SITL_DIR / "arducopter"
INSTANCE = 6
PORT = 5760 + 10 * INSTANCE
SPEEDUP = 6
HOME = "-35.363261,149.165230,584,353"
COMMON = {"FRAME_CLASS": 1, "FRAME_TYPE": 1, "LOG_BITMASK": 395263, "SCHED_LOOP_RATE": 400,
          "SIM_ESC_TELEM": 1, "FLTMODE1": 2, "FLTMODE6": 9}     # mode switch ch5: ALT_HOLD / LAND


def available() -> str | None:
    """None when the SITL binary can run here, else why not (for pytest.skip)."""
    if not BINARY.exists():
        return f"ArduPilot SITL binary not found at {BINARY}"
    if not os.access(BINARY, os.X_OK):
        return f"{BINARY} is not executable"
    return None


def cache_path(extra: dict) -> Path:
    key = hashlib.sha256(Path(__file__).read_bytes() + repr(sorted(extra.items())).encode()).hexdigest()[:12]
    root = Path(os.environ.get("QUAD_SITL_SITL_LOGS") or Path(tempfile.gettempdir()) / "quad_sitl_sitl_logs")
    return root / f"rate_{key}.bin"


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
    from pymavlink import mavutil

    with tempfile.TemporaryDirectory(prefix="sitl_rate_") as tmp:
        tmp = Path(tmp)
        shutil.copy(SITL_DIR / "thesis_f450.json", tmp / "frame.json")
        params = dict(COMMON, **(extra or {}))
        (tmp / "extra.parm").write_text("".join(f"{k} {v}\n" for k, v in params.items()))
        cmd = [str(BINARY), "--model", "x:frame.json", "--speedup", str(SPEEDUP), f"-I{INSTANCE}",
               "--home", HOME, "--defaults", f"{SITL_DIR / 'copter.parm'},extra.parm", "-w"]
        proc = subprocess.Popen(cmd, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            conn = None
            for _ in range(100):
                try:
                    conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{PORT}", source_system=255,
                                                      autoreconnect=False)
                    break
                except OSError:
                    time.sleep(0.2)
            if conn is None:
                raise RuntimeError(f"SITL: no MAVLink on tcp:127.0.0.1:{PORT}")
            conn.wait_heartbeat(timeout=30)
            conn.mav.request_data_stream_send(conn.target_system, conn.target_component,
                                              mavutil.mavlink.MAV_DATA_STREAM_ALL, 10, 1)
            _fly(_Pilot(conn))
            conn.close()
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        logs = sorted((tmp / "logs").glob("*.BIN"), key=lambda q: q.stat().st_mtime)
        if not logs:
            raise RuntimeError("SITL flight: no log written")
        out.parent.mkdir(parents=True, exist_ok=True)
        part = out.with_suffix(".part")
        shutil.copy(logs[-1], part)
        os.replace(part, out)       # atomic: a half-made log is never taken for a cached one
    return out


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
