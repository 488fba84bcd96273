"""Child processes for the tools: `quad-sitl run` for the link benchmarks (bench_fuzz,
bench_lossy_link, bench_kill9_params: free loopback ports, start/stop, RSS from /proc, a pymavlink
client), and ArduPilot's own SITL for the real-log makers (make_sitl_logset, sitl_rate_log:
launch in a private temp dir, connect, fly, keep the log)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def rss_kb(pid: int, field: str = "VmRSS") -> int:
    """Resident set size (or VmHWM, the peak) of a process, kB, from /proc/PID/status."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


class SitlRun:
    """One ``python -m quad_sitl run ...`` child (this checkout first on PYTHONPATH)."""

    def __init__(self, state_dir: Path, *args: str, speedup: str = "1"):
        env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.cmd = [sys.executable, "-m", "quad_sitl", "run", "--speedup", speedup, "--state-dir", str(state_dir),
                    "--quiet", *args]
        self.proc = subprocess.Popen(self.cmd, env=env, cwd=str(REPO), stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def kill9(self) -> None:
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait()

    def stop(self, timeout: float = 20.0) -> int:
        """SIGINT (clean stop: params and logs flushed); SIGKILL if it hangs."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.kill9()
        return self.proc.returncode


def gcs(spec: str, sysid: int = 255):
    """A pymavlink ground station on ``spec`` (e.g. udpin:127.0.0.1:PORT for our udpout)."""
    return mavutil.mavlink_connection(spec, source_system=sysid, source_component=190)


def wait_heartbeat(m, timeout: float = 90.0, beat: bool = True):
    """The vehicle's first HEARTBEAT (the run compiles/loads its kernels first: up to ~20 s)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if beat:
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        if hb is not None and hb.get_srcSystem() == 1:
            return hb
    raise SystemExit(f"no HEARTBEAT from the vehicle within {timeout:.0f} s")


# --- ArduPilot's own SITL (../shared/ardupilot-sitl): the real-log makers make_sitl_logset, sitl_rate_log
AP_DIR = REPO.parent / "shared" / "ardupilot-sitl"
AP_BINARY = AP_DIR / "arducopter"
AP_HOME = "-35.363261,149.165230,584,353"
# the thesis frame as an X quad, the 400 Hz loop, the log rates real 4.x users have
# (LOG_BITMASK 395263: ATTITUDE_FAST|MED, GPS, PM, CTUN, NTUN, RCIN, IMU, CMD, CURRENT, RCOUT,
# MOTBATT, IMU_FAST) and ESC telemetry
AP_COMMON = {"FRAME_CLASS": 1, "FRAME_TYPE": 1, "LOG_BITMASK": 395263, "SCHED_LOOP_RATE": 400, "SIM_ESC_TELEM": 1}


def ap_available() -> str | None:
    """None when the ArduPilot SITL binary can run here, else why not (for pytest.skip)."""
    if not AP_BINARY.exists():
        return f"ArduPilot SITL binary not found at {AP_BINARY}"
    if not os.access(AP_BINARY, os.X_OK):
        return f"{AP_BINARY} is not executable"
    return None


def ap_log_cache() -> Path:
    """Where the real-log makers cache their logs: $QUAD_SITL_SITL_LOGS or $TMPDIR/quad_sitl_sitl_logs."""
    import tempfile

    return Path(os.environ.get("QUAD_SITL_SITL_LOGS") or Path(tempfile.gettempdir()) / "quad_sitl_sitl_logs")


def ap_instance(default: int) -> int:
    """The SITL instance (TCP 5760 + 10 N): $QUAD_SITL_SITL_INSTANCE, else the tool's own."""
    return int(os.environ.get("QUAD_SITL_SITL_INSTANCE") or default)


def ap_flight(out: Path, params: dict, fly, *, instance: int, speedup: int, stream_hz: int, name: str) -> Path:
    """One ArduCopter SITL flight of thesis_f450.json with ``params`` (over copter.parm) in a
    private temp dir: connect pymavlink on TCP 5760 + 10 instance, stream at ``stream_hz``,
    ``fly(conn)``, stop the SITL, and copy its newest log to ``out`` atomically (a half-made log
    is never taken for a cached one)."""
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory(prefix=f"sitl_{name}_") as tmp:
        tmp = Path(tmp)
        shutil.copy(AP_DIR / "thesis_f450.json", tmp / "frame.json")    # SITL strips a leading "/"
        (tmp / "extra.parm").write_text("".join(f"{k} {v}\n" for k, v in params.items()))
        port = 5760 + 10 * instance
        cmd = [str(AP_BINARY), "--model", "x:frame.json", "--speedup", str(speedup), f"-I{instance}",
               "--home", AP_HOME, "--defaults", f"{AP_DIR / 'copter.parm'},extra.parm", "-w"]
        proc = subprocess.Popen(cmd, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            conn = None
            for _ in range(100):
                try:
                    conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, autoreconnect=False)
                    break
                except OSError:
                    time.sleep(0.2)
            if conn is None:
                raise RuntimeError(f"SITL: no MAVLink on tcp:127.0.0.1:{port}")
            conn.wait_heartbeat(timeout=30)
            conn.mav.request_data_stream_send(conn.target_system, conn.target_component,
                                              mavutil.mavlink.MAV_DATA_STREAM_ALL, stream_hz, 1)
            fly(conn)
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
            raise RuntimeError(f"SITL flight {name}: no log written")
        out.parent.mkdir(parents=True, exist_ok=True)
        part = out.with_suffix(".part")
        shutil.copy(logs[-1], part)
        os.replace(part, out)
    return out
