"""Compile (cold cache) or load every per-tick kernel before a run starts its clock.

``quad-sitl run`` calls ``warm_up`` first, so a first run's compile is paid up front instead of
as a stall at the first arm that a ground station would see; ``quad-sitl fly`` calls
``compile_in_children`` and then loads each kernel at its first call. On a cold cache the
kernels are compiled in child processes, one after another (``python -m quad_sitl.warm_up``),
while this process, which never sets up LLVM, waits with its 16-45 MB: what LLVM keeps of a
compile (140 MB for the whole tick) is never given back, so one process compiling everything
peaked at 291 MB. The first child flies a short throwaway flight through the modes, which
compiles every kernel the tick calls until its memory limit (``jit.CompileLimit``: it then runs
the rest as plain Python and lists their signatures); the next children compile what was
listed; the last records the signatures (``jit.mark_cache_complete``). With that record
``warm_up`` only loads them from the cache (``jit.load_cached``), flying nothing. It flies the
simulation, so it lives beside loop.py, not in ``quad_sitl.jit`` (which imports nothing of the
simulation).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quad_sitl import jit

# (mode, throttle us, seconds): on the ground, then airborne (the navigation modes only run
# their controllers in the air)
WARM_UP_FLIGHT = (("STABILIZE", 1000, 0.3), ("ACRO", 1000, 0.3), ("ALT_HOLD", 1800, 1.5),
                  ("ALT_HOLD", 1500, 0.3), ("LOITER", 1500, 0.5), ("GUIDED", 1500, 0.5),
                  ("RTL", 1500, 0.5), ("LAND", 1500, 0.5))

PEAK_RSS_GOAL_MB = 250.0     # issue 10: a first run's peak, this process and its compile child together
# fly and run wait with 15-45 MB; a bigger caller (a test process) cannot keep to the goal anyway,
# and its children still get the room to compile in about three rounds, not one kernel each
BESIDE_AT_MOST_MB = 45.0
MAX_CHILDREN = 16            # each compiles at least one kernel; more means something is wrong


def warm_up(fly: bool = False) -> float:
    """Make every per-tick kernel ready in this process: load them from a complete cache, after
    compiling them in child processes if it is not (28-32 CPU s here at load 5-9 on a first run), so a
    paced run pays that up front instead of as a stall at the first arm. If the children fail,
    or ``fly`` (the test of what the flight compiles), this process flies the warm-up flight
    itself. Returns the wall seconds it took."""
    if not jit.WANTED:
        return 0.0
    t0 = time.perf_counter()
    if not fly:
        compile_in_children()
    if not fly and jit.cache_complete():
        for module in jit.cached_kernel_modules():
            importlib.import_module(module)
        jit.load_cached()
        return time.perf_counter() - t0
    if not jit.available():
        return 0.0
    jit.set_up_compiler()
    fly_warm_up_flight()
    jit.mark_cache_complete()
    return time.perf_counter() - t0


def fly_warm_up_flight() -> None:
    """The throwaway flight whose kernel calls compile (or load) every per-tick kernel."""
    from quad_sitl.logs.flight_logger import FlightLogger
    from quad_sitl.loop import Simulation
    from quad_sitl.params.store import ParamStore
    from quad_sitl.scenario.trace import Trace
    from quad_sitl.sim import imu_jit
    from quad_sitl.vehicle import load_vehicle

    log_dir = tempfile.TemporaryDirectory(prefix="quad_sitl_warm_up_")
    params, vehicle = ParamStore(), load_vehicle(None)
    # with a logger: run logs at 400 Hz, and its records are packed by a kernel
    sim = Simulation(vehicle, params, seed=0, logger=FlightLogger(log_dir.name, params, vehicle))
    try:
        sim.run_for(3.0)                      # boot: gyro calibration, GPS fix
        for mode, throttle_us, seconds in WARM_UP_FLIGHT:
            sim.set_mode(mode)
            if not sim.fc.armed:
                sim.arm(force=True)
            sim.rc_channels[2] = throttle_us
            sim.run_for(seconds)
        sim.plant.step(sim.physics_dt_s)      # the per-substep path of plants with Python-only effects
        Trace(()).record(sim)                 # fly's per-tick scenario record
        imu_jit.notch_update(imu_jit.new_state(), 0.0, 0.0, 0.0, 0.0, 0)   # the gyro notch (INS_HNTCH_ENABLE)
    finally:
        sim.close()
        log_dir.cleanup()


def compile_in_children(announce=None) -> list[dict]:
    """On an incomplete cache, compile every per-tick kernel in child processes, one after another,
    each within the memory this process leaves of PEAK_RSS_GOAL_MB (``announce``, a text stream, is
    told first). Per child: its peak RSS, this process's RSS meanwhile (MB), its wall and CPU seconds
    and exit code. [] when the cache is complete, numba is off, or the cache cannot be recorded (a
    read-only install: kernels compile at their first call)."""
    if jit.cache_complete() or not jit.cache_writable():
        return []
    children: list[dict] = []
    with jit.CompileLock():
        if jit.cache_complete():              # another process compiled them while we waited
            return children
        if announce is not None:
            print("compiling the flight kernels (first run on this machine; about 30 CPU s) ...",
                  file=announce, flush=True)
        with tempfile.TemporaryDirectory(prefix="quad_sitl_compile_") as tmp:
            state = Path(tmp) / "deferred.pkl"
            while len(children) < MAX_CHILDREN:
                children.append(_run_child(state))
                if children[-1]["exit_code"] != 0 or jit.cache_complete():
                    break
    return children


def _run_child(state: Path) -> dict:
    beside_mb = jit.rss_mb() or 0.0
    env = dict(os.environ)
    root = str(jit.PACKAGE_DIR.parent)        # the child imports this very tree
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    limit_mb = PEAK_RSS_GOAL_MB - min(beside_mb, BESIDE_AT_MOST_MB)
    cmd = [sys.executable, "-m", "quad_sitl.warm_up", str(state), "--limit-mb", f"{limit_mb:.0f}"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    per_kb = 1024.0 if sys.platform != "darwin" else 1024.0 * 1024.0     # ru_maxrss: KB, bytes on macOS
    return {"peak_rss_mb": usage.ru_maxrss / per_kb, "beside_mb": beside_mb, "wall_s": time.perf_counter() - t0,
            "cpu_s": usage.ru_utime + usage.ru_stime, "exit_code": proc.returncode}


def describe(children: list[dict]) -> str:
    """One line for the user about the compile children (tools/bench_first_run.py reads it)."""
    import resource

    peaks = ", ".join(f"{c['peak_rss_mb']:.0f}" for c in children)
    own_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    failed = [c["exit_code"] for c in children if c["exit_code"] != 0]
    return (f"compiled the flight kernels in {len(children)} child processes in "
            f"{sum(c['wall_s'] for c in children):.1f} s, {sum(c['cpu_s'] for c in children):.1f} CPU s "
            f"(first run on this machine; cached from now on): peak RSS {peaks} MB, this process "
            f"{max(c['beside_mb'] for c in children):.0f} MB meanwhile, {own_mb:.0f} MB at most"
            + (f"; a child failed (exit {failed[0]})" if failed else ""))


def _merge(into: dict, signatures: dict) -> dict:
    for name, sigs in signatures.items():
        known = into.setdefault(name, [])
        known.extend(s for s in sigs if s not in known)
    return into


def compile_child(state: Path, limit_mb: float) -> int:
    """One compile child: fly the warm-up flight (no state yet) or compile what the last child
    deferred (state), within limit_mb of RSS; then hand the rest on, or record the cache complete."""
    if not jit.available():
        return 0
    limit = jit.limit_compiles(limit_mb)
    jit.set_up_compiler()
    done: dict = {}
    if state.exists():
        handed = pickle.loads(state.read_bytes())
        done = handed["signatures"]
        for name, sigs in handed["deferred"].items():
            dispatcher = jit.kernel_named(name)
            for sig in sigs if dispatcher is not None else ():
                jit.compile_within_limit(dispatcher, sig)
    else:
        fly_warm_up_flight()
    _merge(done, jit.signatures_so_far())
    if limit.deferred:
        tmp = state.with_name(state.name + ".tmp")
        tmp.write_bytes(pickle.dumps({"signatures": done, "deferred": limit.deferred}))
        os.replace(tmp, state)
    else:
        jit.mark_cache_complete(done)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="a compile child of quad_sitl.warm_up.compile_in_children")
    ap.add_argument("state", type=Path, help="what the previous child deferred (absent for the first)")
    ap.add_argument("--limit-mb", type=float, required=True, help="start no compile beyond this RSS")
    args = ap.parse_args(argv)
    return compile_child(args.state, args.limit_mb)


if __name__ == "__main__":
    raise SystemExit(main())
