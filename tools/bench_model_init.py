"""Benchmark: `model init` + `diagnose` of a 10-minute ArduCopter log, on one core.

    python tools/bench_model_init.py [--log LOG.bin] [--runs 1] [--tree OLD_TREE --tree .]

Without --log it uses the 10-minute ArduPilot 4.5.7 SITL flight "long" of
tools/make_sitl_logset.py (400 Hz IMU/ATT/RATE, RCOU 10 Hz: the motor commands are rebuilt
from RATE). Each run is a fresh process pinned to one CPU (taskset when available) that
reads the log, builds the model (init_model) and diagnoses the same log with it; the tool
prints each stage's wall time, the process's CPU time and peak RSS. The target: within 20 s
and 1 GB. With --tree (repeated) each run round alternates between those source trees (an
old checkout against this one: on a shared machine only runs side by side compare).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from quad_sitl.analysis.logdata import load_log
from quad_sitl.analysis.model_init import init_model
from quad_sitl.analysis.diagnose import diagnose
t_import = time.perf_counter()
ld = load_log(sys.argv[1])
t_read = time.perf_counter()
out = init_model(ld)
t_init = time.perf_counter()
d = diagnose(ld, out["model"])
t_diag = time.perf_counter()
import resource
print(json.dumps({"import_s": t_import - t0, "read_s": t_read - t_import, "init_s": t_init - t_read,
                  "diagnose_s": t_diag - t_init, "total_s": t_diag - t0, "log_s": float(ld.t_s[-1] - ld.t_s[0]),
                  "samples": len(ld), "accepted": d["accepted"],
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""


def run_once(log: Path, tree: Path = ROOT) -> dict:
    cmd = [sys.executable, "-c", CHILD, str(log)]
    if shutil.which("taskset"):
        cmd = ["taskset", "-c", "0"] + cmd
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    t0 = time.perf_counter()
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=str(tree))   # -c puts the cwd first on sys.path
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"exit {p.returncode}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["wall_s"] = time.perf_counter() - t0
    out["cpu_s"] = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", default=None, help="a log (default: the SITL 'long' flight)")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--tree", action="append", default=None,
                    help="a source tree to run (repeat: the runs alternate between them; default this one)")
    args = ap.parse_args(argv)
    if args.log:
        log = Path(args.log)
    else:
        import importlib.util

        spec = importlib.util.spec_from_file_location("make_sitl_logset", ROOT / "tools" / "make_sitl_logset.py")
        logset = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(logset)
        why = logset.available()
        if why:
            print(f"error: {why}", file=sys.stderr)
            return 2
        log = logset.logset(["long"])["long"]
    if not log.is_file():
        print(f"error: {log}: not a file", file=sys.stderr)
        return 2
    trees = [Path(t).resolve() for t in args.tree] if args.tree else [ROOT]
    for t in trees:
        if not (t / "quad_sitl" / "analysis" / "model_init.py").is_file():
            print(f"error: --tree {t}: not a quad_sitl source tree (no quad_sitl/analysis/model_init.py)",
                  file=sys.stderr)
            return 2
    for i in range(args.runs):
        for tree in trees:
            r = run_once(log, tree)
            print((f"{tree}: " if len(trees) > 1 else "") + f"run {i + 1}: {r['log_s']:.0f} s log ({r['samples']} "
                  f"samples): read {r['read_s']:.1f} s, init {r['init_s']:.1f} s, diagnose {r['diagnose_s']:.1f} s, "
                  f"total {r['total_s']:.1f} s (process wall {r['wall_s']:.1f} s, CPU {r['cpu_s']:.1f} s), "
                  f"peak RSS {r['peak_rss_mb']:.0f} MB; accepted {r['accepted'] or 'nothing'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
