"""Benchmark of the model tools on the longest real log in ../shared/reallogs/: read + diagnose,
wall time and peak memory on one core. Target (issue 8): `model init` + `diagnose` of a
10-minute real log within 20 s and 1 GB.

    python tools/bench_model_reallog.py                  # the longest readable real log
    python tools/bench_model_reallog.py --log FILE.bin   # another log
    python tools/bench_model_reallog.py --repeat 3

Each run is a child process pinned to one CPU (BLAS on one thread), so that its peak RSS
(ru_maxrss) is its own. Steps timed: import, read (load_log), `model init` (the hook: timed
when quad_sitl.analysis has an ``init_model``/``model_init`` function, else reported as not
available), diagnose with the built-in model.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "reallogs"
TARGET_S, TARGET_MB = 20.0, 1024.0
INIT_HOOKS = (("quad_sitl.analysis.model_init", "model_init"), ("quad_sitl.analysis.model_init", "init_model"),
              ("quad_sitl.analysis.init", "init_model"))


def longest_log() -> Path | None:
    """The real log with the longest readable span (logs the tools refuse are skipped)."""
    sys.path.insert(0, str(ROOT))
    from quad_sitl.analysis.logdata import load_log
    from quad_sitl.errors import InputError

    best, span = None, -1.0
    for p in sorted(REAL.glob("*")):
        if p.suffix.lower() != ".bin":
            continue
        try:
            ld = load_log(p)
            ld.require("accel")
        except InputError:
            continue
        if ld.t_s[-1] - ld.t_s[0] > span:
            best, span = p, float(ld.t_s[-1] - ld.t_s[0])
    return best


def _init_hook():
    import importlib
    import importlib.util

    for mod, fn in INIT_HOOKS:
        if importlib.util.find_spec(mod) is not None and hasattr(importlib.import_module(mod), fn):
            return getattr(importlib.import_module(mod), fn)
    return None


def analyse(log: str) -> dict:
    """Child process: one core; time each step."""
    sys.path.insert(0, str(ROOT / "tools"))
    from bench_model import child_read
    from quad_sitl.analysis.diagnose import diagnose

    ld, times, t0 = child_read(log)
    init = _init_hook()
    model = None
    if init is not None:
        t = time.perf_counter()
        model = init(ld)
        times["model_init_s"] = time.perf_counter() - t
    else:
        times["model_init_s"] = None
    t = time.perf_counter()
    d = diagnose(ld, model)
    times["diagnose_s"] = time.perf_counter() - t
    times["total_s"] = time.perf_counter() - t0
    return {"log": log, "samples": len(ld), "rate_hz": ld.rate_hz, "duration_s": float(ld.t_s[-1] - ld.t_s[0]),
            "file_mb": ld.file_bytes / 1e6, "rates": ld.rates, "times": times, "summary": d["summary"],
            "skipped": d["skipped"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", help="this log instead of the longest real one")
    ap.add_argument("--repeat", type=int, default=1, help="runs (each a fresh child process)")
    ap.add_argument("--analyse", metavar="LOG", help=argparse.SUPPRESS)   # child mode
    args = ap.parse_args(argv)
    if args.analyse:
        print(json.dumps(analyse(args.analyse)))
        return 0
    log = Path(args.log) if args.log else longest_log()
    if log is None or not log.is_file():
        print(f"error: no readable real log ({args.log or REAL})", file=sys.stderr)
        return 2
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    ok = True
    for k in range(max(args.repeat, 1)):
        t0 = time.perf_counter()
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.run([sys.executable, __file__, "--analyse", str(log)], capture_output=True, text=True,
                              env=env)
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)     # less sensitive to a busy machine
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return 1
        peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0   # max over the runs so far
        res = json.loads(proc.stdout)
        tm = res["times"]
        if k == 0:
            print(f"log {res['log']}: {res['duration_s']:.0f} s, grid {res['rate_hz']:g} Hz, {res['samples']} samples, "
                  f"{res['file_mb']:.1f} MB; rates {res['rates']}")
            print(f"  diagnose: {res['summary']}")
        steps = ", ".join(f"{n} {'-' if v is None else f'{v:.2f} s'}" for n, v in tm.items())
        good = tm["total_s"] < TARGET_S and peak_mb < TARGET_MB
        ok &= good
        print(f"run {k + 1}: {steps}; child wall {wall:.2f} s, CPU {cpu:.2f} s; peak RSS {peak_mb:.0f} MB "
              f"(target < {TARGET_S:g} s and < {TARGET_MB:g} MB: {'ok' if good else 'OVER'})"
              + ("" if tm["model_init_s"] is not None else "  [model init: not available on this branch]"))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
