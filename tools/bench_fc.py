#!/usr/bin/env python3
"""Benchmark of the flight controller's 400 Hz tick (quad_sitl.fc.controller.FlightController).

1. Records a closed-loop ALT_HOLD flight with manoeuvres (Simulation seed 7: boot 3 s, arm,
   climb, roll/pitch doublets, yaw turns, climbs and descents): every tick's SensorFrame, RC
   channels and the commands (set_mode, arm) given between ticks.
2. Replays the recording into a fresh FlightController and times ``update`` alone
   (us per update: whole flight, and the part after take-off), best of --repeat runs.
3. Times a full Simulation tick with the DataFlash logger on, per stage (sensors, fc, plant,
   logger, rest), by wrapping each stage in perf_counter calls; prints us per stage and the
   real-time factor.

``--ref REV`` (e.g. HEAD~3 or a commit) also builds the FC package of git revision REV
(quad_sitl/fc extracted to a temporary package) and measures it in the same run,
interleaved with the current code, so before/after is a ratio on the same machine state.
It also replays both FCs on the same frames in lockstep and reports the first tick where
their outputs (PWM, telemetry, estimator) differ: a check of the FC alone, independent of
the plant and sensors. ``--profile`` prints a cProfile of the replay of the current FC.

    python tools/bench_fc.py [--seconds 30] [--repeat 5] [--ref REV] [--profile] [--no-sim]
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import importlib
import math
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_sitl.fc.controller import FlightController  # noqa: E402
from quad_sitl.logs.flight_logger import FlightLogger  # noqa: E402
from quad_sitl.loop import Simulation  # noqa: E402
from quad_sitl.params.store import ParamStore  # noqa: E402

SEED = 7
BOOT_S = 3.0
TAKEOFF_S = 6.0          # replay timing "flying" starts this long after arming


def sticks(t: float):
    """(roll, pitch, throttle, yaw) us at flight time t (s after arming)."""
    roll = pitch = yaw = thr = 1500
    if t < 5.0:
        thr = 1750
    elif 8.0 <= t < 24.0:
        k = int((t - 8.0) / 1.0) % 4
        roll = (1650, 1350, 1500, 1500)[k]
        pitch = (1500, 1500, 1650, 1350)[k]
    elif 24.0 <= t < 30.0:
        yaw = 1750 if t < 27.0 else 1250
    elif 30.0 <= t < 38.0:
        pitch = 1500 + int(150 * math.sin(2 * math.pi * 0.5 * (t - 30.0)))
        thr = 1650 if t < 34.0 else 1350
    elif 38.0 <= t < 48.0:
        k = int((t - 38.0) / 2.5) % 4
        roll = (1600, 1500, 1400, 1500)[k]
        yaw = (1500, 1700, 1500, 1300)[k]
    elif t >= 50.0:
        thr = 1350 if int(t) % 4 < 2 else 1600
    return roll, pitch, thr, yaw


def _programme(sim, seconds: float, on_cmd=None, before_tick=None):
    """Boot, ALT_HOLD, arm, fly the stick programme for ``seconds``."""
    for _ in range(int(BOOT_S * 400)):
        if before_tick:
            before_tick(sim)
        sim.tick()
    for cmd in (("mode", "ALT_HOLD"), ("arm", None)):
        if on_cmd:
            on_cmd(cmd)
        ok, why = sim.set_mode(cmd[1]) if cmd[0] == "mode" else sim.arm()
        if not ok:
            raise SystemExit(f"{cmd}: {why}")
    for i in range(int(seconds * 400)):
        if i % 20 == 0:
            r, p, t, y = sticks(i / 400.0)
            sim.rc_channels[0], sim.rc_channels[1], sim.rc_channels[2], sim.rc_channels[3] = r, p, t, y
        if before_tick:
            before_tick(sim)
        sim.tick()


# --- recording and replay -------------------------------------------------------------------
class Recording:
    def __init__(self, seconds: float):
        sim = Simulation(seed=SEED)
        self.home = (sim.vehicle.home_lat_deg, sim.vehicle.home_lon_deg, sim.vehicle.home_alt_m)
        self.ticks = []          # (time_us, frame copy, rc copy)
        self.cmds = {}           # tick index -> [(kind, arg)]
        orig = sim.fc.update

        def rec(time_us, frame, rc):
            self.ticks.append((time_us, frame.copy(), list(rc)))
            return orig(time_us, frame, rc)

        sim.fc.update = rec
        _programme(sim, seconds, on_cmd=lambda c: self.cmds.setdefault(len(self.ticks), []).append(c))
        self.arm_tick = max(self.cmds)
        self.fly_tick = self.arm_tick + int(TAKEOFF_S * 400)


def _drain(fc):
    for q in (fc.messages, fc.events, fc.mode_changes, fc.errors, fc.arm_records):
        if q:
            q.clear()


def _timed(f, inner):
    """``f`` wrapped so that its seconds add to ``inner[0]``."""
    clock = time.perf_counter

    def w(*a):
        t0 = clock()
        r = f(*a)
        inner[0] += clock() - t0
        return r
    return w


def _time_inner(fc, inner):
    """Wrap the FC's mode runs and its rate/motors step so that ``inner[0]`` sums their seconds
    (the rest of update is the part around the mode: sensors-in, radio, supervisors)."""
    for mode in fc.modes.values():
        mode.run = _timed(mode.run, inner)
    fc._run_rate_and_motors = _timed(fc._run_rate_and_motors, inner)


def wrapper_cost_s(n: int = 20000, rounds: int = 7) -> float:
    """What one ``_timed`` wrapper adds outside the time it measures (its call, the clock
    reads, the sum), best of ``rounds``: the split subtracts two a tick."""
    inner = [0.0]
    f = lambda x: x  # noqa: E731
    w = _timed(f, inner)
    clock = time.perf_counter
    best = math.inf
    for _ in range(rounds):
        t0 = clock()
        for i in range(n):
            f(i)
        t1 = clock()
        inner[0] = 0.0
        for i in range(n):
            w(i)
        t2 = clock()
        best = min(best, ((t2 - t1) - inner[0] - (t1 - t0)) / n)
    return max(best, 0.0)


def replay(fc_cls, rec: Recording, trace=None, split=False):
    """Fresh FC over the recording; returns the seconds spent in each ``update`` call (with
    ``split``: outside mode.run and the rate/motors step, less the two wrappers' own cost)."""
    fc = fc_cls(ParamStore(), home=rec.home)
    cmds = rec.cmds
    clock = time.perf_counter
    times = []
    inner = [0.0]
    wrappers_s = 0.0
    if split:
        _time_inner(fc, inner)
        wrappers_s = 2.0 * wrapper_cost_s()
    gc.collect()
    for i, (t_us, frame, rc) in enumerate(rec.ticks):
        for kind, arg in cmds.get(i, ()):
            ok, why = fc.set_mode(arg, reason="scenario") if kind == "mode" else fc.arm(method="scenario")
            assert ok, why
        inner[0] = 0.0
        t0 = clock()
        pwm = fc.update(t_us, frame, rc)
        times.append(clock() - t0 - inner[0] - wrappers_s)
        if trace is not None:
            trace.append(_outputs(fc, pwm))
        _drain(fc)
    return times


def summarise(runs, start: int = 0):
    """us per tick from ticks ``start``..: (best total over runs, sum of per-tick minima).

    The replay is deterministic, so tick i does the same work in every run; the per-tick
    minimum discards the scheduler's interruptions on a busy machine."""
    best = min(sum(r[start:]) for r in runs)
    floor = sum(min(ts) for ts in zip(*(r[start:] for r in runs)))
    n = len(runs[0]) - start
    return best / n * 1e6, floor / n * 1e6


def _outputs(fc, pwm):
    tel, est = fc.telemetry, fc.est
    pids = [tuple(getattr(p, n) for n in ("target", "actual", "error", "P", "I", "D", "FF", "DFF",
                                           "Dmod", "slew_rate", "flags"))
            for p in (tel.pid_roll, tel.pid_pitch, tel.pid_yaw, tel.pid_accz)]
    # FIELDS: the telemetry's values (a revision before it: its slots but the PID infos)
    names = getattr(type(tel), "FIELDS", None) or [n for n in type(tel).__slots__ if not n.startswith("pid_")]
    return (tuple(pwm), tuple(getattr(tel, n) for n in names),
            pids, (est.roll, est.pitch, est.yaw, est.alt_m, est.climb_m_s, est.pn, est.pe, est.vn, est.ve),
            (fc.armed, fc.mode_num, fc.land_complete, tuple(fc.messages), tuple(fc.events)))


# --- full simulation tick breakdown -----------------------------------------------------------
STAGES = ("sensors", "fc", "plant", "logger", "rest", "total")


def sim_breakdown(fc_cls, seconds: float, tmp: str):
    """Per flying tick (after boot), the seconds of each stage of Simulation.tick, logger on:
    a list of [sensors, fc, plant, logger, rest, total] per tick."""
    params = ParamStore()
    sim = Simulation(params=params, seed=SEED)
    logger = FlightLogger(tmp, params, sim.vehicle, seed=SEED)
    sim.logger = logger
    if fc_cls is not FlightController:
        sim.fc = fc_cls(params, home=(sim.vehicle.home_lat_deg, sim.vehicle.home_lon_deg,
                                      sim.vehicle.home_alt_m))
    cur = [0.0] * 4
    rows = []
    clock = time.perf_counter

    def timed(obj, attr, k):
        f = getattr(obj, attr)

        def w(*a):
            t0 = clock()
            r = f(*a)
            cur[k] += clock() - t0
            return r
        setattr(obj, attr, w)

    timed(sim.sensors, "sample", 0)
    timed(sim.fc, "update", 1)
    if hasattr(sim.plant, "control_tick"):      # PWM in, physics, clock: one call
        timed(sim.plant, "control_tick", 2)
    else:                                       # an older tree: set_pwm, then advance
        timed(sim.plant, "set_pwm", 2)
        timed(sim.plant, "advance", 2)
    timed(logger, "tick", 3)
    tick = sim.tick

    def timed_tick():
        cur[:] = (0.0, 0.0, 0.0, 0.0)
        t0 = clock()
        tick()
        total = clock() - t0
        rows.append((*cur, total - sum(cur), total))
    sim.tick = timed_tick
    gc.collect()
    _programme(sim, seconds)
    sim.close()
    return rows[int(BOOT_S * 400):]


def summarise_stages(runs):
    """us per tick per stage: best run (by total) and the sum of per-tick minima."""
    best = min(runs, key=lambda r: sum(x[-1] for x in r))
    n = len(best)
    b = [sum(x[j] for x in best) / n * 1e6 for j in range(len(STAGES))]
    f = [sum(min(r[i][j] for r in runs) for i in range(n)) / n * 1e6 for j in range(len(STAGES))]
    return b, f


# --- reference FC from a git revision -----------------------------------------------------------
def load_ref_fc(rev: str, tmp: str):
    """FlightController class of quad_sitl/fc at git revision ``rev`` (as package _fc_ref)."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "-r", "--name-only", rev, "quad_sitl/fc"],
                           check=True, capture_output=True, text=True).stdout.split()
    base = Path(tmp) / "_fc_ref"
    for f in files:
        if not f.endswith(".py"):
            continue
        src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{f}"], check=True,
                             capture_output=True, text=True).stdout
        dst = base / Path(f).relative_to("quad_sitl/fc")
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(src.replace("quad_sitl.fc", "_fc_ref"))
    sys.path.insert(0, tmp)
    return importlib.import_module("_fc_ref.controller").FlightController


def lockstep_check(ref_cls, rec: Recording) -> str:
    a, b = [], []
    replay(ref_cls, rec, a)
    replay(FlightController, rec, b)
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return f"DIFFERENT from tick {i} (t = {rec.ticks[i][0] * 1e-6:.4f} s): ref {x} / new {y}"
    return f"identical outputs on all {len(a)} ticks (bit-exact)"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0, help="flight time after arming")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--ref", help="git revision of quad_sitl/fc to compare with (same run)")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--no-sim", action="store_true", help="skip the full-tick breakdown")
    ap.add_argument("--split", action="store_true",
                    help="also time update without mode.run and the rate/motors step")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recording(a.seconds)
        n_all, n_fly = len(rec.ticks), len(rec.ticks) - rec.fly_tick
        print(f"recorded {n_all} ticks ({n_fly} flying) of ALT_HOLD flight, seed {SEED}")
        impls = {"new": FlightController}
        if a.ref:
            impls = {"ref": load_ref_fc(a.ref, tmp), "new": FlightController}
            print(f"lockstep vs {a.ref}: {lockstep_check(impls['ref'], rec)}")
        if a.profile:
            prof = cProfile.Profile()
            prof.enable()
            replay(FlightController, rec)
            prof.disable()
            pstats.Stats(prof).sort_stats("tottime").print_stats(35)
        runs = {k: [] for k in impls}
        for _ in range(a.repeat):
            for k, cls in impls.items():
                runs[k].append(replay(cls, rec))
        res = {k: summarise(r) + summarise(r, rec.fly_tick) for k, r in runs.items()}
        print(f"\nFlightController.update, replayed ({a.repeat} runs), us per update "
              f"(best run / sum of per-tick minima):")
        print(f"  {'':6s} {'all ticks':>19s} {'flying':>19s}")
        for k, (b0, f0, b1, f1) in res.items():
            print(f"  {k:6s} {b0:9.2f} {f0:9.2f} {b1:9.2f} {f1:9.2f}")
        if a.ref:
            r = [n / o for n, o in zip(res["new"], res["ref"])]
            print(f"  ratio  {r[0]:9.3f} {r[1]:9.3f} {r[2]:9.3f} {r[3]:9.3f}")
        if a.split:
            runs = {k: [] for k in impls}
            for _ in range(a.repeat):
                for k, cls in impls.items():
                    runs[k].append(replay(cls, rec, split=True))
            res = {k: summarise(r) + summarise(r, rec.fly_tick) for k, r in runs.items()}
            print(f"  around the mode (update - mode.run - rate/motors step; two wrappers of "
                  f"{wrapper_cost_s() * 1e6:.2f} us subtracted):")
            for k, (b0, f0, b1, f1) in res.items():
                print(f"  {k:6s} {b0:9.2f} {f0:9.2f} {b1:9.2f} {f1:9.2f}")
        if not a.no_sim:
            reps = max(2, (a.repeat + 1) // 2)
            if "ref" in impls and "_fc_ref.telemetry" not in sys.modules:
                # the logger's pack kernel reads the telemetry array, which that FC does not have
                print(f"\n{a.ref}'s FC predates the telemetry array: the tick breakdown is of the current tree "
                      "only (compare whole trees by running this tool with each on PYTHONPATH)")
                impls = {"new": impls["new"]}
            runs = {k: [] for k in impls}
            for _ in range(reps):
                for k, cls in impls.items():
                    runs[k].append(sim_breakdown(cls, a.seconds, tmp))
            res = {k: summarise_stages(r) for k, r in runs.items()}
            print(f"\nSimulation tick with logger, after boot ({reps} runs), us per tick:")
            for j, label in enumerate(("best run", "sum of per-tick minima")):
                print(f"  {label}:")
                print("  " + f"{'':6s}" + "".join(f"{c:>9s}" for c in STAGES) + f"{'x real':>9s}")
                for k, r in res.items():
                    print("  " + f"{k:6s}" + "".join(f"{v:9.1f}" for v in r[j]) + f"{2500.0 / r[j][-1]:9.1f}")
                if "ref" in res:
                    print("  ratio " + "".join(f"{n / o:9.3f}" for n, o in zip(res["new"][j], res["ref"][j])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
