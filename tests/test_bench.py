"""Bench fit (thesis Chapter 4 / Appendix B): numbers recomputed from the shipped CSV."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest
from scipy import stats

from quad_sitl.analysis import bench
from quad_sitl.cli import bench as bench_cli
from quad_sitl.errors import InputError

CSV = Path(__file__).resolve().parents[1] / "examples" / "bench" / "thesis_appendix_b.csv"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def data():
    return bench.read_bench_csv(CSV)


@pytest.fixture(scope="module")
def report(data):
    return bench.bench_report(data)


def cli(argv: list[str]) -> int:
    # Stand-in for quad_sitl.cli.main: same add_parser / args.func contract.
    parser = argparse.ArgumentParser(prog="quad-sitl")
    bench_cli.add_parser(parser.add_subparsers(required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_csv_has_the_twelve_appendix_b_rows(data):
    assert len(data["omega_sq_rad2_s2"]) == 12
    # Column sums printed under Tables B.1 / B.2.
    assert data["omega_sq_rad2_s2"].sum() == pytest.approx(45194350.24, abs=0.01)
    # The thesis prints sum(y) = 6.49388; its own twelve rows add up to 6.49280.
    assert data["thrust_kgf"].sum() == pytest.approx(6.49280, abs=1e-5)
    assert data["torque_nm"].sum() == pytest.approx(0.03071144, abs=1e-8)
    # torque = V*I*eta/Omega with eta = 0.3 (eq. 4.4.1)
    torque = data["voltage_v"] * data["current_a"] * 0.3 / data["omega_sq_rad2_s2"] ** 0.5
    assert torque == pytest.approx(data["torque_nm"], rel=1e-6)


def test_thrust_fit(report):
    ours = report["thrust"]["ours"]
    assert ours["slope"] == pytest.approx(1.3545e-7, rel=1e-3)
    assert ours["intercept"] == pytest.approx(0.03094, abs=5e-5)
    assert 0.9 < ours["r_squared"] < 1.0
    assert ours["slope_n_per_rad2_s2"] == pytest.approx(1.3545e-7 * 9.80665, rel=1e-3)
    assert ours["n"] == 12


def test_torque_fit_intercept_is_negative_unlike_thesis(report):
    ours = report["torque"]["ours"]
    assert ours["slope"] == pytest.approx(1.70e-9, rel=5e-3)
    assert ours["intercept"] == pytest.approx(-0.00384, abs=5e-5)
    assert report["torque"]["thesis"]["intercept"] == pytest.approx(0.003866275)
    assert 0.9 < ours["r_squared"] < 1.0


def test_stderr_matches_scipy(data):
    fit = bench.linear_fit(data["omega_sq_rad2_s2"], data["thrust_kgf"])
    ref = stats.linregress(data["omega_sq_rad2_s2"], data["thrust_kgf"])
    assert fit.slope_stderr == pytest.approx(ref.stderr, rel=1e-9)
    assert fit.intercept_stderr == pytest.approx(ref.intercept_stderr, rel=1e-9)
    assert fit.r_squared == pytest.approx(ref.rvalue**2, rel=1e-12)


def test_linear_fit_exact_line():
    fit = bench.linear_fit([1.0, 2.0, 3.0, 4.0], [3.0, 5.0, 7.0, 9.0])
    assert fit.slope == pytest.approx(2.0)
    assert fit.intercept == pytest.approx(1.0)
    assert fit.slope_stderr == pytest.approx(0.0, abs=1e-12)
    assert fit.r_squared == pytest.approx(1.0)


def test_thesis_formulas_and_implied_radius(report):
    # Back-solving Table 4.1: C_T implies R ~ 0.060 m, not 0.1397 m.
    assert bench.THESIS_IMPLIED_RADIUS_M == pytest.approx(0.0601, abs=1e-4)
    assert bench.THESIS_IMPLIED_AREA_M2 == pytest.approx(1.364e-3, rel=1e-3)
    # With the implied R and A the thesis slopes give back the printed coefficients.
    assert report["c_t"]["thesis_radius"]["thesis"] == pytest.approx(2.708042e-3, rel=1e-6)
    assert report["c_d"]["thesis_radius"]["thesis"] == pytest.approx(3.41347e-5, rel=1e-6)
    # 11-inch radius, slope in kgf as the thesis did: 1.35949e-7 / (1.225*pi*0.1397^4).
    assert report["c_t"]["radius"]["thesis"] == pytest.approx(9.2748e-5, rel=1e-4)
    assert report["c_t"]["radius"]["ours"] == pytest.approx(9.2406e-5, rel=1e-4)
    # Slope in N: x 9.80665.
    assert report["c_t"]["radius_si_slope"]["ours"] == pytest.approx(9.2406e-5 * 9.80665, rel=1e-4)
    # C_D = 1.70e-9 / (1.225 * 1.364e-3 * 0.1397 / 2)
    assert report["c_d"]["radius"]["ours"] == pytest.approx(1.4567e-5, rel=1e-3)


def test_report_is_json_serialisable(report):
    again = json.loads(json.dumps(report))
    assert again["thesis_table_4_1"]["C_T"] == 2.708042e-3
    assert again["thesis_table_4_1"]["m_D"] == 1.71363e-9


def test_non_numeric_cell_names_line_and_column(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# comment\nomega_sq_rad2_s2,thrust_kgf,torque_nm\n"
                   "1e6,0.1,0.001\n2e6,abc,0.002\n3e6,0.3,0.003\n")
    with pytest.raises(InputError) as err:
        bench.read_bench_csv(bad)
    assert err.value.source == f"{bad}:4"  # line 4 of the file, comment counted
    assert err.value.key == "thrust_kgf"
    assert err.value.value == "abc"
    assert f"{bad}:4: thrust_kgf" in str(err.value)


def test_missing_column_and_too_few_rows(tmp_path):
    no_torque = tmp_path / "a.csv"
    no_torque.write_text("omega_sq_rad2_s2,thrust_kgf\n1,2\n2,3\n3,4\n")
    with pytest.raises(InputError, match="torque_nm"):
        bench.read_bench_csv(no_torque)
    short = tmp_path / "b.csv"
    short.write_text("omega_sq_rad2_s2,thrust_kgf,torque_nm\n1,2,3\n2,3,4\n")
    with pytest.raises(InputError) as err:
        bench.read_bench_csv(short)
    assert err.value.key == "rows" and err.value.value == 2


def test_run_missing_file_returns_2_with_one_stderr_line(tmp_path, capsys):
    missing = tmp_path / "nope.csv"
    assert cli(["bench", "fit", str(missing), "--plot", str(tmp_path / "p.png")]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert len(err.splitlines()) == 1
    assert err.startswith("error: ") and "nope.csv" in err
    assert not (tmp_path / "p.png").exists()


def test_run_writes_png_and_prints_table(tmp_path, capsys):
    plot = tmp_path / "fit.png"
    assert cli(["bench", "fit", str(CSV), "--plot", str(plot)]) == 0
    assert plot.read_bytes()[:8] == PNG_SIGNATURE
    assert plot.stat().st_size > 10_000  # a real two-panel figure, not an empty file
    assert list(tmp_path.iterdir()) == [plot]  # no temp file left behind
    out = capsys.readouterr().out
    assert "1.35448e-07" in out and "1.35949e-07" in out


def test_run_default_plot_path_is_cwd(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli(["bench", "fit", str(CSV), "--json"]) == 0
    assert (tmp_path / "bench_fit.png").read_bytes()[:8] == PNG_SIGNATURE
    assert json.loads(capsys.readouterr().out)["plot"] == "bench_fit.png"


def test_run_json_output(tmp_path, capsys):
    rc = cli(["bench", "fit", str(CSV), "--json", "--radius-m", "0.06", "--plot", str(tmp_path / "x.png")])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"inputs", "thrust", "torque", "c_t", "c_d", "thesis_table_4_1", "plot"} <= doc.keys()
    assert doc["inputs"]["radius_m"] == 0.06
    assert doc["thrust"]["ours"]["slope"] == pytest.approx(1.3545e-7, rel=1e-3)
    expected_ct = doc["thrust"]["ours"]["slope"] / (1.225 * math.pi * 0.06**4)
    assert doc["c_t"]["radius"]["ours"] == pytest.approx(expected_ct, rel=1e-12)


def test_run_rejects_bad_radius(tmp_path, capsys):
    assert cli(["bench", "fit", str(CSV), "--radius-m", "-1", "--plot", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--radius-m" in err
