"""Vibration, a sensor effect with no low-pass signature: fitted in the IMU spectrum at the
rotor frequency (a band search when the log has no ESC RPM), then as a tracked waveform whose
phase follows the rotor speed, scored on held-out quarters of 1 s segments. diagnose() calls
fit_vibration like any other candidate's fit."""

from __future__ import annotations

import math

import numpy as np

from quad_sitl.analysis.fit_data import K_FOLDS, airborne
from quad_sitl.analysis.logdata import esc_rpm, imu_gaps
from quad_sitl.analysis.model import Model, omega_cmd_array
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.effects.base import CHANNELS

# --- vibration: the IMU spectrum at the rotor frequency ------------------------------------------
VIB_WINDOW_S = 3.0      # long enough to separate 1P lines ~0.5 Hz apart (50 % overlap)
VIB_MAX_WINDOWS = 120
VIB_STEADY = 0.05        # a window's rotor speeds may vary by this (std / mean)
EULER_GAMMA = 0.5772156649015329
VIB_MIN_EXCESS = 1.0     # the 1P band must hold at least as much power again as the floor
VIB_DEAD_FLOOR = 1e-30   # (m/s^2)^2 or (rad/s)^2 in the band: below any sensor's noise, a channel of zeros


def _probe_vibration(model: Model, omega_ref: float, rotating: float = 1.0) -> np.ndarray:
    """Mean square that the vibration effect's own imu hook adds per rotor and channel
    (acc x y z, gyro x y z) at unit amplitudes, rotor i alone at omega_ref: (4, 6)."""
    import random

    from quad_sitl.sim.snapshot import PlantSnapshot

    s = PlantSnapshot()
    s.set_vehicle(model.vehicle)
    out, dt = np.zeros((4, 6)), 2.0 * math.pi / omega_ref / 64.0     # 64 samples per revolution
    for i in range(4):
        eff = REGISTRY["vibration"](rng=random.Random(i), accel_amp_m_s2=1.0, gyro_amp_rad_s=1.0,
                                    omega_ref_rad_s=omega_ref, z_ratio=1.0, rotating=rotating)
        s.omega_rad_s = [omega_ref if j == i else 0.0 for j in range(4)]
        acc = np.zeros((256, 6))
        for k in range(256):
            s.t_s, a, g = k * dt, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            eff.imu(s, a, g)
            acc[k] = a + g
        out[i] = np.mean(acc[64:] ** 2, axis=0)   # three whole revolutions after the first
    return out


def _filter_gain2(rate_hz: float, cutoff_hz: float | None, f: np.ndarray) -> np.ndarray:
    """|H|^2 of the INS filter at f: the impulse response of the model's own LowPassFilter2p
    (1 for samples taken before the filter: cutoff None)."""
    from quad_sitl.analysis.model import lpf2p

    if cutoff_hz is None:
        return np.ones(len(np.atleast_1d(f)))

    imp = np.zeros(512)
    imp[1] = 1.0                       # lpf2p starts at rest on x[0] = 0
    h = lpf2p(imp, rate_hz, cutoff_hz)
    k = np.arange(len(h))
    return np.abs(np.exp(-2j * np.pi * np.outer(f, k) / rate_hz) @ h) ** 2


def _sensor_rate_hz(ld, column: str, default: float) -> float:
    """The IMU record's sensor rate (AHz or GHz, ArduCopter 4.x), else ``default``."""
    imu = ld.raw.get("IMU", {})
    hz = float(np.median(imu[column])) if column in imu and len(imu[column]) else 0.0
    return hz if hz >= default else default


INS_LOG_BAT_OPT_POST = 2    # INS_LOG_BAT_OPT bit 1: the batch holds post-filter samples


