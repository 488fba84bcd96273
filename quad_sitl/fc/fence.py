"""The geofence: AC_Fence and Copter::fence_check as ArduCopter 4.5.7 runs them.

Fences (FENCE_TYPE bits): 1 maximum altitude above home (FENCE_ALT_MAX), 2 circle around home
(FENCE_RADIUS), 4 the inclusion/exclusion polygons and circles uploaded as MAV_MISSION_TYPE_FENCE
items (``set_items``), 8 minimum altitude (FENCE_ALT_MIN). FENCE_ENABLE turns them on;
MAV_CMD_DO_FENCE_ENABLE (``enable``) too, without saving the parameter.

``check`` runs at 25 Hz, armed or not (Copter's scheduler rate for fence_check):
  * a fence is breached ON its limit (altitude >= ALT_MAX, distance from home >= RADIUS),
    not FENCE_MARGIN inside it: the margin is for pre-arm checks and avoidance;
  * a breached altitude or circle fence leaves a backup fence 20 m further out: crossing it
    is a new breach (the breach count rises and the action runs again);
  * any mode change while breached starts a 10 s manual recovery in which the fences are not
    checked at all, so the breach flags (and SYS_STATUS, FENCE_STATUS) stay as they were
    (observed on the 4.5.7 binary: the breach clears 10 s after the fence's own RTL began);
  * the minimum-altitude fence only acts once the vehicle has been above ALT_MIN + margin,
    and not while landing or landed.
On a new breach while armed: STATUSTEXT NOTICE "Fence Breached" (unless landed), then
FENCE_ACTION: 0 report only; 1 RTL, else LAND; 2 LAND; 3 SMART_RTL, else RTL, else LAND; 4 BRAKE,
else LAND; 5 SMART_RTL, else LAND. More than 100 m outside, or landed / zero throttle in a manual
mode (unless the ceiling is breached): LAND or disarm instead. ERR FAILSAFE_FENCE records the
breached types, and 0 when they clear.
AC_Avoid (the velocity limiting that stops GUIDED/LOITER FENCE_MARGIN short of the fence) is not
emulated: here the breach action stops the vehicle.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from mavlink_defs.log_formats import LogErrorSubsystem

TYPE_ALT_MAX, TYPE_CIRCLE, TYPE_POLYGON, TYPE_ALT_MIN = 1, 2, 4, 8
ALL_TYPES = TYPE_ALT_MAX | TYPE_CIRCLE | TYPE_POLYGON | TYPE_ALT_MIN
ACT_REPORT, ACT_RTL_OR_LAND, ACT_LAND, ACT_SRTL_RTL_LAND, ACT_BRAKE_OR_LAND, ACT_SRTL_OR_LAND = range(6)
CHECK_INTERVAL_US = 40_000        # 25 Hz
BACKUP_DISTANCE_M = 20.0          # AC_FENCE_*_BACKUP_DISTANCE (copter)
MANUAL_RECOVERY_S = 10.0          # AC_FENCE_MANUAL_RECOVERY_TIME_MIN
GIVE_UP_DISTANCE_M = 100.0        # AC_FENCE_GIVE_UP_DISTANCE: further out, land where you are
SEV_NOTICE = 5
# MAV_CMD_NAV_FENCE_* (common.xml)
CMD_RETURN_POINT, CMD_POLY_INCLUSION, CMD_POLY_EXCLUSION, CMD_CIRCLE_INCLUSION, CMD_CIRCLE_EXCLUSION = \
    5000, 5001, 5002, 5003, 5004
# MAVLink FENCE_BREACH
BREACH_NONE, BREACH_MINALT, BREACH_MAXALT, BREACH_BOUNDARY = 0, 1, 2, 3


def point_in_polygon(n: float, e: float, vertices) -> bool:
    """Even-odd ray test; ``vertices`` [(n, e), ...] m, not closed."""
    inside = False
    j = len(vertices) - 1
    for i in range(len(vertices)):
        ni, ei = vertices[i]
        nj, ej = vertices[j]
        if (ei > e) != (ej > e) and n < (nj - ni) * (e - ei) / (ej - ei) + ni:
            inside = not inside
        j = i
    return inside


class Fence:
    def __init__(self, params):
        self.params = params
        self.enabled = bool(int(params.get("FENCE_ENABLE")))
        self._enable_param = self.enabled       # FENCE_ENABLE as last seen (a change re-enables all)
        self.breaches = 0                       # bitmask of breached fence types
        self.breach_count = 0
        self.breach_time_ms = 0                 # ms since boot of the last first breach
        self.breach_distance_m = {TYPE_ALT_MAX: 0.0, TYPE_ALT_MIN: 0.0, TYPE_CIRCLE: 0.0, TYPE_POLYGON: 0.0}
        self._backup_m = {TYPE_ALT_MAX: 0.0, TYPE_ALT_MIN: 0.0, TYPE_CIRCLE: 0.0}
        self._floor_armed = False               # ALT_MIN acts once climbed above it + margin
        self._recovery_end_s = -1.0
        self.next_check_us = 0
        self._items: list[dict] = []
        self._zones = None                      # (incl polys, excl polys, incl circles, excl circles), NE m

    # --- configuration ----------------------------------------------------------------------
    def set_items(self, items) -> None:
        """The MAV_MISSION_TYPE_FENCE list (MISSION_ITEM_INT fields: command, param1, x/y degE7)."""
        self._items = [dict(it) for it in items]
        self._zones = None

    def enable(self, value: bool) -> None:
        """MAV_CMD_DO_FENCE_ENABLE 0/1 (not saved): disabling clears every breach."""
        self.enabled = bool(value)
        if not self.enabled:
            self._clear(ALL_TYPES)
            self._floor_armed = False

    def disable_floor(self) -> None:
        """MAV_CMD_DO_FENCE_ENABLE 2."""
        self._floor_armed = False
        self._clear(TYPE_ALT_MIN)

    def _sync_param(self) -> None:
        p = bool(int(self.params.get("FENCE_ENABLE")))
        if p != self._enable_param:
            self._enable_param = p
            self.enable(p)

    @property
    def configured(self) -> int:
        return int(self.params.get("FENCE_TYPE")) & ALL_TYPES

    def present(self) -> int:
        """Configured fences that exist (the polygon needs uploaded items)."""
        mask = TYPE_ALT_MAX | TYPE_CIRCLE | TYPE_ALT_MIN
        if self._items:
            mask |= TYPE_POLYGON
        return self.configured & mask

    def enabled_fences(self) -> int:
        return self.present() if self.enabled else 0

    # --- SYS_STATUS (GCS_MAVLINK::update_sensor_status_flags) -------------------------------
    def sys_status(self) -> tuple[bool, bool, bool]:
        """(present, enabled, healthy) of MAV_SYS_STATUS_GEOFENCE."""
        self._sync_param()
        present = self.present() != 0
        return present, present and self.enabled, not (present and self.breaches)

    def mavlink_breach_type(self) -> int:
        b = self.breaches
        if b & (TYPE_CIRCLE | TYPE_POLYGON):
            return BREACH_BOUNDARY
        if b & TYPE_ALT_MAX:
            return BREACH_MAXALT
        if b & TYPE_ALT_MIN:
            return BREACH_MINALT
        return BREACH_NONE

    # --- geometry ---------------------------------------------------------------------------
    def _load_zones(self, fc):
        incl, excl, incl_c, excl_c = [], [], [], []
        pending, target = [], None
        for it in self._items:
            cmd = int(it["command"])
            n, e, _ = fc.location_to_ned(it["x"] * 1e-7, it["y"] * 1e-7, 0.0)
            if cmd in (CMD_POLY_INCLUSION, CMD_POLY_EXCLUSION):
                if not pending:
                    target = incl if cmd == CMD_POLY_INCLUSION else excl
                    count = max(int(it["param1"]), 0)
                pending.append((n, e))
                if len(pending) >= count:
                    if len(pending) >= 3:
                        target.append(tuple(pending))
                    pending = []
            elif cmd in (CMD_CIRCLE_INCLUSION, CMD_CIRCLE_EXCLUSION) and float(it["param1"]) > 0.0:
                (incl_c if cmd == CMD_CIRCLE_INCLUSION else excl_c).append((n, e, float(it["param1"])))
        self._zones = (incl, excl, incl_c, excl_c)
        return self._zones

    def polygon_breached(self, fc, n: float, e: float) -> bool:
        """AC_PolyFence_loader::breached: outside an inclusion zone or inside an exclusion zone."""
        incl, excl, incl_c, excl_c = self._zones if self._zones is not None else self._load_zones(fc)
        return (any(not point_in_polygon(n, e, p) for p in incl)
                or any(point_in_polygon(n, e, p) for p in excl)
                or any(math.hypot(n - cn, e - ce) > r for cn, ce, r in incl_c)
                or any(math.hypot(n - cn, e - ce) < r for cn, ce, r in excl_c))

    def _position(self, fc):
        """(north, east from home m or None, altitude above home m)."""
        est = fc.est
        hn, he, hd = fc.home_ned()
        alt = est.alt_m + hd
        if fc.home is None or not est.gps_ok:
            return None, None, alt
        return est.pn - hn, est.pe - he, alt

    def within(self, fc, n_m: float, e_m: float, alt_m: float) -> bool:
        """AC_Fence::check_destination_within_fence: a destination (NE m from the estimator
        origin, altitude above home) inside the enabled ceiling, circle and polygons."""
        fences = self.enabled_fences()
        hn, he, _ = fc.home_ned()
        p = self.params
        if fences & TYPE_ALT_MAX and alt_m > float(p.get("FENCE_ALT_MAX")):
            return False
        if fences & TYPE_CIRCLE and math.hypot(n_m - hn, e_m - he) > float(p.get("FENCE_RADIUS")):
            return False
        return not (fences & TYPE_POLYGON and self.polygon_breached(fc, n_m, e_m))

    # --- breaches ---------------------------------------------------------------------------
    def _record(self, fence_type: int, now_s: float) -> None:
        if not self.breaches:
            self.breach_time_ms = int(now_s * 1000.0)
        self.breach_count = min(self.breach_count + 1, 65500)
        self.breaches |= fence_type

    def _clear(self, fence_types: int) -> None:
        self.breaches &= ~fence_types
        for t in self._backup_m:
            if t & fence_types:
                self._backup_m[t] = 0.0

    def _limit(self, fence_type: int, beyond_m: float, now_s: float) -> int:
        """One altitude/circle fence: ``beyond_m`` how far past its limit (>= 0 is outside)."""
        self.breach_distance_m[fence_type] = beyond_m
        if beyond_m >= 0.0:
            backup = self._backup_m[fence_type]
            if not self.breaches & fence_type or (backup != 0.0 and beyond_m >= backup):
                self._record(fence_type, now_s)
                self._backup_m[fence_type] = beyond_m + BACKUP_DISTANCE_M
                return fence_type
            return 0
        if self.breaches & fence_type:
            self._clear(fence_type)
        return 0

    def manual_recovery_start(self, now_s: float) -> None:
        """A mode change while breached: stop checking for MANUAL_RECOVERY_S."""
        if self.breaches:
            self._recovery_end_s = now_s + MANUAL_RECOVERY_S

    def check(self, fc, landing_or_landed: bool) -> int:
        """AC_Fence::check: the bitmask of new breaches."""
        self._sync_param()
        now = fc.time_s
        fences = self.enabled_fences()
        self._clear(ALL_TYPES & ~fences)       # a fence disabled, unconfigured or deleted
        if not fences or now < self._recovery_end_s:
            return 0
        p = self.params
        n, e, alt = self._position(fc)
        new = 0
        if fences & TYPE_ALT_MAX:
            new |= self._limit(TYPE_ALT_MAX, alt - float(p.get("FENCE_ALT_MAX")), now)
        if fences & TYPE_ALT_MIN:
            alt_min = float(p.get("FENCE_ALT_MIN"))
            if landing_or_landed:
                self._floor_armed = False
                self._clear(TYPE_ALT_MIN)
            elif alt >= alt_min + float(p.get("FENCE_MARGIN")):
                self._floor_armed = True
            if self._floor_armed:
                new |= self._limit(TYPE_ALT_MIN, alt_min - alt, now)
        if n is not None:           # without a position the horizontal breaches stay as they are
            if fences & TYPE_CIRCLE:
                new |= self._limit(TYPE_CIRCLE, math.hypot(n, e) - float(p.get("FENCE_RADIUS")), now)
            if fences & TYPE_POLYGON:
                hn, he, _ = fc.home_ned()
                if self.polygon_breached(fc, n + hn, e + he):
                    if not self.breaches & TYPE_POLYGON:
                        self._record(TYPE_POLYGON, now)
                        new |= TYPE_POLYGON
                elif self.breaches & TYPE_POLYGON:
                    self._clear(TYPE_POLYGON)
        return new

    def breach_distance(self, fence_types: int) -> float:
        return max((d for t, d in self.breach_distance_m.items() if t & fence_types), default=0.0)

    # --- arming (AC_Fence::pre_arm_check) ---------------------------------------------------
    def pre_arm_check(self, fc):
        """None, or the failure text (without "PreArm: ")."""
        self._sync_param()
        if not self.enabled:
            return None
        if not self.present():
            return "Fences enabled, but none selected"
        p = self.params
        if self.configured & (TYPE_CIRCLE | TYPE_POLYGON) and (fc.home is None or not fc.est.gps_ok):
            return "Fence requires position"
        radius, margin = float(p.get("FENCE_RADIUS")), float(p.get("FENCE_MARGIN"))
        alt_max, alt_min = float(p.get("FENCE_ALT_MAX")), float(p.get("FENCE_ALT_MIN"))
        if self.configured & TYPE_CIRCLE:
            if radius < 0.0:
                return "Invalid FENCE_RADIUS value"
            if radius < margin:
                return "FENCE_MARGIN is less than FENCE_RADIUS"
        if alt_max < 0.0:
            return "Invalid FENCE_ALT_MAX value"
        if alt_min < -100.0:
            return "Invalid FENCE_ALT_MIN value"
        if self.breaches:
            return "vehicle outside fence"
        if margin < 0.0:
            return "Invalid FENCE_MARGIN value"
        if alt_max < alt_min:
            return "FENCE_ALT_MAX < FENCE_ALT_MIN"
        if alt_max - alt_min <= 2.0 * margin:
            return "FENCE_MARGIN too big"
        return None

    def requires_position(self) -> bool:
        """A horizontal fence is enabled (arming needs a position estimate in any mode)."""
        self._sync_param()
        return bool(self.enabled_fences() & (TYPE_CIRCLE | TYPE_POLYGON))

    # --- Copter::fence_check ----------------------------------------------------------------
    def run(self, fc) -> None:
        """The 25 Hz Copter::fence_check (the controller calls it once ``fc.time_us`` reaches
        ``next_check_us``): check, then act on a new breach while armed."""
        self.next_check_us = fc.time_us + CHECK_INTERVAL_US
        before = self.breaches
        landing = fc.mode.is_landing or fc.land_complete or not fc.armed
        new = self.check(fc, landing)
        sub = int(LogErrorSubsystem.FAILSAFE_FENCE)
        if not fc.armed:
            return
        if not new:
            if before and not self.breaches:
                fc.errors.append((sub, 0))
            return
        if not fc.land_complete:
            fc.messages.append((SEV_NOTICE, "Fence Breached"))
        action = int(self.params.get("FENCE_ACTION"))
        if action != ACT_REPORT:
            if fc.land_complete or (fc.mode.has_manual_throttle and fc.rc.throttle_zero and not fc.failsafe_radio
                                    and not self.breaches & TYPE_ALT_MAX):
                fc.disarm(force=True, reason="fence_breach")
            elif self.breach_distance(new) > GIVE_UP_DISTANCE_M:
                fc.set_mode(M.LAND, reason="fence_breach")
            else:
                chain = {ACT_LAND: (M.LAND,), ACT_SRTL_RTL_LAND: (M.SMART_RTL, M.RTL, M.LAND),
                         ACT_BRAKE_OR_LAND: (M.BRAKE, M.LAND), ACT_SRTL_OR_LAND: (M.SMART_RTL, M.LAND)}
                for mode in chain.get(action, (M.RTL, M.LAND)):
                    if fc.set_mode(mode, reason="fence_breach")[0]:
                        break
        fc.errors.append((sub, new))
