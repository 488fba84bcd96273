"""The model tools on real ArduCopter logs (../shared/reallogs/, see its PROVENANCE.md).

The logs are read from the shared folder, never copied into the repository; each test skips
with the reason when its log is absent. Figures asserted were read off the logs (noted per
test).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quad_sitl.analysis.logdata import load_log
from quad_sitl.analysis.model import load_model, omega_cmd_array

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "reallogs"
LOG_364 = "real_copter364_fmuv5_quad.bin"          # 3.6.4, IMU 25 Hz, RCOU 10 Hz, MOT_PWM_MIN/MAX 0
LOG_462 = "real_copter462_pixhawk4_quad_trunc80k.bin"   # 4.6.2, 0.4 s on the ground, 1077 PARM
LOG_313 = "real_copter313_px4v2_2014.bin"          # 3.1.3, TimeMS, no RCOU, CURR
LOG_PLUS = "sitl_copter470dev_plus_matlabjson.BIN"  # 4.7-dev SITL, QUAD/PLUS


def real(name: str) -> Path:
    path = REAL / name
    if not path.is_file():
        pytest.skip(f"real log {path} not present (../shared/reallogs/ is not part of the repository)")
    return path


# --- 1. parameters ---------------------------------------------------------------------------------
def test_params_come_from_every_parm_record():
    ld = load_log(real(LOG_462))
    # DFReader's params dict stops at the first GPS record with a valid week: 329 names there
    assert len(ld.params) == 1077
    assert ld.params["MOT_PWM_MIN"] == 1120.0 and ld.params["MOT_PWM_MAX"] == 1920.0
    assert ld.params["FRAME_CLASS"] == 1.0 and ld.params["FRAME_TYPE"] == 1.0
    assert ld.params["MOT_THST_HOVER"] == pytest.approx(0.3123, abs=1e-4)


def test_params_logged_again_keep_their_history_and_the_last_value():
    ld = load_log(real(LOG_364))
    hover = ld.param_history["MOT_THST_HOVER"]        # learnt in flight: logged three times
    assert [round(v, 3) for _, v in hover] == [0.14, 0.159, 0.259]
    assert ld.params["MOT_THST_HOVER"] == hover[-1][1]
    assert [t for t, _ in hover] == sorted(t for t, _ in hover)


# --- 2. MOT_PWM_MIN/MAX = 0 --------------------------------------------------------------------------
def test_pwm_min_max_zero_maps_rcou_with_the_throttle_channel_range():
    ld = load_log(real(LOG_364))
    assert (ld.params["MOT_PWM_MIN"], ld.params["MOT_PWM_MAX"]) == (0.0, 0.0)
    assert ld.pwm_range_us == (1094.0, 1934.0) and "RC3_MIN/MAX" in ld.pwm_range_source
    v = load_model().vehicle
    omega = omega_cmd_array(v, np.array([[1094.0] * 4, [1934.0] * 4]), ld.pwm_range_us)
    assert omega[0, 0] == 0.0 and omega[1, 0] == pytest.approx(v.omega_max_rad_s)
    # what 3.6.4 output armed at ground idle: RC3_MIN + MOT_SPIN_ARM * range = 1178 us
    values, counts = np.unique(ld.raw["RCOU"]["C1"], return_counts=True)
    lo, hi = ld.pwm_range_us
    assert values[np.argmax(counts)] == pytest.approx(lo + ld.params["MOT_SPIN_ARM"] * (hi - lo), abs=1.0)
    # the log's own output range, not the model's 1000..2000: full output is full speed
    ld462 = load_log(real(LOG_462))
    assert ld462.pwm_range_us == (1120.0, 1920.0)
