"""Run a snippet that prints JSON in a fresh interpreter, with or without numba
(QUAD_SITL_NO_JIT=1): compiled kernels are checked against their plain-Python selves. And a
module of test kernels loaded from a temporary file, apart from the package's."""

from __future__ import annotations

import json
import os
import subprocess
import sys


def run_json(script: str, no_jit: bool):
    env = dict(os.environ)
    env.pop("QUAD_SITL_NO_JIT", None)
    if no_jit:
        env["QUAD_SITL_NO_JIT"] = "1"
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, check=True).stdout
    return json.loads(out)


# a kernel called by another with constant arguments, and the same function made a kernel twice
NESTED_KERNELS = '''
from quad_sitl import jit


def _twice(s, k):
    return 2.0 * s[k]


twice = jit.kernel(_twice)


def _sum_of_three(s):
    return twice(s, 0) + twice(s, 1) + twice(s, 2)


sum_of_three = jit.kernel(_sum_of_three)
same = jit.kernel(_twice)
'''


def load_kernels_module(name: str, source: str, tmp_path, monkeypatch):
    """A module of kernels written to a temporary file and imported, stamped and listed apart from
    the package's kernels (monkeypatch restores jit's stamps, kernel list and compile limit)."""
    import importlib.util

    from quad_sitl import jit

    monkeypatch.setattr(jit, "STAMP_FILE", tmp_path / "__pycache__" / "kernel_sources.json")
    monkeypatch.setattr(jit, "_stamps", {})
    monkeypatch.setattr(jit, "KERNELS", [])
    monkeypatch.setattr(jit, "_limit", None)
    path = tmp_path / f"{name}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, module)
    spec.loader.exec_module(module)
    return module
