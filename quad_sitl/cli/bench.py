"""`quad-sitl bench fit FILE.csv`: refit the thesis Chapter 4 bench data and compare with Table 4.1."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path

from quad_sitl.errors import EXIT_BAD_INPUT, EXIT_OK, InputError

DEFAULT_PLOT = "bench_fit.png"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `bench fit`; main.py dispatches through args.func."""
    p = subparsers.add_parser("bench", help="motor/prop bench tools (thesis Chapter 4)")
    sub = p.add_subparsers(dest="bench_command", metavar="COMMAND", required=True)
    fit = sub.add_parser("fit", help="fit thrust and torque vs Omega^2, compare with thesis Table 4.1")
    fit.add_argument("csv", metavar="FILE.csv", help="bench CSV (see examples/bench/thesis_appendix_b.csv)")
    fit.add_argument("--plot", metavar="PATH", default=DEFAULT_PLOT,
                     help=f"PNG plot to write (default: {DEFAULT_PLOT} in the current directory)")
    fit.add_argument("--json", action="store_true", help="print the report as JSON instead of a table")
    fit.add_argument("--radius-m", type=float, default=None,
                     help="prop radius for C_T and C_D, m (default: 11-inch prop, 0.1397)")
    fit.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from quad_sitl.analysis import bench     # numpy: imported here, not by every command's start-up

    radius_m = bench.RADIUS_11IN_M if args.radius_m is None else args.radius_m
    try:
        if not radius_m > 0:  # also rejects NaN
            raise InputError("--radius-m", None, radius_m, "a positive radius in metres")
        data = bench.read_bench_csv(args.csv)
        report = bench.bench_report(data, radius_m=radius_m)
        report["plot"] = str(save_plot(data, report, Path(args.plot)))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print_table(report)
    return EXIT_OK


def print_table(report: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="Bench fit vs thesis Table 4.1")
    for name in ("quantity", "ours", "thesis"):
        table.add_column(name, justify="left" if name == "quantity" else "right")
    dash = "-"  # the thesis gives no stderr or R^2

    def num(value) -> str:
        return dash if value is None else f"{value:.6g}"

    for key, label, units in (("thrust", "thrust", "kgf"), ("torque", "torque", "N.m")):
        ours, thesis = report[key]["ours"], report[key]["thesis"]
        table.add_row(f"{label} slope, {units}/(rad/s)^2", num(ours["slope"]), num(thesis["slope"]))
        table.add_row(f"{label} intercept, {units}", num(ours["intercept"]), num(thesis["intercept"]))
        table.add_row(f"{label} slope stderr", num(ours["slope_stderr"]), dash)
        table.add_row(f"{label} intercept stderr", num(ours["intercept_stderr"]), dash)
        table.add_row(f"{label} R^2", num(ours["r_squared"]), dash)
        if key == "thrust":
            table.add_row("thrust slope, N/(rad/s)^2", num(ours["slope_n_per_rad2_s2"]),
                          num(thesis["slope_n_per_rad2_s2"]))
    for variant in ("radius", "radius_si_slope", "thesis_radius"):
        c = report["c_t"][variant]
        si = ", slope in N" if variant == "radius_si_slope" else ", slope in kgf"
        table.add_row(f"C_T, R={c['radius_m']:.4g} m{si}", num(c["ours"]), num(c["thesis"]))
    for variant in ("radius", "thesis_radius"):
        c = report["c_d"][variant]
        table.add_row(f"C_D, R={c['radius_m']:.4g} m, A={c['blade_area_m2']:.4g} m^2",
                      num(c["ours"]), num(c["thesis"]))
    console = Console()
    console.print(table)
    console.print(f"n = {report['thrust']['ours']['n']} rows; thesis Table 4.1 C_T and C_D are "
                  f"reproduced with R = {report['inputs']['thesis_implied_radius_m']:.4f} m, "
                  f"A = {report['inputs']['thesis_implied_area_m2']:.4g} m^2 (back-solved).")
    console.print(f"plot: {report['plot']}")


def save_plot(data: dict, report: dict, path: Path) -> Path:
    """Write the PNG atomically: temp file in the target dir, then os.replace."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from quad_sitl.analysis import bench

    # Figure + Agg canvas directly: no pyplot global state, no display needed.
    fig = Figure(figsize=(10, 4.5))
    FigureCanvasAgg(fig)
    x = data[bench.OMEGA_SQ]
    x_line = np.linspace(0.0, x.max() * 1.05, 50)
    panels = ((bench.THRUST, "thrust", "thrust, kgf"), (bench.TORQUE, "torque", "torque, N.m"))
    for ax, (column, key, ylabel) in zip(fig.subplots(1, 2), panels):
        ours, thesis = report[key]["ours"], report[key]["thesis"]
        ax.plot(x, data[column], "o", label="bench data")
        ax.plot(x_line, ours["slope"] * x_line + ours["intercept"],
                label=f"ours: {ours['slope']:.4g} x {ours['intercept']:+.4g}")
        ax.plot(x_line, thesis["slope"] * x_line + thesis["intercept"], "--",
                label=f"thesis: {thesis['slope']:.4g} x {thesis['intercept']:+.4g}")
        ax.set_xlabel("Omega^2, (rad/s)^2")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.tight_layout()

    path = path.expanduser()
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise InputError("--plot", None, str(path), f"a writable path ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png", dpi=100)
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600; a plot is not a secret
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise InputError("--plot", None, str(path), f"a writable path ({exc.strerror})") from None
    return path
