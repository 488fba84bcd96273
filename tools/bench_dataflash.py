#!/usr/bin/env python3
"""Micro-benchmark of quad_sitl.logs.dataflash.DataFlashWriter.

Writes records to a temporary file (flushes included, as in the sim loop) and
prints records/s and MB/s per case:
  * one format at a time through write(name, ...) and through writer_for(name)
  * a 400 Hz ArduCopter-like tick mix (ATT, RATE, IMU, PIDR/P/Y, RCOU, CTUN,
    MOTB, SIMX every tick; GPS, BARO, BAT, XKF1, VIBE, MAG at 10-50 Hz)

Usage: python tools/bench_dataflash.py [--seconds-sim 60] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from quad_sitl.logs.dataflash import DataFlashWriter

T0 = 10_000_000
SAMPLE = {
    "ATT": (0, 1.5, 1.4, -2.0, -2.1, 90.0, 89.5, 3),
    "RATE": (0, 10.0, 9.5, 0.01, -5.0, -4.8, -0.02, 1.0, 1.1, 0.0, 5.0, 4.0, 0.5, 0.0),
    "IMU": (0, 0, 0.01, -0.02, 0.003, 0.1, -0.2, -9.8, 0, 0, 35.0, 1, 1, 400, 400),
    "PIDR": (0, 0.2, 0.19, 0.01, 0.0013, 0.02, 0.0001, 0.0, 0.0, 1.0, 0.0, 0),
    "PIDP": (0, 0.2, 0.19, 0.01, 0.0013, 0.02, 0.0001, 0.0, 0.0, 1.0, 0.0, 0),
    "PIDY": (0, 0.2, 0.19, 0.01, 0.0013, 0.02, 0.0001, 0.0, 0.0, 1.0, 0.0, 0),
    "RCOU": (0, 1500, 1510, 1490, 1505, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    "CTUN": (0, 0.4, 0.0, 0.41, 0.39, 10.0, 9.9, 9.95, 0.0, 0.0, 0.0, 0, 3),
    "MOTB": (0, 1.0, 1.0, 1.0, 1.0, 0.4, 2),
    "SIMX": (0, 700.0, 701.0, 699.0, 700.5),
    "GPS": (0, 0, 3, 123456, 2300, 12, 0.8, 47.397742, 8.545594, 498.2, 1.2, 45.0, -0.1, 0.0, 1),
    "BARO": (0, 0, 10.0, 498.0, 101200.0, 25.5, 0.1, 12345, 0.0, 25.0, 1, 101200.0),
    "BAT": (0, 0, 16.2, 16.4, 12.5, 450.0, 7.1, 25.0, 0.02, 80, 1, 100),
    "XKF1": (0, 0, 1.5, -2.0, 89.5, 0.1, 0.2, -0.1, -0.1, 1.0, 2.0, -10.0, 0.01, -0.02, 0.0, 500.0),
    "VIBE": (0, 0, 1.2, 1.1, 2.0, 0),
    "MAG": (0, 0, 220, -30, 410, 5, -3, 10, 0, 0, 0, 1, 12345),
}
# (format, divider of the 400 Hz tick)
TICK = [("ATT", 1), ("RATE", 1), ("IMU", 1), ("PIDR", 1), ("PIDP", 1), ("PIDY", 1),
        ("RCOU", 1), ("CTUN", 1), ("MOTB", 1), ("SIMX", 1), ("GPS", 40), ("BARO", 8),
        ("BAT", 40), ("XKF1", 40), ("VIBE", 40), ("MAG", 40)]


def _run(fn) -> tuple[float, int, int]:
    """fn(writer) -> records written; returns (seconds, records, bytes)."""
    fd, path = tempfile.mkstemp(suffix=".BIN")
    os.close(fd)
    try:
        w = DataFlashWriter(path, time_us=T0)
        start_size = w.size
        t = time.perf_counter()
        n = fn(w)
        w.flush()
        dt = time.perf_counter() - t
        nbytes = w.size - start_size
        w.close(fsync=False)
        return dt, n, nbytes
    finally:
        os.unlink(path)


def bench_single(name: str, count: int, fast: bool):
    values = SAMPLE[name]

    def fn(w: DataFlashWriter) -> int:
        rest = values[1:]
        if fast:
            write = w.writer_for(name)
            for i in range(count):
                write(T0 + i, *rest)
        else:
            write = w.write
            for i in range(count):
                write(name, T0 + i, *rest)
        return count
    return _run(fn)


def bench_tick_mix(ticks: int, fast: bool):
    def fn(w: DataFlashWriter) -> int:
        # target: a bound writer (fast) or the format name for write(name, ...)
        plan = [(w.writer_for(n) if fast else n, SAMPLE[n][1:], d) for n, d in TICK]
        n_rec = 0
        write = w.write
        for k in range(ticks):
            t_us = T0 + k * 2500
            for target, rest, div in plan:
                if k % div == 0:
                    if fast:
                        target(t_us, *rest)
                    else:
                        write(target, t_us, *rest)
                    n_rec += 1
            w.maybe_flush(t_us)
        return n_rec
    return _run(fn)


def _report(label: str, dt: float, n: int, nbytes: int) -> None:
    print(f"{label:<34} {n / dt:>12,.0f} rec/s {nbytes / dt / 1e6:>8.1f} MB/s "
          f"({n} rec, {nbytes / 1e6:.1f} MB, {dt:.3f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds-sim", type=float, default=60.0, help="sim seconds of 400 Hz mix")
    ap.add_argument("--count", type=int, default=200_000, help="records per single-format case")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs")
    args = ap.parse_args()

    def best(fn, *a):
        return min((fn(*a) for _ in range(args.repeat)), key=lambda r: r[0])

    print(f"DataFlashWriter benchmark (best of {args.repeat}; includes flushes to a temp file)")
    for name in ("ATT", "IMU", "RCOU", "GPS", "XKF1"):
        for fast in (False, True):
            label = f"{name:<5} {'writer_for()' if fast else 'write(name, ...)'}"
            _report(label, *best(bench_single, name, args.count, fast))
    ticks = int(args.seconds_sim * 400)
    for fast in (False, True):
        dt, n, nbytes = best(bench_tick_mix, ticks, fast)
        label = f"400 Hz mix {'writer_for()' if fast else 'write(name, ...)'}"
        _report(label, dt, n, nbytes)
        print(f"{'':<34} {dt / ticks * 1e6:>9.1f} us per 2500 us tick "
              f"({n / ticks:.1f} rec/tick, {args.seconds_sim / dt:.0f}x real time)")


if __name__ == "__main__":
    main()
