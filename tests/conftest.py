"""Session set-up shared by all tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile (cold cache) or load the numba kernels once, up front: a first-run compile inside
    a paced emulator thread would otherwise eat into a ground-station test's timeouts."""
    from quad_sitl import jit

    return jit.warm_up()
