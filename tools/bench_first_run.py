#!/usr/bin/env python3
"""The first run on a machine: `quad-sitl fly examples/scenarios/hover.toml` from a fresh copy
of this tree (no __pycache__: no byte code, no numba cache), so it compiles every kernel.

    python tools/bench_first_run.py [--runs 2] [--json]

Per run: a new temporary copy of the files git tracks (and untracked ones it does not ignore),
then the command, timed from outside as tools/bench_startup.py does: wall and CPU seconds to
the first tick, the whole process's wall and CPU seconds (its compile children's included) and
its peak RSS (ru_maxrss from wait4: the largest of fly and its children). A cold fly compiles the
kernels in child processes before its flight (quad_sitl.warm_up.compile_in_children) and prints
them: ``compile_children``, their wall and CPU seconds, the largest child's peak RSS
(``children_peak_rss_mb``), fly's own RSS meanwhile (``fly_rss_while_compiling_mb``: the two
together are what the machine holds at once) and fly's own peak (``fly_peak_rss_mb``);
``compiled_signatures`` and ``compile_wall_s`` are what fly compiled itself, at first calls
(none, unless the children failed).
``compile_cpu_s`` is the cold process's CPU seconds minus those of the warm run in the same copy
(byte code and kernels cached): what the first run costs beyond every later one. NUMBA_CACHE_DIR is unset for the child,
so numba caches inside the copy. Then the same command once more in that copy: the warm figures
beside the cold ones.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_startup import ROOT, machine, print_report, spread, time_fly  # noqa: E402

KEYS = ("first_tick_s", "first_tick_cpu_s", "process_wall_s", "cpu_s", "peak_rss_mb", "compiled_signatures",
        "compile_wall_s", "compile_cpu_s", "compile_children", "children_wall_s", "children_cpu_s",
        "children_peak_rss_mb", "fly_rss_while_compiling_mb", "fly_peak_rss_mb")


def fresh_copy(dest: Path) -> Path:
    """The tree as a clean clone would have it, plus the uncommitted edits: no caches."""
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, check=True).stdout.decode().split("\0")
    for rel in filter(None, listed):
        src = ROOT / rel
        if src.is_file():
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)
    return dest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=2, help="cold runs, each in a new copy (default 2)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    os.environ.pop("NUMBA_CACHE_DIR", None)
    cold, warm = [], []
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="bench_first_run_") as tmp:
            copy = fresh_copy(Path(tmp) / "quad_sitl")
            cold.append(time_fly(copy))
            warm.append(time_fly(copy))
            # what the compile cost: the cold process's CPU beyond the same flight's, warm
            cold[-1]["compile_cpu_s"] = cold[-1]["cpu_s"] - warm[-1]["cpu_s"]
            warm[-1]["compile_cpu_s"] = 0.0
    report = {"machine": machine(), "runs": args.runs, "load_average": os.getloadavg(),
              "cold": {k: spread([r[k] for r in cold]) for k in KEYS},
              "warm": {k: spread([r[k] for r in warm]) for k in KEYS}}
    print_report(report, {f"quad-sitl fly hover.toml, {name} cache": name for name in ("cold", "warm")},
                 f"{args.runs} runs, each in a fresh copy", args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
