"""quad_sitl.warm_up compiles every per-tick kernel before a paced run, so a ground station
never sees a first-run compile stall in flight; with all of them cached it loads them, flying
nothing."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from quad_sitl import jit
from quad_sitl.loop import Simulation
from quad_sitl.warm_up import warm_up

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba not available")


def _compiled():
    """Per kernel: how many signatures numba compiled in this process (cache misses)."""
    return {id(k): sum(k.stats.cache_misses.values()) for k in jit.KERNELS}


def _fly_through_the_modes():
    sim = Simulation(seed=3)
    sim.run_for(3.0)
    assert sim.set_mode("ALT_HOLD")[0] and sim.arm()[0]
    sim.rc_channels[2] = 1800
    sim.run_for(3.0)
    sim.rc_channels[2] = 1500
    for mode in ("LOITER", "STABILIZE", "ACRO", "ALT_HOLD", "GUIDED", "RTL", "LAND"):
        sim.set_mode(mode)
        sim.rc_channels[0] = 1600
        sim.run_for(0.5)
        sim.rc_channels[0] = 1500
    sim.run_for(8.0)
    sim.close()


REPO = Path(__file__).resolve().parents[1]


def test_after_warm_up_a_flight_through_the_modes_compiles_nothing_new():
    took = warm_up(fly=True)
    assert took > 0.0
    assert jit.cache_complete()
    assert sum(1 for k in jit.KERNELS if k.signatures) >= 15      # the hot path's kernels are ready
    loaded = {id(k): len(k.signatures) for k in jit.KERNELS}
    before = _compiled()
    _fly_through_the_modes()
    after = _compiled()
    grew = [k.py_func.__qualname__ for k in jit.KERNELS if after[id(k)] != before[id(k)]]
    assert grew == [], f"compiled in flight after the warm-up: {grew}"
    assert {id(k): len(k.signatures) for k in jit.KERNELS} == loaded     # and loaded nothing new


LOAD_SCRIPT = """
import json, sys
from quad_sitl import jit
from quad_sitl.warm_up import warm_up
warm_up()
print(json.dumps({"flew": "quad_sitl.loop" in sys.modules,
                  "loaded": sum(len(k.signatures) for k in jit.KERNELS),
                  "compiled": sum(sum(k.stats.cache_misses.values()) for k in jit.KERNELS)}))
"""


def test_with_the_cache_complete_a_new_process_loads_every_kernel_and_flies_nothing():
    warm_up(fly=True)                                  # the cache complete, its record written
    expected = sum(len(k.signatures) for k in jit.KERNELS)
    out = subprocess.run([sys.executable, "-c", LOAD_SCRIPT], cwd=REPO, capture_output=True, text=True,
                         timeout=120, check=True).stdout
    seen = json.loads(out.splitlines()[-1])
    assert seen == {"flew": False, "loaded": expected, "compiled": 0}


def test_an_edited_kernel_source_or_a_lost_index_file_means_incomplete(tmp_path, monkeypatch):
    src = tmp_path / "kernel_src.py"
    src.write_text("x = 1\n")
    index = tmp_path / "__pycache__" / "kernel_src.f-1.py311.nbi"
    index.parent.mkdir()
    index.write_bytes(b"index")
    monkeypatch.setattr(jit, "PACKAGE_DIR", tmp_path)
    monkeypatch.setattr(jit, "STAMP_FILE", tmp_path / "__pycache__" / "kernel_sources.json")
    jit._write_stamps({str(src): jit._stamp(str(src))})
    assert not jit.cache_complete()                    # never marked
    jit.mark_cache_complete()
    assert jit.cache_complete()
    src.write_text("x = 22\n")                         # size changed: numba recompiles it
    assert not jit.cache_complete()
    jit._write_stamps({str(src): jit._stamp(str(src))})
    jit.mark_cache_complete()
    assert jit.cache_complete()
    index.unlink()
    assert not jit.cache_complete()
