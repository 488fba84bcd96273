"""`quad-sitl run`: parser, a real run in a subprocess (duration, SIGINT), reboot, bad input.

The sub-command is driven through a local argparse holding only ``run.add_parser`` (main.py
registers it too, but this test does not depend on that).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import DFReader
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.cli import run as run_cli

pytestmark = pytest.mark.usefixtures("compiled_kernels")   # paced runs with wall-clock timeouts
REPO = Path(__file__).resolve().parents[1]
ENTRY = ("import argparse, sys\nfrom quad_sitl.cli import run\np = argparse.ArgumentParser(prog='quad-sitl')\n"
         "run.add_parser(p.add_subparsers(dest='command', required=True))\n"
         "a = p.parse_args(sys.argv[1:])\nsys.exit(a.func(a))\n")


def parser():
    p = argparse.ArgumentParser(prog="quad-sitl")
    run_cli.add_parser(p.add_subparsers(dest="command", required=True))
    return p


def quad_sitl(*args, **kw):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.Popen([sys.executable, "-c", ENTRY, "run", *args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def udp_listener():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.2)
    return s, s.getsockname()[1]


def wait_heartbeat(sock, proc, timeout=20.0):
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            data = sock.recv(65535)
        except socket.timeout:
            continue
        for m in mav.parse_buffer(data) or ():
            if m.get_type() == "HEARTBEAT":
                return m
    return None


def assert_log(state_dir: Path):
    logs = sorted((state_dir / "logs").glob("*.BIN"))
    assert logs and logs[-1].stat().st_size > 1000, logs
    log = DFReader.DFReader_binary(str(logs[-1]))
    first = log.recv_msg()
    assert first is not None and first.get_type() in ("FMT", "FMTU", "UNIT", "MULT", "PARM", "MSG")


def test_parser_defaults_and_values():
    a = parser().parse_args(["run"])
    assert a.speedup == 1.0 and a.out is None and a.master is None and a.state_dir == "quad_sitl_state"
    assert run_cli._endpoint_list(a.master, run_cli.DEFAULT_MASTER, "udpin") == ["tcpin:127.0.0.1:5760"]
    assert run_cli._endpoint_list(a.out, run_cli.DEFAULT_OUT, "udpout") == ["udpout:127.0.0.1:14550"]
    a = parser().parse_args(["run", "--speedup", "max", "--out", "127.0.0.1:14551", "--out", "udpin:0.0.0.0:14552",
                             "--master", "none", "--bind", "0.0.0.0", "--seed", "7", "--duration-s", "2.5",
                             "--wipe", "--quiet", "--defaults", "a.parm", "--defaults", "b.parm"])
    assert a.speedup is None and a.seed == 7 and a.duration_s == 2.5 and a.wipe and a.quiet
    assert a.defaults == ["a.parm", "b.parm"] and a.bind == "0.0.0.0"
    assert run_cli._endpoint_list(a.out, run_cli.DEFAULT_OUT, "udpout") == ["udpout:127.0.0.1:14551",
                                                                            "udpin:0.0.0.0:14552"]
    assert run_cli._endpoint_list(a.master, run_cli.DEFAULT_MASTER, "udpin") == []
    for bad in (["run", "--speedup", "0"], ["run", "--speedup", "fast"], ["run", "--seed", "x"]):
        with pytest.raises(SystemExit):
            parser().parse_args(bad)


def test_run_duration_exits_zero_with_log(tmp_path):
    sock, port = udp_listener()
    p = quad_sitl("--duration-s", "3", "--speedup", "10", "--quiet", "--state-dir", str(tmp_path),
                  "--master", "tcpin:127.0.0.1:0", "--out", f"udpout:127.0.0.1:{port}")
    hb = wait_heartbeat(sock, p)
    out, err = p.communicate(timeout=60)
    sock.close()
    assert p.returncode == 0, err
    assert hb is not None and hb.type == mavlink2.MAV_TYPE_QUADROTOR and hb.autopilot == 3
    assert out == ""                                      # --quiet
    assert_log(tmp_path)


def test_run_sigint_is_clean(tmp_path):
    sock, port = udp_listener()
    p = quad_sitl("--speedup", "2", "--state-dir", str(tmp_path), "--master", "none",
                  "--out", f"udpout:127.0.0.1:{port}")
    assert wait_heartbeat(sock, p) is not None, p.stderr.read() if p.poll() is not None else ''
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    sock.close()
    assert p.returncode == 0, err
    assert "stopped (SIGINT)" in out
    assert_log(tmp_path)


def test_bad_input_is_one_line_exit_2(tmp_path):
    p = quad_sitl("--duration-s", "1", "--state-dir", str(tmp_path), "--defaults", str(tmp_path / "missing.parm"),
                  "--master", "none", "--out", "none")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and err.startswith("error: ") and "missing.parm" in err and "Traceback" not in err
    p = quad_sitl("--duration-s", "1", "--state-dir", str(tmp_path), "--master", "tcpin:127.0.0.1:99999",
                  "--out", "none")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "99999" in err


def test_reboot_rebuilds_vehicle_keeps_links(tmp_path):
    args = parser().parse_args(["run", "--speedup", "max", "--duration-s", "2", "--quiet", "--no-log",
                                "--state-dir", str(tmp_path), "--master", "udpin:127.0.0.1:0", "--out", "none"])
    runner = run_cli.Runner(args)
    first = runner.sim
    endpoints = list(runner.server.endpoints)
    first.tick_hooks.append(lambda sim: sim.time_us == 500_000 and runner.server.request_reboot())
    assert runner.loop() == 0
    assert runner.reboots == 1 and runner.sim is not first and runner.server.endpoints == []
    assert runner.sim.time_us == 1_500_000                   # 0.5 s before + the remaining 1.5 s
    assert endpoints and runner.server.sim is runner.sim


def test_status_panel_renders(tmp_path):
    import io

    from rich.console import Console

    from quad_sitl.cli.status_panel import StatusPanel
    args = parser().parse_args(["run", "--speedup", "max", "--quiet", "--no-log", "--state-dir", str(tmp_path),
                                "--master", "udpin:127.0.0.1:0", "--out", "none"])
    runner = run_cli.Runner(args)
    from quad_sitl.loop import Pacer
    runner.pacer = Pacer(None)
    for _ in range(400):
        runner.sim.tick()
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=120)
    console.print(StatusPanel(runner, console=console).render())
    runner.server.close()
    runner.sim.close()
    text = out.getvalue()
    assert "STABILIZE" in text and "disarmed" in text and "udpin:127.0.0.1:" in text and "battery" in text
