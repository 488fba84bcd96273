"""ArduPilot SITL logs of the thesis frame: `model init` on one null flight, then `diagnose`
with that model on the other flights; writes docs/ardupilot_sitl_diagnosis.md.

    python tools/sitl_diagnosis_table.py            # makes/reuses the logs (make_sitl_logset.py)
    python tools/sitl_diagnosis_table.py --no-write

Per flight: what was injected (SIM_ params), what diagnose accepts first and its fitted
parameters, and the error on the effect's channels before and after (RMS of the
equation-error residual over the airborne samples of the 50 Hz fit grid, the init model vs
the init model with the accepted effects). tests/test_sitl_model_init.py asserts the same.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
DOC = ROOT / "docs" / "ardupilot_sitl_diagnosis.md"

_spec = importlib.util.spec_from_file_location("make_sitl_logset", ROOT / "tools" / "make_sitl_logset.py")
logset = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(logset)

# flight: (injected, what diagnose must find first, the channels it acts on)
EXPECT = {
    "null_b": ("nothing (other doublet timing)", None, ()),
    "wind": ("SIM_WIND_SPD 3 m/s from 45 deg, SIM_WIND_T 1", "wind", ("acc_x", "acc_y")),
    "weak_motor": ("SIM_ENGINE_FAIL 0 (motor 1), SIM_ENGINE_MUL 0.8", "motor_mismatch",
                   ("gyr_dot_x", "gyr_dot_y", "gyr_dot_z")),
    "vibration": ("SIM_VIB_MOT_MAX 130, SIM_ACC1_RND 3 m/s^2", "vibration", ("acc_x", "acc_y", "acc_z")),
    "vibration_batch": ("the same, IMU records at 25 Hz, batch sampler on (INS_LOG_BAT_MASK 1)", "vibration",
                        ("acc_x", "acc_y", "acc_z")),
}


def with_sitl_engine_mul(ld, flight: str = "weak_motor"):
    """The log with the failed motor's logged command turned into what ArduPilot's ESC got:
    SIM_ENGINE_MUL scales the servo output of SIM_ENGINE_FAIL above 1000 us
    (AP_HAL_SITL/SITL_State.cpp, SITL_State::_simulator_servos: (PWM - 1000) x MUL + 1000; sim/sim_faults.py
    does the same). The fault in SITL's own form: what do the library's effects leave of it?"""
    from quad_sitl.analysis.logdata import LogData

    p = logset.FLIGHTS[flight]["params"]
    key, mul = f"C{int(p['SIM_ENGINE_FAIL']) + 1}", float(p["SIM_ENGINE_MUL"])
    raw = dict(ld.raw)
    raw["RCOU"] = dict(raw["RCOU"], **{key: (np.asarray(raw["RCOU"][key], float) - 1000.0) * mul + 1000.0})
    return LogData(ld.path, raw, ld.params, ld.truncated_at, ld.file_bytes, param_history=ld.param_history,
                   imu_batch=ld.imu_batch, pwm_info=ld.pwm_info)


def thrust_share_of_scaled_command(model, flight: str = "weak_motor", pwms=(1350.0, 1600.0)) -> list[float]:
    """The thrust the failed motor makes at PWM x over the thrust at x, through the model's ESC
    map, with SIM_ENGINE_MUL applied as SITL does: one eps cannot be all of them."""
    from quad_sitl.analysis.model import omega_cmd_array

    mul = float(logset.FLIGHTS[flight]["params"]["SIM_ENGINE_MUL"])
    out = []
    for pwm in pwms:
        w = omega_cmd_array(model.vehicle, np.array([pwm, (pwm - 1000.0) * mul + 1000.0]), (1000.0, 2000.0))
        out.append(float((w[1] / w[0]) ** 2))
    return out


def channel_rms(ld, model, channels) -> dict[str, float]:
    """RMS of the residual per channel on the airborne rows of the 50 Hz fit grid."""
    from quad_sitl.analysis.fit_data import FitData
    from quad_sitl.sim.effects.base import CHANNELS

    g = FitData(ld, model).low
    r = g.meas - g.pred(model)
    return {c: float(np.sqrt(np.mean(r[:, CHANNELS.index(c)] ** 2))) for c in channels}


def run(names=None, init_flight="null_a") -> dict:
    """Init on ``init_flight``; diagnose each other flight. Returns the rows and the init result."""
    from quad_sitl.analysis.diagnose import diagnose
    from quad_sitl.analysis.logdata import load_log
    from quad_sitl.analysis.model_init import init_model

    names = list(names or EXPECT)
    paths = logset.logset([init_flight] + names)
    t0 = time.perf_counter()
    init = init_model(load_log(paths[init_flight]))
    t_init = time.perf_counter() - t0
    model = init["model"]
    rows = []
    for n in names:
        injected, want, channels = EXPECT[n]
        ld = load_log(paths[n])
        t0 = time.perf_counter()
        d = diagnose(ld, model)
        secs = time.perf_counter() - t0
        acc = [r for r in d["ranking"] if r["accepted"]]
        row = {"flight": n, "injected": injected, "expected": want, "accepted": d["accepted"],
               "first": acc[0]["effect"] if acc else None, "seconds": secs, "channels": channels,
               "params": {k: (v, acc[0]["stderr"].get(k)) for k, v in acc[0]["params"].items()} if acc else {},
               "summary": d["summary"]}
        if acc and channels:
            m2 = model
            for a in acc:
                if a["effect"] != "vibration":
                    m2 = m2.with_effect(a["effect"], dict(a.get("fixed", {}), **a["params"]))
            if acc[0]["effect"] == "vibration":   # a sensor effect: the 1P-band IMU signal, held out
                tr = acc[0]["tracked"]
                row["before"], row["after"] = tr["rms_before"], tr["rms_after"]
                row["drop"] = {c: acc[0]["error_drop_per_channel"].get(c) for c in channels}
                row["source"] = f"{acc[0]['imu_source']}; phase tracked in {tr['segment_s']:.2g} s segments"
            else:
                before, after = channel_rms(ld, model, channels), channel_rms(ld, m2, channels)
                row["before"], row["after"] = before, after
                row["drop"] = {c: 1.0 - after[c] / before[c] for c in channels}
        if n == "weak_motor":      # the fault as SITL applies it: is cg_offset ArduPilot's or ours?
            scaled = with_sitl_engine_mul(ld)
            ds = diagnose(scaled, model)
            gyr = ("gyr_dot_x", "gyr_dot_y", "gyr_dot_z")
            row["cg_offset"] = next((r for r in d["ranking"] if r["effect"] == "cg_offset" and r["accepted"]), None)
            row["command_scaled"] = {
                "accepted": ds["accepted"], "rms_logged": channel_rms(ld, model, gyr),
                "rms_scaled": channel_rms(scaled, model, gyr), "biases": ds["biases"],
                "fits": {r["effect"]: r for r in ds["ranking"] if r["effect"] in ("cg_offset", "motor_mismatch")},
                "thrust_share": thrust_share_of_scaled_command(model)}
        rows.append(row)
    return {"rows": rows, "init": init, "init_seconds": t_init, "init_flight": init_flight,
            "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}


def markdown(res: dict) -> str:
    init = res["init"]
    out = ["# ArduPilot 4.5.7 SITL logs of the thesis frame: model init, then diagnose", "",
           "Generated by `python tools/sitl_diagnosis_table.py` (logs: `tools/make_sitl_logset.py`, ArduCopter "
           "4.5.7 SITL with `thesis_f450.json`, GUIDED flight: hover, roll/pitch/yaw/climb doublets, forward "
           "flight out and back; IMU/ATT/RATE at 400 Hz (vibration_batch: IMU at 25 Hz), RCOU at 10 Hz, motor "
           "commands rebuilt from RATE).", "",
           f"The model: `quad-sitl model init` of flight `{res['init_flight']}` ({res['init_seconds']:.1f} s). "
           "Its fitted and param values:", "",
           "| value | | from |", "|---|---|---|"]
    for r in init["values"]:
        se = "" if r["stderr"] is None else f" ± {r['stderr']:.2g}"
        out.append(f"| {r['key']} | {r['value']:.4g}{se} {r['units']} | {r['how']} |")
    load = res.get("load_average")
    out += ["", "Diagnose with that model on the other flights (nothing else changed; s: wall seconds"
            + (f", load average {load:.1f} when this was generated" if load is not None else "") + "):", "",
            "| flight | injected | accepted (first first) | fitted | channels: RMS before -> after (drop) | s |",
            "|---|---|---|---|---|---|"]
    for r in res["rows"]:
        fitted = ", ".join(f"{k} = {v:.4g}" + ("" if se is None else f" ± {se:.2g}")
                           for k, (v, se) in r["params"].items()) or "-"
        if "after" in r:
            ch = "; ".join(f"{c}: {r['before'][c]:.3g} -> {r['after'][c]:.3g} ({100 * r['drop'][c]:.0f} %)"
                           for c in r["channels"])
        elif "drop" in r:
            ch = "; ".join(f"{c}: held-out drop {100 * (r['drop'][c] or 0):.0f} %" for c in r["channels"])
        else:
            ch = "-"
        if r.get("source"):
            ch += f" ({r['source']})"
        out.append(f"| {r['flight']} | {r['injected']} | {', '.join(r['accepted']) or 'nothing'} | {fitted} | "
                   f"{ch} | {r['seconds']:.1f} |")
    out += ["", "Notes:", "",
            "- Wind and the weak motor: the error on the effect's channels falls by 98-100 %. The weak motor's "
            "yaw channel keeps a constant bias (named in the summary): motor_mismatch's eps scales a motor's thrust "
            "only (its drag torque keeps k_Q w^2), so a weaker motor's lost yaw torque stays in the residual.",
            weak_motor_note(res),
            "- Vibration is found at the ESC telemetry RPM (~83 Hz; the init model's ESC map says ~57 Hz) as "
            "ArduPilot injects it (AP_InertialSensor_SITL::generate_accel): the same sin(phase) per motor on x, y "
            "and z (z_ratio 1, rotating 0: one shake direction). Its error is the IMU signal in the 1P band "
            "(rotor range +- 10 %), held out: the line is fitted as a waveform whose phase follows the ESC RPM, "
            "per 1 s segment on three quarters and scored on the fourth (ArduPilot jitters each sample's phase "
            "step by up to 12 %, so the phase wanders: in a check on this log the held-out drop was 73 % with "
            "0.5 s segments, 65 % with 1 s, 51 % with 1.5 s and 26 % with 3 s). The windows' "
            "band power alone falls only 26-29 %: four lines at one speed beat with random relative phases. "
            "The fit runs on the log's own rate (400 Hz IMU: an 83 Hz line is below its 200 Hz Nyquist; the 50 Hz "
            "fit grid would fold it to 17 Hz); with IMU records at 25 Hz it runs on the IMU batch sampler "
            "(1 kHz raw bursts of ~1 s). accel_amp_m_s2 is per rotor at omega_ref through the omega^2 template: "
            "1.6 from the 400 Hz IMU (through the INS filter at the sensor's 1 kHz), 2.6 from the raw batches; "
            "SIM_ACC1_RND is 3. The gap between the two is not explained yet.",
            "- Inertia: the stderr is the delete-one-block jackknife over 5 s blocks (a doublet each) where larger than the residual's (ixx ~0.3 %, "
            "iyy 0.2 %); the fitted values sit ~3 % below the frame's on both null flights alike: a bias of the "
            "model's structure (motor map, yaw damping) that no resampling of one log reveals.",
            "- Not modelled by the library: the yaw-rate damping of ArduPilot's frame (gyr_dot_z ~ gyro_z in "
            "every summary)."]
    out += ["", "Summaries:", ""] + [f"- {r['flight']}: {r['summary']}" for r in res["rows"]]
    return "\n".join(out) + "\n"


def weak_motor_note(res: dict) -> str:
    """Why the weak motor gets cg_offset too, with the numbers of the command-scaled check."""
    row = next((r for r in res["rows"] if r["flight"] == "weak_motor" and "command_scaled" in r), None)
    if row is None:
        return "- (weak_motor not run: no check of its second effect)"
    cs = row["command_scaled"]
    cg = row.get("cg_offset")
    lo, hi = cs["thrust_share"]
    fits = "; ".join(f"{e} {', '.join(f'{k} {v:+.2g}' for k, v in r['params'].items())} (delta BIC "
                     f"{r['delta_bic']:.0f}, held-out drop {100 * r['error_drop']:.0f} %)" for e, r in cs["fits"].items())
    rms = ", ".join(f"{c} {cs['rms_logged'][c]:.3g} -> {cs['rms_scaled'][c]:.3g}" for c in cs["rms_logged"])
    return ("- The weak motor also gets cg_offset, second" + (
        f" (dx {cg['params']['dx_m'] * 1e3:+.1f} mm, dy {cg['params']['dy_m'] * 1e3:+.1f} mm)" if cg else "")
        + ". It is the library's error, not ArduPilot's: SIM_ENGINE_MUL scales motor 1's PWM above 1000 us "
        "(AP_HAL_SITL/SITL_State.cpp, `SITL_State::_simulator_servos`; quad_sitl's sim/sim_faults.py does the same), and through "
        f"the ESC's thrust curve (MOT_THST_EXPO 0.65, MOT_SPIN_MIN 0.15) that is {100 * lo:.0f} % of the thrust at "
        f"1350 us but {100 * hi:.0f} % at 1600 us, where motor_mismatch's eps is one thrust share: the part of "
        "the loss that follows the command stays in roll and pitch (their residual after motor_mismatch alone "
        "correlates with pwm1, r = -0.58/+0.57), and cg_offset, a moment proportional to the total thrust, takes "
        "it. The check: with motor 1's logged command scaled as SITL scales it "
        "(`with_sitl_engine_mul`), the same init model's residual RMS falls " + rms + " rad/s^2 (the yaw bias "
        "goes as well: the slower rotor's drag torque, which eps cannot scale), and diagnose accepts "
        + (", ".join(cs["accepted"]) or "nothing") + f" ({fits}). ArduPilot's motor positions are symmetric "
        "(nothing is accepted on the null flights). The library has no command-scale (ESC) form of a weak "
        "motor; until it has, a weak motor is reported as motor_mismatch plus a sub-millimetre cg_offset.")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("flights", nargs="*")
    args = ap.parse_args(argv)
    why = logset.available()
    if why:
        print(f"error: {why}", file=sys.stderr)
        return 2
    res = run(args.flights or None)
    text = markdown(res)
    print(text)
    if not args.no_write:
        DOC.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
