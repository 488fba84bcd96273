"""Hidden-effect suite: fly logs with one (or two) effects hidden in the plant, diagnose them
with a model that lacks them, fit, and tabulate recovery, parameter error and error drop.

    python tools/hidden_effect_table.py            # all cases, 2 workers; writes docs/hidden_effects.md
    python tools/hidden_effect_table.py --jobs 1 --case tether --no-write

The plant of every case is the thesis vehicle with ONLY the hidden effect(s) on (its
shipped motor_lag, battery_sag and drag are switched off), the model is the thesis model
(examples/models/thesis_model.toml: no effects) plus `model_effects`. Manoeuvres are the
scenario files in examples/scenarios/hidden/. tests/test_hidden_effects.py runs the same
cases and asserts the required results; this tool writes the table that was measured.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from quad_sitl.sim.effects import REGISTRY  # noqa: E402
from quad_sitl.sim.effects.base import Effect, EffectParam  # noqa: E402

SCENARIOS = ROOT / "examples" / "scenarios" / "hidden"
THESIS_MODEL = ROOT / "examples" / "models" / "thesis_model.toml"
DOC = ROOT / "docs" / "hidden_effects.md"
PARAM_TOL = 0.15          # fitted parameters within 15 % of the truth
DROP_MIN = 0.50           # affected channels' held-out error falls by >= 50 % after fit
ANGLE_TOL_DEG = 15.0      # wind direction (an angle: absolute tolerance)


class RollYawCoupling(Effect):
    """TEST ONLY, not in the library: a yaw moment proportional to the roll rate (an airframe
    asymmetry). Registered in REGISTRY only while its log is flown, never while diagnosing."""

    name = "roll_yaw_coupling"
    params = (EffectParam("c_nm_s", "N.m/(rad/s)", 0.02, -1.0, 1.0, "yaw moment per roll rate"),)
    channels = ("gyr_dot_z",)
    excited_by = "roll doublets and chirps"
    confused_with = ("torque_scale",)
    doc = "M_z = c p (test-only)"

    def wrench(self, s):
        return (0.0, 0.0, 0.0, 0.0, 0.0, self.c_nm_s * s.p)


OFF = {"motor_lag": {"enabled": False}, "battery_sag": {"enabled": False},
       "rotor_drag": {"enabled": False}, "parasitic_drag": {"enabled": False}}
MISMATCH = {"eps1": 0.04, "eps2": -0.04, "eps3": 0.02, "eps4": -0.01}   # all four 1P lines >= 0.6 Hz apart

# name: scenario, hidden effects (plant), truth (scored parameters), model effects, affected channels
CASES = {
    "ground_effect": dict(scenario="ground_low", hidden={"ground_effect": {"k": 2.0}}, affected=["acc_z"],
                          score={"ground_effect": ["k"]}),   # rotor_height_m also absorbs the EKF height offset
    "rotor_drag": dict(scenario="forward_flight", hidden={"rotor_drag": {"k_d": 2.3e-4}}, affected=["acc_x", "acc_y"]),
    "parasitic_drag": dict(scenario="forward_flight", hidden={"parasitic_drag": {"cd_xy": 0.03, "cd_z": 0.05}},
                           affected=["acc_x", "acc_y"]),
    "motor_lag": dict(scenario="fast_doublets", hidden={"motor_lag": {"tau_s": 0.05}},
                      affected=["gyr_dot_x", "gyr_dot_y"]),
    "battery_sag": dict(scenario="battery_drain", hidden={"battery_sag": {"v_ref_v": 12.6}}, affected=["acc_z"]),
    "gyroscopic": dict(scenario="yaw_roll_combo", hidden={"gyroscopic": {"j_r_kgm2": 1.0e-4}},
                       affected=["gyr_dot_x", "gyr_dot_y"]),
    "cg_offset": dict(scenario="hover_yaw_thrust", hidden={"cg_offset": {"dx_m": 0.004, "dy_m": 0.008}},
                      affected=["gyr_dot_x", "gyr_dot_y"]),
    "motor_mismatch": dict(scenario="hover_yaw_thrust",
                           hidden={"motor_mismatch": {"eps1": 0.04, "eps2": -0.03, "eps3": 0.05, "eps4": 0.02}},
                           affected=["acc_z", "gyr_dot_x", "gyr_dot_y"]),
    "tether": dict(scenario="forward_flight",
                   hidden={"tether": {"k_xy_n_m": 1.0, "c_xy_n_s_m": 0.5, "anchor_n_m": 0.5, "anchor_e_m": -0.3,
                                      "line_length_m": 50.0, "k_z_n_m": 0.0, "c_z_n_s_m": 0.0}},
                   score={"tether": ["k_xy_n_m", "c_xy_n_s_m"]}, affected=["acc_x", "acc_y"]),
    "wind": dict(scenario="wind_yaw", hidden={"wind": {"speed_m_s": 4.0, "direction_deg": 120.0, "turb_m_s": 0.3,
                                                       "gust_m_s": 0.0}, "rotor_drag": {"k_d": 2.3e-4}},
                 model_effects={"rotor_drag": {"k_d": 2.3e-4}}, score={"wind": ["speed_m_s", "direction_deg"]},
                 affected=["acc_x", "acc_y"]),
    # a symmetric plant keeps diagonal rotors phase-locked and the 1P lines add coherently;
    # real motors differ: a known +-2 % mismatch (in plant and model) lets their phases drift
    "vibration": dict(scenario="hover_yaw_thrust",
                      hidden={"vibration": {"accel_amp_m_s2": 3.0, "gyro_amp_rad_s": 0.05}, "motor_mismatch": MISMATCH},
                      model_effects={"motor_mismatch": MISMATCH},
                      score={"vibration": ["accel_amp_m_s2", "gyro_amp_rad_s"]}, affected=["acc_x", "acc_y"]),
    "thrust_scale": dict(scenario="hover_yaw_thrust", hidden={"thrust_scale": {"scale": -0.08}}, affected=["acc_z"]),
    "torque_scale": dict(scenario="hover_yaw_thrust", hidden={"torque_scale": {"scale": 0.2}}, affected=["gyr_dot_z"]),
    # pairs: both effects in the top three
    "pair:ground_effect+cg_offset": dict(scenario="ground_low", kind="pair",
                                         hidden={"ground_effect": {"k": 2.0}, "cg_offset": {"dx_m": 0.004, "dy_m": 0.008}}),
    "pair:rotor_drag+motor_lag": dict(scenario="forward_doublets", kind="pair",
                                      hidden={"rotor_drag": {"k_d": 2.3e-4}, "motor_lag": {"tau_s": 0.05}}),
    "pair:tether+thrust_scale": dict(scenario="forward_flight", kind="pair",
                                     hidden={"tether": {"k_xy_n_m": 1.0, "c_xy_n_s_m": 0.5, "line_length_m": 50.0,
                                                        "k_z_n_m": 0.0, "c_z_n_s_m": 0.0},
                                             "thrust_scale": {"scale": -0.08}}),
    # joint: two effects on the same channel, both must be accepted and sized (a candidate
    # fitted against the frozen values of the first could only explain what that one left)
    "joint:battery_sag+ground_effect": dict(
        scenario="ground_low", kind="joint", overrides={"battery.capacity_mah": 600.0,
                                                        "battery.internal_resistance_ohm": 0.08},
        hidden={"ground_effect": {"k": 2.0}, "battery_sag": {"v_ref_v": 12.6}},
        score={"ground_effect": ["k"], "battery_sag": ["v_ref_v"]},
        tol={"ground_effect": PARAM_TOL, "battery_sag": 0.001}),   # v_ref: 0.1 % is 0.2 % of thrust
    # no hidden effect: nothing may be accepted
    "null:fast_doublets": dict(scenario="fast_doublets", kind="null", hidden={}),
    "null:forward_flight": dict(scenario="forward_flight", kind="null", hidden={}),
    "null:hover_yaw_thrust": dict(scenario="hover_yaw_thrust", kind="null", hidden={}),
    # confounded: pure hover with a CG offset -> (cg_offset, motor_mismatch) not separable
    "confounded:cg_offset@pure_hover": dict(scenario="pure_hover", kind="confounded",
                                            hidden={"cg_offset": {"dx_m": 0.004, "dy_m": 0.008}},
                                            pair=["cg_offset", "motor_mismatch"]),
    # outside the library: no library effect accepted (or low confidence), the variable named
    "outside:roll_yaw_coupling": dict(scenario="fast_doublets", kind="outside",
                                      hidden={"roll_yaw_coupling": {"c_nm_s": 0.02}},
                                      expect_unexplained=("gyr_dot_z", "gyro_x")),
}


def fly(case: str, out_dir: str, seed: int | None = None) -> str:
    """Fly a case's scenario with its hidden effects on; returns the log path. ``seed``
    replaces the scenario file's seed (sensor noise, turbulence, vibration phases)."""
    from quad_sitl.scenario.runner import Scenario

    spec = CASES[case]
    with open(SCENARIOS / f"{spec['scenario']}.toml", "rb") as f:
        doc = tomllib.load(f)
    effects = {k: dict(v) for k, v in OFF.items()}
    for name, params in spec["hidden"].items():
        effects[name] = dict(params, enabled=True)
    doc["effects"] = effects
    doc.setdefault("vehicle_overrides", {}).update(spec.get("overrides", {}))
    if seed is not None:
        doc["seed"] = int(seed)
    test_only = "roll_yaw_coupling" in spec["hidden"]
    if test_only:
        REGISTRY[RollYawCoupling.name] = RollYawCoupling
    try:
        scen = Scenario.from_dict(doc, source=f"{spec['scenario']}.toml[{case}]", base_dir=SCENARIOS)
        res = scen.run(log_dir=out_dir)
    finally:
        if test_only:
            REGISTRY.pop(RollYawCoupling.name, None)
    if not res.log_path:
        raise RuntimeError(f"{case}: no log written")
    return res.log_path


