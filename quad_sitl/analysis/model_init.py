"""`model init`: a baseline model of the vehicle that flew a log (the user's own vehicle).

    out = init_model(ld, mass_kg=1.2, arm_m=0.25)      # {"model": Model, "values": [...], ...}
    save_init(out, "my.toml")

1. From the log's parameters: frame (FRAME_CLASS/FRAME_TYPE), PWM range (MOT_PWM_MIN/MAX,
   0 = RC3_MIN/MAX as ArduCopter), MOT_THST_EXPO, MOT_SPIN_MIN (where the ESC starts),
   battery cells (MOT_BAT_VOLT_MAX / 4.2 V, else the highest logged voltage) and capacity
   (BATT_CAPACITY). What the user gives (--mass-kg, --prop-in, --arm-m) and bench data
   (--bench, thesis Chapter 4 least squares) come next; everything else is the thesis
   F450's value, marked "assumed".
2. Battery sag on, referenced to a full pack (assumed: the thrust map holds at 4.2 V a cell).
3. Fitted, in this order, each through the model (Model.predict, the simulation's code):
   thrust scale from the hover and climbs (acc_z) -> thrust_coeff; roll and pitch inertia
   from the roll/pitch doublets (gyr_dot_x/y = M/I, linear in 1/I); then the baseline
   effects by the diagnosis' own greedy selection (torque_scale from the yaw doublets ->
   torque_coeff, so the yaw torque ratio k_Q/k_T; rotor/parasitic drag from forward flight;
   motor lag where the log's rates allow it), each accepted by the same rules as
   `diagnose`; then inertia and thrust once more on top of them.
   Yaw: gyr_dot_z = sum(k_Q w^2)/Izz only gives k_Q/Izz; Izz is assumed as the thesis'
   Izz/(Ixx+Iyy) times the fitted Ixx+Iyy.
4. Every value carries its source: "log param ...", "user", "bench ...", "fitted ... +-
   stderr (manoeuvre)", or "assumed ...".
Effects that only correct the baseline belong here, so that `diagnose` on a later flight
of the same vehicle finds only what changed.
"""

from __future__ import annotations

import math

import numpy as np

from quad_sitl.analysis.fit_data import FitData, airborne, jackknife_se, tau_samples
from quad_sitl.analysis.model import Model, model_toml
from quad_sitl.errors import InputError
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.vehicle.loader import load_vehicle
from quad_sitl.vehicle.schema import FIELDS

# effects that correct a baseline; the scale ones are folded into the constants
BASELINE_EFFECTS = ("thrust_scale", "torque_scale", "rotor_drag", "parasitic_drag", "motor_lag")
FOLD = {"thrust_scale": "thrust_coeff", "torque_scale": "torque_coeff"}
MANOEUVRE = {"thrust_coeff": "hover and climbs (acc_z)", "ixx_kgm2": "roll doublets (gyr_dot_x)",
             "iyy_kgm2": "pitch doublets (gyr_dot_y)", "torque_coeff": "yaw doublets (gyr_dot_z)",
             "rotor_drag": "forward flight (acc_x, acc_y)", "parasitic_drag": "forward flight and climbs",
             "motor_lag": "roll/pitch/yaw doublets (angular acceleration phase)"}
CELL_FULL_V = 4.2
MIN_FLIGHT_S = 10.0
INCH_M = 0.0254


def _fail(key, value, expected):
    raise InputError("model init", key, value, expected)


def _frame(params: dict) -> str:
    fc, ft = params.get("FRAME_CLASS"), params.get("FRAME_TYPE")
    if fc is not None and fc not in (0.0, 1.0):
        _fail("FRAME_CLASS", f"{fc:g}", "a quad (FRAME_CLASS 1): model files describe quads only")
    frame = {0.0: "quad_plus", 1.0: "quad_x", None: "quad_x"}.get(ft)
    if frame is None:
        _fail("FRAME_TYPE", f"{ft:g}", "PLUS (0) or X (1)")
    return frame


