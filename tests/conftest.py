"""Session set-up shared by all tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def compiled_kernels():
    """The kernels compiled or loaded up front (tests/kernels.py): for tests that start paced
    runs themselves (``pytestmark = pytest.mark.usefixtures("compiled_kernels")``); the
    gcs_harness emulators ask for it on their own."""
    from kernels import ready

    return ready()