def model_for(case: str):
    from quad_sitl.analysis.model import load_model

    m = load_model(str(THESIS_MODEL))
    for name, params in CASES[case].get("model_effects", {}).items():
        m = m.with_effect(name, params)
    return m


def _param_error(name: str, fitted: dict, truth: dict, scored) -> tuple[float, dict]:
    errs = {}
    for k in scored:
        if k == "direction_deg":
            d = (fitted[k] - truth[k] + 180.0) % 360.0 - 180.0
            errs[k] = abs(d) / 360.0 * (360.0 / ANGLE_TOL_DEG) * PARAM_TOL   # 15 deg -> 15 %
        else:
            errs[k] = abs(fitted[k] - truth[k]) / abs(truth[k])
    return (max(errs.values()) if errs else math.nan), errs


def evaluate(case: str, out_dir: str | None = None, seed: int | None = None) -> dict:
    """Fly, diagnose and (single effects) fit one case; the measured row."""
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.fit import fit_effect
    from quad_sitl.analysis.logdata import load_log

    spec = CASES[case]
    kind = spec.get("kind", "single")
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="hidden_")
        out_dir = tmp.name
    t0 = time.perf_counter()
    path = fly(case, os.path.join(out_dir, case.replace(":", "_").replace("+", "_").replace("@", "_")), seed)
    t_fly = time.perf_counter() - t0
    ld = load_log(path)
    model = model_for(case)
    t0 = time.perf_counter()
    diag = diagnose(ld, model)
    t_diag = time.perf_counter() - t0
    ranking = [r["effect"] for r in diag["ranking"]]
    row = {"case": case, "kind": kind, "scenario": spec["scenario"], "log": path,
           "hidden": sorted(k for k in spec["hidden"] if k not in spec.get("model_effects", {})),
           "accepted": diag["accepted"], "top3": ranking[:3], "ranking": ranking,
           "not_separable": diag["not_separable"], "unexplained": diag["unexplained"],
           "summary": diag["summary"], "confidence": {r["effect"]: r.get("confidence") for r in diag["ranking"]
                                                     if r["accepted"]},
           "fly_s": round(t_fly, 1), "diagnose_s": round(t_diag, 2), "seconds_flown": float(ld.t_s[-1])}
    if kind == "single":
        name = next(iter(spec["hidden"]))
        row["effect"] = name
        row["rank"] = ranking.index(name) + 1 if name in ranking else None
        row["first_and_accepted"] = bool(ranking and ranking[0] == name and name in diag["accepted"])
        fit = fit_effect(ld, model, name)
        truth = spec["hidden"][name]
        scored = spec.get("score", {}).get(name) or list(fit["params"])
        row["param_error"], row["param_errors"] = _param_error(name, fit["params"], truth, scored)
        row["fitted"] = {k: fit["params"][k] for k in fit["params"]}
        row["stderr"] = {k: fit["stderr"][k] for k in fit["params"]}
        row["truth"] = {k: truth[k] for k in scored}
        drops = fit["error_drop_per_channel"]
        row["error_drop"] = {c: round(drops[c], 4) for c in spec["affected"]}
        row["error_drop_min"] = min(drops[c] for c in spec["affected"])
        if name == "ground_effect":     # the same fit with a noisy logged height
            row["height_noise"] = height_noise_rows(path)
    if kind == "joint":         # every hidden effect accepted, sized by the diagnosis itself
        final = {r["effect"]: r["params"] for r in diag["ranking"] if r["accepted"]}
        row["fitted"] = {n: {k: final[n][k] for k in ks} for n, ks in spec["score"].items() if n in final}
        row["truth"] = {n: {k: spec["hidden"][n][k] for k in ks} for n, ks in spec["score"].items()}
        row["param_errors"] = {n: _param_error(n, row["fitted"][n], row["truth"][n], ks)[0]
                               for n, ks in spec["score"].items() if n in row["fitted"]}
    if tmp is not None:
        tmp.cleanup()
    return row


