"""The height the fits use: the logged height fused with the measured vertical acceleration.

A rangefinder, baro or EKF height carries centimetres of noise, and an effect that is
nonlinear in the height (ground effect ~ 1/z^2) fitted on a noisy height is biased: errors
in the variables (at 5 cm of noise the gain came out 20 % high). The accelerometer knows the
fast part of the height well (double integration, errors that grow only slowly), the logged
height its slow part. A zero-phase complementary filter takes each where it is good:

    c  = double integral of a_up on the grid, a_up = -(R f)_z - g   (f: specific force, body)
    d  = h_logged - c at the logged samples   (noise, plus the slow drift of c)
    h  = c + LP(d)                            (LP: zero-phase Butterworth at f_c, on d's own rate)

Forward-backward 2nd-order Butterworth has |H|^2 = 1 / (1 + (f/f_c)^4): its first three
moments vanish, so the drift of c from a constant accelerometer bias (a quadratic in time)
passes through exactly and cancels. The crossover f_c is where the two error spectra meet:
white height noise sigma^2 / (f_s / 2) against the double-integrated acceleration error
ACC_ERROR^2 / (2 pi f)^4; sigma is estimated from the logged samples' second differences
after removing the acceleration's (robust: MAD).
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY_M_S2 = 9.80665
# acceleration error density the crossover assumes (m/s^2/sqrt(Hz)): attitude error times
# the horizontal specific force, bias drift and vibration residue of a flying multirotor
ACC_ERROR = 0.05
F_MIN_HZ, F_MAX_SHARE = 0.1, 0.2     # crossover between 0.1 Hz and 0.2 x the height's rate


def _cumtrapz(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def noise_sigma(t_m: np.ndarray, d: np.ndarray) -> float:
    """White noise of the samples d (the logged height minus the acceleration's double
    integral): robust spread of the second differences, var = 6 sigma^2 for white noise."""
    if len(d) < 5:
        return 0.0
    d2 = d[2:] - 2.0 * d[1:-1] + d[:-2]
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def fuse_height(t_s: np.ndarray, acc_body: np.ndarray, rot: np.ndarray, t_m: np.ndarray,
                h_m: np.ndarray) -> tuple[np.ndarray, dict]:
    """The logged height h_m (at its own times t_m) fused with the vertical acceleration on
    the grid t_s: (height on the grid, {"sigma_m", "crossover_hz"})."""
    from scipy.signal import butter, sosfiltfilt

    a_up = -np.einsum("nj,nj->n", rot[:, 2, :], acc_body) - GRAVITY_M_S2
    c = _cumtrapz(t_s, _cumtrapz(t_s, a_up))
    d = h_m - np.interp(t_m, t_s, c)
    fs = 1.0 / float(np.median(np.diff(t_m))) if len(t_m) > 1 else 0.0
    sigma = noise_sigma(t_m, d)
    if len(t_m) < 30 or not fs > 0:
        return np.interp(t_s, t_m, h_m), {"sigma_m": sigma, "crossover_hz": None}
    f_max = F_MAX_SHARE * fs
    fc = f_max if sigma <= 0 else (ACC_ERROR ** 2 * fs / (2.0 * sigma ** 2)) ** 0.25 / (2.0 * math.pi)
    fc = min(max(fc, F_MIN_HZ), f_max)
    # the quadratic drift of c is taken out first (exactly passed by the filter anyway;
    # this only spares the filter's edges)
    tt = t_m - t_m.mean()
    trend = np.polyval(np.polyfit(tt, d, 2), tt)
    smooth = trend + sosfiltfilt(butter(2, fc / (0.5 * fs), output="sos"), d - trend)
    return c + np.interp(t_s, t_m, smooth), {"sigma_m": sigma, "crossover_hz": fc}
