"""`quad-sitl model init` (registered by quad_sitl/cli/model.py).

    quad-sitl model init LOG --out MY.toml [--mass-kg M] [--prop-in D] [--arm-m L]
                         [--bench FILE.csv] [--name NAME] [--json]

Builds the baseline model of the vehicle that flew LOG (quad_sitl.analysis.model_init):
params from the log, values the user gives, fits from the flight, every value with its
source; writes MY.toml atomically. Bad input: one line ``error: ...``, exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys

from quad_sitl.cli.model_diagnose import _clean, _guarded, _pm
from quad_sitl.errors import EXIT_OK, InputError


def add_subcommands(sub) -> None:
    i = sub.add_parser("init", help="write a baseline model of the vehicle that flew a log",
                       description="Build the model of YOUR vehicle from one flight log: frame, motor order, "
                       "PWM range, thrust expo, spin min and battery from the log's params; thrust from the "
                       "hover, roll/pitch inertia and the yaw torque ratio from doublets, drag from forward "
                       "flight, motor lag where the rates allow; every fitted value with its standard error and "
                       "manoeuvre, every other one marked assumed. Fly a flight with hover, doublets on "
                       "roll/pitch/yaw/throttle and some forward flight.")
    i.add_argument("log", metavar="LOG.bin")
    i.add_argument("--out", required=True, metavar="MY.toml", help="the model file to write")
    i.add_argument("--mass-kg", type=float, default=None, metavar="M", help="take-off mass (kg)")
    i.add_argument("--prop-in", type=float, default=None, metavar="D", help="prop diameter (inches)")
    i.add_argument("--arm-m", type=float, default=None, metavar="L", help="motor distance from the centre (m)")
    i.add_argument("--bench", default=None, metavar="FILE.csv",
                   help="motor bench data (as `quad-sitl bench fit` reads): thrust and torque coefficients")
    i.add_argument("--name", default=None, help="the model's name (default my_vehicle)")
    i.add_argument("--json", action="store_true", help="print the result as JSON only")
    i.set_defaults(func=run_init)


@_guarded
def run_init(args: argparse.Namespace) -> int:
    from pathlib import Path

    from quad_sitl.analysis.logdata import load_log
    from quad_sitl.analysis.model_init import init_model, save_init

    out_path = Path(args.out)
    if out_path.is_dir() or not out_path.parent.is_dir():
        raise InputError("--out", None, args.out, "a model file path in an existing folder")
    if args.bench is not None and not Path(args.bench).is_file():
        raise InputError("--bench", None, args.bench, "an existing bench CSV file")
    ld = load_log(args.log)
    out = init_model(ld, mass_kg=args.mass_kg, prop_in=args.prop_in, arm_m=args.arm_m, bench=args.bench,
                     name=args.name, progress=not args.json and sys.stderr.isatty())
    path = save_init(out, out_path)
    res = {k: v for k, v in out.items() if k != "model"}
    res["out"] = str(path)
    res["effects"] = out["model"].effects
    if args.json:
        print(json.dumps(_clean(res), indent=2))
    else:
        print_init(res)
    return EXIT_OK


def print_init(r: dict) -> None:
    from rich import box
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    con = Console(width=None if sys.stdout.isatty() else 160)
    con.print(f"[bold]model init[/bold] from {escape(r['log'])}")
    t = Table(box=box.SIMPLE_HEAD)
    for col in ("value", "", "from", "source"):
        t.add_column(col, no_wrap=col != "source")
    for row in r["values"]:
        t.add_row(row["key"], _pm(row["value"], row["stderr"], row["units"]), row["how"], escape(row["source"]))
    con.print(t)
    src = r.get("pwm_source") or {}
    if src.get("source") == "RATE":
        con.print(f"motor commands rebuilt from RATE at {src['rate_hz']:g} Hz (RCOU at {src['logged_rate_hz']:g} Hz; "
                  f"{src['rebuild_rms_us']:.1f} us RMS against {src['rebuild_checked']} RCOU records in flight)")
    elif src.get("why"):
        con.print(f"motor commands: {escape(src['why'])}")
    for s in r["steps"]:
        con.print(f"{s['step']}: {escape(s['summary'])}")
        for name, why in s.get("not_found", {}).items():
            con.print(f"  not in the model: {name} ({escape(why)})")
    con.print(f"wrote {escape(r['out'])}; next: quad-sitl model diagnose LOG2 --model {escape(r['out'])}")
