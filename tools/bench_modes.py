#!/usr/bin/env python3
"""Per-tick cost of a hover in each flight mode (no logger): boot 3 s, ALT_HOLD, arm, climb
4 s (LAND 10 s), centre the throttle, switch to the mode, then the best of 3 x 3 s of simulated time.
The navigation modes run the XY position controller and their own mode code on top of
ALT_HOLD's work; this shows what that costs.

Two figures per mode: the whole Simulation tick, and ``mode.run`` alone (the mode's
``run`` wrapped in clock calls during separate rounds; the wrapper's own cost, timed on an
empty method the same way, is subtracted). The clock is this thread's CPU time
(time.thread_time), so that time the process spends preempted on a loaded machine does not
count; ``--wall`` times with perf_counter instead. LAND is descending throughout
(it starts high enough to sink at 0.5-1.5 m/s throughout), GUIDED holds the point where it was entered.

    python tools/bench_modes.py [--wall] [MODE ...]  (default: ALT_HOLD LOITER GUIDED LAND POSHOLD BRAKE)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quad_sitl.warm_up import warm_up  # noqa: E402
from quad_sitl.loop import Simulation  # noqa: E402

DEFAULT_MODES = ["ALT_HOLD", "LOITER", "GUIDED", "LAND", "POSHOLD", "BRAKE"]
CLIMB_S = {"LAND": 10.0}      # LAND needs height to descend through both measurements


clock = time.thread_time


class _RunTimer:
    """Wraps a mode's bound ``run``: accumulates its time on ``clock`` and its call count."""

    def __init__(self, run):
        self.run, self.total_s, self.calls = run, 0.0, 0

    def __call__(self, fc):
        t0 = clock()
        self.run(fc)
        self.total_s += clock() - t0
        self.calls += 1


def _wrapper_overhead_s(n: int = 20000) -> float:
    """Seconds one _RunTimer call costs around an empty run (subtracted from the mode's)."""
    timer = _RunTimer(lambda fc: None)
    for _ in range(n):
        timer(None)
    return timer.total_s / n


def hover_cost_us(mode: str, seconds: float = 3.0, repeat: int = 3) -> tuple[float, float]:
    """(us per Simulation tick, us per mode.run) in ``mode``, best of ``repeat`` rounds each."""
    s = Simulation(seed=1)
    s.run_for(3.0)
    s.set_mode("ALT_HOLD")
    ok, why = s.arm()
    if not ok:
        raise SystemExit("arm failed: " + why)
    s.rc_channels[2] = 1800
    s.run_for(CLIMB_S.get(mode, 4.0))
    s.rc_channels[2] = 1500
    s.run_for(1.0)
    ok, why = s.set_mode(mode)
    if not ok:
        raise SystemExit(f"{mode}: {why}")
    s.run_for(0.5)
    ticks = seconds * 400
    tick_us = min(_timed(s, seconds) for _ in range(repeat)) / ticks * 1e6
    m = s.fc.mode
    overhead_s = _wrapper_overhead_s()
    runs = []
    for _ in range(repeat):
        m.run = timer = _RunTimer(type(m).run.__get__(m))
        s.run_for(seconds)
        del m.run
        runs.append(timer.total_s / timer.calls - overhead_s)
    if s.fc.mode is not m or not s.fc.armed:
        raise SystemExit(f"{mode}: left the mode or disarmed during the measurement")
    s.close()
    return tick_us, min(runs) * 1e6


def _timed(sim, seconds: float) -> float:
    t0 = clock()
    sim.run_for(seconds)
    return clock() - t0


def main(argv=None) -> int:
    global clock
    args = list(argv if argv is not None else sys.argv[1:])
    if "--wall" in args:
        args.remove("--wall")
        clock = time.perf_counter
    modes = args or DEFAULT_MODES
    warm_up()
    for mode in modes:
        tick, run = hover_cost_us(mode)
        print(f"{mode:10s} tick {tick:6.1f} us  mode.run {run:5.2f} us  "
              f"({1e6 / (tick * 400):5.0f}x real time, no logger; {'wall' if clock is time.perf_counter else 'CPU'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
