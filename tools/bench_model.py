"""Benchmark of the model tools: `model compare` (+ `model diagnose` when present) on a
5-minute log with the IMU at 400 Hz. Target (issue 4): < 15 s on one core, < 1 GB peak.

    python tools/bench_model.py                      # fly the 5-minute log, then time the analysis
    python tools/bench_model.py --log FILE.BIN       # time an existing log
    python tools/bench_model.py --minutes 1 --keep /tmp/benchlogs

The analysis runs in a child process so that its peak memory (ru_maxrss) is its own, not
the flight's. Steps timed: read (load_log), compare accel (one model), compare accel with a
baseline, and diagnose (quad_sitl.analysis.diagnose.diagnose, if that module exists).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
THESIS_MODEL = str(ROOT / "examples" / "models" / "thesis_model.toml")
FAST_LOGS = 442367     # LOG_BITMASK with ATTITUDE_FAST and IMU_FAST: IMU/ATT/RCOU at 400 Hz
TARGET_S, TARGET_MB = 15.0, 1024.0


def excitation_timeline(minutes: float) -> tuple[list, float]:
    """Take off, then doublets and chirps on every axis in 30 s blocks, LAND at the end."""
    t_end = max(minutes * 60.0 - 15.0, 30.0)
    tl = [{"at_s": 0.5, "mode": "ALT_HOLD"}, {"at_s": 2.0, "action": "arm"},
          {"at_s": 3.0, "action": "rc", "channel": 3, "pwm": 1800},
          {"action": "wait", "until": "altitude", "above_m": 4.0, "timeout_s": 15.0},
          {"action": "rc", "channel": 3, "pwm": 1500}]
    t = 12.0
    block = [(1, "doublet", 100), (2, "doublet", 100), (4, "doublet", 200), (1, "chirp", 80),
             (2, "chirp", 80), (3, "doublet", 150)]
    while t + 30.0 < t_end:
        for ch, kind, amp in block:
            sig = ({"kind": "doublet", "amplitude": amp, "width_s": 0.5} if kind == "doublet" else
                   {"kind": "chirp", "amplitude": amp, "f0_hz": 0.3, "f1_hz": 4.0, "duration_s": 6.0})
            tl.append({"at_s": round(t, 3), "action": "rc", "channel": ch, "signal": sig})
            t += 3.0 if kind == "doublet" else 7.0
    tl += [{"at_s": round(max(t, t_end), 3), "mode": "LAND"},
           {"action": "wait", "until": "disarmed", "timeout_s": 40.0}]
    return tl, max(t, t_end) + 40.0


def fly(minutes: float, out_dir: Path) -> Path:
    from quad_sitl.scenario.runner import Scenario

    tl, duration = excitation_timeline(minutes)
    doc = {"name": "bench_model", "duration_s": duration, "seed": 7,
           "params": {"LOG_BITMASK": FAST_LOGS}, "timeline": tl}
    t0 = time.perf_counter()
    res = Scenario.from_dict(doc, "bench_model", out_dir).run(log_dir=out_dir)
    print(f"flew {res.sim_time_s:.0f} s of sim in {time.perf_counter() - t0:.1f} s wall "
          f"({'pass' if res.passed else 'FAIL: ' + res.summary()})", file=sys.stderr)
    return Path(res.log_path)


def _run_diagnose(ld, model):
    """diagnose() of the other half of the model tools, when it exists (None otherwise)."""
    import importlib.util

    if importlib.util.find_spec("quad_sitl.analysis.diagnose") is None:
        return None
    from quad_sitl.analysis import diagnose as dg
    fn = getattr(dg, "diagnose", None)
    return None if fn is None else fn(ld, model)


def child_read(log: str):
    """A child process's first steps: pinned to one CPU (BLAS to one thread: the parent's env),
    the model tools imported and the log read, each timed. Returns (ld, times, t0)."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    times = {}
    t0 = time.perf_counter()
    import scipy.signal  # noqa: F401  (imported lazily by the log reader: count it here)

    import quad_sitl.analysis.compare  # noqa: F401
    import quad_sitl.analysis.diagnose  # noqa: F401
    from quad_sitl.analysis.logdata import load_log
    times["import_s"] = time.perf_counter() - t0
    t = time.perf_counter()
    ld = load_log(log)
    times["read_s"] = time.perf_counter() - t
    return ld, times, t0


def analyse(log: str) -> dict:
    """Child process: time each step; peak memory is read by the parent."""
    from quad_sitl.analysis.compare import compare
    from quad_sitl.analysis.model import load_model

    ld, times, t0 = child_read(log)
    model = load_model(THESIS_MODEL)
    t = time.perf_counter()
    r = compare(ld, model=model)
    times["compare_s"] = time.perf_counter() - t
    t = time.perf_counter()
    compare(ld, model=model, baseline="thesis_f450")
    times["compare_baseline_s"] = time.perf_counter() - t
    t = time.perf_counter()
    d = _run_diagnose(ld, model)
    times["diagnose_s"] = None if d is None else time.perf_counter() - t
    times["total_s"] = time.perf_counter() - t0 - times["compare_baseline_s"]
    return {"log": log, "samples": len(ld), "rate_hz": ld.rate_hz, "duration_s": float(ld.t_s[-1] - ld.t_s[0]),
            "file_mb": ld.file_bytes / 1e6, "times": times, "diagnose": None if d is None else d["summary"],
            "fit_pct": {c: m["fit_pct"] for c, m in r["channels"].items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", help="use this log instead of flying one")
    ap.add_argument("--minutes", type=float, default=5.0, help="length of the flown log (default 5)")
    ap.add_argument("--keep", metavar="DIR", help="write the flown log here (default: a temp dir)")
    ap.add_argument("--analyse", metavar="LOG", help=argparse.SUPPRESS)   # child mode
    args = ap.parse_args(argv)
    if args.analyse:
        print(json.dumps(analyse(args.analyse)))
        return 0
    tmp = None
    log = args.log
    if log is None:
        out = Path(args.keep) if args.keep else Path(tmp := tempfile.mkdtemp(prefix="bench_model_"))
        out.mkdir(parents=True, exist_ok=True)
        log = str(fly(args.minutes, out))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.run([sys.executable, __file__, "--analyse", log], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        print(proc.stderr, file=sys.stderr)
        return 1
    peak_mb = max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before) / 1024.0
    res = json.loads(proc.stdout)
    tm = res["times"]
    print(f"log {res['log']}: {res['duration_s']:.0f} s at {res['rate_hz']:g} Hz, {res['samples']} samples, "
          f"{res['file_mb']:.1f} MB")
    for k, v in tm.items():
        print(f"  {k:<20} {'-' if v is None else f'{v:6.2f} s'}")
    ok_t, ok_m = tm["total_s"] < TARGET_S, peak_mb < TARGET_MB
    print(f"  peak memory          {peak_mb:6.0f} MB")
    if res.get("diagnose"):
        print(f"  diagnose found       {res['diagnose']}")
    print(f"read + compare + diagnose: {tm['total_s']:.2f} s (target < {TARGET_S:g} s: {'ok' if ok_t else 'OVER'}), "
          f"peak {peak_mb:.0f} MB (target < {TARGET_MB:g} MB: {'ok' if ok_m else 'OVER'})"
          + ("" if tm["diagnose_s"] is not None else "  [diagnose not available: compare only]"))
    if tmp and not args.keep:
        import shutil
        shutil.rmtree(tmp, ignore_errors=True)
    return 0 if ok_t and ok_m else 1


if __name__ == "__main__":
    raise SystemExit(main())