def _batch_source(ld, acc_pred, f_rot, omega, ok, fmax):
    """The IMU batch sampler (ISBH/ISBD) as the high-rate IMU where the IMU records are too slow
    for the 1P line (IMU at 25 Hz without IMU_FAST): accel batch k and gyro batch k (the sampler
    alternates them, ~1 s each) side by side, the rotor speeds, the model's low-pass accel and
    "airborne" interpolated at the accel batch's times. Returns (sig, f_rot, omega, starts,
    n_win, rate_hz, post_filter) with one window per steady airborne batch, or why not (str)."""
    acc, gyr = ld.imu_batch.get("acc", []), ld.imu_batch.get("gyr", [])
    if not acc or not gyr:
        return "this log has no IMU batch sampler with accel and gyro (INS_LOG_BAT_MASK)"
    rate = float(np.median([b["rate_hz"] for b in acc]))
    if rate < 2.6 * fmax:
        return f"its batch sampler runs at {rate:g} Hz"
    n = int(np.median([len(b["t_s"]) for b in acc + gyr]))    # a batch cut short (logger drop) is left out
    g0 = np.array([b["t_s"][0] for b in gyr])
    sig, fr, om, starts = [], [], [], []
    for a in acc:
        k = int(np.searchsorted(g0, a["t_s"][0]))    # the gyro batch that follows this accel batch
        if k == len(gyr) or g0[k] - a["t_s"][0] > 3.0 * n / rate or min(len(a["t_s"]), len(gyr[k]["t_s"])) < n:
            continue
        g = gyr[k]
        t = a["t_s"][:n]
        at = lambda x: np.column_stack([np.interp(t, ld.t_s, x[:, j]) for j in range(x.shape[1])])  # noqa: E731
        f = at(f_rot)
        airborne_all = np.interp(t, ld.t_s, ok.astype(float)).min() >= 1.0
        if airborne_all and np.all(f.std(0) <= VIB_STEADY * f.mean(0)):
            starts.append(len(sig) * n)
        sig.append(np.column_stack([a["xyz"][:n] - at(acc_pred), g["xyz"][:n]]))
        fr.append(f)
        om.append(at(omega))
    post = bool(int(ld.params.get("INS_LOG_BAT_OPT", 0)) & INS_LOG_BAT_OPT_POST)
    return np.concatenate(sig), np.concatenate(fr), np.concatenate(om), starts, n, rate, post


VIB_SCALES = np.arange(0.5, 3.0001, 0.02)   # rotor-speed scales searched (true / model 1P)
VIB_SCALE_GAIN = 2.0    # a scale other than 1 must lift the band/flank ratio this much over scale 1


def _band_scale(sig, starts, n_win, fs, f_rot, gain, freqs, t_lin, win) -> float:
    """The scale k of the model's rotor frequencies whose 1P band stands out most over its
    flanks in the whitened IMU spectrum (median over the steady windows); 1.0 unless k beats
    scale 1 by VIB_SCALE_GAIN. Bands must stay below 0.95 Nyquist."""
    ratios = np.full((len(starts), len(VIB_SCALES)), np.nan)
    df = freqs[1]
    for w, i in enumerate(starts):
        x = sig[i:i + n_win]
        x = x - x.mean(0) - t_lin * (t_lin * x).sum(0) / (t_lin ** 2).sum()
        white = np.abs(np.fft.rfft(x * win[:, None], axis=0)) ** 2 / gain
        white = (white / np.maximum(np.median(white[freqs > 5.0], 0), 1e-300)).sum(1)
        fm = f_rot[i:i + n_win].mean(0)
        for j, k in enumerate(VIB_SCALES):
            lo_f, hi_f, fb = 0.93 * k * fm.min() - 2 * df, 1.07 * k * fm.max() + 2 * df, k * float(fm.mean())
            if 1.6 * fb > 0.95 * fs / 2:
                break
            band = (freqs >= lo_f) & (freqs <= hi_f)
            flank = ((freqs >= 0.55 * fb) & (freqs <= 0.75 * fb)) | ((freqs >= 1.35 * fb) & (freqs <= 1.6 * fb))
            if band.any() and flank.any():
                ratios[w, j] = white[band].mean() / max(white[flank].mean(), 1e-300)
    cols = ~np.all(np.isnan(ratios), axis=0)
    if not cols.any():
        return 1.0
    score = np.full(len(VIB_SCALES), np.nan)
    score[cols] = np.nanmedian(ratios[:, cols], axis=0)
    one = int(np.argmin(np.abs(VIB_SCALES - 1.0)))
    best = int(np.nanargmax(score))
    if best == one or not score[best] > VIB_SCALE_GAIN * (score[one] if np.isfinite(score[one]) else 0.0):
        return 1.0
    return float(VIB_SCALES[best])