class _Book:
    """The values and where each came from."""

    def __init__(self, vehicle):
        self.v = vehicle
        self.rows: dict[str, dict] = {}

    def set(self, key, value, how, detail, stderr=None, units=None):
        if key in self.v.values:
            self.v.values[key] = float(value)
        src = {"param": f"log param {detail}", "user": f"user: {detail}", "bench": f"bench: {detail}",
               "fitted": f"fitted by quad-sitl model init ({detail})", "assumed": f"assumed: {detail}"}[how]
        if stderr is not None:
            src += f", +- {stderr:.3g}"
        if key in self.v.values:
            self.v.sources[key] = src
        self.rows[key] = {"key": key, "value": float(value), "stderr": None if stderr is None else float(stderr),
                          "units": units or _UNITS.get(key, ""), "how": how, "source": src}


_UNITS = {f.key: f.units for f in FIELDS}


def _from_params(book: _Book, ld, mass_kg, prop_in, arm_m):
    p = ld.params
    v = book.v
    v.frame = _frame(p)
    lo, hi = p.get("MOT_PWM_MIN"), p.get("MOT_PWM_MAX")
    if lo and hi:
        book.set("pwm_min_us", lo, "param", "MOT_PWM_MIN")
        book.set("pwm_max_us", hi, "param", "MOT_PWM_MAX")
    elif p.get("RC3_MIN") and p.get("RC3_MAX"):
        book.set("pwm_min_us", p["RC3_MIN"], "param", "RC3_MIN (MOT_PWM_MIN 0)")
        book.set("pwm_max_us", p["RC3_MAX"], "param", "RC3_MAX (MOT_PWM_MAX 0)")
    if book.v.values["pwm_max_us"] <= book.v.values["pwm_min_us"]:
        _fail("MOT_PWM_MIN/MAX", f"{book.v.values['pwm_min_us']:g}/{book.v.values['pwm_max_us']:g}",
              "a PWM range with MIN < MAX")
    if "MOT_THST_EXPO" in p:
        book.set("thrust_expo", min(max(p["MOT_THST_EXPO"], 0.0), 1.0), "param", "MOT_THST_EXPO")
    if "MOT_SPIN_MIN" in p:
        book.set("cmd_min", min(max(p["MOT_SPIN_MIN"], 0.0), 0.5), "param", "MOT_SPIN_MIN (where the ESC starts)")
    vmax = p.get("MOT_BAT_VOLT_MAX") or 0.0
    if vmax > 0:
        book.set("cells", max(1, round(vmax / CELL_FULL_V)), "param", f"MOT_BAT_VOLT_MAX {vmax:g} V / {CELL_FULL_V} V")
    elif ld.voltage_v is not None and np.nanmax(ld.voltage_v) > 2.0:
        book.set("cells", max(1, math.ceil(np.nanmax(ld.voltage_v) / CELL_FULL_V - 0.05)), "param",
                 "highest BAT.Volt / 4.2 V")
    if p.get("BATT_CAPACITY"):
        book.set("capacity_mah", p["BATT_CAPACITY"], "param", "BATT_CAPACITY")
    m0, l0 = v.values["mass_kg"], v.values["arm_length_m"]
    for key, val, what in (("mass_kg", mass_kg, "--mass-kg"), ("arm_length_m", arm_m, "--arm-m")):
        if val is not None:
            if not (val > 0 and math.isfinite(val)):
                _fail(what, val, "a positive number")
            book.set(key, val, "user", what)
        else:
            book.set(key, v.values[key], "assumed", "the thesis F450's value (give " + what + ")")
    if prop_in is not None:
        if not (prop_in > 0 and math.isfinite(prop_in)):
            _fail("--prop-in", prop_in, "a positive prop diameter in inches")
        book.set("radius_m", 0.5 * prop_in * INCH_M, "user", f"--prop-in {prop_in:g}")
    else:
        book.set("radius_m", v.values["radius_m"], "assumed", "the thesis' 11-inch prop (give --prop-in)")
    # inertia: the thesis values scaled as m L^2 (start values; roll/pitch are fitted)
    k = (v.values["mass_kg"] / m0) * (v.values["arm_length_m"] / l0) ** 2
    for key in ("ixx_kgm2", "iyy_kgm2", "izz_kgm2"):
        v.values[key] *= k


