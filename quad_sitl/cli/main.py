"""`quad-sitl` / `python -m quad_sitl`: the command-line entry point.

Sub-commands are registered by modules with an ``add_parser(subparsers)`` function that
sets ``func`` (``args.func(args) -> exit code``). This file holds ``fly`` and ``vehicle``;
the other modules are listed in SUBCOMMAND_MODULES. To add one, write
quad_sitl/cli/NAME.py with ``add_parser`` and add it to the import and the tuple below.

Exit codes: 0 success (all expectations pass), 1 an expectation failed, 2 bad input
(an InputError anywhere: one line ``error: ...`` on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys

from quad_sitl.cli import bench, model, run, survey
from quad_sitl.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, InputError

SUBCOMMAND_MODULES = (bench, model, run, survey)   # each has add_parser(subparsers)


# --- fly --------------------------------------------------------------------------------
def add_fly_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("fly", help="fly a scenario file headless and check its expectations",
                              description="Fly a scenario (TOML, see examples/scenarios/README.md) in "
                              "lockstep and print a pass/fail table of its expectations.")
    p.add_argument("scenario", metavar="SCENARIO.toml")
    p.add_argument("--log-dir", metavar="DIR", help="write a DataFlash log (NNNNNNNN.BIN) into DIR")
    p.add_argument("--speedup", metavar="N|max", default="max",
                   help="sim seconds per wall second, or 'max' for as fast as possible (default: max)")
    p.add_argument("--seed", type=int, metavar="N", help="random seed (default: the scenario's seed)")
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of a table")
    p.add_argument("--progress", action="store_true", help="print a progress line every 5 sim seconds")
    p.set_defaults(func=run_fly)
    return p


def parse_speedup(text: str) -> float | None:
    if str(text).lower() == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not value > 0 or value == float("inf"):
        raise InputError("--speedup", None, text, "a positive number or 'max'")
    return value


def run_fly(args: argparse.Namespace) -> int:
    from quad_sitl.warm_up import compile_in_children, describe

    speedup = parse_speedup(args.speedup)
    # A first run on this machine compiles the kernels in child processes first, before this
    # process imports any (the scenario's mode names do): it never sets up LLVM, which keeps
    # ~140 MB, and the less it holds meanwhile, the more each child may. Each kernel is then
    # loaded from the cache at its first call (or, should the children fail, compiled then: its
    # wall time counts in the speed).
    children = compile_in_children(announce=sys.stderr)
    from quad_sitl.scenario.runner import Scenario

    scenario = Scenario.from_file(args.scenario)      # all validation happens here
    result = scenario.run(log_dir=args.log_dir, speedup=speedup, seed=args.seed, progress=args.progress)
    from quad_sitl import jit

    if children:
        print(describe(children), file=sys.stderr, flush=True)
    compiled, first_calls_s = jit.compiled_so_far()
    if compiled:
        print(f"compiled {compiled} kernel signatures in {first_calls_s:.1f} s of this flight (first run on "
              "this machine or an edited kernel; cached from now on)", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print_result(result)
    return EXIT_OK if result.passed else EXIT_FAILED


def _number(v) -> str:
    if isinstance(v, bool) or not isinstance(v, float):
        return str(v)
    if v == 0.0:
        return "0"
    return f"{v:.2f}" if 0.01 <= abs(v) < 1000 else f"{v:.3g}"


def format_value(value, units: str = "") -> str:
    if value is None:
        return "-"
    if isinstance(value, (list, tuple)):
        text = "..".join(_number(v) for v in value)
    else:
        text = _number(value)
    return f"{text} {units}".strip()


def print_result(result) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=f"{result.name} ({result.source})")
    for col, justify in (("expectation", "left"), ("measured", "right"), ("limit", "right"),
                         ("result", "center")):
        table.add_column(col, justify=justify)
    for r in result.rows:
        mark = "[green]pass[/green]" if r.passed else "[bold red]FAIL[/bold red]"
        limit = format_value(r.limit, r.units)
        if isinstance(r.limit, list):
            limit = f"in {limit}"
        elif r.limit is not None and r.kind != "timeline":
            limit = f"<= {limit}"
        table.add_row(r.name, format_value(r.measured, r.units), limit, mark)
    console.print(table)
    for r in result.rows:
        console.print(f"  {'ok  ' if r.passed else '[bold red]FAIL[/bold red]'} {r.name}: {r.text}",
                      highlight=False)
    speed = "inf" if result.speedup == float("inf") else f"{result.speedup:.1f}x"
    console.print(f"sim time {result.sim_time_s:.2f} s, wall time {result.wall_time_s:.2f} s, "
                  f"achieved speed {speed} real time, seed {result.seed}", highlight=False)
    console.print(f"log: {result.log_path or '(none: use --log-dir DIR)'}", highlight=False)
    verdict = "[green]PASS[/green]" if result.passed else "[bold red]FAIL[/bold red]"
    console.print(f"{verdict}: {sum(r.passed for r in result.rows)}/{len(result.rows)} checks passed")


# --- vehicle show -----------------------------------------------------------------------
def add_vehicle_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("vehicle", help="vehicle files: show constants with units and sources")
    sub = p.add_subparsers(dest="vehicle_command", metavar="COMMAND", required=True)
    show = sub.add_parser("show", help="print a vehicle's constants, units, sources and effects")
    show.add_argument("vehicle", nargs="?", default=None, metavar="NAME|PATH",
                      help="built-in vehicle name or vehicle TOML path (default: thesis_f450)")
    show.add_argument("--json", action="store_true", help="print as JSON")
    show.set_defaults(func=run_vehicle_show)
    return p


def run_vehicle_show(args: argparse.Namespace) -> int:
    from quad_sitl.sim.effects import REGISTRY
    from quad_sitl.vehicle import load_vehicle
    from quad_sitl.vehicle.schema import FIELDS

    v = load_vehicle(args.vehicle)
    if args.json:
        print(json.dumps({
            "name": v.name, "description": v.description, "frame": v.frame, "path": v.path,
            "values": {f"{f.section}.{f.key}": {"value": v.values[f.key], "units": f.units,
                                                "source": v.sources.get(f.key, "")} for f in FIELDS},
            "effects": v.effects}, indent=2))
        return EXIT_OK
    from rich.console import Console
    from rich.table import Table

    console = Console()
    console.print(f"[bold]{v.name}[/bold]: {v.description} ({v.frame}; {v.path})")
    table = Table(title="constants")
    for col in ("key", "value", "units", "source"):
        table.add_column(col, justify="right" if col == "value" else "left")
    for f in FIELDS:
        table.add_row(f"{f.section}.{f.key}", f"{v.values[f.key]:.6g}", f.units,
                      v.sources.get(f.key, "(no source given)"))
    console.print(table)
    effects = Table(title="effects enabled")
    for col in ("effect", "parameter", "value", "units", "meaning"):
        effects.add_column(col, justify="right" if col == "value" else "left")
    for name, values in v.effects.items():
        for p in REGISTRY[name].params:
            effects.add_row(name, p.name, f"{values.get(p.name, p.default):.6g}", p.units, p.doc)
    console.print(effects if v.effects else "effects enabled: none")
    return EXIT_OK


# --- entry point ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quad-sitl",
                                     description="ArduCopter 4.x SITL emulator of the thesis F450 quadcopter")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_fly_parser(subparsers)
    add_vehicle_parser(subparsers)
    for module in SUBCOMMAND_MODULES:
        module.add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # --help (0) or a usage error (2), already printed by argparse
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
