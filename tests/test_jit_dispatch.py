"""How quad_sitl.jit dispatches kernels: a kernel that another kernel calls with constant
arguments is compiled once, for int64, not once per constant (numba types a constant as a
literal and would compile a specialisation for each: 14 extra compiles of the hot path, about
a sixth of a first run); a function made a kernel twice is one dispatcher; the compile count
is what ``fly`` reports."""

from __future__ import annotations

import numpy as np
import pytest

from jit_script import NESTED_KERNELS, load_kernels_module
from quad_sitl import jit

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba not available")

@pytest.fixture
def kernels_module(tmp_path, monkeypatch):
    """A module of two kernels in a temporary file, stamped and listed apart from the package's."""
    return load_kernels_module("kernels_under_test", NESTED_KERNELS, tmp_path, monkeypatch)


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