def _from_bench(book: _Book, bench_path):
    from quad_sitl.analysis.bench import G_M_S2, THRUST, TORQUE, OMEGA_SQ, linear_fit, read_bench_csv

    data = read_bench_csv(bench_path)
    t = linear_fit(data[OMEGA_SQ], data[THRUST])
    q = linear_fit(data[OMEGA_SQ], data[TORQUE])
    kt, kq = t.slope * G_M_S2, q.slope
    if not (kt > 0 and kq > 0):
        _fail("--bench", str(bench_path), "bench data with thrust and torque rising with speed")
    book.set("thrust_coeff", kt, "bench", f"{bench_path} thrust slope", t.slope_stderr * G_M_S2)
    book.set("torque_coeff", kq, "bench", f"{bench_path} torque slope", q.slope_stderr)


JACKKNIFE_BLOCK_S = 5.0     # a block holds a doublet and its settling: blocks differ by manoeuvre


def _doublet_blocks(n: int, rate_hz: float, folds) -> list:
    """Contiguous JACKKNIFE_BLOCK_S blocks of the n rows (at least 4), else the grid's folds. The
    five folds are too few to see how the doublets differ (ixx 0.1 % on ArduPilot's frame, where
    5 s blocks say 0.3 %)."""
    k = int(n / (JACKKNIFE_BLOCK_S * rate_hz))
    return np.array_split(np.arange(n), k) if k >= 4 else list(folds)


def _fit_inertia(data: FitData, model: Model, book: _Book, bench: bool = False):
    """gyr_dot = M/I - (gyroscopic coupling)/I: the measured angular acceleration regressed on
    the model's, per axis (the model's is linear in 1/I); stderr from the residual, with the
    samples' correlation time, or the block jackknife if larger. Yaw sees k_Q/Izz: without
    bench data the ratio goes into k_Q (Izz assumed), with bench k_Q into Izz."""
    g = data.low
    pred = g.pred(model)
    vals = {}
    z_key = "izz_kgm2" if bench else "torque_coeff"
    for key, c in (("ixx_kgm2", 3), ("iyy_kgm2", 4), (z_key, 5)):
        x, y = pred[:, c], g.meas[:, c]
        sxx = float(x @ x)
        if sxx <= 0:
            continue
        ratio = float(x @ y) / sxx                    # I_model / I_true (or k_Q,true / k_Q,model)
        r = y - ratio * x
        tau = float(tau_samples(r[:, None])[0])
        se_ratio = math.sqrt(float(r @ r) / max(len(r) - 1, 1) * tau / sxx)
        # the doublets disagree with each other more than the noise says (the other vehicle's
        # dynamics): the delete-a-block jackknife over blocks of a doublet each, if larger
        out = []
        for block in _doublet_blocks(len(x), g.rate_hz, g.folds):
            keep = np.ones(len(x), bool)
            keep[block] = False
            out.append(float(x[keep] @ y[keep]) / max(float(x[keep] @ x[keep]), 1e-300))
        se_ratio = max(se_ratio, float(jackknife_se(np.array(out)[:, None])[0]))
        if not ratio > 0.05:
            continue
        old = model.vehicle.values[key]
        vals[key] = old * ratio if key == "torque_coeff" else old / ratio
        se = old * se_ratio if key == "torque_coeff" else vals[key] * se_ratio / ratio
        axis = MANOEUVRE["torque_coeff"] if c == 5 else MANOEUVRE[key]
        book.set(key, vals[key], "fitted", axis + (" with the bench k_Q" if key == "izz_kgm2" else ""), stderr=se)
    return model.with_values(**vals)


def _fold(model: Model, res: dict, book: _Book, bench: bool = False) -> Model:
    """A fitted scale effect into its constant. Without bench data: k_T or k_Q *= 1 + scale.
    With bench k_T and k_Q: the thrust scale goes into omega_max (T = k_T w^2, so w *=
    sqrt(1 + scale)) and the torque scale into Izz (gyr_dot_z = M_z / Izz)."""
    name = res["effect"]
    s, se = res["params"]["scale"], res["stderr"]["scale"]
    key = FOLD[name]
    old = model.vehicle.values
    if bench and name == "thrust_scale":
        key, k, dk = "omega_max_rad_s", math.sqrt(1.0 + s), 0.5 * se / math.sqrt(1.0 + s)
    elif bench and name == "torque_scale":
        key, k, dk = "izz_kgm2", 1.0 / (1.0 + s), se / (1.0 + s) ** 2
    else:
        k, dk = 1.0 + s, se
    val = old[key] * k
    book.set(key, val, "fitted", MANOEUVRE[FOLD[name]] + (" with the bench coefficient" if bench else ""),
             stderr=abs(old[key]) * dk)
    return model.without_effect(name).with_values(**{key: val})


