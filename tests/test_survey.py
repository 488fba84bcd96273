"""Solar-farm survey: the planner's geometry and the CAM-record coverage check (no flight)."""

from __future__ import annotations

import math

import pytest

from quad_sitl.errors import InputError
from quad_sitl.geo import latlon_from_ne
from quad_sitl.survey.coverage import Shot, coverage_report, footprint_ac
from quad_sitl.survey.plan import SurveySpec, plan_survey
from pymavlink.dialects.v20 import ardupilotmega as C

HOME = (-35.363261, 149.165230)


def farm(ne_corners, **kw) -> SurveySpec:
    corners = tuple(latlon_from_ne(*HOME, n, e) for n, e in ne_corners)
    return SurveySpec(corners, **{"row_pitch_m": 6.0, "alt_m": 20.0, **kw})


# a 80 x 40 m field whose rows run east-west, 20 m north of home
FIELD = ((20, 10), (20, 90), (60, 90), (60, 10))


def ideal_shots(plan, alt_m=None, roll_deg=0.0, drop_line=None):
    """Pictures exactly where the plan fires them, level, heading along each line."""
    yaw = math.degrees(math.atan2(plan.frame.along[1], plan.frame.along[0]))
    shots = []
    for i, ln in enumerate(plan.lines):
        if i == drop_line:
            continue
        n = int((ln.a_end_m - ln.a_start_m) // plan.spec.trigger_dist_m) + 1
        for k in range(n):
            lat, lon = plan.frame.to_latlon(ln.a_start_m + k * plan.spec.trigger_dist_m, ln.c_m)
            shots.append(Shot(float(len(shots)), lat, lon, alt_m or plan.spec.alt_m, roll_deg, 0.0, yaw))
    return shots


def test_rows_lines_and_footprint_follow_the_geometry():
    spec = farm(FIELD)
    plan = plan_survey(spec)
    # 40 m across at a 6 m pitch: rows at 3, 9, ..., 33 m (the next, 39 m, would stick out)
    assert [round(r.c_m, 6) for r in plan.rows] == [3.0, 9.0, 15.0, 21.0, 27.0, 33.0]
    assert all(abs(r.length_m - 80.0) < 0.01 for r in plan.rows)
    w = 2 * 20.0 * math.tan(math.radians(35.0 / 2))
    assert spec.footprint_cross_m == pytest.approx(w)
    along = 2 * 20.0 * math.tan(math.radians(27.0 / 2))
    assert spec.trigger_dist_m == pytest.approx(along * 0.3 - 2 * 20.0 * math.tan(math.radians(1.5)))
    gaps = [b.c_m - a.c_m for a, b in zip(plan.lines, plan.lines[1:])]
    assert gaps and all(g == pytest.approx(w * 0.4) for g in gaps)
    # every row lies inside some line's footprint band
    assert all(any(abs(r.c_m - ln.c_m) <= w / 2 for ln in plan.lines) for r in plan.rows)
    # lines start and end half a footprint beyond the rows
    assert plan.lines[0].a_start_m == pytest.approx(-spec.footprint_along_m / 2, abs=0.01)


def test_mission_is_takeoff_speed_lines_with_triggers_then_rtl():
    plan = plan_survey(farm(FIELD, speed_m_s=5.0))
    cmds = [it["command"] for it in plan.items]
    assert cmds[:2] == [C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_DO_CHANGE_SPEED]
    assert cmds[-1] == C.MAV_CMD_NAV_RETURN_TO_LAUNCH
    assert plan.items[1]["param2"] == 5.0
    body = cmds[2:-1]
    assert body == [C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_DO_SET_CAM_TRIGG_DIST] * 2 * len(plan.lines)
    on = [it["param1"] for it in plan.items[3:-1:4]]
    off = [it["param1"] for it in plan.items[5:-1:4]]
    assert all(v == pytest.approx(plan.spec.trigger_dist_m) for v in on) and off == [0.0] * len(plan.lines)
    # lawnmower: the second line is flown the other way
    a = [plan.frame.to_ac(it["x"] * 1e-7, it["y"] * 1e-7)[0] for it in plan.items if it["command"] == C.MAV_CMD_NAV_WAYPOINT]
    assert a[1] > a[0] and a[3] < a[2]


def test_ideal_pictures_cover_every_row_with_the_requested_overlap():
    plan = plan_survey(farm(FIELD))
    report = coverage_report(plan, ideal_shots(plan))
    assert report["ok"], report["rows"]
    assert all(r["coverage"] > 0.999 for r in report["rows"])
    # pictures taken level overlap by more than asked: the spacing leaves room for tilt
    planned = 1.0 - plan.spec.trigger_dist_m / plan.spec.footprint_along_m
    assert all(r["front_overlap_min"] == pytest.approx(planned, abs=0.01) for r in report["rows"])
    assert planned > 0.75
    assert report["side_overlap_min"] == pytest.approx(0.6, abs=0.01)


def test_a_missing_line_leaves_rows_uncovered():
    plan = plan_survey(farm(FIELD))
    report = coverage_report(plan, ideal_shots(plan, drop_line=len(plan.lines) - 1))
    assert not report["ok"]
    assert not report["rows"][-1]["ok"] and report["rows"][-1]["coverage"] < 0.5
    assert report["rows"][0]["ok"]


def test_flying_too_low_loses_the_overlap():
    plan = plan_survey(farm(FIELD))
    report = coverage_report(plan, ideal_shots(plan, alt_m=12.0))   # footprints 40 % smaller
    assert not report["ok"]
    assert min(r["front_overlap_min"] for r in report["rows"]) < 0.6


def test_footprint_is_the_fov_rectangle_and_moves_with_roll():
    plan = plan_survey(farm(FIELD))
    spec = plan.spec
    lat, lon = plan.frame.to_latlon(40.0, 20.0)
    yaw = math.degrees(math.atan2(plan.frame.along[1], plan.frame.along[0]))
    level = footprint_ac(plan, Shot(0.0, lat, lon, 20.0, 0.0, 0.0, yaw))
    a = [p[0] for p in level]
    c = [p[1] for p in level]
    assert max(a) - min(a) == pytest.approx(spec.footprint_along_m, rel=1e-6)
    assert max(c) - min(c) == pytest.approx(spec.footprint_cross_m, rel=1e-6)
    rolled = footprint_ac(plan, Shot(0.0, lat, lon, 20.0, 10.0, 0.0, yaw))
    shift = sum(p[1] for p in rolled) / 4 - sum(c) / 4
    assert abs(shift) > 20.0 * math.tan(math.radians(10.0)) * 0.9      # the picture slides sideways


@pytest.mark.parametrize("kw, key", [({"alt_m": 500.0}, "alt_m"), ({"front_overlap": 1.2}, "front_overlap"),
                                     ({"row_pitch_m": 0.0}, "row_pitch_m")])
def test_bad_spec_names_the_key(kw, key):
    with pytest.raises(InputError) as err:
        farm(FIELD, **kw)
    assert err.value.key == key


def test_non_convex_farm_is_refused():
    with pytest.raises(InputError) as err:
        plan_survey(farm(((20, 10), (20, 90), (30, 50), (60, 90), (60, 10))))
    assert err.value.key == "corners"


# --- the CLI and the example flight -------------------------------------------------------------
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
FARM = REPO / "examples" / "survey" / "solar_farm.toml"
ENTRY = "import sys; from quad_sitl.cli.main import main; sys.exit(main())"


def cli(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-c", ENTRY, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_plan_cli_writes_the_example_mission_exactly(tmp_path):
    out = tmp_path / "farm.waypoints"
    r = cli("survey", "plan", "--farm", str(FARM), "--out", str(out), "--home=40.3322,-3.7652,667")
    assert r.returncode == 0, r.stderr
    assert "6 panel rows, 5 flight lines" in r.stdout
    # the example scenario flies the committed file: it is what the planner writes
    assert out.read_text() == (REPO / "examples" / "survey" / "solar_farm.waypoints").read_text()


def test_plan_cli_bad_option_is_one_line_exit_2(tmp_path):
    r = cli("survey", "plan", "--farm", str(FARM), "--alt", "500", "--out", str(tmp_path / "x.waypoints"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "alt_m" in r.stderr and "500" in r.stderr
    assert not (tmp_path / "x.waypoints").exists()


def test_the_solar_survey_flown_in_auto_in_wind_covers_every_row(solar_survey_flight, tmp_path):
    from quad_sitl.survey.coverage import read_shots
    from quad_sitl.survey.plan import load_spec

    code, out, log_dir = solar_survey_flight          # `quad-sitl fly --log-dir` (conftest)
    assert code == 0, out
    [log] = log_dir.glob("*.BIN")
    plan = plan_survey(load_spec(FARM))
    shots = read_shots(log)
    # one CAM record per trigger distance along 5 lines (ArduCopter's distance trigger)
    expected = sum((ln.a_end_m - ln.a_start_m) / plan.spec.trigger_dist_m + 1 for ln in plan.lines)
    assert abs(len(shots) - expected) <= 0.05 * expected
    report = coverage_report(plan, shots)
    assert report["ok"], report["rows"]
    assert report["lines_flown"] == len(plan.lines)
    assert all(r["front_overlap_min"] >= plan.spec.front_overlap for r in report["rows"])
    png = tmp_path / "coverage.png"
    r = cli("survey", "check", str(log), "--farm", str(FARM), "--plot", str(png))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "every row covered" in r.stdout and png.stat().st_size > 20_000