VIB_TRACK_S = 1.0     # phase-tracked segments: ArduPilot's 12 % frequency jitter makes the phase wander
VIB_TRACK_FOLDS = 4   # held-out quarters of each segment
VIB_TRACK_RIDGE = 1e-3
VIB_REFINE = (np.linspace(0.96, 1.04, 33), np.linspace(-0.003, 0.003, 25))   # scale search, coarse then fine
VIB_REFINE_SEGMENTS = 40


class _Track:
    """The vibration as a waveform: per VIB_TRACK_S segment of the steady windows and per channel,
    sum_i Re(c_i exp(j phi_i(t))) with phi_i = 2 pi int f_i dt (the rotor frequencies: the line
    follows the rotor speed), c_i fitted by least squares (ridge: rotors at one speed give the same
    regressor). The signal is the 1P band (the steady windows' rotor range +- 10 %, zero-phase
    band-pass) on the log's own rate: a 50 Hz grid would alias an 83 Hz line to 17 Hz."""

    def __init__(self, sig, f_rot, fs, starts, n_win, pieces: bool = False):
        """``pieces``: ``sig`` is back-to-back records of n_win samples (batches), filtered apart."""
        from scipy.signal import butter, sosfiltfilt

        rows = np.concatenate([np.arange(i, i + n_win) for i in starts])
        self.band_hz = [0.9 * float(np.min(f_rot[rows])), min(1.1 * float(np.max(f_rot[rows])), 0.95 * fs / 2)]
        sos = butter(4, self.band_hz, btype="band", fs=fs, output="sos")
        if pieces:
            self.y = np.concatenate([sosfiltfilt(sos, sig[i:i + n_win], axis=0) for i in range(0, len(sig), n_win)])
        else:
            self.y = sosfiltfilt(sos, sig, axis=0)
        self.phi = 2.0 * math.pi * np.cumsum(f_rot, axis=0) / fs
        self.n = min(int(round(VIB_TRACK_S * fs)), n_win)
        self.segs = sorted({j for i in starts for j in range(i, i + n_win - self.n + 1, self.n)})

    def _coef(self, x, y):
        ata = x.T @ x
        return np.linalg.solve(ata + VIB_TRACK_RIDGE * np.trace(ata) / len(ata) * np.eye(len(ata)), x.T @ y)

    def _regressors(self, j, scale):
        p = scale * (self.phi[j:j + self.n] - self.phi[j])
        return np.column_stack([np.cos(p), np.sin(p)])

    def refine(self, scale: float) -> float:
        """The rotor-frequency scale near ``scale`` whose tracked line leaves the least energy in
        a subset of segments (a band search's scale is only good to ~2 %, a phase needs ~0.1 %)."""
        pick = [self.segs[int(k)] for k in np.linspace(0, len(self.segs) - 1, min(VIB_REFINE_SEGMENTS, len(self.segs)))]

        def left(k):
            out = 0.0
            for j in pick:
                x, y = self._regressors(j, k), self.y[j:j + self.n]
                out += float(np.sum((y - x @ self._coef(x, y)) ** 2))
            return out

        coarse, fine = VIB_REFINE
        best = min(scale * coarse, key=left)
        return float(min(best * (1.0 + fine), key=left))

    def axis_phase(self) -> tuple[float, float]:
        """The vibration effect's ``rotating`` from the tracked x and y lines: their correlation
        is cos(rotating pi/2) (correlation 1: rotating 0, the same sine on both; correlation 0:
        rotating 1, a quarter turn apart). Pooled over the segments; the stderr from their spread."""
        sxy = sxx = syy = 0.0
        each = []
        for j in self.segs:
            x, y = self._regressors(j, 1.0), self.y[j:j + self.n, :2]
            fit = x @ self._coef(x, y)
            a, b, c = float(fit[:, 0] @ fit[:, 1]), float(fit[:, 0] @ fit[:, 0]), float(fit[:, 1] @ fit[:, 1])
            sxy, sxx, syy = sxy + a, sxx + b, syy + c
            if b > 0 and c > 0:
                each.append(math.acos(max(-1.0, min(1.0, a / math.sqrt(b * c)))) / (0.5 * math.pi))
        if not (sxx > 0 and syy > 0) or len(each) < 2:
            return 1.0, math.inf
        rho = max(-1.0, min(1.0, sxy / math.sqrt(sxx * syy)))
        rot = min(math.acos(rho) / (0.5 * math.pi), 1.0)
        return rot, float(np.std(each) / math.sqrt(len(each)))

    def heldout(self):
        """Per channel, the held-out energy before and after: c fitted on three quarters of each
        segment, scored on the fourth."""
        h0, h1 = np.zeros(self.y.shape[1]), np.zeros(self.y.shape[1])
        quarters = np.array_split(np.arange(self.n), VIB_TRACK_FOLDS)
        for j in self.segs:
            x, y = self._regressors(j, 1.0), self.y[j:j + self.n]
            for q in quarters:
                tr = np.ones(self.n, bool)
                tr[q] = False
                h0 += np.sum(y[q] ** 2, 0)
                h1 += np.sum((y[q] - x[q] @ self._coef(x[tr], y[tr])) ** 2, 0)
        return h0, h1


