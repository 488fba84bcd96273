"""Run a snippet that prints JSON in a fresh interpreter, with or without numba
(QUAD_SITL_NO_JIT=1): compiled kernels are checked against their plain-Python selves."""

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
