"""Vibration where the model does not expect it: other props turn at other speeds, and an
imbalance that shakes mostly along z.

The plant's rotors turn 1.5x faster than the model's ESC map says (omega_max 810 rad/s,
k_T / 2.25: the same thrust), so the 1P line sits near 80 Hz while the model puts it near
54 Hz. fit_vibration searches a band of rotor-speed scales and finds it there.
"""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("hidden_effect_table", ROOT / "tools" / "hidden_effect_table.py")
het = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(het)

FAST = 1.5


def fly_vibration(log_dir, fast=1.0, z_ratio=0.3):
    """The hidden-effect suite's vibration flight; rotors ``fast`` x the model's speed (same
    thrust), the imbalance's vertical part ``z_ratio`` of the in-plane one."""
    from quad_sitl.scenario.runner import Scenario
    from quad_sitl.vehicle.loader import load_vehicle

    v = load_vehicle(None)
    with open(het.SCENARIOS / "hover_yaw_thrust.toml", "rb") as f:
        doc = tomllib.load(f)
    doc["effects"] = dict({k: dict(x) for k, x in het.OFF.items()},
                          vibration={"enabled": True, "accel_amp_m_s2": 3.0, "gyro_amp_rad_s": 0.05,
                                     "z_ratio": z_ratio},
                          motor_mismatch=dict(het.MISMATCH, enabled=True))
    doc["vehicle_overrides"] = {"motor": {"omega_max_rad_s": v.values["omega_max_rad_s"] * fast},
                                "rotor": {"thrust_coeff": v.values["thrust_coeff"] / fast ** 2,
                                          "torque_coeff": v.values["torque_coeff"] / fast ** 2}}
    res = Scenario.from_dict(doc, source="vibration", base_dir=het.SCENARIOS).run(log_dir=str(log_dir))
    return res.log_path


@pytest.fixture(scope="module")
def fast_rotor_log(tmp_path_factory):
    return fly_vibration(tmp_path_factory.mktemp("fast_rotor"), fast=FAST)


def test_a_1p_line_away_from_the_models_rotor_frequency_is_found_by_the_band_search(fast_rotor_log):
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log

    ld = load_log(fast_rotor_log)
    model = het.model_for("vibration")
    out = diagnose(ld, model, candidates=["vibration"])
    r = out["ranking"][0]
    assert out["accepted"] == ["vibration"], r.get("reason")
    assert r["rotor_hz_scale"] == pytest.approx(FAST, abs=0.06)
    lo, hi = r["rotor_hz"]
    assert 70.0 < lo < hi < 100.0
    assert r["params"]["accel_amp_m_s2"] > 1.0 and r["error_drop"] > 0.5


def test_an_imbalance_that_shakes_mostly_along_z_is_found_with_its_axis_split(tmp_path):
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log

    ld = load_log(fly_vibration(tmp_path, z_ratio=3.0))
    out = diagnose(ld, het.model_for("vibration"), candidates=["vibration"])
    r = out["ranking"][0]
    assert out["accepted"] == ["vibration"], r.get("reason")
    assert r["params"]["z_ratio"] == pytest.approx(3.0, rel=0.15)
    assert r["params"]["accel_amp_m_s2"] == pytest.approx(3.0, rel=0.15)
    assert r["error_drop_per_channel"]["acc_z"] > 0.5