def fit_vibration(ld, model: Model, start: dict | None = None) -> dict:
    """Vibration from the IMU at the rotors' 1P: amplitudes from the band power, window by
    window; the error drop from the line tracked as a waveform.

    The IMU: the IMU records when they are fast enough (> 2.6x the line), else the IMU batch
    sampler's bursts (_batch_source). Per 3 s window (accelerometer: the model's residual; gyro:
    as logged): the band power around the rotors' 1P frequencies (ESC telemetry RPM where the
    log has it, else omega_i / 2 pi from RCOU through the model's ESC map, scaled by a band
    search and refined by the tracked line when the line sits elsewhere: other props turn at
    other speeds) minus the noise floor from the flanks; the template is the vibration hook's
    own output per rotor (probed) times (omega/omega_ref)^(2 amp_exponent) and the INS filter
    gain at the sensor rate. Least squares over windows gives A^2 (accel) and G^2 (gyro); delta
    BIC is on the band-power excess. The axis phase (``rotating``) and the held-out error drop
    come from _Track: the 1P-band signal per 1 s segment against the line whose phase follows
    the rotor speed, fitted on three quarters of each segment and scored on the fourth.
    """
    values = dict({p.name: p.default for p in REGISTRY["vibration"].params}, **(start or {}))
    omega_ref = values["omega_ref_rad_s"]
    fs = ld.rate_hz
    zero = {c: 0.0 for c in CHANNELS}
    base = {"effect": "vibration", "params": {"accel_amp_m_s2": 0.0, "gyro_amp_rad_s": 0.0,
                                              "z_ratio": float(values["z_ratio"]), "rotating": float(values["rotating"])},
            "stderr": {"accel_amp_m_s2": math.inf, "gyro_amp_rad_s": math.inf, "z_ratio": math.inf, "rotating": math.inf},
            "units": {"accel_amp_m_s2": "m/s^2", "gyro_amp_rad_s": "rad/s", "z_ratio": "-", "rotating": "-"},
            "fixed": {k: float(values[k]) for k in ("omega_ref_rad_s", "amp_exponent", "freq_jitter")},
            "correlation": {}, "delta_bic": 0.0, "log_lr": 0.0, "explained": 0.0, "explained_per_channel": zero,
            "error_drop": 0.0, "error_drop_raw": 0.0, "error_drop_per_channel": zero, "pinned": [],
            "rate_hz": fs, "_signature": None, "spectral": True,
            "_all_params": dict(values, accel_amp_m_s2=0.0, gyro_amp_rad_s=0.0)}
    omega = omega_cmd_array(model.vehicle, ld.pwm, ld.pwm_range_us)
    f_rot = omega / (2.0 * math.pi)
    esc = esc_rpm(ld)
    base["rotor_hz_source"] = "the model's ESC map"
    if esc is not None:       # the real rotor speeds: the 1P lines sit there, whatever the model says
        f_rot = np.maximum(esc, 0.0) / 60.0
        base["rotor_hz_source"] = "ESC telemetry RPM"
    air = airborne(ld)
    n_win = int(round(VIB_WINDOW_S * fs))
    ok = air & (f_rot.min(axis=1) > 5.0) & ~imu_gaps(ld)     # no window across a logger drop
    fmax = float(np.percentile(f_rot[ok].max(axis=1), 95)) if ok.any() else 0.0
    if not ok.any():
        base["not_testable"] = "no flight with spinning rotors"
        return base
    ca = float(ld.params.get("INS_ACCEL_FILTER", 20.0))
    cg = float(ld.params.get("INS_GYRO_FILTER", 20.0))
    pred = model.predict(ld)     # acc: the residual (the thrust jitter the model explains is out)
    acc_pred = np.column_stack([pred[c] for c in CHANNELS[:3]])
    from_batch = fs < 2.6 * fmax or n_win < 32     # the logged IMU cannot hold the line: the batch sampler may
    if from_batch:
        batch = _batch_source(ld, acc_pred, f_rot, omega, ok, fmax)
        if isinstance(batch, str):
            base["not_testable"] = (f"the IMU is logged at {fs:g} Hz: the rotor frequency (~{fmax:.0f} Hz) needs "
                                    f"IMU_FAST logging (> 2.6x it) or the IMU batch sampler; {batch}")
            return base
        sig, f_rot, omega, starts, n_win, fs, post = batch
        base["rate_hz"] = fs
        base["imu_source"] = (f"ISBH/ISBD batch sampler: {len(starts)} steady airborne batches of {n_win / fs:.2f} s at "
                              f"{fs:g} Hz ({'post' if post else 'pre'}-filter); the IMU records are at {ld.rate_hz:g} Hz")
        fs_a = fs_g = fs
        if not post:      # raw sensor samples: no INS filter on them
            ca = cg = None
    else:
        hop = n_win // 2
        # quasi-steady windows only: a rotor line that sweeps within the window leaves the band
        starts = [i for i in range(0, len(ok) - n_win, hop) if ok[i:i + n_win].all() and np.all(
            f_rot[i:i + n_win].std(0) <= VIB_STEADY * f_rot[i:i + n_win].mean(0))]
        sig = np.column_stack([ld.acc - acc_pred, ld.gyro])
        # the INS filters run at the sensors' rates (IMU.AHz/GHz: 1 kHz in ArduPilot SITL), not the log's
        fs_a, fs_g = (_sensor_rate_hz(ld, c, fs) for c in ("AHz", "GHz"))
        base["imu_source"] = f"IMU records at {fs:g} Hz"
    if len(starts) < 2 * K_FOLDS:
        base["not_testable"] = (f"only {len(starts)} steady {n_win / fs:.3g} s windows (rotor speeds within 5 %)")
        return base
    if len(starts) > VIB_MAX_WINDOWS:
        starts = [starts[int(k)] for k in np.linspace(0, len(starts) - 1, VIB_MAX_WINDOWS)]
    win = np.hanning(n_win)
    freqs = np.fft.rfftfreq(n_win, 1.0 / fs)
    df = freqs[1]
    gain = np.column_stack([_filter_gain2(fs_a, ca, freqs)] * 3 + [_filter_gain2(fs_g, cg, freqs)] * 3)
    gain = np.maximum(gain, 1e-12)
    t_lin = np.linspace(-1.0, 1.0, n_win)[:, None]
    if esc is None:   # the model's rotor speed may be off (other props): search a band of scales
        k = _band_scale(sig, starts, n_win, fs, f_rot, gain, freqs, t_lin, win)
        if k != 1.0:
            f_rot = f_rot * k
            base["rotor_hz_source"] = f"the model's ESC map x {k:.2f} (the 1P line found by a band search)"
        base["rotor_hz_scale"] = k
    # the line as a waveform, phase tracked from the rotor speed (see _Track)
    tracker = _Track(sig, f_rot, fs, starts, n_win, pieces=from_batch)
    if esc is None:   # ESC RPM is the line's own frequency; a band search's scale is refined
        fine = tracker.refine(1.0)
        f_rot, tracker.phi = f_rot * fine, tracker.phi * fine
        base["rotor_hz_scale"] = base["rotor_hz_scale"] * fine
    rot, rot_se = tracker.axis_phase()
    probe = _probe_vibration(model, omega_ref, rot)
    expo = float(values["amp_exponent"])
    exc, tmpl, floor, hf, fbar, near = [], [], [], [], [], []
    for i in starts:
        x = sig[i:i + n_win]
        x = x - x.mean(0) - t_lin * (t_lin * x).sum(0) / (t_lin ** 2).sum()
        psd = 2.0 * np.abs(np.fft.rfft(x * win[:, None], axis=0)) ** 2 / (fs * np.sum(win ** 2))
        fm = f_rot[i:i + n_win].mean(0)
        fb = float(fm.mean())
        band = (freqs >= 0.93 * fm.min() - 2 * df) & (freqs <= 1.07 * fm.max() + 2 * df)
        lo = (freqs >= 0.55 * fb) & (freqs <= 0.75 * fb)
        hi = (freqs >= 1.35 * fb) & (freqs <= min(1.6 * fb, 0.95 * fs / 2))
        # noise floor: whitened by the INS filter gain (known from PARM), a power law through
        # both flanks (straight line in log-log), times the gain again over the band
        white = psd / gain
        fl_bins = lo | hi
        lf = np.log(freqs[fl_bins])
        coef = np.linalg.lstsq(np.column_stack([np.ones_like(lf), lf]),
                               np.log(np.maximum(white[fl_bins], 1e-300)), rcond=None)[0]
        # exp(mean log) of a periodogram bin (chi^2, 2 dof) is exp(-Euler gamma) of its mean
        fl = (np.exp(coef[0] + EULER_GAMMA + np.outer(np.log(freqs[band]), coef[1])) * gain[band]).sum(0) * df
        a4 = np.mean((omega[i:i + n_win] / omega_ref) ** (2.0 * expo), axis=0)
        g2 = np.column_stack([_filter_gain2(fs_a, ca, fm)] * 3 + [_filter_gain2(fs_g, cg, fm)] * 3)
        exc.append(psd[band].sum(0) * df - fl)
        tmpl.append(np.sum(probe * a4[:, None] * g2, axis=0))
        floor.append(fl)
        hf.append(psd[freqs > 0.5 * fb].sum(0) * df)
        fbar.append(fb)
        wide = (freqs >= 0.6 * fb) & (freqs <= min(1.6 * fb, 0.95 * fs / 2))
        pk = freqs[wide][np.argmax((white[wide] / np.maximum(white[wide].mean(0), 1e-300)).sum(1))]
        near.append(np.min(np.abs(pk - fm)) <= max(2.0 * df, 0.03 * fb))
    exc, tmpl, floor, hf = (np.array(a) for a in (exc, tmpl, floor, hf))
    # a channel with no floor holds no signal (a quantised batch of a quiet gyro): no information
    dead = ~(floor > VIB_DEAD_FLOOR)
    floor = np.where(dead, 1.0, floor)
    exc, tmpl, hf = np.where(dead, 0.0, exc), np.where(dead, 0.0, tmpl), np.where(dead, 0.0, hf)
    e, g = exc / floor, tmpl / floor
    # the axis split is fitted: in-plane (acc x, y) and vertical (acc z) band powers apart,
    # z_ratio^2 = theta_z / theta_xy; the gyro's yaw part then takes the same ratio
    folds = np.array_split(np.arange(len(starts)), K_FOLDS)
    params, std, lr, h0, h1 = {}, {}, 0.0, np.zeros(6), np.zeros(6)
    theta = np.zeros(6)
    n_obs = e.size
    zr_hi = next(p.hi for p in REGISTRY["vibration"].params if p.name == "z_ratio")

    def lsq(sl):
        ee, gg = e[:, sl], g[:, sl]
        th = max(float(np.sum(ee * gg) / max(np.sum(gg * gg), 1e-300)), 0.0)
        rss1 = float(np.sum((ee - th * gg) ** 2))
        return th, math.sqrt(rss1 / max(ee.size - 1, 1) / max(np.sum(gg * gg), 1e-300))

    (t_xy, s_xy), (t_z, s_z) = lsq(slice(0, 2)), lsq(slice(2, 3))
    zr = min(math.sqrt(t_z / t_xy), zr_hi) if t_xy > 0 else (zr_hi if t_z > 0 else float(values["z_ratio"]))
    amp2 = t_xy if zr < zr_hi else t_z / zr_hi ** 2        # all along z: the in-plane part at the bound
    theta[0:2], theta[2] = amp2, amp2 * zr * zr
    g[:, 5] *= zr * zr
    tmpl[:, 5] *= zr * zr
    theta[3:6], s_g = lsq(slice(3, 6))
    params = {"accel_amp_m_s2": math.sqrt(amp2), "gyro_amp_rad_s": math.sqrt(theta[3]), "z_ratio": zr,
              "rotating": rot}
    half = lambda th, sd: sd / (2.0 * math.sqrt(th)) if th > 0 else math.sqrt(sd)   # noqa: E731
    std = {"accel_amp_m_s2": half(amp2, s_xy), "gyro_amp_rad_s": half(theta[3], s_g),
           "z_ratio": zr / 2.0 * math.hypot(s_z / t_z, s_xy / t_xy) if t_z > 0 and t_xy > 0 else math.inf,
           "rotating": rot_se}
    for sl in (slice(0, 2), slice(2, 3), slice(3, 6)):
        ee, gg = e[:, sl], g[:, sl]
        lr += ee.size * math.log(max(float(np.sum(ee ** 2)), 1e-300)
                                 / max(float(np.sum((ee - theta[sl.start] * gg) ** 2)), 1e-300))
        for fold in folds:
            tr = np.setdiff1d(np.arange(len(starts)), fold)
            tk = max(float(np.sum(ee[tr] * gg[tr]) / max(np.sum(gg[tr] ** 2), 1e-300)), 0.0)
            h0[sl] += np.sum(ee[fold] ** 2, 0)
            h1[sl] += np.sum((ee[fold] - tk * gg[fold]) ** 2, 0)
    explained_c = np.clip(np.sum(theta * tmpl, 0) / np.maximum(np.sum(hf, 0), 1e-300), 0.0, 1.0)
    fb = np.array(fbar)
    track = None     # share of windows whose spectral peak sits on a rotor's 1P (if they move)
    if fb.std() > 0.03 * fb.mean() and len(fb) > 5:
        track = float(np.mean(near))
    names6 = list(CHANNELS[:3]) + ["gyr_x", "gyr_y", "gyr_z"]
    # the error on the channels: the 1P-band IMU signal, held out, minus the phase-tracked line
    t0, t1 = tracker.heldout()
    n_seg, track_band = len(tracker.segs), tracker.band_hz
    n_rows = max(n_seg * tracker.n, 1)
    live = t0 > 0     # a channel with no 1P-band signal at all (a quantised quiet gyro batch) drops nothing
    drop_c = np.where(live, 1.0 - np.sqrt(t1 / np.where(live, t0, 1.0)), 0.0)
    drop = 1.0 - math.sqrt(t1[:3].sum() / t0[:3].sum()) if t0[:3].sum() > 0 else 0.0
    base.update({
        "params": params, "stderr": std, "delta_bic": lr - 3.0 * math.log(n_obs), "log_lr": lr,
        "explained": float(min(np.sum(theta * tmpl / floor) / max(np.sum(hf / floor), 1e-300), 1.0)),
        "explained_per_channel": dict(zip(names6, map(float, explained_c))),
        "error_drop": float(np.clip(drop, 0.0, 1.0)), "error_drop_raw": float(drop),
        "error_drop_per_channel": dict(zip(names6, map(float, drop_c))),
        "tracked": {"segment_s": tracker.n / fs, "band_hz": track_band, "rate_hz": fs,
                    "n_segments": n_seg, "rms_before": dict(zip(names6, map(float, np.sqrt(t0 / n_rows)))),
                    "rms_after": dict(zip(names6, map(float, np.sqrt(t1 / n_rows))))},
        # the window-to-window band power: four lines at one speed beat (random relative phases)
        "band_power_drop": float(1.0 - math.sqrt(h1.sum() / max(h0.sum(), 1e-300))),
        "band_excess_over_floor": float(np.median(e[:, :3])), "peak_on_rotor_share": track,
        "n_windows": len(starts), "rotor_hz": [float(fb.min()), float(fb.max())],
        "_all_params": dict(values, **params)})
    if base["band_excess_over_floor"] < VIB_MIN_EXCESS:
        base["not_testable"] = (f"no 1P peak: the band power is {base['band_excess_over_floor']:.2f}x the "
                                f"noise floor above it (needs > {VIB_MIN_EXCESS:g})")
    if track is not None and track < 0.5:
        base["not_testable"] = (f"the IMU peak sits on a rotor's 1P in only {100 * track:.0f} % of the "
                                "windows while the rotors change speed: a structural resonance, not prop imbalance")
    return base


# --- the ranking ------------------------------------------------------------------------------------
