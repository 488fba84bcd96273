"""`quad-sitl survey plan|check`: the solar-farm inspection mission and its coverage check.

``plan`` writes a QGC WPL 110 mission (Mission Planner, QGroundControl and MAVProxy ``wp load``
read it) from the farm's corners, the panel-row pitch, the altitude, the camera's field of view
and the overlaps. ``check`` reads the CAM records of the flight's DataFlash log and says, per
panel row, whether it was seen whole with the requested overlap (exit 0), or not (exit 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from quad_sitl.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, InputError

DEFAULT_HOME_ALT_M = 584.0     # AMSL of item 0 when no --home is given (ArduPilot SITL's CMAC home)


def _spec_options() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("the farm and the camera (a farm file, or these options on top of it)")
    g.add_argument("--farm", metavar="FARM.toml", help="farm file (examples/survey/solar_farm.toml)")
    g.add_argument("--corners", metavar="LAT,LON;LAT,LON;...", help="the farm's corners, in order around it")
    g.add_argument("--row-pitch", type=float, metavar="M", help="panel rows, centre to centre, m")
    g.add_argument("--alt", type=float, metavar="M", help="survey altitude above home, m")
    g.add_argument("--fov", metavar="CROSSxALONG", help="camera field of view, deg (default 35x27)")
    g.add_argument("--overlap", metavar="FRONT[,SIDE]", help="overlaps in %% (default 70,60)")
    g.add_argument("--speed", type=float, metavar="M/S", help="survey ground speed (default 4)")
    return p


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("survey", help="solar-farm inspection: plan the mission, check the coverage")
    sub = p.add_subparsers(dest="survey_command", metavar="COMMAND", required=True)
    spec = _spec_options()
    plan = sub.add_parser("plan", parents=[spec], help="write the survey mission (QGC WPL 110)")
    plan.add_argument("--out", required=True, metavar="MISSION.waypoints")
    plan.add_argument("--home", metavar="LAT,LON,ALT", help="item 0 of the file (default: the first corner)")
    plan.add_argument("--json", action="store_true", help="print the plan summary as JSON")
    plan.set_defaults(func=run_plan)
    check = sub.add_parser("check", parents=[spec], help="per-row coverage and overlap from a log's CAM records")
    check.add_argument("log", metavar="LOG.bin")
    check.add_argument("--plot", metavar="PNG", help="track and footprints picture to write")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.set_defaults(func=run_check)
    return p


def _numbers(text: str, key: str, n: tuple[int, ...], sep: str = ",") -> list[float]:
    try:
        vals = [float(v) for v in text.replace("x", sep).split(sep)]
    except ValueError:
        vals = []
    if len(vals) not in n:
        raise InputError(key, None, text, f"{' or '.join(map(str, n))} numbers separated by '{sep}'")
    return vals


def spec_from_args(args):
    from quad_sitl.survey.plan import load_spec

    over: dict = {"row_pitch_m": args.row_pitch, "alt_m": args.alt, "speed_m_s": args.speed}
    if args.corners:
        over["corners"] = [_numbers(c, "--corners", (2,)) for c in args.corners.split(";") if c.strip()]
    if args.fov:
        over["fov_cross_deg"], over["fov_along_deg"] = _numbers(args.fov, "--fov", (2,), "x")
    if args.overlap:
        vals = _numbers(args.overlap, "--overlap", (1, 2))
        over["front_overlap"] = vals[0] / 100.0
        if len(vals) == 2:
            over["side_overlap"] = vals[1] / 100.0
    return load_spec(args.farm, over)


def run_plan(args) -> int:
    from quad_sitl.fc import mission_file
    from quad_sitl.survey.plan import plan_survey

    try:
        plan = plan_survey(spec_from_args(args))
        if args.home:
            home = _numbers(args.home, "--home", (3,))
        else:
            home = [*plan.spec.corners[0], DEFAULT_HOME_ALT_M]
        mission_file.write(args.out, home, plan.items)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    summary = {"out": str(args.out), **plan.summary()}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"wrote {args.out}: {summary['rows']} panel rows, {summary['lines']} flight lines, "
              f"{summary['items']} items; footprint {summary['footprint_cross_m']} x {summary['footprint_along_m']} m, "
              f"lines {summary['line_spacing_m']} m apart, a picture every {summary['trigger_dist_m']} m "
              f"(~{summary['photos']}); {summary['track_length_m']} m of track, ~{summary['survey_time_s']:.0f} s")
    return EXIT_OK


def run_check(args) -> int:
    from quad_sitl.survey.coverage import coverage_report, read_shots, read_track
    from quad_sitl.survey.plan import plan_survey
    from quad_sitl.survey.plot import save_coverage_plot

    try:
        plan = plan_survey(spec_from_args(args))
        shots = read_shots(args.log)
        report = coverage_report(plan, shots)
        if args.plot:
            track = [plan.frame.to_ac(lat, lon) for lat, lon in read_track(args.log)]
            report["plot"] = str(save_coverage_plot(plan, report, track, Path(args.plot)))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    report.pop("footprints")
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print_table(report)
    return EXIT_OK if report["ok"] else EXIT_FAILED


def print_table(report: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"Panel-row coverage: {report['pictures']} pictures on {report['lines_flown']} "
                        f"of {report['lines_planned']} lines")
    for name in ("row", "length m", "pictures", "covered", "front overlap (min)", "result"):
        table.add_column(name, justify="right")
    want = report["front_overlap_wanted"]
    for r in report["rows"]:
        table.add_row(str(r["row"]), f"{r['length_m']:.1f}", str(r["pictures"]), f"{r['coverage']:.1%}",
                      f"{r['front_overlap_min']:.0%} (want {want:.0%})", "ok" if r["ok"] else "FAIL")
    console = Console()
    console.print(table)
    side = report["side_overlap_min"]
    console.print(f"side overlap between lines: {'-' if side is None else f'{side:.0%}'} "
                  f"(want {report['side_overlap_wanted']:.0%}); "
                  f"{'every row covered' if report['ok'] else 'NOT every row covered'}"
                  + (f"; plot: {report['plot']}" if "plot" in report else ""))
