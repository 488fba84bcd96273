"""Hidden-effect suite (issue 4): logs flown with an effect ON in the plant and OFF in the
model must be diagnosed, fitted and confirmed; null logs must accept nothing.

The cases (plant effects, truths, manoeuvres, affected channels) live in
tools/hidden_effect_table.py, which also writes the measured table to
docs/hidden_effects.md. All logs are flown once per session (module fixture, 2 worker
processes, fixed seeds, a temp dir) and the table is printed (pytest -s shows it).

| Case | Required result |
|---|---|
| Every single effect of the library | The right effect ranks first and is accepted |
| Fitted parameters | Within 15 % of the truth |
| Affected channels after `fit` | Error falls by >= 50 % |
| Null logs (no hidden effect) | No effect accepted |
| Pairs of hidden effects | Both in the top three |
| Ground effect, 2 and 5 cm of height noise | Gain within 8 % of the truth and 2 % of the noise-free fit, error within 2 stderr |
| Two effects on one channel (battery sag + ground effect) | Both accepted, ground effect k within 15 %, v_ref within 0.1 % |
| Pure hover with a CG offset | (cg_offset, motor_mismatch) not separable |
| An effect outside the library | No library effect accepted (or low confidence); the correlated variable named |
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from quad_sitl.cli.main import main
from quad_sitl.sim.effects import REGISTRY

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("hidden_effect_table", ROOT / "tools" / "hidden_effect_table.py")
H = importlib.util.module_from_spec(_spec)
sys.modules["hidden_effect_table"] = H        # the worker processes pickle its functions by name
_spec.loader.exec_module(H)

SINGLE = [c for c, s in H.CASES.items() if s.get("kind", "single") == "single"]
PAIRS = [c for c, s in H.CASES.items() if s.get("kind") == "pair"]
NULLS = [c for c, s in H.CASES.items() if s.get("kind") == "null"]
JOINT = [c for c, s in H.CASES.items() if s.get("kind") == "joint"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("hidden_logs")
    res = H.run_all(jobs=2, out_dir=str(out))
    print("\n" + H.table(res))
    return res


def _why(row) -> str:
    return f"{row['case']}: ranking {row['ranking'][:4]}, accepted {row['accepted']}, {row['summary']}"


def test_every_library_effect_has_a_case():
    assert set(SINGLE) == set(REGISTRY), set(REGISTRY) ^ set(SINGLE)
    assert "roll_yaw_coupling" not in REGISTRY      # the test-only effect never stays registered


@pytest.mark.parametrize("case", SINGLE)
def test_hidden_effect_ranks_first_and_is_accepted(results, case):
    row = results[case]
    assert row["ranking"][0] == case, _why(row)
    assert case in row["accepted"], _why(row)


@pytest.mark.parametrize("case", SINGLE)
def test_fitted_parameters_within_15_percent(results, case):
    row = results[case]
    assert row["param_error"] <= H.PARAM_TOL, (row["fitted"], row["truth"], row["param_errors"])


@pytest.mark.parametrize("case", SINGLE)
def test_affected_channels_error_falls_after_fit(results, case):
    row = results[case]
    assert row["error_drop_min"] >= H.DROP_MIN, row["error_drop"]


@pytest.mark.parametrize("case", NULLS)
def test_null_log_accepts_nothing(results, case):
    row = results[case]
    assert row["accepted"] == [], _why(row)
    assert "no missing effect found" in row["summary"]


@pytest.mark.parametrize("case", PAIRS)
def test_pair_both_in_top_three(results, case):
    row = results[case]
    for name in row["hidden"]:
        assert name in row["top3"], _why(row)


@pytest.mark.parametrize("case", JOINT)
def test_two_effects_on_one_channel_are_both_accepted_and_sized(results, case):
    """Battery sag and ground effect both act on acc_z. Fitted against battery sag's frozen
    values (which had taken the ground effect's mean: v_ref 12.574 V), ground effect came out
    at k = 0.34 for a true 2.0 and was rejected; fitted jointly, both are found and sized."""
    row = results[case]
    assert set(row["hidden"]) <= set(row["accepted"]), _why(row)
    for name, tol in H.CASES[case]["tol"].items():
        assert row["param_errors"][name] <= tol, (name, row["fitted"], row["truth"])


def test_ground_effect_gain_unbiased_under_height_noise_with_honest_stderr(results):
    """2 and 5 cm of white noise on the logged height (4 seeds each): fitted on the raw height
    the gain came out +6.7 % and +22 % high with a stderr 5x smaller than its error; on the
    height fused with the vertical acceleration the noise moves it by < 2 % and the error
    stays within 2 stderr. The stderr (block jackknife) stays informative: <= 15 % of k (over
    five flight seeds the noise-free k spread by 0.14, 7 %)."""
    rows = results["ground_effect"]["height_noise"]
    truth = H.CASES["ground_effect"]["hidden"]["ground_effect"]["k"]
    clean = rows[0]["k"]
    for sigma in H.HEIGHT_NOISE_M:
        sel = [r for r in rows if r["sigma_m"] == sigma]
        mean = sum(r["k"] for r in sel) / len(sel)
        assert abs(mean / truth - 1.0) <= 0.08, (sigma, sel)
        assert abs(mean / clean - 1.0) <= 0.02, (sigma, clean, sel)        # what the noise adds
        assert all(abs(r["k"] - truth) <= 2.0 * r["k_se"] for r in sel), (sigma, sel)
        assert all(r["k_se"] <= 0.15 * truth for r in sel), (sigma, sel)
        assert all(abs(r["sigma_found_m"] / sigma - 1.0) <= 0.15 for r in sel), (sigma, sel)


def test_pure_hover_cg_offset_and_motor_mismatch_not_separable(results):
    row = results["confounded:cg_offset@pure_hover"]
    assert any(set(p) == {"cg_offset", "motor_mismatch"} for p in row["not_separable"]), _why(row)


def test_effect_outside_the_library_is_not_invented(results):
    row = results["outside:roll_yaw_coupling"]
    low = all(c == "low" for c in row["confidence"].values())
    assert row["accepted"] == [] or low, _why(row)
    ch, var = H.CASES[row["case"]]["expect_unexplained"]
    assert any(u["channel"] == ch and u["correlates_with"] == var for u in row["unexplained"]), row["unexplained"]


def test_cli_fit_writes_a_model_that_flies_and_the_error_falls(results, tmp_path, capsys):
    from quad_sitl.analysis.compare import compare
    from quad_sitl.vehicle import load_vehicle

    log = results["thrust_scale"]["log"]
    out = tmp_path / "m2.toml"
    assert main(["model", "fit", log, "--effect", "thrust_scale", "--model", str(H.THESIS_MODEL),
                 "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert abs(res["params"]["scale"] + 0.08) < 0.012 and res["out"] == str(out)
    text = out.read_text()
    assert "[effects.thrust_scale]" in text and "fitted by quad-sitl model fit from" in text
    assert load_vehicle(str(out)).effects["thrust_scale"]["scale"] == pytest.approx(res["params"]["scale"])
    cmp = compare(log, model=str(out), baseline=str(H.THESIS_MODEL))
    assert cmp["channels"]["acc_z"]["change"]["rms_change_pct"] <= -50.0, cmp["channels"]["acc_z"]


def test_cli_diagnose_json_contract(results, capsys):
    log = results["cg_offset"]["log"]
    assert main(["model", "diagnose", log, "--model", str(H.THESIS_MODEL), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"ranking", "not_separable", "unexplained"}
    top = out["ranking"][0]
    assert set(top) >= {"effect", "accepted", "params", "stderr", "explained", "delta_bic", "error_drop"}
    assert top["effect"] == "cg_offset" and top["accepted"] is True
    assert all(0.0 <= r["explained"] <= 1.0 and 0.0 <= r["error_drop"] <= 1.0 for r in out["ranking"])
    assert main(["model", "diagnose", log, "--model", str(H.THESIS_MODEL)]) == 0
    assert "cg_offset" in capsys.readouterr().out


def test_cli_bad_input_is_one_error_line_and_exit_2(results, tmp_path, capsys):
    log = results["cg_offset"]["log"]
    bad_model = tmp_path / "bad.toml"
    bad_model.write_text("name = 'x'\n[frame]\nmass_kg = -1\n")
    cases = [["model", "diagnose", str(tmp_path / "missing.bin")],
             ["model", "diagnose", log, "--model", str(bad_model)],
             ["model", "fit", log, "--effect", "no_such_effect", "--out", str(tmp_path / "o.toml")],
             ["model", "fit", log, "--effect", "wind", "--model", str(H.THESIS_MODEL), "--out", str(tmp_path / "w.toml")]]
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(b"\x00\x01not a log" * 100)
    cases.append(["model", "diagnose", str(garbage)])
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: "), (argv, err)
        assert "Traceback" not in err[0]
