"""Cost of SensorSuite.sample() and Estimator.update() per 400 Hz tick, pure Python.

    python tools/bench_sensors.py [--ticks 40000] [--repeat 5]

The plant is the built-in vehicle hovering-ish at constant PWM and stepped between ticks
(not timed), so the truth moves and every sensor path runs; the parameters are the real
ParamStore with its defaults (INS filters on, GPS 5 Hz with 100 ms lag, noise on), plus a
case with the INS filters off. Prints the best of --repeat runs in microseconds per call.
"""

from __future__ import annotations

import argparse
import platform
import time

from quad_sitl.fc.estimator import Estimator
from quad_sitl.params.store import ParamStore
from quad_sitl.sim.plant import Plant
from quad_sitl.sim.sensors import SensorSuite
from quad_sitl.vehicle.loader import load_vehicle


def run(ticks: int, params) -> tuple[float, float]:
    v = load_vehicle()
    plant = Plant(v)
    plant.set_state(pd=-20.0)
    plant.set_pwm([1620.0] * 4)
    suite = SensorSuite(v, params, 1)
    est = Estimator(params, v.home_lat_deg, v.home_lon_deg, v.home_alt_m)
    clock = time.perf_counter
    t_s = t_e = 0.0
    t_us = 0
    for _ in range(ticks):
        a = clock()
        frame = suite.sample(t_us, plant)
        b = clock()
        est.update(frame, 0.0025)
        c = clock()
        t_s += b - a
        t_e += c - b
        plant.step(1.0 / 400.0)  # one coarse step: the truth only has to move
        t_us += 2500
    return t_s / ticks * 1e6, t_e / ticks * 1e6


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=40000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"python {platform.python_version()} on {platform.machine()}, {args.ticks} ticks, best of {args.repeat}")
    cases = [("defaults (INS filters 20 Hz)", {})]
    cases.append(("INS filters off", {"INS_GYRO_FILTER": 0, "INS_ACCEL_FILTER": 0}))
    for name, overrides in cases:
        store = ParamStore()
        for k, val in overrides.items():
            store.set(k, val)
        best = [min(x) for x in zip(*(run(args.ticks, store) for _ in range(args.repeat)))]
        print(f"{name:30s} sample() {best[0]:6.2f} us   update() {best[1]:6.2f} us   "
              f"total {best[0] + best[1]:6.2f} us/tick")


if __name__ == "__main__":
    main()
