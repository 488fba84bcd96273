"""Motor commands at a high rate from what ArduCopter 4.x really logs.

ArduCopter writes RCOU (and MOTB) in its 10 Hz loop whatever LOG_BITMASK says, while RATE can
be logged at 400 Hz. RATE.ROut/POut/YOut are the mixer's roll, pitch and yaw inputs and AOut
its (filtered) throttle; through the emulator's own mixer and thrust linearisation
(fc.motors.MotorsMatrix.mix_series, the kernel the emulator flies with), with the log's MOT_
parameters, its frame, and MOTB's ThrAvMx, LiftMax and BatVolt, they give the PWM of every
motor at the RATE rate.

The rebuilt series is checked against the logged RCOU at its own time stamps, and used only
where it agrees (RMS within AGREE_US, or AGREE_FRAC of the output range); outside flight
(RCOU at or below ground idle: spool states the mixer does not run in) the logged RCOU is held.
"""

from __future__ import annotations

import numpy as np

REBUILD_BELOW_HZ = 100.0    # RCOU slower than this is rebuilt when RATE is at least this fast
AGREE_US = 8.0
AGREE_FRAC = 0.01


def _rate(t: np.ndarray) -> float:
    d = np.diff(t)
    d = d[d > 0]
    return float(1.0 / np.median(d)) if len(d) else 0.0


def log_param_store(params: dict):
    """A ParamStore holding the log's values of the parameters this emulator knows (defaults for
    the rest): (store, names not applied)."""
    from quad_sitl.params.store import ParamStore

    store = ParamStore()
    skipped = []
    for name, value in sorted(params.items()):
        if name not in store.values:    # unknown here: asking the store would look for a spelling hint
            skipped.append(name)
            continue
        try:
            store.set(name, value, source="log")
        except Exception:     # out of its range
            skipped.append(name)
    return store, skipped


ISA_GAS_CONSTANT = 287.26      # J/(kg K), as AP_Baro
SSL_AIR_DENSITY = 1.225         # kg/m^3
ISA_LAPSE_RATE = 0.0065         # K/m


def air_density_ratio(raw: dict, t: np.ndarray):
    """AP_Baro::get_air_density_ratio from BARO (1 / EAS2TAS^2: pressure over the ground
    temperature lapsed to the baro altitude, against sea-level density); None without BARO."""
    b = raw.get("BARO")
    if b is None or not all(k in b for k in ("Press", "GndTemp", "Alt")):
        return None
    temp_k = b["GndTemp"] + 273.15 - ISA_LAPSE_RATE * b["Alt"]
    ratio = b["Press"] / (ISA_GAS_CONSTANT * temp_k) / SSL_AIR_DENSITY
    return np.interp(t, b["t_s"], ratio)


