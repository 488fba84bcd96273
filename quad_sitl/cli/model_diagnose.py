"""`quad-sitl model diagnose` and `quad-sitl model fit` (registered by quad_sitl/cli/model.py).

    quad-sitl model diagnose LOG [--model M] [--json] [--effects a,b,...]
    quad-sitl model fit LOG --effect NAME [--model M] --out M2 [--json]

diagnose ranks the library's effects by how much of the held-out residual each explains and
marks the accepted ones; fit adds one effect with fitted parameters and writes the new model
file (then `quad-sitl model compare LOG --model M2 --baseline M` shows the error fall).
Bad input (a missing or corrupt log, a bad model file, an unknown effect): one line
``error: ...`` on stderr and exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from quad_sitl.errors import EXIT_BAD_INPUT, EXIT_OK, InputError

DEFAULT_MODEL_HELP = "model/vehicle TOML or built-in vehicle name (default: thesis_f450)"


def add_subcommands(sub) -> None:
    d = sub.add_parser("diagnose", help="rank the library's effects by how much of the residual each explains",
                       description="Find the effect missing from a model: every library effect the model lacks "
                       "is fitted to the log (bounded robust least squares through the model), ranked by the "
                       "share of the held-out residual it removes, and accepted when delta BIC > 10, the "
                       "held-out error drop > 10 %% and no parameter sits on a bound. Also: effect pairs this "
                       "log cannot tell apart, and what any remaining residual correlates with.")
    d.add_argument("log", metavar="LOG.bin")
    d.add_argument("--model", metavar="M", default=None, help=DEFAULT_MODEL_HELP)
    d.add_argument("--effects", metavar="A,B", default=None, help="only these candidate effects")
    d.add_argument("--json", action="store_true", help="print the result as JSON only")
    d.set_defaults(func=run_diagnose)
    f = sub.add_parser("fit", help="fit one effect's parameters and write the improved model file",
                       description="Fit the parameters of one effect (scipy least_squares, bounds, soft_l1 "
                       "loss) to the log through the model and write the model with the effect added.")
    f.add_argument("log", metavar="LOG.bin")
    f.add_argument("--effect", required=True, metavar="NAME", help="effect name (see `quad-sitl model effects`)")
    f.add_argument("--model", metavar="M", default=None, help=DEFAULT_MODEL_HELP)
    f.add_argument("--out", required=True, metavar="M2.toml", help="the model file to write")
    f.add_argument("--json", action="store_true", help="print the result as JSON only")
    f.set_defaults(func=run_fit)


def _clean(x):
    """JSON-safe: numpy scalars to float, non-finite to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _guarded(fn):
    """Turn bad input into one `error:` line and exit 2 (main() does so for InputError too;
    this also covers the standalone use of these functions and unexpected read errors)."""
    def run(args):
        try:
            return fn(args)
        except InputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except (OSError, ValueError, KeyError) as exc:
            print(f"error: {getattr(args, 'log', '')}: {type(exc).__name__}: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    run.__name__ = fn.__name__
    return run


def _load(args):
    from quad_sitl.analysis.logdata import load_log
    from quad_sitl.analysis.model import load_model

    model = load_model(args.model)      # bad model file: InputError before the (slow) log read
    ld = load_log(args.log)
    ld.require("accel")
    return ld, model


def _pm(value: float, err, units: str) -> str:
    if err is None or not math.isfinite(err):
        return f"{value:.4g} {units}"
    return f"{value:.4g} ± {err:.2g} {units}"


# --- diagnose ----------------------------------------------------------------------------------
@_guarded
def run_diagnose(args: argparse.Namespace) -> int:
    from quad_sitl.analysis.diagnose import diagnose

    ld, model = _load(args)
    cands = [c.strip() for c in args.effects.split(",") if c.strip()] if args.effects else None
    out = diagnose(ld, model, progress=not args.json and sys.stderr.isatty(), candidates=cands)
    if args.json:
        print(json.dumps(_clean(out), indent=2))
    else:
        print_diagnose(out)
    return EXIT_OK


def print_diagnose(out: dict) -> None:
    from rich import box
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    con = Console(width=None if sys.stdout.isatty() else 160)
    con.print(f"[bold]diagnose[/bold] {escape(out['log'])} with model {escape(str(out['model']))}")
    t = Table(title="candidate effects, best first", box=box.SIMPLE_HEAD, padding=(0, 1))
    for col in ("#", "effect", "accepted", "explained", "ΔBIC", "held-out drop", "parameters ± σ", "why not"):
        right = col in ("#", "explained", "ΔBIC", "held-out drop")
        t.add_column(col, justify="right" if right else "left", no_wrap=col != "why not")
    for i, r in enumerate(out["ranking"], 1):
        params = "\n".join(f"{k} = " + _pm(v, r["stderr"].get(k), r["units"].get(k, ""))
                           for k, v in r["params"].items())
        acc = ("[green]yes[/green]" + (" (low confidence)" if r.get("confidence") == "low" else "")
               if r["accepted"] else "no")
        why = "" if r["accepted"] else r["reason"].split("; ")[0]
        t.add_row(str(i), r["effect"], acc, f"{100 * r['explained']:.1f} %", f"{r['delta_bic']:.1f}",
                  f"{100 * r['error_drop']:.1f} %", escape(params), escape(why))
    con.print(t)
    acc = [r for r in out["ranking"] if r["accepted"]]
    for r in acc:
        per = ", ".join(f"{c} {100 * v:.0f} %" for c, v in r["explained_per_channel"].items() if v >= 0.01)
        con.print(f"  {r['effect']}: explained per channel: {per or '-'}")
    for p in out["not_separable_detail"]:
        a, b = p["effects"]
        con.print(f"[yellow]not separable with this log:[/yellow] {a} and {b} (signatures correlate "
                  f"{p['signature_corr']:.2f}); fly: {escape(p['manoeuvre'])}")
    if out["unexplained"]:
        con.print("residual structure no accepted effect explains:")
        for u in out["unexplained"]:
            con.print(f"  {u['channel']} correlates with {u['correlates_with']} (r = {u['r']:+.2f}, "
                      f"RMS {u['rms']:.3g})")
    for b in out.get("biases", []):
        con.print(f"constant bias: {b['channel']} {b['bias']:+.3g} ± {b['stderr']:.2g} {b['units']} "
                  f"({escape(b['meaning'])})")
    for name, why in out.get("skipped", {}).items():
        con.print(f"[dim]skipped {name}: {escape(why)}[/dim]")
    for w in out["warnings"]:
        con.print(f"[yellow]warning:[/yellow] {escape(w)}")
    con.print(f"[bold]{escape(out['summary'])}[/bold]")


# --- fit ------------------------------------------------------------------------------------------
@_guarded
def run_fit(args: argparse.Namespace) -> int:
    from quad_sitl.analysis.fit import fit_effect, public, write_model
    from quad_sitl.sim.effects import REGISTRY

    if args.effect not in REGISTRY:
        raise InputError("--effect", None, args.effect, "an effect name, one of " + ", ".join(sorted(REGISTRY)))
    ld, model = _load(args)
    res = fit_effect(ld, model, args.effect)
    path = write_model(res["model"], args.out, fitted=res)
    out = dict(public(res), out=str(path))
    if args.json:
        print(json.dumps(_clean(out), indent=2))
    else:
        print_fit(out)
    return EXIT_OK


def print_fit(r: dict) -> None:
    from rich import box
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    con = Console(width=None if sys.stdout.isatty() else 160)
    con.print(f"[bold]fit[/bold] {r['effect']} to {escape(r['log'])} (model {escape(str(r['base_model']))}, "
              f"{r.get('n_samples', '-')} samples at {r['rate_hz']:g} Hz)")
    t = Table(title="parameters", box=box.SIMPLE_HEAD)
    for col in ("parameter", "value ± σ", "units"):
        t.add_column(col)
    for k, v in r["params"].items():
        t.add_row(k, _pm(v, r["stderr"].get(k), ""), r["units"].get(k, ""))
    con.print(t)
    corr = r.get("correlation") or {}
    strong = [(a, b, c) for a, row in corr.items() for b, c in row.items() if a < b and abs(c) > 0.1]
    if strong:
        con.print("correlations: " + ", ".join(f"C({a}, {b}) = {c:+.2f}" for a, b, c in strong))
    before, after = r.get("rms_heldout_before"), r.get("rms_heldout_after")
    drops = r["error_drop_per_channel"]
    h = Table(title="held-out time blocks, per channel", box=box.SIMPLE_HEAD)
    for col in ("channel", "RMS before", "RMS after", "error drop"):
        h.add_column(col, justify="left" if col == "channel" else "right")
    for ch, d in drops.items():
        h.add_row(ch, "-" if before is None else f"{before[ch]:.4g}", "-" if after is None else f"{after[ch]:.4g}",
                  f"{100 * d:.1f} %")
    con.print(h)
    con.print(f"delta BIC {r['delta_bic']:.1f}, explained {100 * r['explained']:.1f} %, held-out error drop "
              f"{100 * r['error_drop']:.1f} %" + (f", at a bound: {', '.join(r['pinned'])}" if r["pinned"] else ""))
    for w in r.get("warnings", []):
        con.print(f"[yellow]warning:[/yellow] {escape(w)}")
    con.print(f"wrote {escape(r['out'])}; see the error fall: quad-sitl model compare {escape(r['log'])} "
              f"--model {escape(r['out'])} --baseline {escape(str(r['base_model']))}")
