"""Model vs log: data layer, predictions, compare at three levels, CLI, report.

Logs come from the emulator itself (scenario runner + FlightLogger into tmp_path), so the
plant is known exactly: the shipped vehicle (thesis_f450: motor lag and battery sag on) is
the "identical model"; examples/models/thesis_model.toml (no effects) is the thesis model.
The figures asserted were measured on these logs (noted per test) with margin.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quad_sitl.analysis.compare import compare, run_compare
from quad_sitl.analysis.logdata import load_log
from quad_sitl.analysis.model import load_model, omega_cmd_array, residuals, save_model
from quad_sitl.errors import InputError
from quad_sitl.scenario.runner import Scenario

ROOT = Path(__file__).resolve().parents[1]
THESIS_MODEL = str(ROOT / "examples" / "models" / "thesis_model.toml")
FAST_LOGS = 442367            # default LOG_BITMASK | ATTITUDE_FAST | IMU_FAST: 400 Hz IMU/ATT/RCOU
NO_RCOUT = 442367 & ~(1 << 10)
CH6 = ("acc_x", "acc_y", "acc_z", "gyr_dot_x", "gyr_dot_y", "gyr_dot_z")


def _fly(tmp_dir: Path, timeline: list, duration: float, bitmask: int = FAST_LOGS, seed: int = 3,
         extra: dict | None = None) -> Path:
    doc = {"name": "t", "duration_s": duration, "seed": seed, "params": {"LOG_BITMASK": bitmask},
           "timeline": timeline, **(extra or {})}
    result = Scenario.from_dict(doc, "test.toml", tmp_dir).run(log_dir=tmp_dir)
    assert result.log_path, result.summary()
    return Path(result.log_path)


def _takeoff(alt: float, pwm: int = 1800) -> list:
    return [{"at_s": 0.5, "mode": "ALT_HOLD"}, {"at_s": 2.0, "action": "arm"},
            {"at_s": 3.0, "action": "rc", "channel": 3, "pwm": pwm},
            {"action": "wait", "until": "altitude", "above_m": alt, "timeout_s": 15.0},
            {"action": "rc", "channel": 3, "pwm": 1500}]


@pytest.fixture(scope="module")
def sysid_log(tmp_path_factory) -> Path:
    """Take off, doublets on roll/pitch/yaw, a short roll chirp, throttle doublet, LAND (~45 s)."""
    d = tmp_path_factory.mktemp("sysid")
    tl = _takeoff(3.0) + [
        {"at_s": 10.0, "action": "rc", "channel": 1, "signal": {"kind": "doublet", "amplitude": 100, "width_s": 0.5}},
        {"at_s": 13.0, "action": "rc", "channel": 2, "signal": {"kind": "doublet", "amplitude": 100, "width_s": 0.5}},
        {"at_s": 16.0, "action": "rc", "channel": 4, "signal": {"kind": "doublet", "amplitude": 200, "width_s": 0.5}},
        {"at_s": 19.0, "action": "rc", "channel": 1, "wait": True,
         "signal": {"kind": "chirp", "amplitude": 80, "f0_hz": 0.5, "f1_hz": 4.0, "duration_s": 8.0}},
        {"at_s": 28.0, "action": "rc", "channel": 3, "signal": {"kind": "doublet", "amplitude": 200, "width_s": 1.0}},
        {"at_s": 32.0, "mode": "LAND"},
        {"action": "wait", "until": "disarmed", "timeout_s": 25.0}]
    return _fly(d, tl, 60.0)


@pytest.fixture(scope="module")
def low_hover_log(tmp_path_factory) -> Path:
    """Take off to ~0.4 m and hover there (inside two rotor diameters, 0.56 m), then LAND.

    Flown with the sticks only (stick arming, mode switch on channel 5: FLTMODE1 = ALT_HOLD,
    FLTMODE6 = LAND), so that the log holds everything a replay needs in RCIN + MODE/ARM.
    """
    d = tmp_path_factory.mktemp("low")
    tl = [{"at_s": 0.5, "action": "rc", "channel": 4, "pwm": 2000},      # yaw right: arm after 2 s
          {"at_s": 3.0, "action": "rc", "channel": 4, "pwm": 1500},
          {"at_s": 3.5, "action": "rc", "channel": 3, "pwm": 1650},
          {"action": "wait", "until": "altitude", "above_m": 0.35, "timeout_s": 10.0},
          {"action": "rc", "channel": 3, "pwm": 1500},
          {"at_s": 16.0, "action": "rc", "channel": 5, "pwm": 1900},     # switch position 6: LAND
          {"action": "wait", "until": "disarmed", "timeout_s": 20.0}]
    return _fly(d, tl, 40.0, extra={"params": {"LOG_BITMASK": FAST_LOGS, "FLTMODE1": 2, "FLTMODE6": 9}})


@pytest.fixture(scope="module")
def slow_log(tmp_path_factory) -> Path:
    """Default LOG_BITMASK: ATT/RCOU at 10 Hz, IMU at 25 Hz; a short hover."""
    d = tmp_path_factory.mktemp("slow")
    return _fly(d, _takeoff(2.0) + [{"at_s": 12.0, "mode": "LAND"}], 14.0, bitmask=180222)


def cli(argv, monkeypatch):
    from quad_sitl.cli import main as cli_main
    from quad_sitl.cli import model as model_cli

    if model_cli not in cli_main.SUBCOMMAND_MODULES:
        monkeypatch.setattr(cli_main, "SUBCOMMAND_MODULES", cli_main.SUBCOMMAND_MODULES + (model_cli,))
    return cli_main.main([str(a) for a in argv])


# --- data layer ----------------------------------------------------------------------------
def test_log_layer_grid_and_bulk_decode_matches_dfreader(sysid_log):
    ld = load_log(sysid_log)
    assert ld.rate_hz == 400.0 and ld.rates["IMU"] == 400.0 and ld.rates["RCOU"] == 400.0
    assert ld.gyro.shape == (len(ld), 3) and ld.pwm.shape == (len(ld), 4) and ld.rot.shape == (len(ld), 3, 3)
    assert ld.truncated_at is None and "SIM" not in ld.raw and "SIM2" not in ld.raw
    assert ld.height_source == "XKF1" and ld.params["LOG_BITMASK"] == FAST_LOGS
    assert np.allclose(np.einsum("nij,nkj->nik", ld.rot[:50], ld.rot[:50]), np.eye(3))
    ref = load_log(sysid_log, decode="dfreader")     # DFReader's own per-message decode
    for msg in ("IMU", "ATT", "RCOU", "BAT", "XKF1"):
        for field, values in ref.raw[msg].items():
            np.testing.assert_array_equal(ld.raw[msg][field], values, err_msg=f"{msg}.{field}")


def test_esc_map_vectorised_matches_scalar():
    from quad_sitl.sim.motors import Esc

    v = load_model().vehicle
    esc = Esc(v.pwm_min_us, v.pwm_max_us, v.cmd_min, v.thrust_expo, v.omega_max_rad_s)
    pwm = np.linspace(900, 2100, 241)[:, None] * np.ones(4)
    np.testing.assert_allclose(omega_cmd_array(v, pwm)[:, 0], [esc.omega_cmd(p) for p in pwm[:, 0]], rtol=1e-12)


def test_truncated_log_reads_what_is_valid(sysid_log, tmp_path):
    data = sysid_log.read_bytes()
    cut = tmp_path / "half.bin"
    cut.write_bytes(data[: len(data) // 2])
    ld = load_log(cut)
    stop = ld.truncated_at
    assert stop is not None and stop["file_bytes"] == len(data) // 2
    assert 0 < stop["offset_bytes"] <= len(data) // 2 and stop["lost_bytes"] < 256
    full = load_log(sysid_log)
    assert 0.4 * full.t_s[-1] < stop["time_s"] < 0.6 * full.t_s[-1]
    assert abs(ld.t_s[-1] - stop["time_s"]) < 0.1
    r = compare(cut, model="thesis_f450")
    assert any("reading stopped at byte" in w for w in r["warnings"])
    assert r["log"]["truncated_at"]["offset_bytes"] == stop["offset_bytes"]


def test_corrupt_bytes_are_skipped_and_reported(sysid_log, tmp_path):
    data = bytearray(sysid_log.read_bytes())
    at = len(data) // 3
    data[at:at + 400] = bytes(range(200)) * 2
    bad = tmp_path / "corrupt.bin"
    bad.write_bytes(bytes(data))
    ld = load_log(bad)
    assert ld.truncated_at["resumed"] and abs(ld.truncated_at["offset_bytes"] - at) < 256
    assert ld.t_s[-1] > 0.9 * load_log(sysid_log).t_s[-1]     # reading went on after the damage


def test_missing_rcou_names_message_and_level(tmp_path, monkeypatch, capsys):
    log = _fly(tmp_path, [{"at_s": 0.5, "mode": "ALT_HOLD"}, {"at_s": 2.0, "action": "arm"}], 4.0,
               bitmask=NO_RCOUT)
    with pytest.raises(InputError) as info:
        compare(log)
    assert "level accel needs IMU and RCOU and ATT; missing RCOU" in str(info.value)
    assert cli(["model", "compare", log], monkeypatch) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "missing RCOU" in err[0]


def test_rate_warning_for_motor_lag_on_a_slow_log(slow_log):
    r = compare(slow_log, model="thesis_f450")
    assert any("motor_lag needs RCOU and IMU well above 50 Hz; this log has RCOU at 10 Hz" in w
               for w in r["warnings"])


# --- predictions ---------------------------------------------------------------------------
def test_identical_model_fits_and_thesis_model_does_not(sysid_log):
    # measured on this log (seed 3): plant model fit acc_z 90.1 %, gyr_dot_x/y/z 98.2/95.4/93.9 %;
    # thesis model 42.7 %, 22.8/17.0/85.9 %; RMS ratios thesis/plant 5.8, 42, 18, 2.3.
    # acc_x/acc_y carry only sensor noise in this flight (no drag in the plant): flagged.
    same = compare(sysid_log, model="thesis_f450")
    ch = same["channels"]
    assert set(CH6) <= set(ch)
    assert ch["acc_z"]["fit_pct"] > 80.0
    for c in ("gyr_dot_x", "gyr_dot_y", "gyr_dot_z"):
        assert ch[c]["fit_pct"] > 88.0, (c, ch[c])
    assert ch["acc_x"]["low_signal"] and not ch["acc_z"]["low_signal"]
    thesis = compare(sysid_log, model=THESIS_MODEL)["channels"]
    # motor lag drives the angular accelerations, battery sag the thrust (acc_z)
    for c, factor in (("gyr_dot_x", 5.0), ("gyr_dot_y", 5.0), ("gyr_dot_z", 1.8), ("acc_z", 3.0)):
        assert thesis[c]["rms"] > factor * ch[c]["rms"], (c, thesis[c]["rms"], ch[c]["rms"])
    assert thesis["acc_z"]["bias"] > 0.2       # sagging voltage: less thrust than the thesis model says


def test_residuals_are_measured_minus_predicted(sysid_log):
    ld = load_log(sysid_log)
    m = load_model("thesis_f450")
    pred = m.predict(ld)
    res = residuals(m, ld, pred)
    np.testing.assert_allclose(res["acc_z"], ld.acc[:, 2] - pred["acc_z"])
    assert set(res) == set(CH6)
    lag = m.with_effect("motor_lag", {"tau_s": 0.08})
    assert lag.effects["motor_lag"]["tau_s"] == 0.08 and m.effects["motor_lag"]["tau_s"] == 0.04
    with pytest.raises(InputError):
        m.with_effect("no_such_effect")


def test_baseline_change_reported(sysid_log):
    # measured: RMS change -83 % acc_z, -98 % gyr_dot_x, -94 % gyr_dot_y; fit +47/+75/+78 points
    r = compare(sysid_log, model="thesis_f450", baseline=THESIS_MODEL)
    assert r["baseline"]["model"]["effects"] == {}
    for c in ("gyr_dot_x", "gyr_dot_y", "acc_z"):
        chg = r["change"][c]
        assert chg["rms_change_pct"] < -60.0 and chg["fit_change_pct"] > 20.0, (c, chg)
        assert r["channels"][c]["change"] == chg


def test_kstep_and_replay_levels(sysid_log):
    # measured: plant model gyr_x/y/z 98.3/97.6/99.6 %, thesis model 26.9/60.8/92.6 % (RMS x42 on gyr_x)
    k = compare(sysid_log, model="thesis_f450", level="kstep", k_s=0.5)
    assert set(k["channels"]) == {"gyr_x", "gyr_y", "gyr_z", "vel_n", "vel_e", "vel_d"}
    assert k["channels"]["gyr_x"]["fit_pct"] > 90.0 and k["k_s"] == 0.5
    kt = compare(sysid_log, model=THESIS_MODEL, level="kstep", k_s=0.5)
    assert kt["channels"]["gyr_x"]["rms"] > 3.0 * k["channels"]["gyr_x"]["rms"]


def test_replay_level_flies_the_logged_sticks(low_hover_log):
    # measured: plant model rcou_1..4 fit 87 %, bias -0.2 us, thesis model 19 %, +8.7 us;
    # alt bias 0.2 m (a hover has no
    # attitude signal to speak of: roll/pitch fit % are flagged low-signal there)
    r = compare(low_hover_log, model="thesis_f450", level="replay")
    ch = r["channels"]
    assert {"roll", "pitch", "yaw", "rate_roll", "rate_pitch", "rate_yaw", "rcou_1", "rcou_4", "alt"} <= set(ch)
    for m in ("rcou_1", "rcou_2", "rcou_3", "rcou_4"):
        assert ch[m]["fit_pct"] > 70.0 and abs(ch[m]["bias"]) < 5.0, (m, ch[m])
    assert abs(ch["alt"]["bias"]) < 0.5
    thesis = compare(low_hover_log, model=THESIS_MODEL, level="replay")["channels"]
    assert thesis["rcou_1"]["bias"] > 3.0      # no battery sag: the thesis model hovers on less PWM


# --- regimes, JSON, report, CLI ---------------------------------------------------------------
def test_regimes_include_near_ground_for_a_low_hover(low_hover_log):
    r = compare(low_hover_log, model="thesis_f450")
    reg = r["regimes"]
    assert set(reg) == {"on_ground", "near_ground", "hover", "climb", "descent", "fast_forward",
                        "high_yaw_rate", "low_battery"}
    assert reg["near_ground"]["duration_s"] > 5.0 and reg["near_ground"]["rms"]["acc_z"] is not None
    assert reg["on_ground"]["samples"] > 0 and reg["fast_forward"]["samples"] == 0


def test_json_contract(sysid_log, monkeypatch, capsys):
    assert cli(["model", "compare", sysid_log, "--model", THESIS_MODEL, "--baseline", "thesis_f450",
                "--json"], monkeypatch) == 0
    out = json.loads(capsys.readouterr().out)       # stdout is JSON only
    assert out["level"] == "accel"
    for c in CH6:
        assert {"fit_pct", "rms", "bias", "whiteness"} <= set(out["channels"][c])
        assert {"outside_frac", "q", "p", "n_eff"} <= set(out["channels"][c]["whiteness"])
    assert "regimes" in out and "worst_windows" in out and "warnings" in out
    assert len(out["worst_windows"]) == 5 and out["worst_windows"][0]["t1_s"] > out["worst_windows"][0]["t0_s"]
    assert set(out["change"]) == set(out["channels"]) and "baseline" in out


def test_report_writes_index_with_images(sysid_log, tmp_path, monkeypatch, capsys):
    d = tmp_path / "rep"
    assert cli(["model", "compare", sysid_log, "--model", "thesis_f450", "--baseline", THESIS_MODEL,
                "--report", d], monkeypatch) == 0
    html = (d / "index.html").read_text()
    assert html.count("<img") >= 8 and "data:image/png;base64," in html and "near_ground" in html
    for name in ("acc_z.png", "gyr_dot_x.png", "regimes.png", "before_after.png"):
        assert (d / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in d.iterdir() if p.name.startswith(".report-")]
    assert "report:" in capsys.readouterr().out


def test_bad_model_files_exit_2_one_line(sysid_log, tmp_path, monkeypatch, capsys):
    typo = tmp_path / "typo.toml"
    typo.write_text(Path(THESIS_MODEL).read_text().replace("mass_kg", "mass_kgg"))
    plus = tmp_path / "plus.toml"
    plus.write_text(Path(THESIS_MODEL).read_text().replace('frame_layout = "quad_x"', 'frame_layout = "quad_plus"'))
    badfx = tmp_path / "fx.toml"
    badfx.write_text(Path(THESIS_MODEL).read_text() + "\n[effects.motor_lag]\ntau_s = 9.0\n")
    for path, fragment in ((typo, "mass_kgg"), (plus, "FRAME_TYPE 1)"), (badfx, "tau_s"),
                           (tmp_path / "missing.toml", "missing.toml")):
        assert cli(["model", "compare", sysid_log, "--model", path], monkeypatch) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:") and fragment in err[0], err
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a log" * 100)
    assert cli(["model", "compare", junk], monkeypatch) == 2
    assert capsys.readouterr().err.startswith("error:")


def test_effects_listing(monkeypatch, capsys):
    assert cli(["model", "effects", "--json"], monkeypatch) == 0
    lib = {e["name"]: e for e in json.loads(capsys.readouterr().out)["effects"]}
    assert len(lib) == 13 and lib["motor_lag"]["params"][0]["units"] == "s"
    assert {"channels", "excited_by", "confused_with"} <= set(lib["ground_effect"])
    assert cli(["model", "effects"], monkeypatch) == 0
    assert "tau_s [s]" in capsys.readouterr().out


def test_thesis_model_is_the_vehicle_without_effects(tmp_path):
    thesis, shipped = load_model(THESIS_MODEL), load_model("thesis_f450")
    assert thesis.effects == {} and thesis.vehicle.values == shipped.vehicle.values
    assert set(shipped.effects) == {"motor_lag", "battery_sag"}
    out = save_model(shipped.with_effect("rotor_drag", {"k_d": 3e-4}), tmp_path / "m.toml", "fitted")
    back = load_model(out)
    assert back.effects["rotor_drag"] == {"k_d": 3e-4} and back.vehicle.values == shipped.vehicle.values


def test_run_compare_returns_series_for_plots(sysid_log):
    result, evs, ld = run_compare(sysid_log, "thesis_f450")
    ev = evs[0]
    assert len(ev.t_s) == len(ld) and set(ev.measured) == set(CH6) and ev.used.sum() == result["samples"]["used"]


def test_help_and_usage_errors(monkeypatch, capsys):
    assert cli(["model", "--help"], monkeypatch) == 0
    assert cli(["model", "compare", "--help"], monkeypatch) == 0
    assert "--baseline" in capsys.readouterr().out
    assert cli(["model", "compare", "x.bin", "--level", "sideways"], monkeypatch) == 2
    assert cli(["model", "compare", "no_such.bin"], monkeypatch) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("error:")
