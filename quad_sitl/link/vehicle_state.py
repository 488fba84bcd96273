"""What the link needs to know about the flight controller, tolerant of what it exposes.

The FC (quad_sitl/fc/controller.py) has ``armed``, ``mode_num``, ``land_complete``, ``est``,
``telemetry``, ``failsafe_radio`` / ``failsafe_battery`` and ``arming.pre_arm_checks(fc)``; the
helpers below also accept the names a later FC may add (``any_failsafe_triggered()``,
``position_control_active``, ``prearm_ok``, ``home``), so HEARTBEAT and SYS_STATUS follow it.
"""

from __future__ import annotations

from mavlink_defs import modes as M

# modes that run the horizontal position controller (HEARTBEAT GUIDED_ENABLED flag)
POSITION_MODES = {M.AUTO, M.GUIDED, M.LOITER, M.RTL, M.CIRCLE, M.POSHOLD, M.BRAKE, M.SMART_RTL,
                  M.FOLLOW, M.ZIGZAG, M.AVOID_ADSB, M.AUTO_RTL, M.THROW}
MANUAL_THROTTLE_MODES = {M.STABILIZE, M.ACRO, M.DRIFT, M.FLIP, M.TURTLE}


def fc_failsafe(fc) -> bool:
    f = getattr(fc, "any_failsafe_triggered", None)
    if callable(f):
        return bool(f())
    if any(getattr(fc, "failsafe_" + n, False) for n in ("radio", "battery", "gcs", "ekf", "terrain", "adsb")):
        return True
    fs = getattr(fc, "failsafe", None)
    if fs is None:
        return bool(getattr(fc, "failsafe_active", False))
    if isinstance(fs, (bool, int)):
        return bool(fs)
    if isinstance(fs, dict):
        return any(bool(v) for v in fs.values())
    if any(bool(getattr(fs, n, False)) for n in ("radio", "battery", "gcs", "ekf", "terrain", "adsb", "active")):
        return True
    return False


def fc_position_control(fc) -> bool:
    v = getattr(fc, "position_control_active", None)
    if v is not None:
        return bool(v() if callable(v) else v)
    return bool(getattr(fc, "armed", False)) and int(getattr(fc, "mode_num", 0)) in POSITION_MODES


def fc_prearm_ok(fc) -> bool:
    v = getattr(fc, "prearm_ok", None)
    if v is not None:
        return bool(v() if callable(v) else v)
    arming = getattr(fc, "arming", None)
    check = getattr(arming, "pre_arm_checks", None)
    if callable(check):
        return check(fc) is None
    return True


def origin(server) -> tuple[float, float, float]:
    """The EKF origin (lat, lon, alt AMSL): the frame of est.pn/pe/pd and of the plant's truth."""
    est = getattr(server.fc, "est", None)
    if est is not None and hasattr(est, "home_lat_deg"):
        return est.home_lat_deg, est.home_lon_deg, est.home_alt_m
    v = server.sim.vehicle
    return v.home_lat_deg, v.home_lon_deg, v.home_alt_m


def home(server) -> tuple[float, float, float]:
    """Home (lat, lon, alt AMSL): ``fc.home`` once set (first fix, arming, DO_SET_HOME), else the origin."""
    h = getattr(server.fc, "home", None)
    if h is not None and len(h) >= 3:
        return float(h[0]), float(h[1]), float(h[2])
    return origin(server)


def home_set(server) -> bool:
    return getattr(server.fc, "home", None) is not None


def home_ned(server) -> tuple[float, float, float]:
    """Home from the origin, NED metres (HOME_POSITION x, y, z)."""
    f = getattr(server.fc, "home_ned", None)
    return tuple(f()) if callable(f) else (0.0, 0.0, 0.0)
