"""Which effect is missing from the model? Rank the library against a log (sysid.md 5.6).

    out = diagnose(ld, model)     # {"ranking": [...], "not_separable": [...], "unexplained": [...]}

1. The equation-error residual of the current model on the airborne samples of a 50 Hz
   copy of the log (fit_data.FitData; 100 Hz for motor lag and once the model has one).
2. Every effect of the library that the model lacks is fitted through the model, jointly
   with the effects accepted so far, all their parameters free (fit.fit_on_grid:
   Model.with_effect -> predict, bounded soft_l1 least squares): parameters +- stderr,
   explained share, delta BIC with an effective sample size (the candidate's parameters
   only), and the error drop on held-out time blocks. Against the accepted effects' frozen
   values a candidate could only explain what they left: battery sag accepted first takes
   the mean of a ground effect, which then looks too small to pass. Vibration, a sensor
   effect with no low-pass signature, is fitted in the IMU spectrum instead (vibration_fit.fit_vibration).
3. Greedy forward selection. A candidate passes if delta BIC > ACCEPT_DBIC, its held-out
   error drop > ACCEPT_DROP and no fitted parameter sits on a bound that is not "off".
   Of those that pass, the one removing the largest share of the HELD-OUT residual energy
   is accepted with the values its joint fit gave every accepted effect; each earlier pick
   is then tested again, fitted jointly with the others (backward elimination), and the
   other candidates are refitted (those whose channels the joint fit does not touch keep
   their fit), up to MAX_ACCEPT effects.
4. Confounding: candidates that explain the same residual (signature correlation >=
   CONFUSED_CORR) nearly as well (log-likelihood gain >= CONFUSED_SHARE of the best's)
   cannot be told apart with this log: the simplest (fewest parameters) is accepted and
   the pair is reported with the manoeuvre that would separate them (SEPARATE, else the
   effects' excited_by); NESTED pairs (one a special case of the other) are not reported.
5. Whatever structure remains: each channel's final residual is correlated with logged
   variables (velocities, height, voltage, PWM, rates, attitude, position, time), so the
   user learns what is missing even beyond the library. An accepted effect is of low
   confidence if its channels keep such a correlation (|r| >= LOW_CONFIDENCE_R), it is not
   separable, or it removes < 20 % of its channels' held-out error.
"""

from __future__ import annotations

import math

import numpy as np

from quad_sitl.analysis.fit import F_SCALE, SPEC, fit_in, public, with_fit
from quad_sitl.analysis.fit_data import FAST, K_FOLDS, FitData, biases as _biases
from quad_sitl.analysis.fit_data import unexplained as _unexplained
from quad_sitl.analysis.model import load_model
from quad_sitl.errors import InputError
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.effects.base import CHANNELS

ACCEPT_DBIC = 10.0
ACCEPT_DROP = 0.10
MAX_ACCEPT = 3
CONFUSED_CORR = 0.9
CONFUSED_SHARE = 0.9
LOW_CONFIDENCE_R = 0.5
NO_EFFECT = "no missing effect found"

# One effect is a special case of the other (equal eps_i = a thrust scale): never "not separable".
NESTED = {frozenset(("motor_mismatch", "thrust_scale"))}

# Pair-specific separating manoeuvres (else: both effects' excited_by).
SEPARATE = {frozenset(k.split("/")): v for k, v in {
    "cg_offset/motor_mismatch": "yaw spins and roll/pitch steps at several thrust levels (each motor's share "
                                "of the thrust changes)",
    "battery_sag/thrust_scale": "a long hover draining the battery, and climbs (current steps): the voltage must vary",
    "ground_effect/thrust_scale": "hover at several heights from 0.2 m to 2 m",
    "ground_effect/battery_sag": "low hovers early and late in the flight (several voltages)",
    "rotor_drag/parasitic_drag": "forward flight at several speeds, slow and fast (linear vs quadratic in airspeed)",
    "rotor_drag/wind": "hover with slow yaw rotations, and legs up and down wind",
    "wind/cg_offset": "hover with slow yaw rotations (body- vs world-fixed force)",
    "wind/tether": "fly away from the anchor in several directions",
    "tether/rotor_drag": "hold positions at several distances from the anchor",
    "torque_scale/battery_sag": "yaw steps early and late in the flight (several voltages)",
}.items()}


def _touched(res) -> set:
    return set(res.get("channels_changed", ()))


def _sig_corr(a, b) -> float:
    sa, sb = a.get("_signature"), b.get("_signature")
    if sa is None or sb is None or sa.shape != sb.shape:
        return 0.0
    x, y = sa.astype(float).ravel(), sb.astype(float).ravel()
    d = math.sqrt(float(x @ x) * float(y @ y))
    return float(x @ y) / d if d > 0 else 0.0


def _score(r: dict) -> float:
    """Ranking score: the share of the held-out residual energy (noise units, all channels)
    the effect removes; for vibration, the share of the IMU's high-band energy."""
    return r.get("heldout_explained", r["explained"]) if r["delta_bic"] > 0 else -1.0 + 1e-6 * r["delta_bic"]


