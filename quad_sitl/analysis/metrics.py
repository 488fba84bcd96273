"""Per-channel goodness of fit and residual tests, and the worst time windows.

fit % is MATLAB's compare/goodnessOfFit NRMSE fit: 100 (1 - ||y - yhat|| / ||y - mean(y)||),
negative when the model is worse than the mean. Whiteness follows MATLAB resid / the
dsmc crate: the residual autocorrelation at lags 1..25 against the 99 % band
+-2.58/sqrt(N_eff), and the Ljung-Box Q = N (N + 2) sum r_k^2 / (N - k) ~ chi2(25).
N_eff: the residual is decimated by the length over which the measurement processing
(INS low-pass, Savitzky-Golay window) correlates neighbouring samples, so that sensor
noise alone passes the test; the decimation is reported.
"""

from __future__ import annotations

import numpy as np

MAX_LAG = 25
Z99 = 2.58


def fit_pct(y: np.ndarray, yhat: np.ndarray) -> float | None:
    den = np.linalg.norm(y - y.mean())
    if not len(y) or den == 0.0:
        return None
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / den))


def signal_acf1(y: np.ndarray, decimate: int = 1) -> float:
    """Lag-1 autocorrelation of y decimated past the measurement filters' memory: ~0 when y
    is only sensor noise, near 1 when it carries dynamics."""
    x = y[:: max(int(decimate), 1)]
    x = x - x.mean()
    den = float(x @ x)
    return float(x[1:] @ x[:-1] / den) if len(x) > 3 and den > 0.0 else 0.0


def whiteness(r: np.ndarray, decimate: int = 1, max_lag: int = MAX_LAG) -> dict:
    """Fraction of ACF lags 1..max_lag outside the 99 % band, Ljung-Box Q and p (decimated)."""
    from scipy.stats import chi2

    x = r[:: max(int(decimate), 1)]
    x = x[np.isfinite(x)]
    n = len(x)
    if n <= 2 * max_lag:
        return {"outside_frac": None, "q": None, "p": None, "n_eff": n, "decimation": int(decimate),
                "max_lag": max_lag, "acf": []}
    x = x - x.mean()
    den = float(x @ x)
    if den == 0.0:
        return {"outside_frac": 0.0, "q": 0.0, "p": 1.0, "n_eff": n, "decimation": int(decimate),
                "max_lag": max_lag, "acf": [0.0] * max_lag}
    # ACF by FFT: O(N log N) for long logs
    m = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(x, m)
    acf = np.fft.irfft(f * np.conj(f), m)[1:max_lag + 1] / den
    band = Z99 / np.sqrt(n)
    q = float(n * (n + 2) * np.sum(acf * acf / (n - np.arange(1, max_lag + 1))))
    return {"outside_frac": float(np.mean(np.abs(acf) > band)), "q": q, "p": float(chi2.sf(q, max_lag)),
            "n_eff": n, "decimation": int(decimate), "max_lag": max_lag, "band": float(band),
            "acf": [round(float(a), 4) for a in acf]}


def channel_metrics(y: np.ndarray, yhat: np.ndarray, decimate: int = 1) -> dict:
    """fit %, RMS, bias, whiteness for one channel over the finite samples."""
    ok = np.isfinite(y) & np.isfinite(yhat)
    y, yhat = y[ok], yhat[ok]
    if not len(y):
        return {"fit_pct": None, "rms": None, "bias": None, "whiteness": None, "samples": 0}
    r = y - yhat
    sig = float(np.std(y))
    rho = signal_acf1(y, decimate)
    return {
        "fit_pct": fit_pct(y, yhat),
        "rms": float(np.sqrt(np.mean(r * r))),
        "bias": float(np.mean(r)),
        "whiteness": whiteness(r, decimate),
        "samples": int(len(y)),
        "signal_std": sig,
        "signal_acf1": rho,
        # fit % needs signal: a channel that carries only sensor noise fits ~0 % even for a
        # perfect model, so say so rather than let the number be misread
        "low_signal": bool(rho < 0.5),
    }


def worst_windows(residuals: dict[str, np.ndarray], t_s: np.ndarray, window_s: float = 2.0,
                  top: int = 5, scale: dict[str, float] | None = None) -> list[dict]:
    """The non-overlapping windows with the largest residual RMS.

    Score = mean over channels of window RMS / the channel's overall RMS (``scale``), so that
    channels in different units count alike; NaN samples (excluded, e.g. on ground) are
    skipped and a window needs half its samples valid.
    """
    names = list(residuals)
    if not names or len(t_s) < 2:
        return []
    dt = float(np.median(np.diff(t_s)))
    w = max(int(round(window_s / dt)), 1)
    nwin = len(t_s) // w
    if nwin == 0:
        return []
    score = np.zeros(nwin)
    per = {}
    valid_all = np.zeros(nwin, bool)
    for ch in names:
        r = residuals[ch][: nwin * w].reshape(nwin, w)
        ok = np.isfinite(r)
        cnt = ok.sum(axis=1)
        sq = np.where(ok, r, 0.0) ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(sq.sum(axis=1) / cnt)
        valid = cnt >= w // 2
        valid_all |= valid
        per[ch] = np.where(valid, rms, np.nan)
        s = (scale or {}).get(ch)
        if not s:       # no valid window at all (an all-ground log): no scale, and no numpy warning
            vals = rms[valid & np.isfinite(rms)]
            s = (float(np.sqrt(np.mean(vals ** 2))) if len(vals) else 0.0) or 1.0
        score += np.where(valid, rms / s, 0.0)
    score /= len(names)
    order = [i for i in np.argsort(-score) if valid_all[i]][:top]
    out = []
    for i in order:
        rms = {ch: (None if not np.isfinite(per[ch][i]) else float(per[ch][i])) for ch in names}
        worst = max((ch for ch in names if rms[ch] is not None),
                    key=lambda c: rms[c] / ((scale or {}).get(c) or 1.0), default=None)
        out.append({"t0_s": float(t_s[i * w]), "t1_s": float(t_s[min((i + 1) * w, len(t_s)) - 1]),
                    "score": float(score[i]), "worst_channel": worst, "rms": rms})
    return out
