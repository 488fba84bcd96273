"""Motor commands at the IMU rate from RATE's outputs: ArduCopter's own mixer over the log.

ArduCopter 4.5 logs RCOU at 10 Hz whatever LOG_BITMASK says, but RATE (ROut, POut, YOut,
AOut: the rate controllers' outputs and the filtered throttle, the mixer's inputs) at the
loop rate with ATTITUDE_FAST. The emulator's compiled mixer and thrust linearisation
(quad_sitl.fc.motors_kernel: AP_MotorsMatrix::output_armed_stabilizing and
thrust_to_actuator, one implementation) turn them back into the four PWMs, with the
battery compensation from MOTB (LiftMax, BatVolt, ThrAvMax, 10 Hz, interpolated: they
move at 0.5 Hz). The rebuilt PWM is used between two RCOU samples only when it matches
both of them (spool-up, landing and saturation fall back to the held RCOU).
"""

from __future__ import annotations

import numpy as np

from quad_sitl import jit
from quad_sitl.fc import motors_kernel as K
from quad_sitl.fc.motors import FRAMES

MATCH_US = 20.0        # a rebuilt PWM within this of the logged RCOU sample is taken as right
MIN_RCOU_HZ = 50.0     # RCOU faster than this is used as logged
R_AIR = 287.26         # J/(kg K), dry air (ArduPilot AP_Baro ISA constants)
RHO_SEA_LEVEL = 1.225  # kg/m^3, ISA sea level


def _rebuild(s, roll, pitch, yaw, thr, avg_max, lift, batt, density_ratio, out):
    """The mixer and the thrust linearisation per sample; PWM into out (n, 4). The mixer's
    compensation gain is 1 / (lift_max * air density ratio), the curve's lift_max is lift."""
    lo = s[K.PWM_MIN]
    rng = s[K.PWM_MAX] - lo
    for i in range(len(roll)):
        s[K.LIFT_MAX] = lift[i]
        s[K.BATT_FILT] = batt[i]
        K.mix(s, roll[i], pitch[i], yaw[i], thr[i], avg_max[i], 1.0, lift[i] * density_ratio[i],
              False, False, False, False)
        for j in range(K.NUM_MOTORS):
            out[i, j] = lo + rng * K._thrust_to_actuator(s, s[K.RPYT + j])


_rebuild = jit.kernel(_rebuild)


def _mixer_state(params: dict, frame: str):
    s = K.new_state(K.SIZE)
    geo = FRAMES[frame]
    rf = [np.cos(np.radians(a + 90.0)) for a, _, _ in geo]
    pf = [np.cos(np.radians(a)) for a, _, _ in geo]
    yf = [y for _, y, _ in geo]
    for base, f in ((K.ROLL_F, rf), (K.PITCH_F, pf), (K.YAW_F, yf)):
        m = max(abs(x) for x in f)
        for i, v in enumerate(f):
            s[base + i] = float(0.5 * v / m)
    pwm_min, pwm_max = params.get("MOT_PWM_MIN", 1000.0), params.get("MOT_PWM_MAX", 2000.0)
    if not pwm_min or not pwm_max:     # 0: ArduCopter uses the throttle channel's range
        pwm_min, pwm_max = params.get("RC3_MIN", 1000.0), params.get("RC3_MAX", 2000.0)
    s[K.PWM_MIN], s[K.PWM_MAX] = float(pwm_min), float(pwm_max)
    s[K.SPIN_MIN] = float(params.get("MOT_SPIN_MIN", 0.15))
    s[K.SPIN_MAX] = float(params.get("MOT_SPIN_MAX", 0.95))
    s[K.EXPO] = float(min(max(params.get("MOT_THST_EXPO", 0.65), -1.0), 1.0))
    s[K.YAW_HEADROOM] = float(params.get("MOT_YAW_HEADROOM", 200.0)) * 0.001
    return s


def density_ratio(ld) -> np.ndarray:
    """Air density / 1.225 kg/m^3 from BARO pressure and temperature (AP_Motors compensates the
    mixer by it, AP_MOTORS_DENSITY_COMP), clamped to 0.5..1.25 as ArduPilot; 1 without BARO."""
    if not ld.has("BARO") or "Press" not in ld.raw["BARO"] or "Temp" not in ld.raw["BARO"]:
        return np.ones(len(ld))
    rho = ld.grid("BARO", "Press") / (R_AIR * (ld.grid("BARO", "Temp") + 273.15)) / RHO_SEA_LEVEL
    return np.clip(rho, 0.5, 1.25)


