"""A constant residual bias is named: an IMU mounted 2 deg off reads g sin(2 deg) = 0.34 m/s^2
on acc_x in hover, which no effect of the library explains and the structure search (which
removes means) never saw."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("hidden_effect_table", ROOT / "tools" / "hidden_effect_table.py")
het = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(het)

TILT_DEG = 2.0


@pytest.fixture(scope="module")
def null_log(tmp_path_factory):
    return het.fly("null:hover_yaw_thrust", str(tmp_path_factory.mktemp("bias")))


def test_an_accelerometer_bias_from_a_tilted_imu_is_named_with_its_size(null_log):
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log

    model = het.model_for("null:hover_yaw_thrust")
    clean = diagnose(load_log(null_log), model, candidates=["thrust_scale"])
    assert clean["biases"] == [], clean["biases"]
    ld = load_log(null_log)
    bias = 9.80665 * math.sin(math.radians(TILT_DEG))
    ld.raw["IMU"]["AccX"] = ld.raw["IMU"]["AccX"] + bias      # the IMU's own reading, before the grid
    ld.acc[:, 0] += bias
    out = diagnose(ld, model, candidates=["thrust_scale"])
    named = [b for b in out["biases"] if b["channel"] == "acc_x"]
    assert len(named) == 1, out["biases"]
    assert named[0]["bias"] == pytest.approx(bias, abs=0.05)
    assert f"{TILT_DEG:.1f} deg" in named[0]["meaning"] or "1.9 deg" in named[0]["meaning"]
    assert "acc_x +0.3" in out["summary"]
