"""Model vs log at three levels: accel (equation error), kstep (short open-loop integration),
replay (the logged RCIN through the flight controller and the model as plant).

    result = compare("00000001.BIN", model="examples/models/thesis_model.toml")
    result["channels"]["acc_z"]["fit_pct"]

Channels, per level (measured from the log; predicted by the model):
  accel  acc_x acc_y acc_z (m/s^2: IMU specific force, body FRD) and gyr_dot_x/y/z (rad/s^2:
         Savitzky-Golay derivative of the IMU gyro), predicted from the logged state and RCOU.
  kstep  gyr_x gyr_y gyr_z (rad/s, body rates; measured: IMU gyro) and vel_n vel_e vel_d (m/s,
         NED; measured: EKF velocity XKF1/NKF1): the model's accelerations integrated from the
         logged rates/velocity at the start of every k_s window. Attitude, RCOU and the effects'
         inputs stay logged inside a window (the error of the accel level, accumulated over k_s).
  replay roll pitch yaw (deg, ATT), rate_roll rate_pitch rate_yaw (deg/s, RATE or IMU),
         rcou_1..rcou_4 (us, RCOU), alt (m, EKF height): the emulator's flight controller with the
         log's parameters flies the model, driven by the logged RCIN sticks (channels 1-4) and the
         logged arming and mode changes. Closed loop: the controller hides plant errors in
         attitude, so the motor outputs (rcou_*) are the telling channels (sysid.md 5.2).
Samples at rest on the ground are excluded from the channel metrics (the regimes table
still shows them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quad_sitl.analysis import metrics, regimes
from quad_sitl.analysis.logdata import LogData, load_log
from quad_sitl.analysis.model import Model, ins_filter_hz, load_model, lpf2p, measured
from quad_sitl.errors import InputError
from quad_sitl.sim.effects.base import CHANNELS

LEVELS = ("accel", "kstep", "replay")
DEFAULT_MODEL = "thesis_f450"    # the built-in vehicle: for an emulator log, the plant itself
UNITS = {"acc": "m/s^2", "gyr_dot": "rad/s^2", "gyr": "rad/s", "vel": "m/s", "roll": "deg",
         "pitch": "deg", "yaw": "deg", "rate": "deg/s", "rcou": "us", "alt": "m"}


def unit_of(channel: str) -> str:
    for prefix in ("gyr_dot", "gyr", "acc", "vel", "rate", "rcou"):
        if channel.startswith(prefix):
            return UNITS[prefix]
    return UNITS.get(channel, "")


@dataclass
class Evaluation:
    """One model on one log at one level: the series behind the numbers (for plots)."""
    level: str
    model: Model
    t_s: np.ndarray
    measured: dict
    predicted: dict
    used: np.ndarray                 # samples that count in the channel metrics
    ground: np.ndarray
    decimate: int
    notes: list = field(default_factory=list)

    def residuals(self, masked: bool = True) -> dict:
        out = {}
        for ch in self.measured:
            r = self.measured[ch] - self.predicted[ch]
            out[ch] = np.where(self.used, r, np.nan) if masked else r
        return out


def _cumtrapz(x: np.ndarray, dt: float) -> np.ndarray:
    out = np.zeros_like(x)
    out[1:] = np.cumsum(0.5 * (x[1:] + x[:-1]), axis=0) * dt
    return out


def _accel(ld: LogData, model: Model) -> Evaluation:
    pred = model.predict(ld)
    ground = model.last_ground
    dec = max(ld.sg_window, int(round(ld.rate_hz / (2.0 * max(ins_filter_hz(ld, "INS_GYRO_FILTER"), 1.0)))))
    return Evaluation("accel", model, ld.t_s, measured(ld), pred, ~ground, ground, dec)


def _kstep(ld: LogData, model: Model, k_s: float) -> Evaluation:
    if not (k_s > 0 and math.isfinite(k_s)):
        raise InputError("--k", None, k_s, "a positive window length in seconds")
    if ld.vel_ned is None:
        raise InputError(ld.path, None, "messages " + ", ".join(ld.messages_present),
                         "level kstep needs the velocity (XKF1, NKF1 or GPS); missing all of them")
    a = model.accelerations(ld)
    ground = model.last_ground
    f = lpf2p(a[:, :3], ld.rate_hz, ins_filter_hz(ld, "INS_ACCEL_FILTER"))
    wdot = lpf2p(a[:, 3:], ld.rate_hz, ins_filter_hz(ld, "INS_GYRO_FILTER"))
    n, k = len(ld), max(int(round(k_s / ld.dt_s)), 2)
    start = (np.arange(n) // k) * k
    inc = _cumtrapz(wdot, ld.dt_s)
    rates = ld.gyro[start] + inc - inc[start]
    a_ned = np.einsum("nij,nj->ni", ld.rot, f)
    a_ned[:, 2] += model.vehicle.gravity_m_s2
    incv = _cumtrapz(a_ned, ld.dt_s)
    vel = ld.vel_ned[start] + incv - incv[start]
    # a window that touches the ground is not integrable open loop: drop all of it
    win_ground = np.add.reduceat(ground.astype(int), np.arange(0, n, k)) > 0
    used = ~win_ground[np.arange(n) // k]
    meas = {"gyr_x": ld.gyro[:, 0], "gyr_y": ld.gyro[:, 1], "gyr_z": ld.gyro[:, 2],
            "vel_n": ld.vel_ned[:, 0], "vel_e": ld.vel_ned[:, 1], "vel_d": ld.vel_ned[:, 2]}
    pred = {"gyr_x": rates[:, 0], "gyr_y": rates[:, 1], "gyr_z": rates[:, 2],
            "vel_n": vel[:, 0], "vel_e": vel[:, 1], "vel_d": vel[:, 2]}
    notes = [f"kstep: integration restarts from the logged state every {k * ld.dt_s:g} s"]
    return Evaluation("kstep", model, ld.t_s, meas, pred, used, ground, k, notes)


def _replay_inputs(ld: LogData):
    """(t_ref, events [(log time, kind, value)]) from ARM/EV and MODE records.

    t_ref is the log time of sim time 0: one control period before the first RCIN record
    (a record stamped T holds what the tick ending at T used)."""
    from quad_sitl.loop import CONTROL_PERIOD_US

    t_ref = max(float(ld.raw["RCIN"]["t_s"][0]) - CONTROL_PERIOD_US * 1e-6, 0.0)
    events = []
    if ld.has("ARM"):
        events += [(float(t), "arm", int(v != 0)) for t, v in zip(ld.raw["ARM"]["t_s"], ld.raw["ARM"]["ArmState"])]
    elif ld.has("EV"):
        events += [(float(t), "arm", int(i == 10)) for t, i in zip(ld.raw["EV"]["t_s"], ld.raw["EV"]["Id"])
                   if int(i) in (10, 11)]
    arms = [e for e in events if e[1] == "arm"]
    if arms and arms[0][2] == 0:        # the log starts armed (or lost its arming record)
        events.insert(0, (t_ref, "arm", 1))
    if ld.has("MODE"):
        events += [(float(t), "mode", int(m)) for t, m in zip(ld.raw["MODE"]["t_s"], ld.raw["MODE"]["ModeNum"])]
    return t_ref, sorted(events, key=lambda e: e[0])


def _param_store(ld: LogData, notes: list):
    from quad_sitl.analysis.motor_rebuild import log_param_store

    store, skipped = log_param_store(ld.params)
    if skipped:
        notes.append(f"replay: {len(skipped)} log parameters not applied (unknown or invalid here): "
                     + ", ".join(skipped[:8]) + (" ..." if len(skipped) > 8 else ""))
    return store


def _replay(ld: LogData, model: Model, progress=None) -> Evaluation:
    from quad_sitl.loop import CONTROL_PERIOD_US, Simulation

    notes: list[str] = []
    t_ref, events = _replay_inputs(ld)
    sim = Simulation(model.vehicle, _param_store(ld, notes), seed=0)
    rc_t, rc = ld.raw["RCIN"]["t_s"], [ld.raw["RCIN"].get(f"C{c}") for c in range(1, 5)]
    n_ticks = int((ld.t_s[-1] - t_ref) * 1e6 // CONTROL_PERIOD_US)
    rec = np.empty((n_ticks, 12))
    ev_i = 0
    refused = []
    pending = []        # refused actions are retried every tick until a newer one replaces them
    period = CONTROL_PERIOD_US * 1e-6
    for k in range(n_ticks):
        t_log = t_ref + sim.time_us * 1e-6 + period    # log time at the end of this tick
        while ev_i < len(events) and events[ev_i][0] <= t_log + 1e-9:
            pending = [p for p in pending if p[1] != events[ev_i][1]] + [events[ev_i]]
            ev_i += 1
        for item in list(pending):
            t_ev, kind, val = item
            if kind == "mode":
                ok, why = sim.set_mode(val)
            elif val and not sim.fc.armed:
                ok, why = sim.arm(force=True)
            elif not val and sim.fc.armed:
                ok, why = sim.disarm(force=True)
            else:
                ok, why = True, ""
            if ok:
                pending.remove(item)
                if t_log - t_ev > 0.5:
                    refused.append(f"{kind} {val} of {t_ev:.2f} s done only at {t_log:.2f} s")
            elif t_log - t_ev > 10.0:
                pending.remove(item)
                refused.append(f"{kind} {val} at {t_ev:.2f} s: {why}")
        i = max(int(np.searchsorted(rc_t, t_log + 1e-9, side="right")) - 1, 0)
        for c in range(4):
            if rc[c] is not None:
                sim.rc_channels[c] = int(rc[c][i])
        sim.tick()
        est = sim.fc.est
        pwm = sim.plant.snap.pwm_us
        rec[k] = (t_ref + sim.time_us * 1e-6, est.roll, est.pitch, est.yaw, est.gyro_x, est.gyro_y,
                  est.gyro_z, pwm[0], pwm[1], pwm[2], pwm[3], -est.pd)
        if progress is not None and k % 4000 == 0:
            progress(k / max(n_ticks, 1))
    if refused:
        notes.append("replay: " + "; ".join(refused[:5]))
    t = ld.t_s
    deg = np.degrees
    pred = {"roll": deg(np.interp(t, rec[:, 0], rec[:, 1])), "pitch": deg(np.interp(t, rec[:, 0], rec[:, 2])),
            "yaw": deg(np.interp(t, rec[:, 0], np.unwrap(rec[:, 3])))}
    meas = {"roll": deg(ld.roll), "pitch": deg(ld.pitch), "yaw": deg(ld.yaw)}
    # yaw: compare the wrapped difference, keep the measured branch
    pred["yaw"] = meas["yaw"] - ((meas["yaw"] - pred["yaw"] + 180.0) % 360.0 - 180.0)
    for j, axis in enumerate(("roll", "pitch", "yaw")):
        pred[f"rate_{axis}"] = deg(np.interp(t, rec[:, 0], rec[:, 4 + j]))
        lg = ld.grid("RATE", "RPY"[j]) if ld.has("RATE") else None
        meas[f"rate_{axis}"] = lg if lg is not None else deg(ld.gyro[:, j])
    for m in range(4):
        pred[f"rcou_{m + 1}"] = np.interp(t, rec[:, 0], rec[:, 7 + m])
        meas[f"rcou_{m + 1}"] = ld.pwm[:, m]
    if ld.pos_ned is not None:
        pred["alt"] = np.interp(t, rec[:, 0], rec[:, 11])
        meas["alt"] = -ld.pos_ned[:, 2]
    ground = model.last_ground if getattr(model, "last_ground", None) is not None else np.zeros(len(t), bool)
    dec = max(int(round(ld.rate_hz / 10.0)), 1)
    return Evaluation("replay", model, t, meas, pred, ~ground, ground, dec, notes)


def evaluate(ld: LogData, model: Model, level: str = "accel", k_s: float = 0.5, progress=None) -> Evaluation:
    if level not in LEVELS:
        raise InputError("--level", None, level, "one of " + ", ".join(LEVELS))
    ld.require(level)
    if level == "accel":
        return _accel(ld, model)
    if level == "kstep":
        return _kstep(ld, model, k_s)
    model.predict(ld)                   # for the ground mask
    return _replay(ld, model, progress)


def summarize(ev: Evaluation, ld: LogData) -> dict:
    """The JSON-contract numbers of one evaluation."""
    chans = {}
    for ch in ev.measured:
        m = metrics.channel_metrics(ev.measured[ch][ev.used], ev.predicted[ch][ev.used], ev.decimate)
        m["units"] = unit_of(ch)
        chans[ch] = m
    res_all = ev.residuals(masked=False)
    v = ev.model.vehicle
    masks = regimes.label(ld, ev.ground, v.radius_m, int(v.cells))
    regs = regimes.regime_rms(res_all, masks, ld.dt_s)
    scale = {ch: chans[ch]["rms"] for ch in chans}
    worst = metrics.worst_windows(ev.residuals(masked=True), ev.t_s, 2.0, 5, scale)
    return {"model": ev.model.describe(), "channels": chans, "regimes": regs, "worst_windows": worst,
            "samples": {"total": int(len(ev.t_s)), "used": int(ev.used.sum()),
                        "excluded_on_ground": int((~ev.used).sum())}}


def change(now: dict, before: dict) -> dict:
    """Per channel: RMS change in % of the baseline and fit % change (points)."""
    out = {}
    for ch, m in now["channels"].items():
        b = before["channels"].get(ch, {})
        r0, r1 = b.get("rms"), m.get("rms")
        f0, f1 = b.get("fit_pct"), m.get("fit_pct")
        out[ch] = {"rms_before": r0, "rms_after": r1,
                   "rms_change_pct": (100.0 * (r1 - r0) / r0) if r0 and r1 is not None else None,
                   "fit_before": f0, "fit_after": f1,
                   "fit_change_pct": (f1 - f0) if f0 is not None and f1 is not None else None}
    return out


def run_compare(log, model=None, baseline=None, level: str = "accel", k_s: float = 0.5,
                rate_hz: float | None = None, progress=None):
    """compare() plus the Evaluations behind it: (result dict, [evaluation, baseline evaluation])."""
    step = progress or (lambda *a, **k: None)
    if level not in LEVELS:
        raise InputError("--level", None, level, "one of " + ", ".join(LEVELS))
    step("reading log", 0.0)
    ld = log if isinstance(log, LogData) else load_log(log, rate_hz=rate_hz)
    ld.require(level)
    mdl = load_model(DEFAULT_MODEL if model is None else model)
    base = load_model(baseline) if baseline is not None else None
    warnings = ld.rate_warnings(level, list(mdl.effects) + (list(base.effects) if base else []))
    for m in (mdl, base):
        if m is not None:
            warnings += [w for w in m.check_log(ld) if w not in warnings]
    evs = []
    for i, m in enumerate((mdl, base)):
        if m is None:
            continue
        label = "model" if i == 0 else "baseline"
        step(f"{level}: {label}", 0.0)
        evs.append(evaluate(ld, m, level, k_s, progress=lambda f, lb=label: step(f"replay: {lb}", f)))
    if level == "accel":      # the model's mean vertical-acceleration error in flight
        ev = evs[0]
        r = (ev.measured["acc_z"] - ev.predicted["acc_z"])[ev.used]
        if len(r):
            warnings = [w for w in warnings if not w.startswith("this log looks like another vehicle")]
            warnings += [w for w in mdl.wrong_vehicle(ld, float(np.mean(r))) if w not in warnings]
    main = summarize(evs[0], ld)
    for ch, m in main["channels"].items():
        if m.get("low_signal"):
            warnings.append(f"{ch}: the log carries almost no signal beyond sensor noise (std "
                            f"{m['signal_std']:.3g} {m['units']}, lag-1 correlation {m['signal_acf1']:.2f}): "
                            "its fit % is not meaningful")
    notes = evs[0].notes
    if (~evs[0].used).all():
        warnings.append("no airborne samples: the vehicle never left the ground in this log")
    result = {"level": level, "log": ld.summary(), **main, "warnings": warnings + notes}
    if level == "kstep":
        result["k_s"] = k_s
    if base is not None:
        b = summarize(evs[1], ld)
        result["baseline"] = b
        result["change"] = change(main, b)
        for ch, c in result["change"].items():
            main["channels"][ch]["change"] = c
    step("done", 1.0)
    return _clean(result), evs, ld


def compare(log, model=None, baseline=None, level: str = "accel", k_s: float = 0.5,
            rate_hz: float | None = None, progress=None) -> dict:
    """The JSON-contract dict: level, channels {fit_pct, rms, bias, whiteness}, regimes,
    worst_windows, warnings, and with a baseline: baseline and the change per channel."""
    return run_compare(log, model, baseline, level, k_s, rate_hz, progress)[0]


def _clean(x):
    """JSON-safe: numpy scalars to Python, NaN/inf to None."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


__all__ = ["compare", "run_compare", "evaluate", "summarize", "Evaluation", "LEVELS", "CHANNELS"]
