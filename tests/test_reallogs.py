"""The model tools on real ArduCopter logs (../shared/reallogs/, see its PROVENANCE.md).

The logs are read from the shared folder, never copied into the repository; each test skips
with the reason when its log is absent. Figures asserted were read off the logs (noted per
test).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sitl_logs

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


# --- ArduPilot 4.5.7 SITL logs, made at test time (tools/sitl_rate_log.py, cached) -------------------
def _sitl_tool():
    mod = sitl_logs.tool("sitl_rate_log")
    why = mod.available()
    if why:
        pytest.skip(why)
    sitl_logs.wait()                  # the suite flies them in the background (tests/sitl_logs.py)
    return mod


@pytest.fixture(scope="module")
def sensors_log() -> Path:
    """Rangefinder 15 cm above the ground at rest (SITL sonar, RNGFND1_GNDCLEAR 15), IMU batch sampler on."""
    return _sitl_tool().rate_log(sitl_logs.SENSORS)


@pytest.fixture(scope="module")
def rate_log() -> Path:
    """RATE/IMU/ATT at 400 Hz, RCOU/RCIN/MOTB at 10 Hz, ESC telemetry at 100 Hz; no batch sampler."""
    return _sitl_tool().rate_log({})


# --- 3. RFND is the raw range ------------------------------------------------------------------------
def test_rangefinder_height_subtracts_the_resting_reading(sensors_log):
    ld = load_log(sensors_log)
    assert ld.height_source == "RFND"
    raw = ld.raw["RFND"]["Dist"][ld.raw["RFND"]["t_s"] < ld.arm_time_s()]
    assert np.median(raw) == pytest.approx(0.14, abs=0.02)       # the sensor sits 15 cm up
    assert ld.rfnd_offset_m == pytest.approx(np.median(raw))
    rest = ld.t_s < ld.arm_time_s()
    assert abs(np.median(ld.height_agl_m[rest])) < 0.01          # was 0.14 m: never "on the ground"
    # in the hover (doublets, ~2 m): within 0.15 m of the EKF height above the pre-arm point
    ekf = -ld.pos_ned[:, 2] - np.median(-ld.pos_ned[rest, 2])
    high = ekf > 1.5
    assert high.sum() > 2000 and abs(np.median(ld.height_agl_m[high] - ekf[high])) < 0.15


def test_rangefinder_without_a_resting_reading_uses_gndclear(sensors_log):
    from quad_sitl.analysis.logdata import LogData

    ld = load_log(sensors_log)
    raw = {k: dict(v) for k, v in ld.raw.items()}
    keep = raw["RFND"]["t_s"] > ld.arm_time_s() + 3.0            # only readings in flight
    raw["RFND"] = {k: v[keep] for k, v in raw["RFND"].items()}
    ld2 = LogData(ld.path, raw, ld.params, None, ld.file_bytes)
    assert ld2.rfnd_offset_m == pytest.approx(0.15) and "RNGFND1_GNDCLEAR" in ld2.rfnd_offset_source


# --- 7. old and odd logs -------------------------------------------------------------------------------
def test_timems_log_is_read_and_refused_for_its_missing_rcou():
    from quad_sitl.errors import InputError

    ld = load_log(real(LOG_313))          # 3.1.3: TimeMS, CURR, no RCOU (LOG_BITMASK 958)
    assert ld.rates["IMU"] == pytest.approx(50.0, abs=1.0) and ld.rates["ATT"] == pytest.approx(10.0, abs=0.5)
    assert ld.t_s[-1] - ld.t_s[0] > 300.0
    # CURR in centivolts: a 4S pack, 16.4 V at the start, 14.85 V at the end
    assert ld.battery_source == "CURR" and ld.voltage_v[0] == pytest.approx(16.4)
    assert 13.2 < np.median(ld.voltage_v) < 16.8 and ld.params["BATT_CAPACITY"] == 6000.0
    with pytest.raises(InputError) as e:
        ld.require("accel")
    assert "missing RCOU (LOG_BITMASK 958 has no RCOUT bit, 1024" in str(e.value)


def test_an_all_ground_log_gets_a_clear_message_not_a_numpy_error():
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.errors import InputError

    with pytest.raises(InputError, match=r"0 airborne samples in 0\.\d s of log.*at least a few seconds of flight"):
        diagnose(load_log(real(LOG_462)))


def test_a_plus_log_needs_a_plus_model_and_is_read_with_its_layout(tmp_path):
    from quad_sitl.analysis.compare import compare
    from quad_sitl.errors import InputError

    path = real(LOG_PLUS)
    with pytest.raises(InputError, match=r"QUAD/PLUS \(FRAME_CLASS 1, FRAME_TYPE 0\).*--model.*quad_plus"):
        compare(path)
    text = (ROOT / "examples" / "models" / "thesis_model.toml").read_text()
    plus = tmp_path / "plus.toml"
    plus.write_text(text.replace('frame_layout = "quad_x"', 'frame_layout = "quad_plus"'))
    out = compare(path, model=str(plus))
    assert out["samples"]["used"] == 0 and any("never left the ground" in w for w in out["warnings"])


def test_a_hexa_log_is_refused_naming_its_frame():
    from quad_sitl.analysis.logdata import LogData
    from quad_sitl.analysis.model import log_frame
    from quad_sitl.errors import InputError

    ld = load_log(real(LOG_462))
    hexa = LogData(ld.path, ld.raw, dict(ld.params, FRAME_CLASS=2.0), None, ld.file_bytes)
    with pytest.raises(InputError, match=r"FRAME_CLASS: got '2 \(HEXA\)'.*no --model can read"):
        log_frame(hexa)


# --- 4. the IMU batch sampler ----------------------------------------------------------------------------
def test_batch_sampler_is_read_from_a_real_46_log():
    ld = load_log(real(LOG_462))
    assert ld.rates["IMU"] < 60.0                      # IMU records: 20 in 0.4 s
    (seg,) = ld.imu_batch["gyr"]                       # one gyro batch, cut by the 80 kB truncation
    assert seg["rate_hz"] == pytest.approx(2000.3, abs=0.1) and len(seg["t_s"]) == 576
    assert np.allclose(np.diff(seg["t_s"]), 1.0 / seg["rate_hz"])
    # at rest: the same gyro as the (filtered) IMU records, 2 kHz instead of 25 Hz
    imu = np.column_stack([ld.raw["IMU"][f"Gyr{a}"] for a in "XYZ"])
    assert np.abs(seg["xyz"].mean(0) - imu.mean(0)).max() < 0.003
    assert ld.summary()["imu_batch"] == {"gyr": {"batches": 1, "seconds": 0.29, "rate_hz": 2000.3}}


def test_batch_sampler_accel_matches_the_imu_on_a_sitl_log(sensors_log):
    ld = load_log(sensors_log)
    acc = ld.imu_batch["acc"]
    assert len(acc) >= 10 and all(abs(g["rate_hz"] - 1000.0) < 1.0 for g in acc)
    first = acc[0]                                     # on the ground, around arming
    assert first["t_s"][-1] < ld.arm_time_s() + 0.2
    sel = (ld.raw["IMU"]["t_s"] >= first["t_s"][0]) & (ld.raw["IMU"]["t_s"] <= first["t_s"][-1])
    assert np.median(first["xyz"][:, 2]) == pytest.approx(np.median(ld.raw["IMU"]["AccZ"][sel]), abs=0.05)


# --- 5. motor commands at the RATE rate ------------------------------------------------------------------
def test_motor_commands_rebuilt_from_rate_match_rcou_and_improve_the_fit(rate_log):
    from quad_sitl.analysis.compare import compare
    from quad_sitl.analysis.logdata import LogData

    ld = load_log(rate_log)
    info = ld.pwm_info
    assert info["source"] == "RATE" and info["logged_rate_hz"] == pytest.approx(10.0, abs=0.1)
    assert ld.rates["RCOU"] == pytest.approx(400.0, abs=1.0)
    # at the 10 Hz RCOU stamps: measured 2.0-2.1 us RMS, 95 % within 1 us (PWM is whole us)
    assert info["rebuild_checked"] > 150 and info["rebuild_rms_us"] < 4.0 and info["rebuild_p95_us"] <= 1.5
    raw = dict(ld.raw)
    raw["RCOU"] = raw.pop("RCOU_LOGGED")
    held = LogData(ld.path, raw, ld.params, None, ld.file_bytes)
    new, old = compare(ld), compare(held)
    # the thesis model on this vehicle: angular-acceleration RMS with 400 Hz commands over 10 Hz.
    # ArduPilot's SITL flight is paced by the wall clock, so each cold run flies it a little
    # differently: five flights gave x 0.41-0.66, y 0.45-0.60, z 0.47-0.76 (fit % x -10 -> 40)
    for ch, most in (("gyr_dot_x", 0.8), ("gyr_dot_y", 0.8), ("gyr_dot_z", 0.85)):
        assert new["channels"][ch]["rms"] < most * old["channels"][ch]["rms"], ch
    assert not any("RCOU at 10 Hz" in w for w in new["warnings"])
    assert any("RCOU at 10 Hz" in w for w in old["warnings"])


def test_a_rate_log_at_10_hz_says_why_the_commands_are_not_rebuilt():
    ld = load_log(real(LOG_364))
    assert ld.pwm_info["source"] == "RCOU"
    assert ld.pwm_info["why"] == "RCOU at 10 Hz and RATE at 10 Hz: the motor commands cannot be rebuilt above 10 Hz"


# --- 6. what the rates can identify ---------------------------------------------------------------------
def test_effects_the_rates_cannot_identify_are_named_and_never_fitted():
    from quad_sitl.analysis.diagnose import diagnose

    ld = load_log(real(LOG_364))         # IMU 25 Hz, RCOU and RATE 10 Hz
    out = diagnose(ld, str(ROOT / "examples" / "models" / "thesis_model.toml"))   # no effects: all candidates
    ident = out["identifiability"]
    assert not ident["motor_lag"]["identifiable"] and "well above 50 Hz" in ident["motor_lag"]["why"]
    assert not ident["gyroscopic"]["identifiable"] and "IMU at 25 Hz" in ident["gyroscopic"]["why"]
    for name in ("torque_scale", "cg_offset"):       # only angular-acceleration channels
        assert not ident[name]["identifiable"] and "cannot resolve the angular accelerations" in ident[name]["why"]
        assert name in out["skipped"] and name not in [r["effect"] for r in out["ranking"]]
    assert ident["thrust_scale"]["identifiable"] and ident["thrust_scale"]["channels_used"] == ["acc_z"]
    assert ident["thrust_scale"]["channels_unresolved"] == ["gyr_dot_x", "gyr_dot_y"]
    for r in out["ranking"]:              # no fit used an unresolved channel
        if "channels_changed" in r:
            assert not set(r["channels_changed"]) & {"gyr_dot_x", "gyr_dot_y", "gyr_dot_z"}, r["effect"]
    assert not out["accepted"]
    assert any(w.startswith("channels gyr_dot_x, gyr_dot_y, gyr_dot_z are not fitted") for w in out["warnings"])


def test_a_400_hz_rate_log_can_identify_motor_lag(rate_log):
    ld = load_log(rate_log)
    assert ld.channel_limits() == {}
    ident = ld.identifiability({"motor_lag": ("gyr_dot_x",), "gyroscopic": ("gyr_dot_x",)})
    assert ident["motor_lag"]["identifiable"] and ident["gyroscopic"]["identifiable"]
    assert ld.esc_rpm is None and "0 RPM while the motors run" in ld.esc_rpm_note   # SITL JSON frame
    assert ld.rates["ESC1"] == pytest.approx(100.0, abs=1.0)


def test_fit_refuses_an_effect_the_log_cannot_identify():
    from quad_sitl.analysis.fit import fit_effect
    from quad_sitl.errors import InputError

    with pytest.raises(InputError, match=r"--effect: got 'motor_lag', expected an effect this log can identify"):
        fit_effect(load_log(real(LOG_364)), None, "motor_lag")


# --- 8. the wrong-vehicle warning ------------------------------------------------------------------------
def test_compare_warns_when_the_log_is_another_vehicle():
    from quad_sitl.analysis.compare import compare

    out = compare(real(LOG_364))
    (w,) = [w for w in out["warnings"] if w.startswith("this log looks like another vehicle")]
    # measured: hover at 39 % of 1094..1934 us (1420 us) vs 59 % for the thesis model; acc_z -4.47
    assert "hovers at 39 % of the PWM range" in w and "needs 59 %" in w
    assert "acc_z is off by -4.4" in w and "quad-sitl model init LOG" in w and "--model" in w


def test_no_wrong_vehicle_warning_on_the_models_own_vehicle(tmp_path):
    from quad_sitl.analysis.compare import compare
    from quad_sitl.scenario.runner import Scenario

    doc = {"name": "hover", "duration_s": 16.0, "seed": 2, "params": {"LOG_BITMASK": 442367},
           "timeline": [{"at_s": 0.5, "mode": "ALT_HOLD"}, {"at_s": 2.0, "action": "arm"},
                        {"at_s": 3.0, "action": "rc", "channel": 3, "pwm": 1800},
                        {"action": "wait", "until": "altitude", "above_m": 2.0, "timeout_s": 15.0},
                        {"action": "rc", "channel": 3, "pwm": 1500}]}
    log = Scenario.from_dict(doc, "hover.toml", tmp_path).run(log_dir=tmp_path).log_path
    out = compare(log)
    assert not any("another vehicle" in w for w in out["warnings"]), out["warnings"]
    assert abs(out["channels"]["acc_z"]["bias"]) < 0.3


# --- 9. every real log through the CLI -------------------------------------------------------------------
REAL_LOGS = sorted(p.name for p in REAL.glob("*") if p.suffix.lower() == ".bin") if REAL.is_dir() else []


@pytest.mark.parametrize("name", REAL_LOGS or ["(none)"])
def test_every_real_log_gives_a_result_or_a_one_line_reason(name, tmp_path, capsys):
    """compare (with its report), diagnose and fit: exit 0, or 2 with one `error:` line; never a
    traceback or a numpy / Runtime warning."""
    import gc
    import warnings

    from quad_sitl.cli import main as cli_main

    path = real(name)
    runs = (["model", "compare", path, "--report", tmp_path / "report"], ["model", "compare", path, "--json"],
            ["model", "diagnose", path, "--json"],
            ["model", "fit", path, "--effect", "thrust_scale", "--out", tmp_path / "fit.toml"])
    for argv in runs:
        gc.collect()        # earlier tests' garbage (a SITL run's socket) must not warn in here
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rc = cli_main.main([str(a) for a in argv])
            gc.collect()    # what this command left open warns now, inside the check
        out, err = capsys.readouterr()
        what = f"{' '.join(map(str, argv[:2]))} {name}"
        assert not caught, (what, [str(w.message) for w in caught])
        assert "Traceback" not in err and "Warning" not in err, (what, err)
        assert rc in (0, 2), (what, rc, err)
        if rc == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: "), (what, err)
        elif "--json" in argv:
            import json
            json.loads(out)


def test_a_real_log_cut_after_a_few_records_is_refused_in_one_line(tmp_path):
    from quad_sitl.analysis.compare import compare
    from quad_sitl.errors import InputError

    cut = tmp_path / "cut.bin"
    cut.write_bytes(real(LOG_462).read_bytes()[:49635])    # 2 IMU records: the derivative needs 5
    with pytest.raises(InputError, match=r"got '1 samples \(0\.00 s\) where IMU, ATT, RCOU overlap', "
                                         r"expected a log with more than 5 samples"):
        compare(cut)
