"""POSHOLD (ArduCopter/mode_poshold.cpp), SIMPLIFIED: flown exactly as LOITER.

ArduPilot's PosHold passes the pilot's lean angles straight to the attitude controller while
the sticks are moved and blends into a brake (PHLD_BRAKE_RATE / PHLD_BRAKE_ANGLE) and then
into loiter when they are released. Here the whole mode is the LOITER behaviour (stick ->
desired acceleration, LOIT_SPEED, braking with LOIT_BRK_*, position hold with the sticks
centred, ALT_HOLD-style climb rate); the PHLD_* parameters are not used. Needs GPS.
"""

from __future__ import annotations

from mavlink_defs import modes as M
from quad_sitl.fc.modes.loiter import Loiter


class PosHold(Loiter):
    number = M.POSHOLD
    name = M.MODES[M.POSHOLD]
