"""SMART_RTL (ArduCopter/mode_smart_rtl.cpp): fly back along the recorded path, then land at
home. Needs GPS and a path (``fc.srtl_path``, recorded since arming: smart_rtl_path.py);
without one the mode change fails ("init failed") and the failsafes fall back to RTL or LAND.

  WAIT_FOR_PATH_CLEANUP  the path is simplified and its loops pruned (at once here)
  PATH_FOLLOW            WPNav legs to the recorded points, newest first (each a leg that ends
                         at rest: this WPNav has no corner blending); the last point (home, where
                         the vehicle armed) is aimed 2 m above
  PRELAND_POSITION       reaching that point: RTL_ALT_FINAL > 0 descends to it and holds,
                         else LAND as RTL lands (position held, LAND_SPEED*), disarms on landing
Not armable. Yaw as RTL (WP_YAW_BEHAVIOR).
"""

from __future__ import annotations

from mavlink_defs import modes as M
from quad_sitl.fc.modes.rtl import LAND, RTL

WAIT_FOR_PATH_CLEANUP, PATH_FOLLOW, PRELAND_POSITION, DESCEND = (
    "wait_for_path_cleanup", "path_follow", "preland_position", "descend")
PRELAND_HEIGHT_CM = 200.0


class SmartRTL(RTL):
    number = M.SMART_RTL
    name = M.MODES[M.SMART_RTL]
    display_name = "SMARTRTL"            # mode.h name(), as "Mode change to ..." texts show it

    def init(self, fc, ignore_checks: bool) -> bool:
        if not fc.srtl_path.active:
            return False
        fc.wpnav.wp_and_spline_init(self._speed(fc))
        self.state = WAIT_FOR_PATH_CLEANUP
        self.is_landing = False
        self.capture_yaw(fc)
        return True

    def _next_point(self, fc) -> None:
        p = fc.srtl_path.pop_point()
        if p is None:
            self.state = PRELAND_POSITION
            return
        n, e, d = p
        up = -d * 100.0
        if not fc.srtl_path.points:          # the first point of the path: 2 m above it
            up += PRELAND_HEIGHT_CM
            self.state = PRELAND_POSITION
        fc.wpnav.set_wp_destination_neu_cm(n * 100.0, e * 100.0, up)

    def _preland_done(self, fc) -> None:
        final = float(fc.params.get("RTL_ALT_FINAL"))
        if final > 0.0 and not fc.failsafe_radio:
            n, e, _ = fc.wpnav.destination
            fc.wpnav.set_wp_destination_neu_cm(n, e, self.home_neu_cm(fc)[2] + final)
            self.state = DESCEND
        else:
            self.start_land(fc)

    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        if self.state == WAIT_FOR_PATH_CLEANUP:
            fc.srtl_path.thorough_cleanup()
            self.state = PATH_FOLLOW
            self._next_point(fc)
        elif fc.wpnav.reached_wp_destination() and not self.is_disarmed_or_landed(fc):
            if self.state == PATH_FOLLOW:
                self._next_point(fc)
            elif self.state == PRELAND_POSITION:
                self._preland_done(fc)
        if self.state == LAND:
            self._land_run(fc)
        else:
            self.fly_wpnav(fc, self.state == PATH_FOLLOW)
