"""The log prepared for fitting effects: coarser grids, airborne rows, folds, scales.

Used by quad_sitl.analysis.fit (fit_effect) and quad_sitl.analysis.diagnose. The fit runs
on a 50 Hz copy of the log (resample: IMU anti-aliased with a zero-phase filter, INS
filter cutoffs mapped to the same analog filter at the lower rate, RCOU averaged over each
grid step), except the effects in FAST: motor lag is fitted on a 100 Hz copy, where the
lag's exact discretisation over the step-averaged commands matches the full-rate result
(on the thesis vehicle's own log the residual RMS with the true tau is 0.044 rad/s^2 at
100 Hz vs 0.045 at 400 Hz; 50 Hz gives 0.076).
"""

from __future__ import annotations

import math

import numpy as np

from quad_sitl.analysis.model import Model, ground_mask, measured
from quad_sitl.errors import InputError
from quad_sitl.sim.effects.base import CHANNELS

FIT_HZ = 50.0
ANTI_ALIAS_HZ = 20.0    # zero phase, 4th order: < 0.5 % loss below 10 Hz, -68 dB at 1P
K_FOLDS = 5
EDGE_S = 0.5            # airborne segments lose this much at each end (take-off, touchdown)
FAST = ("motor_lag",)
FAST_HZ = 100.0


def _butter_zero_phase(x, rate_hz, cutoff_hz):
    from scipy.signal import butter, sosfiltfilt

    if cutoff_hz >= 0.45 * rate_hz or len(x) < 30:
        return x
    return sosfiltfilt(butter(4, cutoff_hz / (0.5 * rate_hz), output="sos"), x, axis=0)