HEIGHT_NOISE_M = (0.02, 0.05)     # white noise on the logged height (XKF1.PD samples, 25 Hz)
HEIGHT_NOISE_SEEDS = (0, 1, 2, 3)


def with_height_noise(ld, sigma_m: float, seed: int):
    """The log again with white noise of sigma_m on its logged height samples (as a noisy
    rangefinder or baro would give), every derived height rebuilt from them."""
    import numpy as np

    from quad_sitl.analysis.logdata import LogData

    raw = {k: dict(v) for k, v in ld.raw.items()}
    pd = np.asarray(raw["XKF1"]["PD"], float)
    raw["XKF1"]["PD"] = pd + sigma_m * np.random.default_rng(seed).standard_normal(len(pd))
    return LogData(ld.path, raw, ld.params, ld.truncated_at, ld.file_bytes, rate_hz=ld.rate_hz,
                   param_history=ld.param_history, imu_batch=ld.imu_batch, pwm_info=ld.pwm_info)


def height_noise_rows(log_path: str) -> list[dict]:
    """Ground effect fitted on the ground_effect case's log with the height noises of
    HEIGHT_NOISE_M, one row per noise and seed (k, its stderr, the noise the fusion found)."""
    from quad_sitl.analysis.fit import fit_effect
    from quad_sitl.analysis.logdata import load_log

    ld = load_log(log_path)
    model = model_for("ground_effect")
    rows = []
    for sigma, seed in [(0.0, None)] + [(s, sd) for s in HEIGHT_NOISE_M for sd in HEIGHT_NOISE_SEEDS]:
        noisy = ld if seed is None else with_height_noise(ld, sigma, seed)
        fit = fit_effect(noisy, model, "ground_effect")
        rows.append({"sigma_m": sigma, "seed": seed, "k": fit["params"]["k"], "k_se": fit["stderr"]["k"],
                     "sigma_found_m": (noisy.height_fusion or {}).get("sigma_m")})
    return rows


