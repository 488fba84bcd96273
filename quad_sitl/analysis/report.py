"""HTML report of a comparison: measured vs predicted with the residual per channel, residual
RMS by regime, and before/after when there is a baseline.

``write_report(dir, result, evaluations, logdata)`` writes DIR/index.html (self-contained: the
PNG plots are embedded as data URIs) and the same PNGs next to it. Everything is written to
a temporary directory first and moved into place file by file, index.html last, so a reader
never sees a half-written report.
"""

from __future__ import annotations

import base64
import html
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from quad_sitl.errors import InputError

MAX_POINTS = 20000     # plotted points per line (the report is for eyes, not for numbers)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _stride(n: int) -> int:
    return max(1, n // MAX_POINTS)


def _channel_png(path: Path, ch: str, ev, base_ev, units: str) -> None:
    plt = _plt()
    k = _stride(len(ev.t_s))
    t = ev.t_s[::k]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 4.6), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    a1.plot(t, ev.measured[ch][::k], lw=0.7, color="k", label="measured")
    a1.plot(t, ev.predicted[ch][::k], lw=0.7, color="tab:blue", label=f"model {ev.model.name}")
    if base_ev is not None:
        a1.plot(t, base_ev.predicted[ch][::k], lw=0.7, color="tab:orange", alpha=0.8,
                label=f"baseline {base_ev.model.name}")
    a1.set_ylabel(f"{ch} [{units}]")
    a1.legend(loc="upper right", fontsize=8)
    a1.grid(alpha=0.3)
    r = np.where(ev.used, ev.measured[ch] - ev.predicted[ch], np.nan)[::k]
    a2.plot(t, r, lw=0.6, color="tab:blue", label="residual (model)")
    if base_ev is not None:
        rb = np.where(base_ev.used, base_ev.measured[ch] - base_ev.predicted[ch], np.nan)[::k]
        a2.plot(t, rb, lw=0.6, color="tab:orange", alpha=0.7, label="residual (baseline)")
    a2.axhline(0.0, color="k", lw=0.5)
    a2.set_ylabel("residual")
    a2.set_xlabel("log time [s]")
    a2.grid(alpha=0.3)
    a2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _regime_png(path: Path, result: dict) -> None:
    """Residual RMS by regime, as a multiple of the channel's overall RMS (so units mix)."""
    plt = _plt()
    chans = list(result["channels"])
    regs = [n for n, g in result["regimes"].items() if g["samples"] > 0]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    width = 0.8 / max(len(chans), 1)
    for j, ch in enumerate(chans):
        overall = result["channels"][ch]["rms"] or 1.0
        vals = [(result["regimes"][n]["rms"][ch] or 0.0) / overall for n in regs]
        ax.bar(np.arange(len(regs)) + j * width, vals, width, label=ch)
    ax.set_xticks(np.arange(len(regs)) + 0.4 - width / 2)
    ax.set_xticklabels(regs, rotation=20, fontsize=8)
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_ylabel("residual RMS / overall RMS")
    ax.legend(fontsize=7, ncol=min(len(chans), 6))
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _before_after_png(path: Path, result: dict) -> None:
    plt = _plt()
    chans = list(result["channels"])
    fig, ax = plt.subplots(figsize=(10, 3.4))
    x = np.arange(len(chans))
    before = [result["change"][c]["rms_before"] or 0.0 for c in chans]
    after = [result["change"][c]["rms_after"] or 0.0 for c in chans]
    norm = [max(b, a, 1e-12) for b, a in zip(before, after)]
    ax.bar(x - 0.2, [b / n for b, n in zip(before, norm)], 0.4, label="baseline", color="tab:orange")
    ax.bar(x + 0.2, [a / n for a, n in zip(after, norm)], 0.4, label="model", color="tab:blue")
    for i, c in enumerate(chans):
        chg = result["change"][c]["rms_change_pct"]
        if chg is not None:
            ax.text(i, 1.02, f"{chg:+.0f} %", ha="center", fontsize=8)
    ax.set_xticks(x)
    ax.set_xticklabels(chans, fontsize=8)
    ax.set_ylim(0, 1.15)
    ax.set_ylabel("residual RMS (per channel, max = 1)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _img(png: Path) -> str:
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(png.name)}" src="data:image/png;base64,{data}">'


def _table(rows: list[list], head: list[str]) -> str:
    th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _num(x, fmt="{:.3g}") -> str:
    return "-" if x is None else fmt.format(x)


