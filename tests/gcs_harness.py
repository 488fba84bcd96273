"""Shared helpers of the ground-station tests (params, commands, MAVProxy, MAVSDK, tuning tool).

* ``SimThread``: the real Simulation (FC, sensors, plant, optional DataFlash logger and state
  dir) with a MavlinkServer on the full protocol registry, ticking on a thread paced by
  ``quad_sitl.loop.Pacer``; ``with st.lock`` to touch the sim from the test thread.
* ``RunProcess``: ``quad-sitl run`` as a subprocess on free ports (``--master tcpin:...:0``; the
  bound port is read from its start line), stopped with SIGINT or killed.
* ``client``/``wait_msg``/``command``: small pymavlink helpers with wall-clock timeouts.
Nothing here mocks anything: every test talks real MAVLink over loopback.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

# mavutil picks its dialect module once, at its first import: a module imported earlier in the
# session (DFReader imports mavutil) may have chosen MAVLink 1; the clients here speak MAVLink 2.
if mavutil.mavlink.__name__ != mavlink2.__name__:
    mavutil.set_dialect("ardupilotmega")

from kernels import ready as kernels_ready  # noqa: E402

from quad_sitl.link.server import MavlinkServer  # noqa: E402
from quad_sitl.loop import Pacer, Simulation  # noqa: E402
from quad_sitl.params.store import ParamStore  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
M2 = mavlink2


class SimThread:
    def __init__(self, endpoints=("udpin:127.0.0.1:0",), speedup=4.0, state_dir=None, log_dir=None, seed=3,
                 params=None):
        kernels_ready()                  # compiled before the paced clock and its timeouts start
        self.params = params if params is not None else ParamStore(state_dir=state_dir)
        logger = None
        if log_dir is not None:
            from quad_sitl.logs.flight_logger import FlightLogger
            from quad_sitl.vehicle import load_vehicle
            logger = FlightLogger(Path(log_dir), self.params, load_vehicle(None), seed=seed)
        self.sim = Simulation(params=self.params, seed=seed, logger=logger)
        self.server = MavlinkServer(self.sim, list(endpoints), state_dir=state_dir)
        self.lock = threading.Lock()
        self.speedup = speedup
        self._stop = False
        self.error = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        pacer = Pacer(self.speedup)
        try:
            while not self._stop:
                with self.lock:
                    self.sim.tick()
                pacer.pace(self.sim.time_us)
        except BaseException as e:      # surfaced by the tests through st.error
            self.error = e
            raise

    def port(self, i=0) -> int:
        return self.server.endpoints[i].port

    def wait_sim(self, seconds: float, wall_timeout: float = 60.0) -> None:
        end = self.sim.time_us + int(seconds * 1e6)
        deadline = time.monotonic() + wall_timeout
        while self.sim.time_us < end:
            assert self.error is None, self.error
            assert time.monotonic() < deadline, "simulation stalled"
            time.sleep(0.005)

    def wait_until(self, predicate, sim_timeout: float, wall_timeout: float = 120.0, beat=None) -> bool:
        """Poll ``predicate(sim)`` (under the lock) until true or ``sim_timeout`` sim seconds pass;
        ``beat``: a client that keeps sending GCS heartbeats meanwhile (every 0.2 s)."""
        end = self.sim.time_us + int(sim_timeout * 1e6)
        deadline = time.monotonic() + wall_timeout
        next_beat = 0.0
        while self.sim.time_us < end and time.monotonic() < deadline:
            assert self.error is None, self.error
            with self.lock:
                if predicate(self.sim):
                    return True
            if beat is not None and time.monotonic() >= next_beat:
                beat.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                next_beat = time.monotonic() + 0.2
            time.sleep(0.01)
        with self.lock:
            return bool(predicate(self.sim))

    def close(self):
        self._stop = True
        self.thread.join(10)
        self.server.close()
        self.sim.close()
        self.params.close()


def client(spec, source_system=255, **kw):
    c = mavutil.mavlink_connection(spec, source_system=source_system, source_component=190, **kw)
    c.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return c


def wait_msg(c, types, timeout=10.0, condition=None, heartbeat_every=1.0, keep=False):
    """First message of ``types`` (a name or list) satisfying ``condition(msg)``; None on timeout.
    Messages skipped by an earlier ``keep=True`` wait (``command`` uses it) are looked at first.
    Sends a GCS heartbeat every ``heartbeat_every`` s meanwhile (as a real GCS does)."""
    types_set = {types} if isinstance(types, str) else set(types)
    stash = c.__dict__.setdefault("stash", [])
    for i, m in enumerate(stash):
        if m.get_type() in types_set and (condition is None or condition(m)):
            del stash[i]
            return m
    deadline = time.monotonic() + timeout
    next_hb = time.monotonic() + heartbeat_every
    while time.monotonic() < deadline:
        m = c.recv_match(blocking=True, timeout=0.05)
        if time.monotonic() >= next_hb:
            c.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            next_hb += heartbeat_every
        if m is None:
            continue
        if m.get_type() in types_set and (condition is None or condition(m)):
            return m
        if keep and m.get_type() not in ("HEARTBEAT", "BAD_DATA"):
            stash.append(m)
            del stash[:-500]
    return None


def collect(c, seconds, types=None):
    out, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        m = c.recv_match(type=types, blocking=True, timeout=0.05)
        if m is not None:
            out.append(m)
    return out


def drain(c):
    c.__dict__["stash"] = []
    while c.recv_match(blocking=False) is not None:
        pass


def command(c, cmd, *params, timeout=10.0, use_int=False, frame=M2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    """Send COMMAND_LONG (or COMMAND_INT) and return its COMMAND_ACK (None on timeout)."""
    p = list(params) + [0] * (7 - len(params))
    if use_int:
        c.mav.command_int_send(1, 1, frame, cmd, 0, 0, p[0], p[1], p[2], p[3], int(p[4]), int(p[5]), p[6])
    else:
        c.mav.command_long_send(1, 1, cmd, 0, *p)
    return wait_msg(c, "COMMAND_ACK", timeout, lambda m: m.command == cmd, keep=True)


def statustexts(c, seconds):
    return [m.text for m in collect(c, seconds, "STATUSTEXT")]


def wait_text(c, pattern, timeout=10.0):
    rx = re.compile(pattern)
    m = wait_msg(c, "STATUSTEXT", timeout, lambda m: rx.search(m.text) is not None)
    return None if m is None else m.text


# --- quad-sitl run as a subprocess ------------------------------------------------------------
ENTRY = "import sys\nfrom quad_sitl.cli.main import main\nsys.exit(main())\n"


class RunProcess:
    """``quad-sitl run`` on a free TCP port; ``.port`` once started."""

    def __init__(self, *args, state_dir, speedup="4", master="tcpin:127.0.0.1:0", timeout=60.0):
        kernels_ready()                  # the subprocess then loads them from the cache
        env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               "PYTHONUNBUFFERED": "1"}
        cmd = [sys.executable, "-c", ENTRY, "run", "--master", master, "--out", "none", "--speedup", str(speedup),
               "--state-dir", str(state_dir), *args]
        self.proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        self.lines: list[str] = []
        self.port = None
        deadline = time.monotonic() + timeout
        while self.port is None and time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                if self.proc.poll() is not None:
                    raise RuntimeError(f"quad-sitl run exited {self.proc.returncode}: {self.proc.stderr.read()}")
                continue
            self.lines.append(line)
            m = re.search(r"tcpin:127\.0\.0\.1:(\d+)", line)
            if m:
                self.port = int(m.group(1))
        if self.port is None:
            self.kill()
            raise RuntimeError("quad-sitl run printed no listening port: " + "".join(self.lines))
        self._reader = threading.Thread(target=self._drain_stdout, daemon=True)
        self._reader.start()

    def _drain_stdout(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def connect(self, **kw):
        c = client(f"tcp:127.0.0.1:{self.port}", **kw)
        assert wait_msg(c, "HEARTBEAT", 20) is not None, "no HEARTBEAT from quad-sitl run"
        return c

    def stop(self, timeout=20.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        return self.proc.returncode

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)


def arm_when_ready(c, force=False, timeout=30.0):
    """Arm (forced with 2989 if asked), retrying while the estimator settles; the last ACK."""
    deadline = time.monotonic() + timeout
    ack = None
    while time.monotonic() < deadline:
        ack = command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1, 2989 if force else 0)
        if ack is not None and ack.result == M2.MAV_RESULT_ACCEPTED:
            return ack
        time.sleep(0.3)
    return ack


# --- shared by the flight tests over MAVLink (commands, offboard) -----------------------------
def set_mode(c, number):
    return command(c, M2.MAV_CMD_DO_SET_MODE, M2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)


def take_off(st, c, alt=5.0):
    """GUIDED, arm, NAV_TAKEOFF to alt and wait until the truth altitude is there."""
    from mavlink_defs import modes as M

    assert set_mode(c, M.GUIDED).result == M2.MAV_RESULT_ACCEPTED
    assert arm_when_ready(c).result == M2.MAV_RESULT_ACCEPTED
    assert command(c, M2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt).result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: abs(s.altitude_m() - alt) < 0.3, 40, beat=c), st.sim.altitude_m()


def gps_client(st):
    """A pymavlink client on the sim's UDP port, once the estimator has a GPS position."""
    cl = client(f"udpout:127.0.0.1:{st.port()}")
    assert wait_msg(cl, "HEARTBEAT") is not None
    assert st.wait_until(lambda s: s.fc.est.healthy and s.fc.est.gps_ok, 30)
    return cl


# --- fixtures shared by the command and offboard tests (import them by name) ---------------
FLYING_SPEEDUP = 6.0


@pytest.fixture
def st():
    """The emulator on a thread at 6x, for tests that fly GUIDED over the link."""
    s = SimThread(speedup=FLYING_SPEEDUP)
    yield s
    s.close()


@pytest.fixture
def c(st):
    return gps_client(st)
