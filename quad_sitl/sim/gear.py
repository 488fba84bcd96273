"""The landing gear as the accelerometer feels it.

Ground contact (Plant._ground_contact) stops the body within one physics step: no sinking,
no sliding. A real gear takes that velocity out over some milliseconds and the IMU reads it
as a specific-force pulse; without the pulse the estimator never learns of the stop and
keeps flying the pre-touchdown velocity on the ground (seen as a LAND that leans against a
phantom drift). The velocity change goes into a reservoir (m/s, level body frame at rest)
that drains into the specific force with the time constant vehicle.gear_settle_s, so the
pulse integrates to exactly the velocity the contact removed.

Plain float functions: Plant.step calls them, plant_jit compiles the same source.

"""

from __future__ import annotations

import math

GEAR_END_M_S = 1e-6   # below this the reservoir is emptied: the specific force is exact again


def touchdown_dv(vn: float, ve: float, vd: float, yaw_rad: float):
    """Velocity change (m/s, body FRD of the level attitude at rest) the gear takes out of
    an NED velocity at touchdown."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return -(c * vn + s * ve), s * vn - c * ve, -vd


def pulse_alpha(dt_s: float, settle_s: float) -> float:
    """Share of the reservoir felt per physics step."""
    return 1.0 - math.exp(-dt_s / settle_s)


def drain(d0: float, d1: float, d2: float, alpha: float, dt_s: float):
    """One step of the reservoir (d0, d1, d2) m/s: (the specific force felt, m/s^2, 3 axes;
    what remains, 3 axes, emptied below GEAR_END_M_S)."""
    t0, t1, t2 = d0 * alpha, d1 * alpha, d2 * alpha
    r0, r1, r2 = d0 - t0, d1 - t1, d2 - t2
    if abs(r0) + abs(r1) + abs(r2) < GEAR_END_M_S:
        r0 = r1 = r2 = 0.0
    return t0 / dt_s, t1 / dt_s, t2 / dt_s, r0, r1, r2


def ground_holds(vd: float, r31: float, r32: float, r33: float, fx: float, fy: float, fz: float,
                 mass_kg: float, gravity: float) -> bool:
    """At or below ground level, the ground holds the body (Plant's ground contact) unless it
    climbs: moving up with an upward acceleration (body force, N) of more than g."""
    return vd > 0.0 or -(r31 * fx + r32 * fy + r33 * fz) / mass_kg <= gravity