def _html(result: dict, pngs: dict[str, Path]) -> str:
    log, model = result["log"], result["model"]
    base = result.get("baseline")
    head = ["channel", "units", "fit %", "RMS", "bias", "whiteness (lags out)"]
    if base:
        head += ["baseline fit %", "baseline RMS", "RMS change %"]
    rows = []
    for ch, m in result["channels"].items():
        w = m["whiteness"] or {}
        row = [ch, m["units"], _num(m["fit_pct"], "{:.1f}") + (" (low signal)" if m.get("low_signal") else ""),
               _num(m["rms"]), _num(m["bias"], "{:+.3g}"),
               "-" if w.get("outside_frac") is None else f"{100 * w['outside_frac']:.0f} %"]
        if base:
            row += [_num(base["channels"][ch]["fit_pct"], "{:.1f}"), _num(base["channels"][ch]["rms"]),
                    _num(m["change"]["rms_change_pct"], "{:+.0f}")]
        rows.append(row)
    chans = list(result["channels"])
    reg_rows = [[n, f"{g['duration_s']:.1f}"] + [_num(g["rms"][c]) for c in chans]
                for n, g in result["regimes"].items()]
    worst = [[f"{w['t0_s']:.2f}", f"{w['t1_s']:.2f}", w["worst_channel"], f"{w['score']:.2f}"]
             for w in result["worst_windows"]]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>model compare</title><style>"
        "body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;margin:1em 0}"
        "td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px;text-align:right}"
        "td:first-child,th:first-child{text-align:left}img{max-width:100%}</style></head><body>",
        f"<h1>Model vs log: level {html.escape(result['level'])}</h1>",
        f"<p>Model <b>{html.escape(model['name'])}</b> ({html.escape(str(model['path']))}), effects: "
        f"{html.escape(', '.join(model['effects']) or 'none')}."
        + (f" Baseline <b>{html.escape(base['model']['name'])}</b>, effects: "
           f"{html.escape(', '.join(base['model']['effects']) or 'none')}." if base else "")
        + f"<br>Log {html.escape(log['path'])}: {log['samples']} samples at {log['rate_hz']:g} Hz, "
        f"{log['t0_s']:.1f}-{log['t1_s']:.1f} s; {result['samples']['excluded_on_ground']} samples on the "
        "ground excluded from the channel numbers.</p>",
        "<h2>Per channel</h2>", _table(rows, head),
    ]
    if "before_after" in pngs:
        parts += ["<h2>Before / after</h2>", _img(pngs["before_after"])]
    parts += ["<h2>Residual RMS by regime</h2>", _img(pngs["regimes"]),
              _table(reg_rows, ["regime", "time s"] + chans)]
    if worst:
        parts += ["<h2>Worst 2 s windows</h2>", _table(worst, ["from s", "to s", "worst channel", "score"])]
    if result["warnings"]:
        parts += ["<h2>Warnings</h2><ul>"] + [f"<li>{html.escape(w)}</li>" for w in result["warnings"]] + ["</ul>"]
    parts += ["<h2>Measured vs predicted</h2>"]
    for ch in chans:
        parts += [f"<h3>{html.escape(ch)}</h3>", _img(pngs[ch])]
    parts += ["</body></html>"]
    return "\n".join(parts)


def write_report(out_dir, result: dict, evaluations: list, ld=None) -> Path:
    """Write DIR/index.html and its PNGs atomically; returns the index path."""
    from quad_sitl.analysis.compare import unit_of

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--report", None, str(out_dir), f"a writable directory ({exc.strerror})") from None
    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=str(out)))
    try:
        ev = evaluations[0]
        base_ev = evaluations[1] if len(evaluations) > 1 else None
        pngs = {}
        for ch in result["channels"]:
            pngs[ch] = tmp / f"{ch}.png"
            _channel_png(pngs[ch], ch, ev, base_ev, unit_of(ch))
        pngs["regimes"] = tmp / "regimes.png"
        _regime_png(pngs["regimes"], result)
        if "change" in result:
            pngs["before_after"] = tmp / "before_after.png"
            _before_after_png(pngs["before_after"], result)
        (tmp / "index.html").write_text(_html(result, pngs), encoding="utf-8")
        for p in sorted(tmp.iterdir(), key=lambda p: p.name == "index.html"):
            os.replace(p, out / p.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out / "index.html"
