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


def pulse(dv_m_s: float, alpha: float, dt_s: float):
    """One step on one axis: (specific force felt, m/s^2; what remains, m/s)."""
    take = dv_m_s * alpha
    return take / dt_s, dv_m_s - take
