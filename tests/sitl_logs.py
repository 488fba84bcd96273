"""The ArduPilot 4.5.7 SITL logs the suite reads, made in one background process while the other
tests run.

ArduPilot's SITL flies paced by the wall clock (``--speedup`` 4 and 6), so its ~4 minutes of
flights on a cold cache mostly wait (about a quarter of one core, SITL and client together).
conftest.py starts ``python tests/sitl_logs.py`` once the collected tests include one that reads
these logs; their fixtures call ``wait()`` and then ask the tools for the logs as before, which
finds them cached (or flies any one still missing, e.g. when the background run failed). The
logs are the tools' own, keyed by what makes them; this only changes when they are flown.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the test modules that read them (conftest starts the background run only for these)
USERS = ("test_reallogs.py", "test_sitl_model_init.py")
# tests/test_reallogs.py: a rangefinder 15 cm above the ground at rest (SITL sonar,
# RNGFND1_GNDCLEAR 15), IMU batch sampler on; and the plain rate log
SENSORS = {"RNGFND1_TYPE": 100, "RNGFND1_GNDCLEAR": 15, "RNGFND1_MIN_CM": 5, "SIM_SONAR_POS_Z": -0.15,
           "INS_LOG_BAT_MASK": 1}
RATE_LOGS = (SENSORS, {})
# tests/test_sitl_model_init.py
LOGSET = ("null_a", "null_b", "wind", "weak_motor", "vibration", "vibration_batch")
WAIT_S = 1800.0          # a stuck background run is killed; the fixtures then fly what is missing

_background: subprocess.Popen | None = None


def tool(name: str):
    """tools/<name>.py as a module (the tools are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _missing(rate, logset) -> bool:
    return (any(not rate.cache_path(extra).exists() for extra in RATE_LOGS)
            or any(not logset.log_path(name).exists() for name in LOGSET))


def start() -> bool:
    """Start the background run when the SITL binary is here and a log is missing; True if started.
    Its output goes to background.log beside the cached logs."""
    global _background
    rate = tool("sitl_rate_log")
    if _background is not None or rate.available() is not None or not _missing(rate, tool("make_sitl_logset")):
        return False
    log_file = rate.ap_log_cache() / "background.log"
    log_file.parent.mkdir(parents=True, exist_ok=True)
    with open(log_file, "wb") as out:
        # its own session: stop() ends the SITL children with it
        _background = subprocess.Popen([sys.executable, str(Path(__file__).resolve())], cwd=ROOT, stdout=out,
                                       stderr=subprocess.STDOUT, start_new_session=True)
    return True


def stop() -> None:
    """End the background run (SITL children included) if it is still flying."""
    global _background
    if _background is not None and _background.poll() is None:
        os.killpg(_background.pid, signal.SIGTERM)
        _background.wait()
    _background = None


def wait() -> None:
    """Wait for the background run to finish (the fixtures then read the cache)."""
    global _background
    if _background is None:
        return
    try:
        _background.wait(WAIT_S)
    except subprocess.TimeoutExpired:
        pass
    stop()


def main() -> int:
    rate, logset = tool("sitl_rate_log"), tool("make_sitl_logset")
    for extra in RATE_LOGS:               # test_reallogs comes first in the suite
        print(rate.rate_log(extra), flush=True)
    for name, path in logset.logset(list(LOGSET)).items():
        print(name, path, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