def hover_thrust_share(ld) -> tuple[float, str]:
    """The hover throttle (thrust share of full-pack maximum): CTUN.ThH (learnt) in flight,
    else MOT_THST_HOVER."""
    if ld.has("CTUN") and "ThH" in ld.raw["CTUN"]:
        th = ld.raw["CTUN"]["ThH"]
        th = th[(th > 0.05) & (th < 0.95)]
        if len(th):
            return float(np.median(th[len(th) // 2:])), "CTUN.ThH (learnt hover throttle)"
    return float(ld.params.get("MOT_THST_HOVER", 0.35)), "MOT_THST_HOVER"


def _start_thrust(book: _Book, ld, bench: bool) -> None:
    """Start values from the hover throttle: 4 k_T w_max^2 * hover share = m g."""
    share, what = hover_thrust_share(ld)
    v = book.v.values
    t_max = v["mass_kg"] * v["gravity_m_s2"] / (4.0 * max(share, 0.05))
    if bench:
        v["omega_max_rad_s"] = math.sqrt(t_max / v["thrust_coeff"])
    else:
        v["thrust_coeff"] = t_max / v["omega_max_rad_s"] ** 2
        book.set("omega_max_rad_s", v["omega_max_rad_s"], "assumed",
                 "the thesis' full-throttle speed (only k_T w_max^2 is seen; give --bench)")
    book.rows["hover_thrust_share"] = {"key": "hover_thrust_share", "value": share, "stderr": None, "units": "-",
                                       "how": "param", "source": f"log {what} (start value of the thrust fit)"}


def init_model(ld, mass_kg=None, prop_in=None, arm_m=None, bench=None, name=None, progress=False) -> dict:
    """The baseline model of the log's vehicle, with every value's source (see module doc)."""
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.fit import fit_on_grid

    ld.require("accel")
    flown_s = float(airborne(ld).sum()) * ld.dt_s
    if flown_s < MIN_FLIGHT_S:
        raise InputError(ld.path, None, f"{flown_s:.1f} s of flight", f"a log with at least {MIN_FLIGHT_S:g} s of "
                         "flight for model init (hover, doublets on roll/pitch/yaw/throttle, forward flight)")
    base = load_vehicle(None).copy()
    base.effects = {}
    base.name = name or "my_vehicle"
    base.description = f"model init from {ld.path}"
    base.path = "<model init>"
    book = _Book(base)
    for key in base.values:
        base.sources[key] = "assumed: the thesis F450's value (the log cannot tell it)"
    _from_params(book, ld, mass_kg, prop_in, arm_m)
    if bench is not None:
        _from_bench(book, bench)
    _start_thrust(book, ld, bench is not None)
    model = Model(base)
    vref = base.values["cells"] * CELL_FULL_V
    model = model.with_effect("battery_sag", {"v_ref_v": vref})
    effects_src = {"battery_sag": {"v_ref_v": f"assumed: the thrust map holds at a full pack "
                                              f"({int(base.values['cells'])} x {CELL_FULL_V} V)"}}
    steps = []
    # thrust first (the hover fixes it), then roll/pitch inertia, then the baseline effects
    data = FitData(ld, model)
    has_bench = bench is not None
    model = _fold(model, fit_on_grid(data.low, model, "thrust_scale"), book, has_bench)
    data.rebase(model)
    model = _fit_inertia(data, model, book, has_bench)
    data.rebase(model)
    d = diagnose(ld, model, candidates=BASELINE_EFFECTS, max_accept=len(BASELINE_EFFECTS), progress=progress)
    steps.append({"step": "baseline effects", "accepted": d["accepted"], "summary": d["summary"],
                  "not_found": {e["effect"]: e["reason"] for e in d["ranking"] if not e["accepted"]}})
    for entry in d["ranking"]:
        if not entry["accepted"]:
            continue
        n = entry["effect"]
        if n in FOLD:
            model = _fold(model, entry, book, has_bench)
        else:
            model = model.with_effect(n, dict(entry.get("fixed", {}), **entry["params"]))
            effects_src[n] = {k: f"fitted by quad-sitl model init ({MANOEUVRE.get(n, n)}), +- {entry['stderr'][k]:.3g}"
                              for k in entry["params"]}
            for k, val in entry["params"].items():
                book.set(f"effects.{n}.{k}", val, "fitted", MANOEUVRE.get(n, n), stderr=entry["stderr"][k],
                         units=entry["units"].get(k, ""))
    # once more on top of the effects: thrust, then inertia (their values move a little)
    data = FitData(ld, model)
    t2 = fit_on_grid(data.grid("thrust_scale"), model, "thrust_scale")
    model = _fold(model, t2, book, has_bench)
    data.rebase(model)
    model = _fit_inertia(data, model, book, has_bench)
    v = model.vehicle
    if not has_bench:       # the yaw doublets see k_Q/Izz only: Izz assumed, k_Q keeps the ratio
        ratio = base_izz_ratio()
        izz = ratio * (v.values["ixx_kgm2"] + v.values["iyy_kgm2"])
        tq = book.rows.get("torque_coeff")
        kq = v.values["torque_coeff"] * izz / v.values["izz_kgm2"]
        se_q = None if tq is None or tq["stderr"] is None else tq["stderr"] * kq / max(tq["value"], 1e-300)
        model = model.with_values(izz_kgm2=izz, torque_coeff=kq)
        book.set("izz_kgm2", izz, "assumed", f"the thesis' Izz/(Ixx+Iyy) = {ratio:.3f} times the fitted "
                 "Ixx+Iyy (the yaw doublets give k_Q/Izz only; give --bench)")
        fitted_q = tq is not None and tq["how"] == "fitted"
        book.set("torque_coeff", kq, "fitted" if fitted_q else "assumed",
                 MANOEUVRE["torque_coeff"] + ", at the assumed Izz" if fitted_q else "the thesis value",
                 stderr=se_q if fitted_q else None)
        v = model.vehicle
    kq, kt = v.values["torque_coeff"], v.values["thrust_coeff"]
    se_q = book.rows.get("torque_coeff", {}).get("stderr")
    book.rows["yaw_torque_ratio_m"] = {"key": "yaw_torque_ratio_m", "value": kq / kt, "units": "m",
                                       "stderr": None if se_q is None else se_q / kt,
                                       "how": book.rows.get("torque_coeff", {}).get("how", "assumed"),
                                       "source": "k_Q / k_T (yaw doublets and hover, or bench)"}
    for key in v.values:      # every other constant: its source stays as set (param/user/assumed)
        v.sources[key] = book.v.sources.get(key, v.sources.get(key, ""))
    v.name, v.description, v.path = base.name, base.description, base.path
    return {"model": model, "values": list(book.rows.values()), "effect_sources": effects_src,
            "steps": steps, "log": ld.path, "pwm_source": ld.pwm_info,
            "rates": ld.rates}


def base_izz_ratio() -> float:
    t = load_vehicle(None).values
    return t["izz_kgm2"] / (t["ixx_kgm2"] + t["iyy_kgm2"])


def init_toml(out: dict) -> str:
    """The model file text: constants with sources, effects with a source per parameter."""
    model = out["model"]
    head = (f"Model file written by quad-sitl model init from {out['log']}.\n"
            "Each value's source says whether it came from the log's params, the user, bench data,\n"
            "a fit (with its standard error and the manoeuvre) or is assumed.")
    body = model_toml(Model(_no_effects(model.vehicle)), head)
    lines = []
    for name, params in model.effects.items():
        lines += ["", f"[effects.{name}]", "enabled = true"]
        units = {p.name: p.units for p in REGISTRY[name].params}
        srcs = out["effect_sources"].get(name, {})
        for k, val in params.items():
            src = srcs.get(k, "held at the effect's default (not fitted)")
            src = src.replace("\\", "\\\\").replace('"', '\\"')
            lines.append(f'{k} = {{ value = {float(val)!r}, units = "{units[k]}", source = "{src}" }}')
    return body + ("\n".join(lines) + "\n" if lines else "")


def _no_effects(vehicle):
    v = vehicle.copy()
    v.effects = {}
    return v


def save_init(out: dict, path):
    """Write the model file atomically; it must load back."""
    from pathlib import Path

    from quad_sitl.analysis.model import load_model
    from quad_sitl.params.files import atomic_write_text

    path = Path(path)
    atomic_write_text(path, init_toml(out))
    load_model(path)
    return path
