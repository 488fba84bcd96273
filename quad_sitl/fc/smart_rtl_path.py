"""The SmartRTL path (AP_SmartRTL): where the vehicle has been, simplified, for SMART_RTL to
fly back along.

* ``set_home(fc)`` whenever home is set to the current location (Copter's
  set_home_to_current_location): when home is first known (the first position fix, on the
  ground or in flight) and at arming unless home is locked. The path restarts with the current
  position as its first point if there is a position estimate and SRTL_POINTS > 0; otherwise
  SmartRTL stays unavailable. (On the 4.5.7 binary SMART_RTL is refused with "init failed"
  before the EKF has a position and accepted on the ground after.)
* ``update(fc)`` at 3 Hz (Copter's smart_rtl_save_position rate), while armed and not in
  SMART_RTL: a point is added once the vehicle is SRTL_ACCURACY from the last one. Without a
  position for 15 s the path is given up ("SmartRTL deactivated: bad position").
* When the path is full it is cleaned up: simplified (Ramer-Douglas-Peucker, tolerance
  SRTL_ACCURACY / 2) and loops pruned (two non-adjacent segments closer than 0.99 SRTL_ACCURACY:
  the points between them are dropped). If nothing can be freed: "SmartRTL deactivated: buffer
  full". ``thorough_cleanup()`` runs both before SMART_RTL uses the path.
ArduPilot runs the clean-up in a background thread, a little at a time; here it runs at once.
Points are NED metres from the estimator origin.
"""

from __future__ import annotations

import math

UPDATE_INTERVAL_US = 333_333          # 3 Hz
BAD_POSITION_TIMEOUT_S = 15.0         # SMARTRTL_TIMEOUT
PRUNING_DELTA = 0.99                  # x SRTL_ACCURACY
SIMPLIFY_EPSILON = 0.5                # x SRTL_ACCURACY
SEV_WARNING = 4


def _point_segment_distance(p, a, b) -> float:
    ab = [b[i] - a[i] for i in range(3)]
    ap = [p[i] - a[i] for i in range(3)]
    ll = sum(x * x for x in ab)
    t = 0.0 if ll <= 0.0 else min(max(sum(ab[i] * ap[i] for i in range(3)) / ll, 0.0), 1.0)
    return math.dist(p, [a[i] + t * ab[i] for i in range(3)])


def _segment_segment(p1, p2, p3, p4):
    """Closest distance between segments p1p2 and p3p4, and the midpoint of the closest pair."""
    d1 = [p2[i] - p1[i] for i in range(3)]
    d2 = [p4[i] - p3[i] for i in range(3)]
    r = [p1[i] - p3[i] for i in range(3)]
    a, e, f = (sum(x * x for x in d1), sum(x * x for x in d2), sum(d2[i] * r[i] for i in range(3)))
    c, b = sum(d1[i] * r[i] for i in range(3)), sum(d1[i] * d2[i] for i in range(3))
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 and a > 0.0 else 0.0
    t = (b * s + f) / e if e > 0.0 else 0.0
    if t < 0.0:
        t, s = 0.0, (min(max(-c / a, 0.0), 1.0) if a > 0.0 else 0.0)
    elif t > 1.0:
        t, s = 1.0, (min(max((b - c) / a, 0.0), 1.0) if a > 0.0 else 0.0)
    q1 = [p1[i] + s * d1[i] for i in range(3)]
    q2 = [p3[i] + t * d2[i] for i in range(3)]
    return math.dist(q1, q2), tuple((q1[i] + q2[i]) * 0.5 for i in range(3))


def simplify(points, epsilon: float) -> list:
    """Ramer-Douglas-Peucker, iterative; the first and last points stay."""
    n = len(points)
    if n < 3:
        return list(points)
    keep = [False] * n
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        best, idx = -1.0, -1
        for k in range(i + 1, j):
            d = _point_segment_distance(points[k], points[i], points[j])
            if d > best:
                best, idx = d, k
        if best > epsilon:
            keep[idx] = True
            stack += [(i, idx), (idx, j)]
    return [p for p, k in zip(points, keep) if k]


def prune_loops(points, delta: float) -> list:
    """Where the path comes back within delta of an earlier segment, cut the loop out (the two
    close spots joined at their midpoint)."""
    pts = list(points)
    i = 0
    while i < len(pts) - 3:
        for j in range(len(pts) - 2, i + 1, -1):
            d, mid = _segment_segment(pts[i], pts[i + 1], pts[j], pts[j + 1])
            if d < delta:
                pts[i + 1:j + 1] = [mid]
                break
        i += 1
    return pts


class SmartRTLPath:
    def __init__(self, params):
        self.params = params
        self.points: list[tuple[float, float, float]] = []
        self.active = False
        self.next_update_us = 0
        self._bad_since_s = None
        self._home_known = False                # set_home has run since the home was known

    def _accuracy(self) -> float:
        return max(float(self.params.get("SRTL_ACCURACY")), 0.0)

    def set_home(self, fc) -> None:
        self._home_known = fc.home is not None
        self.points = []
        self.active = False
        self.max_points = int(self.params.get("SRTL_POINTS"))
        if self.max_points <= 0 or not fc.est.gps_ok:
            return
        est = fc.est
        self.points = [(est.pn, est.pe, est.pd)]
        self.active = True
        self._bad_since_s = None

    def deactivate(self, fc, reason: str) -> None:
        self.active = False
        fc.messages.append((SEV_WARNING, f"SmartRTL deactivated: {reason}"))

    def update(self, fc, save_position: bool) -> None:
        self.next_update_us = fc.time_us + UPDATE_INTERVAL_US
        if not self._home_known and fc.home is not None:     # home just became known
            self.set_home(fc)
        if not self.active:
            return
        est = fc.est
        if not est.gps_ok:
            if self._bad_since_s is None:
                self._bad_since_s = fc.time_s
            elif fc.time_s - self._bad_since_s > BAD_POSITION_TIMEOUT_S:
                self.deactivate(fc, "bad position")
            return
        self._bad_since_s = None
        if not save_position:
            return
        p = (est.pn, est.pe, est.pd)
        if self.points and math.dist(p, self.points[-1]) <= self._accuracy():
            return
        if len(self.points) >= self.max_points:
            self.routine_cleanup()
            if len(self.points) >= self.max_points:
                self.deactivate(fc, "buffer full")
                return
        self.points.append(p)

    def routine_cleanup(self) -> None:
        acc = self._accuracy()
        self.points = simplify(self.points, acc * SIMPLIFY_EPSILON)
        if len(self.points) >= self.max_points:
            self.points = prune_loops(self.points, acc * PRUNING_DELTA)

    def thorough_cleanup(self) -> None:
        acc = self._accuracy()
        self.points = prune_loops(simplify(self.points, acc * SIMPLIFY_EPSILON), acc * PRUNING_DELTA)

    def pop_point(self):
        return self.points.pop() if self.points else None
