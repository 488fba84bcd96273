"""Cost of the inner flight-control loop per 400 Hz tick (rate PIDs, attitude controller,
mixer, thrust linearisation and PWM), pure Python.

    python tools/bench_fc_inner.py [--ticks 20000]

The inputs are a recorded-like attitude/gyro sequence (a 1 Hz roll/pitch sway with yaw
drift) so every branch of the normal flight path runs; the parameter store is the real
ParamStore with ArduPilot defaults. Prints microseconds per tick in total and per stage.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

from quad_sitl.fc.attitude import AttitudeControl
from quad_sitl.fc.control_math import q_from_euler
from quad_sitl.fc.motors import DesiredSpoolState, MotorsMatrix

try:
    from quad_sitl.params.store import ParamStore
except ImportError:  # pragma: no cover - before the store exists
    ParamStore = None


def inputs(n: int, dt: float):
    out = []
    for k in range(n):
        t = k * dt
        r, p, y = 0.2 * math.sin(6.28 * t), 0.1 * math.cos(6.28 * t), 0.05 * t
        out.append((q_from_euler(r, p, y), (1.2 * math.cos(6.28 * t), -0.6 * math.sin(6.28 * t), 0.05),
                    (0.25 * math.sin(3.0 * t), 0.1, 0.2)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000)
    args = ap.parse_args(argv)
    dt = 0.0025
    params = ParamStore() if ParamStore is not None else None
    if params is not None:
        params.set("MOT_BAT_VOLT_MAX", 12.6)
        params.set("MOT_BAT_VOLT_MIN", 9.9)
    motors = MotorsMatrix(params)
    att = AttitudeControl(params, dt, motors)
    motors.armed = True
    motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
    seq = inputs(args.ticks, dt)
    for q, g, cmd in seq[:2000]:                      # warm up and spool up
        att.rate_controller_and_output(*g, motors, 11.8, dt)
        att.update_ahrs(q, g)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(*cmd)
        att.set_throttle_out(0.4, True, 2.0)
    stages = {"rate PIDs + motors.output": 0.0, "attitude input+run_quat": 0.0,
              "set_throttle_out": 0.0}
    pc = time.perf_counter
    t_all = pc()
    for q, g, cmd in seq:
        t0 = pc()
        att.rate_controller_and_output(g[0], g[1], g[2], motors, 11.8, dt)
        t1 = pc()
        att.update_ahrs(q, g)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(cmd[0], cmd[1], cmd[2])
        t3 = pc()
        att.set_throttle_out(0.4, True, 2.0)
        t4 = pc()
        stages["rate PIDs + motors.output"] += t1 - t0
        stages["attitude input+run_quat"] += t3 - t1
        stages["set_throttle_out"] += t4 - t3
    total = pc() - t_all
    n = len(seq)
    # the same loop without per-stage timers, best and median of 5 runs: the figure to
    # compare with the 40 us budget (the machine may be shared, so the best run is the cost)
    runs = []
    for _ in range(5):
        t_plain = pc()
        for q, g, cmd in seq:
            att.rate_controller_and_output(g[0], g[1], g[2], motors, 11.8, dt)
            att.update_ahrs(q, g)
            att.input_euler_angle_roll_pitch_euler_rate_yaw(cmd[0], cmd[1], cmd[2])
            att.set_throttle_out(0.4, True, 2.0)
        runs.append((pc() - t_plain) / len(seq))
    runs.sort()
    best, median = runs[0], runs[len(runs) // 2]
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"ticks: {n}")
    for k, v in stages.items():
        print(f"  {k:26s} {v / n * 1e6:7.2f} us")
    print(f"  {'total (timed stages)':26s} {total / n * 1e6:7.2f} us")
    print(f"  {'total (plain loop, best)':26s} {best * 1e6:7.2f} us  (median {median * 1e6:.2f} us; "
          f"budget 40 us; {best / dt * 100:.2f} % of real time at 400 Hz)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
