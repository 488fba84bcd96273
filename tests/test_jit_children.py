"""A first run compiles the kernels in child processes (quad_sitl.warm_up.compile_in_children):
the caller never imports numba, the children complete the cache, two first runs at once compile
once, and a child killed mid-way (kill -9) leaves a cache the next run completes. On a copy of the
package whose cache is complete except for one kernel, so each child only flies the warm-up
flight, loading the rest."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_sitl import jit

REPO = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.skipif(not jit.available(), reason="numba not available"),
              pytest.mark.usefixtures("compiled_kernels")]        # the repo's cache complete, to copy

PARENT = """
import json, sys
from quad_sitl import jit, warm_up
children = warm_up.compile_in_children()
print(json.dumps({"children": children, "numba": "numba" in sys.modules, "complete": jit.cache_complete()}))
"""

LOAD = """
import json
from quad_sitl import jit
from quad_sitl.warm_up import warm_up
warm_up()
print(json.dumps({"loaded": sum(len(k.signatures) for k in jit.KERNELS), "compiled": jit.compiled_so_far()[0]}))
"""

DROPPED = "attitude_kernel._throttle_out-*.nb?"


@pytest.fixture
def tree(tmp_path):
    """The package copied with its numba cache, minus the record and one small kernel's files."""
    for pkg in ("quad_sitl", "mavlink_defs"):
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("*.tmp*", "kernel_compile.lock"))
    cache = tmp_path / "quad_sitl" / "__pycache__"
    stamps = json.loads((cache / "kernel_sources.json").read_text())
    moved = {path.replace(str(REPO), str(tmp_path)): stamp for path, stamp in stamps.items()}
    (cache / "kernel_sources.json").write_text(json.dumps(moved))
    (cache / "kernel_cache_complete.pkl").unlink()
    dropped = list((tmp_path / "quad_sitl" / "fc" / "__pycache__").glob(DROPPED))
    assert dropped
    for f in dropped:
        f.unlink()
    return tmp_path


def _env(root: Path) -> dict:
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env["PYTHONPATH"] = str(root)
    return env


def _start(root: Path, script: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script], cwd=root, env=_env(root), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _result(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out.splitlines()[-1])


def _loads_everything(root: Path) -> None:
    seen = _result(_start(root, LOAD))
    assert seen["compiled"] == 0 and seen["loaded"] >= 20, seen


def test_two_first_runs_at_once_compile_once_in_a_child_and_never_import_numba(tree):
    first, second = _start(tree, PARENT), _start(tree, PARENT)
    results = [_result(first), _result(second)]
    children = [c for r in results for c in r["children"]]
    assert len(children) == 1, results                 # the second waited for the first's child, then found it done
    assert children[0]["exit_code"] == 0 and 100.0 < children[0]["peak_rss_mb"] < 250.0, children
    assert all(r["complete"] and not r["numba"] for r in results)
    assert list((tree / "quad_sitl" / "fc" / "__pycache__").glob(DROPPED))      # compiled again
    _loads_everything(tree)


def _child_of(pid: int) -> int | None:
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return None
    return int(kids[0]) if kids else None


def _rss_mb(pid: int) -> float:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0.0
    return int(status.split("VmRSS:")[1].split()[0]) / 1024.0 if "VmRSS:" in status else 0.0


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc to find the child")
def test_a_child_killed_mid_compile_leaves_a_cache_the_next_run_completes(tree):
    parent = _start(tree, PARENT)
    deadline = time.monotonic() + 120.0
    child = None
    while time.monotonic() < deadline and parent.poll() is None:
        child = child or _child_of(parent.pid)
        if child is not None and _rss_mb(child) > 145.0:      # numba's compiler set up: loading, compiling
            os.kill(child, signal.SIGKILL)
            break
        time.sleep(0.02)
    killed = _result(parent)
    assert [c["exit_code"] for c in killed["children"]] == [-signal.SIGKILL], killed
    assert not killed["complete"]
    again = _result(_start(tree, PARENT))
    assert len(again["children"]) == 1 and again["children"][0]["exit_code"] == 0 and again["complete"]
    _loads_everything(tree)
