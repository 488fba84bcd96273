"""`model init` and `diagnose` on real ArduCopter 4.5.7 SITL logs of the thesis frame.

The logs come from tools/make_sitl_logset.py (ArduPilot's own physics, faults injected with
SIM_ params), made once per machine and cached outside the repo (~40 s a flight cold).
Skipped with the reason when ../shared/ardupilot-sitl/arducopter is absent.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import sitl_logs

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("sitl_diagnosis_table", ROOT / "tools" / "sitl_diagnosis_table.py")
table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(table)
logset = table.logset

pytestmark = pytest.mark.skipif(logset.available() is not None, reason=str(logset.available()))

FRAME_IXX, FRAME_IYY = 0.0142014, 0.0137221       # thesis_f450.json moment_inertia


@pytest.fixture(scope="module")
def logs():
    sitl_logs.wait()                  # the suite flies them in the background (tests/sitl_logs.py)
    return logset.logset(["null_a", "null_b", "wind", "weak_motor", "vibration"])


@pytest.fixture(scope="module")
def init(logs):
    from quad_sitl.analysis.logdata import load_log
    from quad_sitl.analysis.model_init import init_model

    return init_model(load_log(logs["null_a"]))


def test_motor_commands_rebuilt_from_rate_match_every_airborne_rcou_sample(logs):
    from quad_sitl.analysis.logdata import load_log

    ld = load_log(logs["null_a"])
    info = ld.pwm_info
    assert info["source"] == "RATE", info
    logged = ld.raw["RCOU_LOGGED"]
    t = logged["t_s"]
    k = np.clip(np.searchsorted(ld.t_s, t), 0, len(ld) - 1)
    airborne = ld.height_agl_m[k] > 1.0
    assert airborne.sum() > 500
    err = np.max(np.abs(np.column_stack([logged[f"C{i}"] for i in range(1, 5)]) - ld.pwm[np.minimum(k + 1, len(ld) - 1)]), 1)
    assert np.mean(err[airborne] <= 20.0) > 0.98, np.percentile(err[airborne], [50, 90, 99])
    assert info["rebuild_rms_us"] < 6.0
    assert ld.rates["RCOU"] == pytest.approx(ld.rates["RATE"], rel=0.01)


def test_init_takes_params_fits_with_stderr_and_marks_the_rest_assumed(init, tmp_path):
    from quad_sitl.analysis.model import load_model
    from quad_sitl.analysis.model_init import save_init

    rows = {r["key"]: r for r in init["values"]}
    assert rows["thrust_expo"]["how"] == "param" and rows["thrust_expo"]["value"] == pytest.approx(0.65)
    assert rows["cmd_min"]["how"] == "param" and rows["cmd_min"]["value"] == pytest.approx(0.15)
    assert rows["capacity_mah"]["value"] == 2600 and rows["cells"]["value"] == 3
    assert rows["mass_kg"]["how"] == "assumed" and rows["izz_kgm2"]["how"] == "assumed"
    for key in ("thrust_coeff", "ixx_kgm2", "iyy_kgm2", "torque_coeff", "effects.rotor_drag.k_d"):
        assert rows[key]["how"] == "fitted" and rows[key]["stderr"] > 0, key
        assert "(" in rows[key]["source"], rows[key]["source"]          # names the manoeuvre
    # ArduPilot's frame has these inertias: the doublets find them within 6 %
    assert rows["ixx_kgm2"]["value"] == pytest.approx(FRAME_IXX, rel=0.06)
    assert rows["iyy_kgm2"]["value"] == pytest.approx(FRAME_IYY, rel=0.06)
    # the block jackknife's stderr: the residual's noise alone said 0.08 % (ixx) where the error is ~3 %
    assert rows["ixx_kgm2"]["stderr"] > 0.0015 * rows["ixx_kgm2"]["value"]
    assert rows["iyy_kgm2"]["stderr"] > 0.0015 * rows["iyy_kgm2"]["value"]
    path = save_init(init, tmp_path / "mine.toml")
    m = load_model(path)
    assert m.vehicle.values["thrust_coeff"] == pytest.approx(rows["thrust_coeff"]["value"])
    assert "rotor_drag" in m.effects and "battery_sag" in m.effects
    text = path.read_text()
    assert "assumed:" in text and "fitted by quad-sitl model init" in text


def test_a_second_null_flight_accepts_nothing_with_the_init_model_but_not_with_the_thesis_one(init, logs):
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log

    ld = load_log(logs["null_b"])
    assert diagnose(ld, init["model"])["accepted"] == []
    # the thesis model differs from ArduPilot's frame (thrust map): a "hidden effect" it is not
    assert diagnose(ld, None, candidates=["thrust_scale"])["accepted"] == ["thrust_scale"]


@pytest.mark.parametrize("flight", ["wind", "weak_motor"])
def test_injected_effect_found_first_and_its_channels_error_falls_by_half(init, logs, flight):
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log

    injected, want, channels = table.EXPECT[flight]
    ld = load_log(logs[flight])
    d = diagnose(ld, init["model"])
    assert d["accepted"][:1] == [want], d["summary"]
    first = next(r for r in d["ranking"] if r["effect"] == want)
    m2 = init["model"].with_effect(want, dict(first.get("fixed", {}), **first["params"]))
    before, after = table.channel_rms(ld, init["model"], channels), table.channel_rms(ld, m2, channels)
    drops = {c: 1 - after[c] / before[c] for c in channels}
    assert max(drops.values()) >= 0.5 and all(d >= 0.5 for c, d in drops.items() if c in ("acc_x", "acc_y",
                                                                                         "gyr_dot_x", "gyr_dot_y")), drops
    if want == "wind":
        assert first["params"]["speed_m_s"] == pytest.approx(3.0, rel=0.1)
        assert first["params"]["direction_deg"] == pytest.approx(45.0, abs=10.0)
    else:
        assert first["params"]["eps1"] < -0.1 and all(abs(first["params"][f"eps{i}"]) < 0.05 for i in (2, 3, 4))


def test_cli_writes_the_model_and_bad_input_is_one_line_and_exit_2(logs, tmp_path, capsys):
    from quad_sitl.cli.main import main

    out = tmp_path / "mine.toml"
    for argv, what in ((["model", "init", str(tmp_path / "none.bin"), "--out", str(out)], "none.bin"),
                       (["model", "init", str(logs["null_a"]), "--out", str(tmp_path / "no" / "x.toml")], "--out"),
                       (["model", "init", str(logs["null_a"]), "--out", str(out), "--mass-kg", "-1"], "--mass-kg"),
                       (["model", "init", str(logs["null_a"]), "--out", str(out), "--bench", "nope.csv"], "--bench")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:") and what in err[0], err
        assert not out.exists()


def test_rotor_rate_vibration_is_found_at_the_esc_rpm_with_arduPilots_equal_axis_split(init, logs):
    """ArduPilot's SITL adds the same sin(phase) to x, y and z per motor (AP_InertialSensor_SITL
    generate_accel), at ESC RPM / 60 (~83 Hz here) while the init model's map says ~57 Hz, with
    a phase that jitters 12 % per sample. Tracked from the ESC RPM in 1 s segments, the line
    takes at least half of the held-out 1P-band error off each accel channel (the window band
    power alone: 26-28 %), and the axes come out as one shake direction (rotating 0)."""
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log

    d = diagnose(load_log(logs["vibration"]), init["model"])
    assert d["accepted"][:1] == ["vibration"], d["summary"]
    r = d["ranking"][0]
    assert r["rotor_hz_source"] == "ESC telemetry RPM"
    assert 75.0 < r["rotor_hz"][0] < r["rotor_hz"][1] < 92.0
    assert r["params"]["z_ratio"] == pytest.approx(1.0, abs=0.25)
    assert min(r["error_drop_per_channel"][c] for c in ("acc_x", "acc_y", "acc_z")) >= 0.5, r["error_drop_per_channel"]
    assert r["params"]["rotating"] < 0.1
    assert r["tracked"]["rate_hz"] == pytest.approx(400.0, rel=0.01)     # the log's own rate: 83 Hz < Nyquist
    before, after = r["tracked"]["rms_before"], r["tracked"]["rms_after"]
    assert all(after[c] <= 0.5 * before[c] for c in ("acc_x", "acc_y", "acc_z")), (before, after)


def test_with_imu_records_at_25_hz_the_vibration_is_fitted_on_the_imu_batch_sampler(init):
    """LOG_BITMASK without IMU_FAST logs IMU at 25 Hz: an 83 Hz line is gone from it. The batch
    sampler (INS_LOG_BAT_MASK 1: ISBH/ISBD, raw 1 kHz accel and gyro in ~1 s bursts) holds it,
    and the rate decision says which effects it serves."""
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.vibration_fit import fit_vibration
    from quad_sitl.analysis.logdata import load_log

    ld = load_log(logset.logset(["vibration_batch"])["vibration_batch"])
    assert ld.rates["IMU"] < 30.0 and ld.batch_summary()["acc"]["rate_hz"] == pytest.approx(1000.0, rel=0.01)
    d = diagnose(ld, init["model"], candidates=["vibration", "motor_lag", "gyroscopic"])
    assert d["accepted"] == ["vibration"], d["summary"]
    r = d["ranking"][0]
    assert r["rate_hz"] == pytest.approx(1000.0, rel=0.01) and "batch sampler" in r["imu_source"]
    assert min(r["error_drop_per_channel"][c] for c in ("acc_x", "acc_y", "acc_z")) >= 0.5, r["error_drop_per_channel"]
    assert r["params"]["rotating"] < 0.1 and r["params"]["z_ratio"] == pytest.approx(1.0, abs=0.25)
    for name in ("motor_lag", "gyroscopic"):
        assert "IMU at 25" in d["skipped"][name] and "batch sampler" in d["skipped"][name], d["skipped"][name]
    ld.imu_batch = {"acc": [], "gyr": []}      # the same log without its batches: the reason, not a fit
    why = fit_vibration(ld, init["model"])["not_testable"]
    assert "IMU is logged at 25" in why and "no IMU batch sampler" in why, why


def test_the_weak_motors_cg_offset_goes_with_its_command_scaled_as_sitl_scales_it(init, logs):
    """SIM_ENGINE_MUL scales motor 1's PWM, not its thrust: through the thrust curve no one eps
    fits every command, and cg_offset took what was left. With the logged command scaled as
    SITL scales it the init model explains the roll and pitch moments, and neither motor_mismatch
    nor cg_offset is accepted (docs/ardupilot_sitl_diagnosis.md)."""
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log

    ld = load_log(logs["weak_motor"])
    scaled = table.with_sitl_engine_mul(ld)
    gyr = ("gyr_dot_x", "gyr_dot_y")
    before, after = table.channel_rms(ld, init["model"], gyr), table.channel_rms(scaled, init["model"], gyr)
    for c in gyr:
        assert after[c] < 0.01 * before[c], (before, after)
    d = diagnose(scaled, init["model"], candidates=["motor_mismatch", "cg_offset", "thrust_scale"])
    assert d["accepted"] == [], d["summary"]
    low, high = table.thrust_share_of_scaled_command(init["model"])
    assert high - low > 0.03, (low, high)