def _verdict(r: dict) -> list[str]:
    why = []
    if r.get("not_testable"):
        why.append(r["not_testable"])
    if not r["delta_bic"] > ACCEPT_DBIC:
        why.append(f"delta BIC {r['delta_bic']:.1f} <= {ACCEPT_DBIC:g}")
    if not r["error_drop"] > ACCEPT_DROP:
        why.append(f"held-out error drop {100 * r['error_drop']:.1f} % <= {100 * ACCEPT_DROP:g} %")
    if r["pinned"]:
        why.append("fitted at a bound: " + ", ".join(r["pinned"]))
    return why


def _pick(ok: list[dict], confirm) -> dict | None:
    """The candidate to accept: the one of ``ok`` that scores best, or the simplest of its
    twins (parsimony: they explain the same thing as well); ``confirm(r)`` gives the fit to
    accept or None when it no longer passes, and the next best is tried."""
    ok = list(ok)
    while ok:
        best = max(ok, key=_score)
        twins = [r for r in ok if r is best or (_sig_corr(best, r) >= CONFUSED_CORR
                                                and r["log_lr"] >= CONFUSED_SHARE * best["log_lr"])]
        best = min(twins, key=lambda r: (len(r["params"]), -_score(r)))
        sure = confirm(best)
        if sure is not None:
            return sure
        ok.remove(best)
    return None


def _separating(a: str, b: str) -> str:
    return SEPARATE.get(frozenset((a, b))) or f"{REGISTRY[a].excited_by}; and {REGISTRY[b].excited_by}"


def _progress(enabled: bool):
    import contextlib

    if not enabled:
        return contextlib.nullcontext(None)
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeElapsedColumn(), console=Console(stderr=True), transient=True)