def height_noise_table(rows: list[dict]) -> str:
    truth = CASES["ground_effect"]["hidden"]["ground_effect"]["k"]
    lines = ["| height noise | noise found (mean) | k, mean over seeds (truth 2) | bias | stderr (mean) | "
             "RMS error | runs within 2 stderr |", "|---|---|---|---|---|---|---|"]
    for sigma in sorted({r["sigma_m"] for r in rows}):
        sel = [r for r in rows if r["sigma_m"] == sigma]
        k = [r["k"] for r in sel]
        mean = sum(k) / len(k)
        rms = math.sqrt(sum((x - truth) ** 2 for x in k) / len(k))
        se = sum(r["k_se"] for r in sel) / len(sel)
        inside = sum(abs(r["k"] - truth) <= 2 * r["k_se"] for r in sel)
        found = [r["sigma_found_m"] for r in sel if r["sigma_found_m"] is not None]
        lines.append(f"| {100 * sigma:g} cm | {100 * sum(found) / max(len(found), 1):.1f} cm | {mean:.3f} | "
                     f"{100 * (mean / truth - 1):+.1f} % | {se:.3f} | {rms:.3f} | {inside}/{len(sel)} |")
    return "\n".join(lines)


def run_all(cases=None, jobs: int = 2, out_dir: str | None = None, seed: int | None = None) -> dict[str, dict]:
    cases = list(cases or CASES)
    if jobs <= 1:
        return {c: evaluate(c, out_dir, seed) for c in cases}
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futs = {c: ex.submit(evaluate, c, out_dir, seed) for c in cases}
        return {c: f.result() for c, f in futs.items()}