def rebuild_rcou(raw: dict, params: dict, frame: str | None) -> tuple[dict, dict]:
    """(raw with RCOU replaced by the rebuilt series when that is possible and agrees, the logged
    one kept as RCOU_LOGGED; a description of what was done and why)."""
    from quad_sitl.fc.motors import MotorsMatrix, pwm_output_range

    rcou, rate, motb = raw.get("RCOU"), raw.get("RATE"), raw.get("MOTB")
    if rcou is None:
        return raw, {"source": None, "why": "no RCOU in the log"}
    hz_rcou = _rate(rcou["t_s"])
    info = {"source": "RCOU", "rate_hz": round(hz_rcou, 2)}
    if hz_rcou >= REBUILD_BELOW_HZ:
        return raw, info
    hz_rate = _rate(rate["t_s"]) if rate is not None else 0.0
    need = ("ROut", "POut", "YOut", "AOut")
    if rate is None or hz_rate < REBUILD_BELOW_HZ or any(k not in rate for k in need):
        info["why"] = (f"RCOU at {hz_rcou:.3g} Hz and RATE " + (f"at {hz_rate:.3g} Hz" if rate is not None else "absent")
                       + f": the motor commands cannot be rebuilt above {hz_rcou:.3g} Hz")
        return raw, info
    if motb is None or not all(k in motb for k in ("LiftMax", "BatVolt", "ThrAvMx")):
        info["why"] = "no MOTB (LiftMax, BatVolt, ThrAvMx): the mixer's throttle limits are unknown"
        return raw, info
    if frame is None or "MOT_SPIN_MIN" not in params:
        info["why"] = "the log's frame or MOT_ parameters are missing: the mixer cannot be rebuilt"
        return raw, info
    lo, hi = pwm_output_range(params.get)          # 3.x flew MOT_PWM_MIN/MAX = 0 on RC3's range
    store, _ = log_param_store(dict(params, MOT_PWM_MIN=lo, MOT_PWM_MAX=hi))
    motors = MotorsMatrix(store, frame)
    t = rate["t_s"]
    sel = (t >= rcou["t_s"][0]) & (t <= rcou["t_s"][-1])
    t = t[sel]
    mt = motb["t_s"]
    at = lambda key: np.interp(t, mt, motb[key])       # noqa: E731  (10 Hz, slow)
    hover = float(params.get("MOT_THST_HOVER", 0.35))
    thr_max = (np.ones(len(t)) if params.get("MOT_BAT_CURR_MAX", 0.0) <= 0.0
               else hover + (1.0 - hover) * at("ThLimit"))
    pwm = motors.mix_series(rate["ROut"][sel], rate["POut"][sel], rate["YOut"][sel], rate["AOut"][sel],
                            at("ThrAvMx"), thr_max, at("LiftMax"), at("BatVolt"), air_density_ratio(raw, t))
    logged = np.column_stack([rcou[f"C{i}"] for i in range(1, 5)])
    idx = np.clip(np.searchsorted(rcou["t_s"], t - 1e-7, side="right") - 1, 0, len(rcou["t_s"]) - 1)
    held = logged[idx]
    idle = lo + (float(params.get("MOT_SPIN_MIN", 0.15)) - 0.005) * (hi - lo)
    flying = held.min(axis=1) > idle
    pwm[~flying] = held[~flying]
    # agreement at the RCOU stamps: the RATE sample written with (or just before) each RCOU
    k = np.clip(np.searchsorted(t, rcou["t_s"] + 1e-7, side="right") - 1, 0, len(t) - 1)
    ok = logged.min(axis=1) > idle
    if ok.sum() < 10:
        info["why"] = f"only {int(ok.sum())} RCOU records in flight: the rebuild cannot be checked"
        return raw, info
    err = pwm[k[ok]] - logged[ok]
    rms = float(np.sqrt(np.mean(err ** 2)))
    limit = max(AGREE_US, AGREE_FRAC * (hi - lo))
    info.update(rebuild_rms_us=round(rms, 2), rebuild_p95_us=round(float(np.percentile(np.abs(err), 95)), 2),
                rebuild_checked=int(ok.sum()))
    if rms > limit:     # (the RCOU stamps in flight; ground and spool-up hold the logged RCOU)
        info["why"] = (f"the mixer rebuilt from RATE differs from the logged RCOU by {rms:.1f} us RMS "
                       f"(> {limit:.1f} us): RCOU at {hz_rcou:.3g} Hz is used as logged")
        return raw, info
    out = dict(raw)
    out["RCOU_LOGGED"] = rcou
    out["RCOU"] = dict({f"C{i + 1}": pwm[:, i] for i in range(4)}, t_s=t, TimeUS=t * 1e6)
    info.update(source="RATE", rate_hz=round(hz_rate, 2), logged_rate_hz=round(hz_rcou, 2),
                rcou_samples=int(len(logged)), rcou_matched=int(np.sum(np.abs(err).max(axis=1) <= limit)),
                share_rebuilt=round(float(flying.mean()), 4), rms_us_at_matched_rcou=round(rms, 2))
    return out, info
