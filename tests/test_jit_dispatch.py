"""How quad_sitl.jit dispatches kernels: a kernel that another kernel calls with constant
arguments is compiled once, for int64, not once per constant (numba types a constant as a
literal and would compile a specialisation for each: 14 extra compiles of the hot path, about
a sixth of a first run); a function made a kernel twice is one dispatcher; the compile count
is what ``fly`` reports."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

from quad_sitl import jit

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba not available")

SOURCE = '''
from quad_sitl import jit


def _twice(s, k):
    return 2.0 * s[k]


twice = jit.kernel(_twice)


def _sum_of_three(s):
    return twice(s, 0) + twice(s, 1) + twice(s, 2)


sum_of_three = jit.kernel(_sum_of_three)
same = jit.kernel(_twice)
'''


@pytest.fixture
def kernels_module(tmp_path, monkeypatch):
    """A module of two kernels in a temporary file, stamped and listed apart from the package's."""
    monkeypatch.setattr(jit, "STAMP_FILE", tmp_path / "__pycache__" / "kernel_sources.json")
    monkeypatch.setattr(jit, "_stamps", {})
    monkeypatch.setattr(jit, "KERNELS", [])
    path = tmp_path / "kernels_under_test.py"
    path.write_text(SOURCE)
    spec = importlib.util.spec_from_file_location("kernels_under_test", path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "kernels_under_test", module)
    spec.loader.exec_module(module)
    return module


def test_constant_arguments_from_a_kernel_compile_one_signature(kernels_module):
    m = kernels_module
    before, _ = jit.compiled_so_far()
    assert m.sum_of_three(np.array([1.0, 2.0, 4.0])) == 14.0
    assert [str(sig) for sig in m.twice.signatures] == ["(Array(float64, 1, 'C', False, aligned=True), int64)"]
    assert m.twice(np.array([1.5]), 0) == 3.0                      # the same signature serves Python
    assert len(m.twice.signatures) == 1
    compiled, first_calls_s = jit.compiled_so_far()
    assert compiled - before == 2 and first_calls_s > 0.0          # one each, the callee in its caller's compile


def test_a_function_made_a_kernel_twice_is_one_dispatcher(kernels_module):
    assert kernels_module.same is kernels_module.twice
    assert len(jit.KERNELS) == 2
