"""GUIDED_NOGPS (ArduCopter/mode_guided_nogps.cpp): GUIDED's angle control only, no position.

The ground station sends SET_ATTITUDE_TARGET (attitude quaternion or body rates, and a climb
rate, or a throttle with GUID_OPTIONS bit 4); position and velocity targets are ignored. On
entry, and GUIDED_TIMEOUT_S (3 s) after the last target, it holds level at the current heading
and altitude. Needs no GPS (only the altitude estimate); armable from a ground station.
"""

from __future__ import annotations

from mavlink_defs import modes as M
from quad_sitl.fc.modes.guided import Guided


class GuidedNoGPS(Guided):
    number = M.GUIDED_NOGPS
    name = M.MODES[M.GUIDED_NOGPS]
    requires_gps = False

    def init(self, fc, ignore_checks: bool) -> bool:
        self.capture_yaw(fc)
        self.sub = None
        self.angle_control_start(fc)
        self.ang_att, self.ang_vel = (0.0, 0.0, self.yaw_hold), (0.0, 0.0, 0.0)
        self.ang_use_thrust, self.ang_thrust, self.ang_climb = False, 0.0, 0.0
        self.ang_s = fc.time_s
        return True

    def run(self, fc) -> None:
        self._angle_run(fc)
