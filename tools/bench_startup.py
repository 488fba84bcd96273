#!/usr/bin/env python3
"""Warm start-up: wall seconds from the command to the first tick, over N runs.

    python tools/bench_startup.py [--runs 7] [--only fly|run] [--json]

The moment of the first tick, seen from outside the process (nothing is timed inside it):
- ``quad-sitl fly examples/scenarios/hover.toml --progress --json``: the first progress line
  arrives on the child's stderr; the runner prints it right after the first tick. The same run
  also gives the speed ``fly`` reports (sim s per wall s of the flight, from its JSON) and the
  whole-process wall and CPU time, so the README can quote both.
- ``quad-sitl run --speedup max --out udpout:127.0.0.1:PORT --master none``: the first
  HEARTBEAT arrives on PORT, where this script listens before it starts the child (the server
  sends it from the first tick's link hook); the child is then stopped with SIGTERM.

The clock starts just before the process is spawned, so Python's own start, the imports and
the kernel loading all count (``fly`` loads, or on a first run compiles, each kernel at its first
call, so a cold fly's compile falls after the first tick: ``compiled_signatures`` and
``compile_wall_s`` are what it printed). ``first_tick_cpu_s`` is the child's CPU time at that moment
(/proc/PID/stat): on a shared machine it says what the start-up costs when the wall time says
mostly how busy the other cores were. Kernels should be cached (run each command once before);
the first run on a machine is ``tools/bench_first_run.py``. Reports median and range.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import selectors
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "scenarios" / "hover.toml"
TIMEOUT_S = 600.0          # the untimed first run may compile the kernels
COMPILED_NOTE = re.compile(r"compiled (\d+) kernel signatures in ([0-9.]+) s")
CHILDREN_NOTE = re.compile(r"compiled the flight kernels in (\d+) child processes in ([0-9.]+) s, ([0-9.]+) CPU s"
                           r".*?peak RSS ([0-9, ]+) MB, this process (\d+) MB meanwhile, (\d+) MB at most")


def child_env(root: Path = ROOT) -> dict:
    """The caller's environment with this tree first on the path, and .pyc files allowed: a
    warm start-up loads the byte code Python wrote on the first run (some shells and CI images
    set PYTHONDONTWRITEBYTECODE, which recompiles every module at every start)."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPATH"] = str(root) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def cpu_so_far(pid: int) -> float | None:
    """The child's CPU seconds until now (user + system, /proc on Linux; None elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_rusage(proc: subprocess.Popen) -> tuple[int, float]:
    """Reap the child; its exit code and CPU seconds (user + system; None if already reaped)."""
    code, usage = wait_usage(proc)
    return code, None if usage is None else usage.ru_utime + usage.ru_stime


def wait_usage(proc: subprocess.Popen):
    """Reap the child; its exit code and resource usage (None if already reaped)."""
    if proc.returncode is not None:
        return proc.returncode, None
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, usage


def time_fly(root: Path = ROOT) -> dict:
    """One `quad-sitl fly` of the hover scenario, from the tree at root."""
    cmd = [sys.executable, "-m", "quad_sitl", "fly", str(root / SCENARIO.relative_to(ROOT)), "--progress", "--json"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=root, env=child_env(root), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first_tick_s = first_tick_cpu_s = None
    out = err = b""
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    sel.register(proc.stderr, selectors.EVENT_READ)
    while sel.get_map() and time.perf_counter() - t0 < TIMEOUT_S:
        for key, _ in sel.select(timeout=1.0):
            chunk = os.read(key.fd, 65536)
            if not chunk:
                sel.unregister(key.fileobj)
            elif key.fileobj is proc.stdout:
                out += chunk
            else:
                err += chunk
                if first_tick_s is None and b"  t=" in err:
                    first_tick_s = time.perf_counter() - t0
                    first_tick_cpu_s = cpu_so_far(proc.pid)
    timed_out = bool(sel.get_map())
    sel.close()
    if timed_out:
        proc.kill()
    code, usage = wait_usage(proc)
    wall_s = time.perf_counter() - t0
    if first_tick_s is None or code != 0:
        raise SystemExit(f"fly failed (exit {code}): {err.decode(errors='replace')[-2000:]}")
    result = json.loads(out)
    compiled = COMPILED_NOTE.search(err.decode(errors="replace"))     # kernels fly compiled at first call
    return {"first_tick_s": first_tick_s, "first_tick_cpu_s": first_tick_cpu_s, "process_wall_s": wall_s,
            "cpu_s": usage.ru_utime + usage.ru_stime, "peak_rss_mb": usage.ru_maxrss / 1024.0,
            "reported_speed_x": result["speedup"], "flight_wall_s": result["wall_time_s"],
            "sim_s": result["sim_time_s"], "compiled_signatures": int(compiled[1]) if compiled else 0,
            "compile_wall_s": float(compiled[2]) if compiled else 0.0, **compile_children(err)}


def compile_children(stderr: bytes) -> dict:
    """What fly printed of its compile children (a first run): how many, their wall and CPU seconds,
    the largest child peak RSS, fly's own RSS meanwhile and its own peak (wait4's ru_maxrss is the
    largest of the process and its children); zeros on a warm run."""
    note = CHILDREN_NOTE.search(stderr.decode(errors="replace"))
    if note is None:
        return {"compile_children": 0, "children_wall_s": 0.0, "children_cpu_s": 0.0, "children_peak_rss_mb": 0.0,
                "fly_rss_while_compiling_mb": 0.0, "fly_peak_rss_mb": 0.0}
    peaks = [float(v) for v in note[4].split(",")]
    return {"compile_children": int(note[1]), "children_wall_s": float(note[2]), "children_cpu_s": float(note[3]),
            "children_peak_rss_mb": max(peaks), "fly_rss_while_compiling_mb": float(note[5]),
            "fly_peak_rss_mb": float(note[6])}


def _is_heartbeat(data: bytes) -> bool:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:
        return False
    return any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 for m in msgs)


def time_run() -> dict:
    """One `quad-sitl run` until its first HEARTBEAT reaches a UDP listener."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as state:
        cmd = [sys.executable, "-m", "quad_sitl", "run", "--speedup", "max", "--out", f"udpout:127.0.0.1:{port}",
               "--master", "none", "--state-dir", state, "--no-log", "--quiet"]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, env=child_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        first_hb_s = first_hb_cpu_s = None
        sock.settimeout(1.0)
        try:
            while first_hb_s is None and time.perf_counter() - t0 < TIMEOUT_S and proc.poll() is None:
                try:
                    data = sock.recv(65536)
                except socket.timeout:
                    continue
                arrived = time.perf_counter() - t0
                if _is_heartbeat(data):
                    first_hb_s, first_hb_cpu_s = arrived, cpu_so_far(proc.pid)
        finally:
            sock.close()
            proc.send_signal(signal.SIGTERM)
            err = proc.stderr.read()
            code, cpu_s = wait_rusage(proc)
        if first_hb_s is None:
            raise SystemExit(f"run sent no HEARTBEAT (exit {code}): {err.decode(errors='replace')[-2000:]}")
    return {"first_tick_s": first_hb_s, "first_tick_cpu_s": first_hb_cpu_s, "cpu_s": cpu_s}


