"""Flight regimes of a log as boolean masks, and residual RMS per regime ("where it fails").

Regimes overlap (a low hover is both hover and near_ground). Thresholds are module
constants so that reports can state them.
"""

from __future__ import annotations

import numpy as np

HOVER_SPEED_M_S = 1.0        # horizontal speed below which (and |climb| below CLIMB_M_S) it hovers
CLIMB_M_S = 0.3              # vertical speed that counts as climbing / descending
FAST_FORWARD_M_S = 3.0       # horizontal speed of fast forward flight
HIGH_YAW_RATE_DEG_S = 60.0
LOW_CELL_V = 3.5             # loaded cell voltage of a low battery
NEAR_GROUND_DIAMETERS = 2.0  # near ground: height below this many rotor diameters

REGIMES = ("on_ground", "near_ground", "hover", "climb", "descent", "fast_forward",
           "high_yaw_rate", "low_battery")
DEFINITIONS = {
    "on_ground": "at rest on the ground (disarmed, landed, or held up by the ground)",
    "near_ground": f"airborne below {NEAR_GROUND_DIAMETERS:g} rotor diameters",
    "hover": f"airborne, horizontal speed < {HOVER_SPEED_M_S:g} m/s and |climb| < {CLIMB_M_S:g} m/s",
    "climb": f"airborne, climbing faster than {CLIMB_M_S:g} m/s",
    "descent": f"airborne, descending faster than {CLIMB_M_S:g} m/s",
    "fast_forward": f"horizontal speed > {FAST_FORWARD_M_S:g} m/s",
    "high_yaw_rate": f"|yaw rate| > {HIGH_YAW_RATE_DEG_S:g} deg/s",
    "low_battery": f"battery below {LOW_CELL_V:g} V per cell",
}


def label(ld, ground: np.ndarray, radius_m: float, cells: int) -> dict[str, np.ndarray]:
    """Boolean masks (N,) per regime. ``ground``: the on-ground mask (Model.last_ground)."""
    n = len(ld)
    air = ~ground
    none = np.zeros(n, bool)
    if ld.vel_ned is not None:
        hs = np.hypot(ld.vel_ned[:, 0], ld.vel_ned[:, 1])
        vd = ld.vel_ned[:, 2]
        hover = air & (hs < HOVER_SPEED_M_S) & (np.abs(vd) < CLIMB_M_S)
        climb, descent = air & (vd < -CLIMB_M_S), air & (vd > CLIMB_M_S)
        fast = air & (hs > FAST_FORWARD_M_S)
    else:
        hover = climb = descent = fast = none
    h = ld.height_agl_m
    near = air & (h < NEAR_GROUND_DIAMETERS * 2.0 * radius_m) if h is not None else none
    yaw = np.abs(ld.gyro[:, 2]) > np.radians(HIGH_YAW_RATE_DEG_S) if ld.gyro is not None else none
    low = ld.voltage_v < LOW_CELL_V * cells if ld.voltage_v is not None else none
    return {"on_ground": ground.copy(), "near_ground": near, "hover": hover, "climb": climb,
            "descent": descent, "fast_forward": fast, "high_yaw_rate": yaw & air, "low_battery": low & air}


def regime_rms(residuals: dict[str, np.ndarray], masks: dict[str, np.ndarray], dt_s: float = 0.0) -> dict:
    """Per regime: sample count, duration and residual RMS per channel (None when empty)."""
    out = {}
    for name, m in masks.items():
        k = int(m.sum())
        chans = {}
        for ch, r in residuals.items():
            sel = r[m]
            sel = sel[np.isfinite(sel)]
            chans[ch] = float(np.sqrt(np.mean(sel * sel))) if len(sel) else None
        out[name] = {"samples": k, "duration_s": round(k * dt_s, 3), "rms": chans,
                     "definition": DEFINITIONS.get(name, "")}
    return out
