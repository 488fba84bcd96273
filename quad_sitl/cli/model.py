"""`quad-sitl model ...`: model vs measurement.

    quad-sitl model compare LOG [--model M] [--baseline M0] [--level accel|kstep|replay]
                                [--k S] [--rate HZ] [--report DIR] [--json]
    quad-sitl model effects [--json]

`diagnose` and `fit` live in quad_sitl/cli/model_diagnose.py, `init` in quad_sitl/cli/model_init.py
(add_subcommands each), registered here when the module exists, so that each file has one owner.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import sys

from quad_sitl.errors import EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("model", help="compare a model with a flight log; the effect library",
                              description="Model vs measurement: compare a model file with a DataFlash "
                              "log, see where it fails, list the effects that may be missing.")
    sub = p.add_subparsers(dest="model_command", metavar="COMMAND", required=True)
    c = sub.add_parser("compare", help="fit %%, RMS, bias and whiteness per channel; by regime; worst windows",
                       description="Compare a model with a log. Levels: accel = equation error (specific "
                       "force and angular acceleration from the logged state and RCOU), kstep = the "
                       "model integrated from the logged state every --k seconds, replay = the logged "
                       "RCIN through the flight controller and the model as plant.")
    c.add_argument("log", metavar="LOG.bin")
    c.add_argument("--model", metavar="M", default=None,
                   help="model/vehicle TOML or built-in vehicle name (default: thesis_f450)")
    c.add_argument("--baseline", metavar="M0", default=None, help="a second model to compare side by side")
    c.add_argument("--level", choices=("accel", "kstep", "replay"), default="accel")
    c.add_argument("--k", type=float, default=0.5, metavar="S", help="kstep window in seconds (default 0.5)")
    c.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="resampling rate (default: the IMU rate, at most 400 Hz)")
    c.add_argument("--report", metavar="DIR", help="write an HTML report with plots into DIR")
    c.add_argument("--json", action="store_true", help="print the result as JSON only")
    c.set_defaults(func=run_compare)
    e = sub.add_parser("effects", help="list the effect library: parameters, channels, excitation, confusions")
    e.add_argument("--json", action="store_true", help="print as JSON")
    e.set_defaults(func=run_effects)
    for mod in ("quad_sitl.cli.model_diagnose", "quad_sitl.cli.model_init"):
        if importlib.util.find_spec(mod) is not None:
            importlib.import_module(mod).add_subcommands(sub)
    return p


# --- progress -----------------------------------------------------------------------------
class _Progress:
    """A rich progress bar on stderr (only on a terminal): steps and replay fraction."""

    def __init__(self):
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(TextColumn("{task.description:<22}"), BarColumn(), TimeElapsedColumn(),
                            console=Console(stderr=True), transient=True, disable=not sys.stderr.isatty())
        self.task = None

    def __enter__(self):
        self.bar.__enter__()
        self.task = self.bar.add_task("starting", total=1.0)
        return self

    def __exit__(self, *exc):
        self.bar.__exit__(*exc)

    def __call__(self, what: str, fraction: float = 0.0):
        self.bar.update(self.task, description=what, completed=fraction)


# --- compare --------------------------------------------------------------------------------
def run_compare(args: argparse.Namespace) -> int:
    from quad_sitl.analysis.compare import run_compare as compare_full

    with _Progress() as progress:
        result, evs, ld = compare_full(args.log, args.model, args.baseline, args.level, args.k,
                                       args.rate, progress=progress)
        if args.report:
            from quad_sitl.analysis.report import write_report
            progress("writing report", 0.0)
            result["report"] = str(write_report(args.report, result, evs, ld))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_compare(result)
    return EXIT_OK


def _f(x, fmt="{:.3g}") -> str:
    return "-" if x is None else fmt.format(x)


def print_compare(r: dict) -> None:
    from rich import box
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    con = Console()
    log = r["log"]
    base = r.get("baseline")
    con.print(f"[bold]{escape(r['model']['name'])}[/bold] ({escape(str(r['model']['path']))}) vs "
              f"[bold]{escape(log['path'])}[/bold]: "
              f"level {r['level']}, {r['samples']['used']} of {r['samples']['total']} samples at "
              f"{log['rate_hz']:g} Hz ({r['samples']['excluded_on_ground']} on the ground excluded)")
    t = Table(title="per channel (residual = measured - predicted)", box=box.SIMPLE_HEAD, padding=(0, 1))
    cols = ["channel", "fit%", "RMS", "bias", "white"]
    if base:
        cols += ["fit0%", "RMS0", "dRMS"]
    for col in cols:
        t.add_column(col, justify="left" if col == "channel" else "right", no_wrap=True)
    for ch, m in r["channels"].items():
        w = m["whiteness"] or {}
        white = "-" if w.get("outside_frac") is None else f"{100 * w['outside_frac']:.0f}%"
        fit = _f(m["fit_pct"], "{:.1f}") + ("*" if m.get("low_signal") else "")
        row = [ch, fit, _f(m["rms"]), _f(m["bias"], "{:+.2g}"), white]
        if base:
            b = base["channels"][ch]
            c = m["change"]["rms_change_pct"]
            colr = "green" if c is not None and c < -5 else "red" if c is not None and c > 5 else "white"
            row += [_f(b["fit_pct"], "{:.1f}"), _f(b["rms"]), f"[{colr}]{_f(c, '{:+.0f}')}%[/{colr}]"]
        t.add_row(*row)
    con.print(t)
    units = {}
    for ch, m in r["channels"].items():
        units.setdefault(m["units"], []).append(ch)
    con.print("[dim]units: " + "; ".join(f"{', '.join(c)} in {u}" for u, c in units.items()) + "[/dim]")
    if base:
        con.print(f"[dim]fit0%, RMS0: baseline {base['model']['name']}; dRMS: RMS change against it[/dim]")
    con.print("[dim]white = share of residual autocorrelation lags 1..25 outside the 99 % band "
              "(0 % = white); * = channel with almost no signal, fit % not meaningful[/dim]")
    chans = list(r["channels"])
    rt = Table(title="residual RMS by regime", box=box.SIMPLE_HEAD, padding=(0, 1))
    rt.add_column("regime", no_wrap=True)
    rt.add_column("time s", justify="right")
    for ch in chans:
        rt.add_column(ch.replace("gyr_dot_", "gdot_"), justify="right", no_wrap=True)
    for name, g in r["regimes"].items():
        rt.add_row(name, f"{g['duration_s']:.1f}", *[_f(g["rms"][ch]) for ch in chans])
    con.print(rt)
    if r["worst_windows"]:
        wt = Table(title="worst 2 s windows", box=box.SIMPLE_HEAD)
        for col in ("from s", "to s", "worst channel", "score (x channel RMS)"):
            wt.add_column(col, justify="right")
        for w in r["worst_windows"]:
            wt.add_row(f"{w['t0_s']:.2f}", f"{w['t1_s']:.2f}", str(w["worst_channel"]), f"{w['score']:.2f}")
        con.print(wt)
    for w in r["warnings"]:
        con.print(f"[yellow]warning:[/yellow] {escape(w)}")
    if r.get("report"):
        con.print(f"report: {r['report']}")


# --- effects --------------------------------------------------------------------------------
def effects_library() -> list[dict]:
    from quad_sitl.sim.effects import REGISTRY

    return [{"name": name, "doc": cls.doc, "hooks": list(cls.hooks()),
             "params": [{"name": p.name, "units": p.units, "default": p.default, "lo": p.lo, "hi": p.hi,
                         "doc": p.doc} for p in cls.params],
             "channels": list(cls.channels), "excited_by": cls.excited_by,
             "confused_with": list(cls.confused_with)} for name, cls in sorted(REGISTRY.items())]


def run_effects(args: argparse.Namespace) -> int:
    lib = effects_library()
    if args.json:
        print(json.dumps({"effects": lib}, indent=2))
        return EXIT_OK
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=f"effect library ({len(lib)} effects)", show_lines=True)
    for col in ("effect", "parameters [units] default (bounds)", "channels", "excited by", "confused with"):
        t.add_column(col)
    for e in lib:
        params = "\n".join(f"{p['name']} [{p['units']}] {p['default']:g} ({p['lo']:g}..{p['hi']:g})"
                           for p in e["params"]) or "(none)"
        t.add_row(*(escape(x) for x in (e["name"], params, ", ".join(e["channels"]), e["excited_by"],
                                         ", ".join(e["confused_with"]))))
    Console().print(t)
    return EXIT_OK
