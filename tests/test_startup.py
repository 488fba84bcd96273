"""Start-up stays light: `quad-sitl fly` and `quad-sitl run` import none of the heavy modules
they do not need before their first tick (the model tools, plotting, scipy's optimisers and
linear algebra, the link for a headless flight, rich). Checked on the real commands with ``python -X importtime``,
which lists every module a process imports, in order; tools/bench_startup.py times it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from quad_sitl import jit

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.usefixtures("compiled_kernels")     # the child loads the cache, compiles nothing

HEAVY = ("scipy.linalg", "scipy.optimize", "scipy.signal", "scipy.interpolate", "matplotlib", "rich",
         "quad_sitl.analysis.compare", "quad_sitl.analysis.diagnose", "quad_sitl.analysis.fit",
         "quad_sitl.analysis.model", "quad_sitl.analysis.logdata", "quad_sitl.survey.plan")


def imported(stderr: str) -> list[str]:
    """Module names from ``-X importtime`` lines, in import order."""
    return [line.split("|")[2].strip() for line in stderr.splitlines()
            if line.startswith("import time:") and "self [us]" not in line]


def heavy(modules: list[str]) -> list[str]:
    """The HEAVY ones imported (a package comes before its submodules; a failed import of a
    submodule, like numba's BLAS probe, is listed too, with nothing under it)."""
    return sorted(set(modules) & set(HEAVY))


def quad_sitl(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-X", "importtime", "-m", "quad_sitl", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_fly_imports_nothing_heavy_before_its_first_tick(tmp_path):
    scenario = tmp_path / "boot.toml"
    scenario.write_text('name = "boot"\nduration_s = 0.1\n')
    done = quad_sitl("fly", str(scenario), "--progress", cwd=REPO)
    assert done.returncode == 0, done.stderr[-2000:]
    before, tick, after = done.stderr.partition("  t=")            # the progress line after tick 1
    assert tick, "no progress line: the first tick was not reached"
    early = imported(before)
    assert "quad_sitl.fc.controller" in early and "quad_sitl.loop" in early
    if jit.available():
        assert "numba" in early
    assert heavy(early) == []
    assert not any(m.startswith("quad_sitl.link") for m in early), "a headless flight opens no link"
    assert "rich" in imported(after)                                # the result table, after the flight


def test_run_imports_nothing_heavy(tmp_path):
    done = quad_sitl("run", "--duration-s", "0.05", "--speedup", "max", "--master", "none", "--out", "none",
                     "--no-log", "--quiet", "--state-dir", str(tmp_path / "state"), cwd=REPO)
    assert done.returncode == 0, done.stderr[-2000:]
    modules = imported(done.stderr)
    assert "quad_sitl.link.server" in modules and "quad_sitl.link.protocols.calibration" in modules
    assert heavy(modules) == []
    assert "quad_sitl.scenario.runner" not in modules


LAZY_FLY = """
import json, resource, sys
from quad_sitl import jit
from quad_sitl.cli.main import main
code = main(["fly", sys.argv[1], "--json"])
children = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"code": code, "children_cpu_s": children.ru_utime + children.ru_stime,
                  "loaded": sum(len(k.signatures) for k in jit.KERNELS), "compiled": jit.compiled_so_far()[0],
                  "compiler_set_up": jit.compiler_set_up()}))
"""


@pytest.mark.skipif(not jit.available(), reason="numba not available")
def test_fly_loads_only_the_kernels_its_flight_calls(tmp_path):
    """No warm-up flight, no compile child, nothing compiled, numba's compiler never set up: each
    kernel the boot calls is loaded from the cache at its first call, and only those."""
    recorded = sum(len(sigs) for sigs in jit.cached_signatures().values())               # the warm-up's
    scenario = tmp_path / "boot.toml"
    scenario.write_text('name = "boot"\nduration_s = 0.5\n')                              # on the ground
    done = subprocess.run([sys.executable, "-c", LAZY_FLY, str(scenario)], cwd=REPO, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    seen = json.loads(done.stdout.splitlines()[-1])
    assert seen["code"] == 0 and seen["children_cpu_s"] == 0.0 and seen["compiled"] == 0
    assert not seen["compiler_set_up"]                  # loading a cached kernel needs no compiler context
    assert 0 < seen["loaded"] < recorded, (seen, recorded)      # no flight controllers for a disarmed boot
