#!/usr/bin/env python3
"""Real-time factor of a 60 s flight: hover plus manoeuvres, 1200 Hz physics, 400 Hz
control, DataFlash logging on. Also peak memory (ru_maxrss) and a per-stage profile.

    python tools/bench_realtime.py [--seconds 60] [--no-log] [--profile]

Run it on an otherwise idle core; the figure is sim seconds per wall second.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quad_sitl.logs.flight_logger import FlightLogger  # noqa: E402
from quad_sitl.loop import Simulation  # noqa: E402
from quad_sitl.params.store import ParamStore  # noqa: E402
from quad_sitl.vehicle import load_vehicle  # noqa: E402


def manoeuvre(sim, t):
    """Sticks as a function of time: climb, hover, roll/pitch doublets, yaw turn, descend."""
    thr = 1500
    roll = pitch = yaw = 1500
    if t < 6:
        thr = 1750
    elif 15 <= t < 35:
        k = int((t - 15) / 2.0) % 4
        roll = (1650, 1350, 1500, 1500)[k]
        pitch = (1500, 1500, 1650, 1350)[k]
    elif 35 <= t < 42:
        yaw = 1700
    elif 42 <= t < 50:
        pitch = 1500 + int(150 * math.sin(2 * math.pi * 0.5 * (t - 42)))
    elif t >= 52:
        thr = 1300
    sim.rc_channels[0], sim.rc_channels[1], sim.rc_channels[2], sim.rc_channels[3] = roll, pitch, thr, yaw


def run(seconds: float, log: bool, tmp: str):
    vehicle = load_vehicle()
    params = ParamStore()
    logger = FlightLogger(tmp, params, vehicle, seed=1) if log else None
    sim = Simulation(vehicle, params, seed=1, logger=logger)
    sim.run_for(3.0)  # boot: gyro calibration, estimator settles
    sim.set_mode("ALT_HOLD")
    ok, why = sim.arm()
    if not ok:
        raise SystemExit("arm failed: " + why)
    start = time.perf_counter()
    cpu0 = time.process_time()
    ticks = int(seconds * 400)
    for i in range(ticks):
        if i % 40 == 0:
            manoeuvre(sim, sim.time_s)
        sim.tick()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu0
    sim.close()
    size = logger.path.stat().st_size if logger else 0
    return sim, wall, cpu, size


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--no-log", action="store_true")
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if a.profile:
            import cProfile
            import pstats
            prof = cProfile.Profile()
            prof.enable()
            run(a.seconds, not a.no_log, tmp)
            prof.disable()
            pstats.Stats(prof).sort_stats("tottime").print_stats(25)
            return 0
        sim, wall, cpu, size = run(a.seconds, not a.no_log, tmp)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    print(f"sim {a.seconds:.0f} s in {wall:.2f} s wall ({cpu:.2f} s CPU): "
          f"real-time factor {a.seconds / wall:.1f}x wall, {a.seconds / cpu:.1f}x CPU")
    print(f"log {'off' if a.no_log else f'{size / 1e6:.1f} MB'}; final altitude {sim.altitude_m():.2f} m, "
          f"armed {sim.fc.armed}, mode {sim.fc.mode_name}")
    print(f"peak memory (max RSS): {peak_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