def verdict(row: dict) -> tuple[bool, str]:
    """The required result of the issue's table for this row."""
    k = row["kind"]
    if k == "single":
        ok = (row["first_and_accepted"] and row["param_error"] <= PARAM_TOL and row["error_drop_min"] >= DROP_MIN)
        return ok, "first+accepted, params <= 15 %, affected error drop >= 50 %"
    if k == "pair":
        return all(h in row["top3"] for h in row["hidden"]), "both in the top three"
    if k == "joint":
        tol = CASES[row["case"]]["tol"]
        ok = all(h in row["accepted"] for h in row["hidden"]) and all(
            row["param_errors"].get(n, math.inf) <= t for n, t in tol.items())
        return ok, "both accepted, " + ", ".join(f"{n} within {100 * t:g} %" for n, t in tol.items())
    if k == "null":
        return not row["accepted"], "nothing accepted"
    if k == "confounded":
        pair = set(CASES[row["case"]]["pair"])
        return any(set(p) == pair for p in row["not_separable"]), "reported not separable"
    ch, var = CASES[row["case"]]["expect_unexplained"]
    low = all(v == "low" for v in row["confidence"].values())
    named = any(u["channel"] == ch and u["correlates_with"] == var for u in row["unexplained"])
    return (not row["accepted"] or low) and named, f"none accepted (or low confidence), {ch} ~ {var} named"


def table(results: dict[str, dict]) -> str:
    singles = [r for r in results.values() if r["kind"] == "single"]
    rec = sum(r["first_and_accepted"] for r in singles)
    lines = ["| case | scenario | result | rank of truth | accepted | parameter error | fitted (truth) | "
             "error / stderr | held-out error drop, affected channels | diagnose s | pass |", "|" + "---|" * 11]
    for r in results.values():
        ok, rule = verdict(r)
        acc = ", ".join(r["accepted"]) or "none"
        if r["kind"] == "single":
            fitted = "; ".join(f"{k} {r['fitted'][k]:.4g} ({r['truth'][k]:.4g})" for k in r["truth"])
            drops = ", ".join(f"{c} {100 * v:.0f} %" for c, v in r["error_drop"].items())
            z = max((abs(r["fitted"][k] - r["truth"][k]) / r["stderr"][k] if r["stderr"][k] > 0 else math.inf)
                    for k in r["truth"] if k != "direction_deg") if any(k != "direction_deg" for k in r["truth"]) \
                else math.nan
            lines.append(f"| {r['case']} | {r['scenario']} | {rule} | {r['rank']} | {acc} | "
                         f"{100 * r['param_error']:.1f} % | {fitted} | {z:.1f} | {drops} | {r['diagnose_s']} | "
                         f"{'yes' if ok else '**NO**'} |")
        else:
            extra = {"pair": "top 3: " + ", ".join(r["top3"]),
                     "joint": "; ".join(f"{n}: " + ", ".join(f"{k} {v:.4g} ({r['truth'][n][k]:.4g})"
                                                             for k, v in f.items())
                                        for n, f in r.get("fitted", {}).items()),
                     "null": r["summary"],
                     "confounded": "not separable: " + "; ".join("/".join(p) for p in r["not_separable"]),
                     "outside": "unexplained: " + "; ".join(f"{u['channel']}~{u['correlates_with']} "
                                                            f"(r={u['r']:+.2f})" for u in r["unexplained"])}[r["kind"]]
            lines.append(f"| {r['case']} | {r['scenario']} | {rule} | - | {acc} | - | {extra} | - | - | "
                         f"{r['diagnose_s']} | {'yes' if ok else '**NO**'} |")
    n_ok = sum(verdict(r)[0] for r in results.values())
    head = [f"Recovery (right effect first and accepted): {rec}/{len(singles)} single effects; "
            f"{n_ok}/{len(results)} cases meet their required result."]
    return "\n".join(head + [""] + lines)


