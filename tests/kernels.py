"""The numba kernels compiled (cold cache) or loaded once per test process, for the tests that
fly a paced emulator with wall-clock timeouts: a first-run compile inside a paced emulator
thread, or in a ``quad-sitl run`` subprocess, would otherwise eat into those timeouts. Tests
that fly unpaced compile what they use when they use it; the others compile nothing."""

from __future__ import annotations

import functools

from quad_sitl.warm_up import warm_up

ready = functools.cache(warm_up)
