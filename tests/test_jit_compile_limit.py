"""A compile child's memory limit (quad_sitl.jit.CompileLimit): past the limit a kernel's first
call runs the plain function, and every kernel it calls too, and its signature is handed on for
the next child to compile; the first compile of a child always starts, so each child progresses."""

from __future__ import annotations


import numpy as np
import pytest

from jit_script import NESTED_KERNELS, load_kernels_module
from quad_sitl import jit

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba not available")

SOURCE = NESTED_KERNELS + '''

def _first(s):
    return s[0] + 1.0


first = jit.kernel(_first)
'''


@pytest.fixture
def kernels_module(tmp_path, monkeypatch):
    """Four kernels in a temporary file, stamped and listed apart from the package's, with no
    limit left behind."""
    return load_kernels_module("limited_kernels", SOURCE, tmp_path, monkeypatch)


def test_past_the_limit_a_first_call_runs_plain_and_is_handed_on(kernels_module):
    m = kernels_module
    limit = jit.limit_compiles(0.0)                      # no room at all, but a child's first compile starts
    s = np.array([1.5, 2.0, 4.0])
    assert m.first(s) == 2.5
    assert len(m.first.signatures) == 1 and limit.started == 1
    assert m.sum_of_three(s) == 15.0                       # plain, as is the kernel it calls
    assert m.sum_of_three(s) == 15.0
    assert m.sum_of_three.signatures == [] and m.twice.signatures == []
    assert list(limit.deferred) == ["limited_kernels:_sum_of_three"]      # the callee compiles inside it later
    [sig] = limit.deferred["limited_kernels:_sum_of_three"]
    assert str(sig) == "(Array(float64, 1, 'C', False, aligned=True),)"
    assert limit.largest_mb >= 0.0


def test_the_next_child_compiles_what_was_handed_on(kernels_module):
    m = kernels_module
    first_child = jit.limit_compiles(0.0)
    s = np.array([1.5, 2.0, 4.0])
    m.first(s)
    m.sum_of_three(s)
    handed = first_child.deferred
    next_child = jit.limit_compiles(1e9)                 # room for everything
    for name, sigs in handed.items():
        dispatcher = jit.kernel_named(name)
        assert dispatcher is m.sum_of_three
        assert all(jit.compile_within_limit(dispatcher, sig) for sig in sigs)
    assert next_child.deferred == {} and next_child.started == 1
    assert len(m.sum_of_three.signatures) == 1 and len(m.twice.signatures) == 1     # the callee with it
    assert m.sum_of_three(s) == 15.0
    names = jit.signatures_so_far()
    assert sorted(names) == ["limited_kernels:_first", "limited_kernels:_sum_of_three", "limited_kernels:_twice"]


def test_a_child_over_its_limit_defers_a_listed_signature(kernels_module):
    m = kernels_module
    s = np.array([1.5, 2.0, 4.0])
    limit = jit.limit_compiles(0.0)
    m.first(s)                                           # the child's one compile
    sig = m.first.signatures[0]
    assert not jit.compile_within_limit(m.sum_of_three, sig)
    assert limit.deferred == {"limited_kernels:_sum_of_three": [sig]}
