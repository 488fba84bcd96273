"""Session set-up shared by all tests."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import pytest

import sitl_logs


@pytest.fixture(scope="session")
def compiled_kernels():
    """The kernels compiled or loaded up front (tests/kernels.py): for tests that start paced
    runs themselves (``pytestmark = pytest.mark.usefixtures("compiled_kernels")``); the
    gcs_harness emulators ask for it on their own."""
    from kernels import ready

    return ready()


@pytest.fixture(scope="session")
def solar_survey_flight(tmp_path_factory):
    """examples/scenarios/solar_survey.toml flown once, as the README flies it (`quad-sitl fly
    --log-dir`): 320 s of AUTO that test_scenario's example check and test_survey's coverage
    checks both read, instead of flying it twice. (exit code, stdout, log dir)."""
    from quad_sitl.cli.main import main

    log_dir = tmp_path_factory.mktemp("solar_survey")
    scenario = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "solar_survey.toml"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["fly", str(scenario), "--speedup", "max", "--log-dir", str(log_dir)])
    return code, out.getvalue(), log_dir


def pytest_collection_modifyitems(session, config, items):
    """The ArduPilot SITL logs some late modules read are flown in the background from here on
    (tests/sitl_logs.py): paced by the wall clock, they would otherwise add ~4 min cold."""
    if any(item.path.name in sitl_logs.USERS for item in items):
        sitl_logs.start()


def pytest_sessionfinish(session, exitstatus):
    sitl_logs.stop()