def _box(x: np.ndarray, n: int, causal: bool) -> np.ndarray:
    """Mean over n samples: the n ending at each sample (causal) or centred on it."""
    if n <= 1:
        return x
    c = np.concatenate([[0.0], np.cumsum(x)])
    hi = np.arange(1, len(x) + 1) if causal else np.minimum(np.arange(len(x)) + n // 2 + 1, len(x))
    lo = np.maximum(hi - n, 0)
    return (c[hi] - c[lo]) / (hi - lo)


def resample(ld, rate_hz: float = FIT_HZ, lagged: bool = False):
    """_resample, once per log and arguments (model init and diagnose ask for the same copies)."""
    return ld.derived(("resample", float(rate_hz), bool(lagged)), lambda: _resample(ld, rate_hz, lagged))


def _resample(ld, rate_hz: float, lagged: bool):
    """A copy of the log on a coarser grid: IMU anti-aliased (zero phase) at its own rate,
    INS filter cutoffs replaced by the ones whose bilinear filter at the new rate is the
    same analog filter (same low-frequency phase as the one that filtered the log), and
    RCOU averaged over the block each grid sample stands for: centred for a memoryless
    ESC, the block before the sample when the model has a motor lag (the lag integrates
    the commands, and its exact discretisation takes the mean command of the step)."""
    from quad_sitl.analysis.logdata import LogData

    if ld.rate_hz <= 1.5 * rate_hz or "IMU" not in ld.raw:
        return ld
    raw = dict(ld.raw)
    if "RCOU" in raw:
        rcou = dict(raw["RCOU"])
        n = int(round((ld.rates.get("RCOU") or 0.0) / rate_hz))
        for key in ("C1", "C2", "C3", "C4"):
            if key in rcou:
                rcou[key] = _box(np.asarray(rcou[key], float), n, lagged)
        raw["RCOU"] = rcou
    imu = dict(raw["IMU"])
    fs = ld.rates.get("IMU") or ld.rate_hz
    for key in ("AccX", "AccY", "AccZ", "GyrX", "GyrY", "GyrZ"):
        if key in imu:
            imu[key] = _butter_zero_phase(np.asarray(imu[key], float), fs, ANTI_ALIAS_HZ)
    raw["IMU"] = imu
    params = dict(ld.params)
    for name in ("INS_ACCEL_FILTER", "INS_GYRO_FILTER"):
        fc = float(params.get(name, 20.0))
        if 0.0 < fc < 0.5 * fs:
            params[name] = rate_hz / math.pi * math.atan(fs / rate_hz * math.tan(math.pi * fc / fs))
    return LogData(ld.path, raw, params, ld.truncated_at, ld.file_bytes, rate_hz=rate_hz,
                   param_history=ld.param_history, imu_batch=ld.imu_batch, pwm_info=ld.pwm_info)


def _dilate(mask: np.ndarray, k: int) -> np.ndarray:
    """True within k samples of a True (any length: a log shorter than the window too)."""
    if k <= 0 or not mask.any():
        return mask
    c = np.concatenate([[0], np.cumsum(mask, dtype=np.int64)])
    i = np.arange(len(mask))
    return c[np.minimum(i + k + 1, len(mask))] - c[np.maximum(i - k, 0)] > 0


def airborne(ld, model: Model | None = None) -> np.ndarray:
    """Samples in flight: not on the ground (the model's ground mask), minus EDGE_S at each
    end. With ``model`` also away from where its ground contact holds the vehicle (touchdown
    before the land detector), so that the fits never straddle that switch."""
    air = ~ground_mask(ld)
    if model is not None:
        model.predict(ld)
        air &= ~_dilate(np.asarray(model.last_ground, bool), int(round(1.0 * ld.rate_hz)))
    h = ld.height_agl_m
    if air.mean() < 0.05 and h is not None and np.mean(h > 0.5) > 0.1:
        # the arming records say "on the ground" while the height says flying (a log whose
        # first ARM/EV record is the disarm): trust the height and the IMU instead
        still = np.linalg.norm(ld.gyro, axis=1) < 0.05
        air = ~((h < 0.05) & still)
    return air & ~_dilate(~air, int(round(EDGE_S * ld.rate_hz)))


def tau_samples(r: np.ndarray, max_lag: int = 200) -> np.ndarray:
    """Integrated autocorrelation time per column (samples, >= 1), summed to the first lag
    where the autocorrelation falls below 0.05."""
    from scipy.fft import next_fast_len

    n = len(r)
    x = r - r.mean(axis=0)
    m = next_fast_len(n + max_lag + 1, real=True)
    f = np.fft.rfft(x, n=m, axis=0)
    acf = np.fft.irfft(f * np.conj(f), n=m, axis=0)[: min(max_lag, n - 1) + 1]
    acf = acf / np.maximum(acf[0], 1e-300)
    out = np.ones(r.shape[1])
    for c in range(r.shape[1]):
        below = np.flatnonzero(acf[1:, c] < 0.05)
        m = below[0] + 1 if len(below) else len(acf)
        out[c] = max(1.0, 1.0 + 2.0 * acf[1:m, c].sum())
    return out


def jackknife_se(estimates: np.ndarray) -> np.ndarray:
    """Delete-a-block jackknife stderr from the K leave-one-block-out estimates (K, p):
    sqrt((K-1)/K sum (theta_i - mean)^2). Contiguous time blocks keep the residual's
    correlation inside each, so it holds where the samples are not independent."""
    k = len(estimates)
    if k < 2:
        return np.full(estimates.shape[1:], np.inf)
    return np.sqrt((k - 1) / k * np.sum((estimates - estimates.mean(0)) ** 2, axis=0))


class Grid:
    """The airborne rows of one time grid, measured channels, folds and channel scales.

    A coarser grid holds two copies of the log that differ only in how RCOU was averaged
    (see resample); each model is predicted on the one that matches its ESC (lag or not).
    """

    def __init__(self, ld, model: Model, rate_hz: float | None = None):
        self.lds = {lag: (resample(ld, rate_hz, lag) if rate_hz else ld) for lag in (False, True)}
        self.ld = self.lds[False]
        self.rate_hz = self.ld.rate_hz
        self.rows = np.flatnonzero(airborne(self.lds[_lagged(model)], model))
        if len(self.rows) < 10 * K_FOLDS:
            span = float(ld.t_s[-1] - ld.t_s[0]) if len(ld.t_s) else 0.0
            raise InputError(ld.path, None, f"{len(self.rows)} airborne samples in {span:.1f} s of log",
                             "a log with at least a few seconds of flight (the vehicle is on the "
                             "ground or the log is too short to fit anything)")
        meas = measured(self.ld)
        self.meas = np.column_stack([meas[c] for c in CHANNELS])[self.rows]
        limits = ld.channel_limits()       # channels the log's rates cannot resolve: never fitted
        self.resolved = np.array([c not in limits for c in CHANNELS])
        self.folds = np.array_split(np.arange(len(self.rows)), K_FOLDS)
        self.r0 = self.meas - self.pred(model)
        self.scale = np.maximum(1.4826 * np.median(np.abs(self.r0 - np.median(self.r0, 0)), 0), 1e-9)
        d = np.diff(self.r0, axis=0)
        self.noise = np.maximum(1.4826 * np.median(np.abs(d), 0) / math.sqrt(2.0), 1e-3 * self.scale)

    def pred(self, model: Model) -> np.ndarray:
        p = model.predict(self.lds[_lagged(model)])
        return np.column_stack([p[c] for c in CHANNELS])[self.rows]

    def rebase(self, model: Model) -> None:
        """The current model changed (an effect was accepted): new baseline residual."""
        self.r0 = self.meas - self.pred(model)


def _lagged(model: Model) -> bool:
    return any(n in FAST for n in model.effects)


class FitData:
    """A log prepared for fitting: a FIT_HZ grid and (lazily) a FAST_HZ grid for FAST effects."""

    def __init__(self, ld, model: Model, fit_hz: float = FIT_HZ):
        self.ld = ld
        self._model = model
        self.grids = {fit_hz: Grid(ld, model, fit_hz)}
        self.low = self.grids[fit_hz]

    def grid(self, effect: str) -> Grid:
        """FAST effects, and every effect once the model has one (the 50 Hz grid's lag is
        off enough to bias the fits of effects that scale the moments), use FAST_HZ."""
        hz = FAST_HZ if effect in FAST or _lagged(self._model) else self.low.rate_hz
        if hz not in self.grids:
            self.grids[hz] = Grid(self.ld, self._model, hz)
        return self.grids[hz]

    def rebase(self, model: Model) -> None:
        self._model = model
        for g in self.grids.values():
            g.rebase(model)


# --- constant biases ------------------------------------------------------------------------------
BIAS_SIGMAS = 5.0                  # a mean this many standard errors from zero (correlated samples)
BIAS_MIN = {"acc": 0.05, "gyr": 0.05}   # m/s^2 and rad/s^2: smaller ones are not worth naming


def biases(grid) -> list[dict]:
    """Channels whose residual has a constant mean the model does not predict (the structure
    search below removes means, so it would never see them): value, standard error (with
    the residual's correlation time) and what it would be -- an accelerometer offset or a
    tilted IMU (acc_x/acc_y: asin(b / g)), or a constant moment."""
    r = grid.r0
    n = len(r)
    tau = tau_samples(r - r.mean(0))
    out = []
    for c, ch in enumerate(CHANNELS):
        m = float(r[:, c].mean())
        se = float(r[:, c].std() * math.sqrt(tau[c] / max(n, 1)))
        if abs(m) < BIAS_MIN[ch[:3]] or abs(m) < BIAS_SIGMAS * se:
            continue
        if ch in ("acc_x", "acc_y"):
            deg = math.degrees(math.asin(max(-1.0, min(1.0, m / 9.80665))))
            what = f"an accelerometer offset, or the IMU mounted {abs(deg):.1f} deg off level " \
                   f"({'pitch' if ch == 'acc_x' else 'roll'} trim)"
        elif ch == "acc_z":
            what = "an accelerometer offset or scale error, or a thrust/mass error the model's hover does not fit"
        else:
            what = "a constant moment: CG offset, a tilted motor or a trim the model lacks"
        out.append({"channel": ch, "bias": m, "stderr": se, "units": "m/s^2" if ch.startswith("acc") else "rad/s^2",
                    "meaning": what})
    return out


# --- what a residual correlates with ------------------------------------------------------------
UNEXPLAINED_R = 0.3
POOR_FIT = 0.3
GROUP_GAIN = 0.1       # a group of variables is named when it beats the best single one by this
# groups tried as a whole (multiple correlation); motor commands and body rates only one by
# one: any small amplitude or timing error of the measurement model maps onto their mix
MULTI = ("world-fixed force", "body velocity", "position", "horizontal speed", "attitude", "battery")


def variables(ld, rows) -> dict[str, dict[str, np.ndarray]]:
    """Logged variables a residual may correlate with, in groups (the grid's airborne rows)."""
    g: dict[str, dict] = {}
    bv = ld.body_velocity()
    if bv is not None:
        g["body velocity"] = dict(u=bv[:, 0], v=bv[:, 1], w=bv[:, 2])
        g["horizontal speed"] = dict(speed_xy=np.hypot(bv[:, 0], bv[:, 1]), speed_xy_sq=bv[:, 0] ** 2 + bv[:, 1] ** 2)
    if ld.rot is not None:     # a force fixed in the world, seen in the body: R^T F
        g["world-fixed force"] = {f"r{i + 1}{j + 1}": ld.rot[:, i, j] for i in range(3) for j in range(3)}
    pos = {} if ld.pos_ned is None else dict(pos_n=ld.pos_ned[:, 0], pos_e=ld.pos_ned[:, 1])
    g["position"] = dict(pos, **({} if ld.height_agl_m is None else {"height": ld.height_agl_m}))
    g["battery"] = {k: a for k, a in (("voltage", ld.voltage_v), ("current", ld.current_a)) if a is not None}
    if ld.pwm is not None:
        g["motor commands"] = dict({f"pwm{i + 1}": ld.pwm[:, i] for i in range(4)}, pwm_mean=ld.pwm.mean(1))
    if ld.gyro is not None:
        g["body rates"] = dict(gyro_x=ld.gyro[:, 0], gyro_y=ld.gyro[:, 1], gyro_z=ld.gyro[:, 2])
    if ld.roll is not None:
        g["attitude"] = dict(roll=ld.roll, pitch=ld.pitch, sin_yaw=np.sin(ld.yaw), cos_yaw=np.cos(ld.yaw))
    g["time"] = dict(time=ld.t_s)
    return {k: {n: np.asarray(a, float)[rows] for n, a in v.items()} for k, v in g.items() if v}


def unexplained(grid) -> list[dict]:
    """Per channel of the grid's current residual: the logged variable it correlates with
    most (r), or a MULTI group of them when their multiple correlation is clearly larger
    (a world-fixed force needs the rotation, not one angle). Only significant structure:
    |r| >= UNEXPLAINED_R and n_eff r^2 > 25 + 2 k (k regressors, n_eff from tau)."""
    r = grid.r0 - grid.r0.mean(0)
    n_eff = len(r) / tau_samples(r / grid.scale)
    out = []
    for c, ch in enumerate(CHANNELS):
        x = r[:, c]
        if not np.any(x):
            continue
        best = (0.0, None, None, 1)         # (r, name, group, k)
        for gname, vs in variables(grid.ld, grid.rows).items():
            a = np.column_stack([v - v.mean() for v in vs.values()])
            keep = a.std(0) > 0
            if not keep.any():
                continue
            a = a[:, keep] / a[:, keep].std(0)
            single = a.T @ x / (np.linalg.norm(a, axis=0) * np.linalg.norm(x))
            k = int(np.argmax(np.abs(single)))
            if abs(single[k]) > abs(best[0]):
                best = (float(single[k]), [n for n, kp in zip(vs, keep) if kp][k], None, 1)
            coef = np.linalg.lstsq(a, x, rcond=None)[0] if gname in MULTI else np.zeros(a.shape[1])
            multi = math.sqrt(max(0.0, 1.0 - float(np.sum((x - a @ coef) ** 2)) / float(x @ x)))
            if gname in MULTI and a.shape[1] > 1 and multi > abs(best[0]) + GROUP_GAIN:
                best = (multi, f"{gname} ({', '.join(n for n, kp in zip(vs, keep) if kp)})", gname, a.shape[1])
        rc, name, group, k = best
        rms = float(np.sqrt(np.mean(grid.r0[:, c] ** 2)))
        significant = n_eff[c] * rc * rc > 25.0 + 2.0 * k
        # a channel the model gets badly wrong (residual > POOR_FIT of the signal, well above
        # the noise) is reported even when its few slow excursions prove little
        poor = rms > POOR_FIT * float(np.std(grid.meas[:, c])) and rms > 3.0 * float(grid.noise[c])
        if name and abs(rc) >= UNEXPLAINED_R and (significant or poor):
            out.append({"channel": ch, "correlates_with": name, "r": round(rc, 3), "group": group, "rms": rms,
                        "significant": bool(significant), "n_eff": round(float(n_eff[c]), 1)})
    return sorted(out, key=lambda d: -abs(d["r"]))