def machine() -> str:
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def spread(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per command (default 7)")
    ap.add_argument("--only", choices=("fly", "run"), help="time only this command")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    commands = {"fly": time_fly, "run": time_run}
    if args.only:
        commands = {args.only: commands[args.only]}
    for fn in commands.values():          # one untimed run: kernels and .pyc files cached
        fn()
    report = {"machine": machine(), "runs": args.runs,
              "load_average": os.getloadavg()}
    for name, fn in commands.items():
        samples = [fn() for _ in range(args.runs)]
        report[name] = {key: spread([s[key] for s in samples]) for key in samples[0] if samples[0][key] is not None}
    print_report(report, {f"quad-sitl {name}": name for name in commands}, f"{args.runs} runs each", args.json)
    return 0


def print_report(report: dict, sections: dict, what: str, as_json: bool) -> None:
    """The report as JSON, or a block per section (title: key in report) of median and range."""
    if as_json:
        print(json.dumps(report, indent=2))
        return
    print(f"{report['machine']}; {what}; load average " + ", ".join(f"{v:.2f}" for v in report["load_average"]))
    for title, key in sections.items():
        print(f"{title}:")
        for name, s in report[key].items():
            print(f"  {name:18s} median {s['median']:8.3f}  range {s['min']:.3f} - {s['max']:.3f}")


if __name__ == "__main__":
    raise SystemExit(main())