def diagnose(log, model=None, progress: bool = False, candidates=None, max_accept: int = MAX_ACCEPT) -> dict:
    """Rank the library's effects against ``log`` for ``model`` (JSON-able dict, best first)."""
    from quad_sitl.analysis.logdata import LogData, load_log

    ld = log if isinstance(log, LogData) else load_log(log)
    model = load_model(model)
    ld.require("accel")
    names = [n for n in (candidates or REGISTRY) if n in REGISTRY and n not in model.effects]
    unknown = [n for n in (candidates or ()) if n not in REGISTRY]
    if unknown:
        raise InputError("effects", None, unknown[0], "an effect name, one of " + ", ".join(sorted(REGISTRY)))
    skipped = {}
    for n in list(names):
        needs = SPEC.get(n, {}).get("needs_any")
        if needs and not any(x in model.effects for x in needs):
            skipped[n] = f"acts only through {' or '.join(needs)}, which the model lacks"
            names.remove(n)
    ident = ld.identifiability({n: REGISTRY[n].channels for n in names})
    for n in list(names):
        if not ident[n]["identifiable"]:
            skipped[n] = "not identifiable from this log: " + ident[n]["why"]
            names.remove(n)
    warnings = model.check_log(ld) + ld.rate_warnings("accel", names)
    limits = ld.channel_limits()
    if limits:
        warnings.append(f"channels {', '.join(limits)} are not fitted: {next(iter(limits.values()))}")
    data = FitData(ld, model)
    k = CHANNELS.index("acc_z")
    warnings = [w for w in warnings if not w.startswith("this log looks like another vehicle")] + model.wrong_vehicle(
        ld, float(np.mean(data.low.r0[:, k])))
    current = model
    accepted: list[dict] = []
    latest: dict[str, dict] = {}
    pairs: dict[frozenset, dict] = {}
    with _progress(progress) as bar:
        round_no = 0
        while True:
            round_no += 1
            todo = [n for n in names if n not in {a["effect"] for a in accepted}]
            if not todo:
                break
            task = bar.add_task(f"diagnose round {round_no}", total=len(todo)) if bar else None
            last = accepted[-1] if accepted else None
            joint = tuple(a["effect"] for a in accepted)
            lin: dict = {}      # the accepted effects' Jacobians at the current model, per grid
            for n in todo:
                prev = latest.get(n)
                keep = prev is not None and last is not None and (prev.get("spectral") or (
                    not (_touched(prev) & _touched(last)) and prev["rate_hz"] == data.grid(n).rate_hz))
                if not keep:   # warm start from the previous round's fit; the accepted ones free too
                    latest[n] = fit_in(data, current, n, prev["_all_params"] if prev else None, prev,
                                       joint=joint, linearised=lin)
                    latest[n]["round"] = round_no
                if bar:
                    bar.advance(task)
            for n in todo:      # kept fits: their share of the NEW baseline's held-out energy
                r = latest[n]
                if "_gain" in r:
                    g = data.grid(n)
                    r["heldout_explained"] = float(r["_gain"].sum() / np.sum(np.sum(g.r0 ** 2, 0) / g.noise ** 2))
            ok = [latest[n] for n in todo if not _verdict(latest[n])]
            if not ok or len(accepted) >= max_accept:
                break

            def confirm(r):     # the decision is made on the exact joint fit, not the screening one
                if not r.get("_linearised"):
                    return r
                exact = fit_in(data, current, r["effect"], r["_all_params"], r, joint=joint)
                exact["round"] = round_no
                latest[r["effect"]] = exact
                return None if _verdict(exact) else exact

            best = _pick(ok, confirm)
            if best is None:
                break
            for n in todo:
                other = latest[n]
                if other is best or other["delta_bic"] <= ACCEPT_DBIC or frozenset((best["effect"], n)) in NESTED:
                    continue
                c = _sig_corr(best, other)
                if c >= CONFUSED_CORR and other["log_lr"] >= CONFUSED_SHARE * best["log_lr"]:
                    key = frozenset((best["effect"], n))
                    pairs[key] = {"effects": [best["effect"], n], "manoeuvre": _separating(best["effect"], n),
                                  "signature_corr": round(c, 3),
                                  "log_lr_difference": round(best["log_lr"] - other["log_lr"], 2)}
            best["accepted"] = True
            accepted.append(best)
            current = with_fit(current, best)       # the accepted ones as the joint fit left them
            data.rebase(current)
            if len(accepted) > 1:       # backward elimination: is each still needed, the others free?
                for old in list(accepted):
                    name = old["effect"]
                    others = current.without_effect(name)
                    data.rebase(others)
                    new = fit_in(data, others, name, old["_all_params"], old,
                                 joint=tuple(a["effect"] for a in accepted if a is not old))
                    new.update(round=old["round"], backfitted=True)
                    latest[name] = new
                    if _verdict(new):   # the later effects explain it: drop it again
                        accepted.remove(old)
                        new["dropped"] = "explained by " + ", ".join(a["effect"] for a in accepted)
                        current = others
                    else:
                        accepted[accepted.index(old)] = new
                        current = with_fit(others, new)
                data.rebase(current)
    done = {a["effect"] for a in accepted}
    for a in accepted:      # a later joint fit moved the earlier picks: report the final values
        if not a.get("spectral"):
            a["params"] = {k: float(current.effects[a["effect"]][k]) for k in a["params"]}
    pairs = {k: v for k, v in pairs.items() if not k <= done}
    # what is left, on the grid that represents the final model best (a motor lag: 100 Hz)
    final_grid = data.grid(FAST[0]) if any(n in FAST for n in current.effects) else data.low
    unexplained = _unexplained(final_grid)
    bias = _biases(final_grid)
    ranking = []
    rest = sorted((latest[n] for n in names if n not in done), key=lambda r: -_score(r))
    for r in accepted + rest:
        entry = public(r)
        entry.pop("spectral", None)
        entry["accepted"] = r["effect"] in done
        entry["reason"] = "accepted" if entry["accepted"] else "; ".join(
            ([f"dropped after backfitting: {r['dropped']}"] if r.get("dropped") else []) + _verdict(r))
        if entry["accepted"]:
            own = set(REGISTRY[r["effect"]].channels)
            strong = [u for u in unexplained if u["channel"] in own and abs(u["r"]) >= LOW_CONFIDENCE_R]
            confused = [p["effects"] for p in pairs.values() if r["effect"] in p["effects"]]
            entry["confidence"] = "low" if (strong or confused or r["error_drop"] < 0.2) else "high"
        ranking.append(entry)
    left = "; ".join(f"{u['channel']} correlates with {u['correlates_with']} (r = {u['r']:+.2f})"
                     for u in unexplained)
    if accepted:
        summary = "missing: " + ", ".join(
            f"{a['effect']} (delta BIC {a['delta_bic']:.0f}, held-out error drop {100 * a['error_drop']:.0f} %)"
            for a in accepted) + (f"; structure remains: {left}" if left else "")
    else:
        summary = NO_EFFECT + (f" in the library, but structure remains: {left}" if left else "")
    if bias:
        summary += "; constant biases: " + ", ".join(
            f"{b['channel']} {b['bias']:+.3g} {b['units']} ({b['meaning']})" for b in bias)
    return {"log": ld.path, "model": model.path, "ranking": ranking,
            "not_separable": [p["effects"] for p in pairs.values()],
            "not_separable_detail": list(pairs.values()), "unexplained": unexplained, "biases": bias,
            "accepted": [a["effect"] for a in accepted], "summary": summary, "skipped": skipped,
            "identifiability": ident, "rates": ld.rates, "motor_commands": ld.pwm_info,
            "warnings": warnings, "rules": {"delta_bic_gt": ACCEPT_DBIC, "error_drop_gt": ACCEPT_DROP,
                                            "not_pinned": True, "folds": K_FOLDS, "soft_l1_f_scale": F_SCALE}}