def robustness(seeds, jobs: int = 2) -> list[str]:
    """The suite again with every scenario seed replaced: one summary line per seed."""
    lines = []
    for sd in seeds:
        res = run_all(None, jobs, seed=sd)
        bad = [f"{r['case']} ({'; '.join(str(v) for v in (r.get('accepted'), r.get('param_error'), r.get('error_drop')))})"
               for r in res.values() if not verdict(r)[0]]
        singles = [r for r in res.values() if r["kind"] == "single"]
        lines.append(f"* seed {sd}: {sum(verdict(r)[0] for r in res.values())}/{len(res)} cases meet their required "
                     f"result, recovery {sum(r['first_and_accepted'] for r in singles)}/{len(singles)}, worst "
                     f"parameter error {100 * max(r['param_error'] for r in singles):.1f} %, smallest affected-"
                     f"channel error drop {100 * min(r['error_drop_min'] for r in singles):.0f} %"
                     + (f"; failing: {', '.join(bad)}" if bad else ""))
    return lines


def write_doc(results: dict[str, dict], path: Path = DOC, robust: list[str] | None = None) -> None:
    text = f"""# Hidden-effect suite: measured results

Generated by `python tools/hidden_effect_table.py` (the same cases as
`tests/test_hidden_effects.py`). Each log is flown by the emulator with the hidden
effect(s) ON in the plant (the thesis vehicle with only those effects; sensor noise on;
IMU/RCOU logged at 400 Hz), and diagnosed with the thesis model (no effects; the wind case
adds rotor_drag, which wind needs) by `quad-sitl model diagnose`; single effects are then
fitted with `quad-sitl model fit`.

* parameter error: max over the scored parameters of |fitted - truth| / |truth| (the
  wind direction counts 15 deg as 15 %); the `fit` result, 50 Hz (motor lag 100 Hz) grid.
* error / stderr: max over the scored parameters (not the wind direction) of |fitted -
  truth| / stderr, the stderr `fit` reports (at least the delete-a-block jackknife over the
  5 folds); an honest stderr keeps most of these below 2. A systematic error common to
  every time block (motor lag's -1.8 % from the 100 Hz grid, parasitic drag's cd_z) is not
  in any stderr one log can give: there the ratio stays large.
* error drop: 1 - RMS_after / RMS_before of the held-out time blocks (5 folds), per
  affected channel, after `fit` (vibration: of the 1P band-power excess of the IMU).
* manoeuvres: `examples/scenarios/hidden/*.toml`; hidden magnitudes in the tool's CASES; "diagnose s" is
  wall time with two cases in parallel on the 2-core machine (the 5-minute benchmark is
  `tools/bench_model.py`).

{table(results)}
""" + ("" if "height_noise" not in results.get("ground_effect", {}) else f"""
Ground effect with a noisy height: the ground_effect case's log again with white noise on
its logged height samples (XKF1.PD, 25 Hz; {len(HEIGHT_NOISE_SEEDS)} noise seeds), fitted by `model fit`.
The fits use the logged height fused with the vertical acceleration
(`quad_sitl/analysis/height.py`); before that, on the raw height, the gain came out +6.7 %
(2 cm) and +22 % (5 cm) high, with a stderr of 0.09 for an error of 0.44.

{height_noise_table(results["ground_effect"]["height_noise"])}
""") + ("" if not robust else "\nThe same suite with every scenario's seed replaced (sensor noise, turbulence, "
       "vibration phases; `--robustness`):\n\n" + "\n".join(robust) + "\n")
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--case", action="append", help="run only this case (repeatable)")
    ap.add_argument("--seed", type=int, help="override every scenario's seed (robustness runs; implies --no-write)")
    ap.add_argument("--no-write", action="store_true", help="print the table, do not write docs/hidden_effects.md")
    ap.add_argument("--robustness", metavar="S1,S2", help="also run the suite with these seeds; summary in the doc")
    args = ap.parse_args(argv)
    random.seed(0)
    t0 = time.perf_counter()
    results = run_all(args.case, args.jobs, seed=args.seed)
    print(table(results))
    print(f"\n{time.perf_counter() - t0:.0f} s wall")
    robust = None
    if args.robustness:
        robust = robustness([int(x) for x in args.robustness.split(",")], args.jobs)
        print("\n".join(robust))
    if not args.no_write and not args.case and args.seed is None:
        write_doc(results, robust=robust)
        print(f"wrote {DOC}")
    return 0 if all(verdict(r)[0] for r in results.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