def rate_pwm(ld):
    """(pwm (N, 4) on the grid, info dict) rebuilt from RATE, or (None, reason) when it cannot be.

    RCOU samples the rebuild does not match (within MATCH_US) keep the held RCOU around them."""
    if ld.pwm is None or not ld.has("RATE") or not all(f in ld.raw["RATE"] for f in ("ROut", "POut", "YOut", "AOut")):
        return None, "no RATE outputs (ROut, POut, YOut, AOut) in the log"
    if ld.rates.get("RATE", 0.0) < 2 * ld.rates.get("RCOU", 0.0) or ld.rates.get("RATE", 0.0) < MIN_RCOU_HZ:
        return None, f"RATE ({ld.rates.get('RATE', 0):g} Hz) is no faster than RCOU"
    ft = ld.params.get("FRAME_TYPE", 1.0)
    frame = {0.0: "quad_plus", 1.0: "quad_x"}.get(ft)
    if frame is None or ld.params.get("FRAME_CLASS", 1.0) not in (0.0, 1.0):
        return None, f"the mixer rebuild knows quad X and PLUS frames only (FRAME_TYPE {ft:g})"
    s = _mixer_state(ld.params, frame)
    ones = np.ones(len(ld))
    lift = ld.grid("MOTB", "LiftMax") if ld.has("MOTB") else ones
    batt = ld.grid("MOTB", "BatVolt") if ld.has("MOTB") else ones
    thr = ld.grid("RATE", "AOut")
    avg = ld.grid("MOTB", "ThrAvMx") if ld.has("MOTB") and "ThrAvMx" in ld.raw["MOTB"] else thr
    avg = np.maximum(avg, thr)
    rho = density_ratio(ld)
    out = np.empty((len(ld), 4))
    args = [np.ascontiguousarray(a, dtype=float) for a in (
        ld.grid("RATE", "ROut"), ld.grid("RATE", "POut"), ld.grid("RATE", "YOut"), thr, avg,
        np.where(lift > 0, lift, 1.0), np.where(batt > 0, batt, 1.0), rho)]
    _rebuild(s, *args, out)
    # check against every logged RCOU sample; use the rebuild only between two that match
    t_rc = ld.raw["RCOU"]["t_s"]
    logged = np.column_stack([ld.raw["RCOU"][f"C{i}"] for i in range(1, 5)])
    k = np.clip(np.searchsorted(ld.t_s, t_rc), 0, len(ld) - 1)
    ok_rc = np.max(np.abs(out[k] - logged), axis=1) <= MATCH_US
    seg = np.clip(np.searchsorted(t_rc, ld.t_s, side="right") - 1, 0, len(t_rc) - 1)
    nxt = np.minimum(seg + 1, len(t_rc) - 1)
    use = ok_rc[seg] & ok_rc[nxt] & (ld.t_s >= t_rc[0]) & (ld.t_s <= t_rc[-1])
    pwm = np.where(use[:, None], out, ld.pwm)
    err = np.abs(out[k] - logged)[ok_rc]
    info = {"source": "RATE", "rcou_samples": int(len(t_rc)), "rcou_matched": int(ok_rc.sum()),
            "share_rebuilt": float(use.mean()),
            "rms_us_at_matched_rcou": float(np.sqrt(np.mean(err ** 2))) if err.size else None}
    return pwm, info


def apply_rate_pwm(ld) -> dict:
    """Replace a slow RCOU on ``ld`` by the RATE rebuild (in place); returns what was done.

    The rebuilt series becomes ld.raw["RCOU"] at the grid times (the logged one is kept as
    raw["RCOU_LOGGED"]), so resampled copies (fit_data.resample) and ld.pwm see it as a
    fast RCOU with the same timing meaning: the command logged at t acts after t."""
    if ld.pwm is None or ld.rates.get("RCOU", 0.0) >= MIN_RCOU_HZ:
        ld.pwm_source = {"source": "RCOU", "reason": f"RCOU at {ld.rates.get('RCOU', 0):g} Hz is used as logged"}
        return ld.pwm_source
    pwm, info = rate_pwm(ld)
    if pwm is None:
        ld.pwm_source = {"source": "RCOU", "reason": info}
        return ld.pwm_source
    ld.raw["RCOU_LOGGED"] = ld.raw["RCOU"]
    t = np.asarray(ld.t_s, float)
    ld.raw["RCOU"] = {"TimeUS": t * 1e6, "t_s": t, **{f"C{i + 1}": pwm[:, i] for i in range(4)}}
    ld.rates["RCOU"] = ld.rate_hz
    ld.pwm = np.column_stack([ld.grid("RCOU", f"C{i}", hold=True) for i in range(1, 5)])
    ld.pwm_source = info
    return info
