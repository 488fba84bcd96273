#!/usr/bin/env python3
"""Per-tick cost of a hover in each flight mode (no logger): boot 3 s, ALT_HOLD, arm, climb
3 s, centre the throttle, switch to the mode, then the best of 3 x 5 s of simulated time.
The navigation modes run the XY position controller and their own mode code on top of
ALT_HOLD's work; this shows what that costs.

    python tools/bench_modes.py [MODE ...]        (default: ALT_HOLD LOITER POSHOLD BRAKE)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quad_sitl.warm_up import warm_up  # noqa: E402
from quad_sitl.loop import Simulation  # noqa: E402


def hover_cost_us(mode: str, seconds: float = 5.0, repeat: int = 3) -> float:
    s = Simulation(seed=1)
    s.run_for(3.0)
    s.set_mode("ALT_HOLD")
    ok, why = s.arm()
    if not ok:
        raise SystemExit("arm failed: " + why)
    s.rc_channels[2] = 1800
    s.run_for(3.0)
    s.rc_channels[2] = 1500
    s.run_for(2.0)
    ok, why = s.set_mode(mode)
    if not ok:
        raise SystemExit(f"{mode}: {why}")
    s.run_for(1.0)
    best = min(_timed(s, seconds) for _ in range(repeat))
    s.close()
    return best / (seconds * 400) * 1e6


def _timed(sim, seconds: float) -> float:
    t0 = time.perf_counter()
    sim.run_for(seconds)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    modes = (argv if argv is not None else sys.argv[1:]) or ["ALT_HOLD", "LOITER", "POSHOLD", "BRAKE"]
    warm_up()
    for mode in modes:
        us = hover_cost_us(mode)
        print(f"{mode:10s} {us:6.1f} us per tick  ({1e6 / (us * 400):5.0f}x real time, no logger)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
