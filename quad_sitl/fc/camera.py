"""The camera trigger (AP_Camera with one backend, CAM1_*).

CAM1_TYPE 0 (ArduCopter's default) means no camera: DO_DIGICAM_CONTROL and trigger distances
do nothing, as in ArduPilot. With a camera, ``take_picture(fc)`` records a shot: the CAM log
record (AP_Camera_Logging: image number, GPS week/ms, location, attitude) and a
CAMERA_FEEDBACK for the link. ``set_trigger_distance(m)`` (DO_SET_CAM_TRIGG_DIST) takes a
picture every time the vehicle has moved that far horizontally from the last one
(AP_Camera_Backend::update; the first position only arms the distance); 0 stops it.

``shots`` keeps every shot of the run (the logger reads it by index); ``feedback`` holds the
shots the link has not sent yet.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple


class Shot(NamedTuple):
    time_us: int
    image: int             # 1.. (CAM Img, CAMERA_FEEDBACK img_idx)
    gps_week_ms: int
    gps_week: int
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float       # above home
    gps_alt_m: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float


class Camera:
    def __init__(self, params):
        self.params = params
        self.image_count = 0
        self.trigger_dist_m = 0.0
        self._last_ne = None
        self.shots: list[Shot] = []
        self.feedback: deque[Shot] = deque(maxlen=64)

    @property
    def enabled(self) -> bool:
        return int(self.params.get("CAM1_TYPE")) != 0

    def set_trigger_distance(self, dist_m: float) -> bool:
        if not self.enabled:
            return False
        self.trigger_dist_m = max(float(dist_m), 0.0)
        self._last_ne = None
        return True

    def take_picture(self, fc) -> bool:
        if not self.enabled:
            return False
        f, est = fc.frame, fc.est
        self.image_count += 1
        home = fc.home or fc.current_location()
        alt = est.home_alt_m + est.alt_m
        shot = Shot(fc.time_us, self.image_count, int(getattr(f, "gps_week_ms", 0)), int(getattr(f, "gps_week", 0)),
                    est.lat_deg, est.lon_deg, alt, alt - home[2], float(getattr(f, "gps_alt_m", alt)),
                    math.degrees(est.roll), math.degrees(est.pitch), math.degrees(est.yaw) % 360.0)
        self.shots.append(shot)
        self.feedback.append(shot)
        return True

    def update(self, fc) -> None:
        """Distance triggering, per tick while a trigger distance is set (the controller tests
        ``trigger_dist_m > 0`` first)."""
        if not fc.est.gps_ok:
            return
        here = (fc.est.pn, fc.est.pe)
        last = self._last_ne
        if last is None:
            self._last_ne = here
            return
        if math.hypot(here[0] - last[0], here[1] - last[1]) >= self.trigger_dist_m and self.take_picture(fc):
            self._last_ne = here
