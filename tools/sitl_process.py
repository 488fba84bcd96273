"""`quad-sitl run` as a child process for the link benchmarks (bench_fuzz, bench_lossy_link,
bench_kill9_params): free loopback ports, start/stop, RSS from /proc, a pymavlink client."""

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
