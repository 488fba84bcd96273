"""Straight-line waypoint navigation with the parameters and behaviour of ArduPilot's AC_WPNav.

A leg runs from an origin to a destination (NEU cm relative to the estimator origin, the
frame of ``est.pn/pe`` and ``-est.pd``). Along the leg a 1-D jerk-limited, rest-to-rest speed
profile (seven segments: jerk, constant accel, jerk, cruise, and the mirror image) is planned
with the limits projected onto the track direction:

  speed  WPNAV_SPEED (or set_speed_xy) horizontally, WPNAV_SPEED_UP / WPNAV_SPEED_DN vertically
  accel  WPNAV_ACCEL horizontally, WPNAV_ACCEL_Z vertically
  jerk   WPNAV_JERK (m/s^3) horizontally, PSC_JERK_Z vertically

This is a simplification of ArduPilot's SCurve (no snap limit, no blending into the next leg),
with the same feel: WPNAV_JERK 1 m/s^3 makes short legs slow to start and stop. The profile
advances in "track time", which runs slower when the vehicle lags behind the target (AC_WPNav
track_scaler_dt, filtered with a time constant WPNAV_ACCEL/WPNAV_JERK). Each tick the target
position, velocity and acceleration are handed to both position controllers
(PosControlXY.set_pos_vel_accel_xy and PosControlZ pos_target/vel_desired/accel_desired).

The destination is reached once the profile has ended and the vehicle is within WPNAV_RADIUS
(3-D); a "fast" waypoint is reached as soon as the profile ends. After that the target stays
at the destination: the vehicle holds position there.
"""

from __future__ import annotations

import math

from mavlink_defs.params import group
from quad_sitl.fc.control_math import inv_sqrt_controller

PARAM_GROUP = group("WPNAV_SPEED", "WPNAV_ACCEL", "WPNAV_JERK", "PSC_JERK_Z", "WPNAV_RADIUS")   # what _refresh reads
SPEED_MIN = 20.0          # cm/s: WPNAV_WP_SPEED_MIN
RADIUS_MIN = 5.0          # cm: WPNAV_WP_RADIUS_MIN


def _vchange(dv: float, accel: float, jerk: float):
    """Jerk-limited speed change of |dv|: (jerk time, constant-accel time, peak accel)."""
    if dv <= 0.0:
        return 0.0, 0.0, 0.0
    if dv * jerk >= accel * accel:
        tj = accel / jerk
        return tj, dv / accel - tj, accel
    tj = math.sqrt(dv / jerk)
    return tj, 0.0, jerk * tj


def _vchange_dist(v0: float, v1: float, accel: float, jerk: float) -> float:
    tj, ta, _ = _vchange(abs(v1 - v0), accel, jerk)
    return 0.5 * (v0 + v1) * (2.0 * tj + ta)


class SpeedProfile:
    """1-D rest-to-rest (or from cruise v0, zero accel) jerk-limited profile over ``length``."""

    def __init__(self, length: float, speed: float, accel: float, jerk: float, v0: float = 0.0):
        self.length = length = max(length, 0.0)
        v0 = max(v0, 0.0)
        speed = max(speed, 1e-3)

        def dist(vp):
            return _vchange_dist(v0, vp, accel, jerk) + _vchange_dist(vp, 0.0, accel, jerk)

        vp = speed
        if dist(vp) > length:
            if v0 >= speed or dist(v0) >= length:
                vp = v0                              # brake straight away (may end short of stopping)
            else:
                lo, hi = v0, speed                   # dist(vp) grows with vp above v0
                for _ in range(40):
                    mid = 0.5 * (lo + hi)
                    if dist(mid) > length:
                        hi = mid
                    else:
                        lo = mid
                vp = lo
        cruise = max(length - dist(vp), 0.0) / vp if vp > 0.0 else 0.0
        segs = []
        s = 1.0 if vp >= v0 else -1.0
        tj, ta, _ = _vchange(abs(vp - v0), accel, jerk)
        segs += [(tj, s * jerk), (ta, 0.0), (tj, -s * jerk), (cruise, 0.0)]
        tj, ta, _ = _vchange(vp, accel, jerk)
        segs += [(tj, -jerk), (ta, 0.0), (tj, jerk)]
        self.segments = []                           # (start time, duration, jerk, s, v, a at start)
        t, p, v, a = 0.0, 0.0, v0, 0.0
        for dur, j in segs:
            if dur <= 0.0:
                continue
            self.segments.append((t, dur, j, p, v, a))
            p, v, a = (p + v * dur + 0.5 * a * dur * dur + j * dur ** 3 / 6.0,
                       v + a * dur + 0.5 * j * dur * dur, a + j * dur)
            t += dur
        self.duration = t
        self.peak_speed = vp

    def at(self, t: float):
        """(position, speed, accel) along the track at profile time t."""
        if t >= self.duration:
            return self.length, 0.0, 0.0
        for t0, dur, j, p, v, a in self.segments:
            if t < t0 + dur:
                x = max(t - t0, 0.0)
                pos = p + v * x + 0.5 * a * x * x + j * x ** 3 / 6.0
                return min(pos, self.length), max(v + a * x + 0.5 * j * x * x, 0.0), a + j * x
        return self.length, 0.0, 0.0


class WPNav:
    def __init__(self, params, dt: float, pos_xy, pos_z):
        self.params = params
        self.dt = dt
        self.pos_xy, self.pos_z = pos_xy, pos_z
        self.speed_override = None        # cm/s: set_speed_xy (None = WPNAV_SPEED)
        self.speed_up_set = self.speed_dn_set = None   # cm/s: set_speed_up/down (None = the params)
        self.origin = (0.0, 0.0, 0.0)
        self.destination = (0.0, 0.0, 0.0)
        self.unit = (0.0, 0.0, 0.0)
        self.profile = None
        self.t = 0.0                      # profile ("track") time
        self.track_scaler = 1.0
        self.reached = True
        self.fast_waypoint = False
        self.active = False
        self._refresh()
        params.subscribe_group(PARAM_GROUP, self._refresh)

    def _refresh(self) -> None:
        g = self.params.get
        self.speed_xy = max(float(g("WPNAV_SPEED")), SPEED_MIN)
        self.speed_up = self.speed_up_set or abs(float(g("WPNAV_SPEED_UP")))
        self.speed_dn = self.speed_dn_set or abs(float(g("WPNAV_SPEED_DN")))
        self.accel_xy = float(g("WPNAV_ACCEL"))
        self.accel_z = float(g("WPNAV_ACCEL_Z"))
        self.jerk_xy = float(g("WPNAV_JERK")) * 100.0
        self.jerk_z = float(g("PSC_JERK_Z")) * 100.0
        self.radius = max(float(g("WPNAV_RADIUS")), RADIUS_MIN)

    # --- limits ------------------------------------------------------------------------------
    @property
    def speed_xy_cms(self) -> float:
        return self.speed_override if self.speed_override else self.speed_xy

    def set_speed_xy(self, speed_cms: float) -> None:
        """Change the horizontal speed; a leg in progress continues at the new speed."""
        self.speed_override = max(float(speed_cms), SPEED_MIN)
        self.pos_xy.set_max_speed_accel_xy(self.speed_xy_cms, self.accel_xy)
        self.pos_xy.set_correction_speed_accel_xy(self.speed_xy_cms, self.accel_xy)
        self._replan()

    def set_speed_z(self, up_cms: float | None = None, down_cms: float | None = None) -> None:
        """AC_WPNav::set_speed_up / set_speed_down: the climb or descent speed of the legs from now
        on (until a reboot); a leg in progress is re-planned from where it is at that speed."""
        if up_cms is not None:
            self.speed_up_set = self.speed_up = float(up_cms)
        if down_cms is not None:
            self.speed_dn_set = self.speed_dn = float(down_cms)
        self.pos_z.set_max_speed_accel_z(-self.speed_dn, self.speed_up, self.accel_z)
        self._replan()

    def _replan(self) -> None:
        if self.profile is not None and not self.path_finished:
            s, v, _ = self.profile.at(self.t)
            here = tuple(o + u * s for o, u in zip(self.origin, self.unit))
            self._plan(here, self.destination, v)

    def _apply_limits(self) -> None:
        self.pos_xy.set_max_speed_accel_xy(self.speed_xy_cms, self.accel_xy)
        self.pos_xy.set_correction_speed_accel_xy(self.speed_xy_cms, self.accel_xy)
        self.pos_z.set_max_speed_accel_z(-self.speed_dn, self.speed_up, self.accel_z)

    # --- legs --------------------------------------------------------------------------------------
    def stopping_point(self):
        """NEU cm where the vehicle stops from its current velocity (both controllers' limits)."""
        n, e = self.pos_xy.stopping_point_xy()
        est, pz = self.pos_z.est, self.pos_z
        u, vu = est.alt_m * 100.0, est.climb_m_s * 100.0
        if vu != 0.0:
            d = inv_sqrt_controller(abs(vu), pz.kp_pos, pz.accel_max)
            u += math.copysign(d, vu)
        return n, e, u

    def wp_and_spline_init(self, speed_cms: float | None = None) -> None:
        """Start navigating: limits set, controllers initialised, target at the stopping point."""
        self.speed_override = speed_cms
        self.track_scaler = 1.0
        self._apply_limits()
        if not self.pos_xy.is_active_xy():
            self.pos_xy.init_xy_controller_stopping_point()
        if not self.pos_z.is_active_z():
            self.pos_z.init_z_controller()
        here = self.stopping_point()
        self.origin = self.destination = here
        self.unit = (0.0, 0.0, 0.0)
        self.profile = SpeedProfile(0.0, 1.0, 1.0, 1.0)
        self.t = 0.0
        self.reached = True
        self.active = True

    def set_wp_destination_neu_cm(self, n: float, e: float, u: float, fast: bool = False) -> None:
        """New leg to (n, e, u) cm. Origin: the last destination if it was reached and the
        controllers are running, else the stopping point (as AC_WPNav)."""
        if not self.active or not self.reached or not self.pos_xy.is_active_xy():
            self.wp_and_spline_init(self.speed_override)
        self._apply_limits()
        self.fast_waypoint = fast
        self._plan(self.destination, (float(n), float(e), float(u)), 0.0)

    def _plan(self, origin, dest, v0: float) -> None:
        dn, de, du = (d - o for d, o in zip(dest, origin))
        length = math.sqrt(dn * dn + de * de + du * du)
        self.origin, self.destination = tuple(origin), tuple(dest)
        self.reached = False
        self.t = 0.0
        if length < 1e-6:
            self.unit = (0.0, 0.0, 0.0)
            self.profile = SpeedProfile(0.0, 1.0, 1.0, 1.0)
            return
        un, ue, uu = dn / length, de / length, du / length
        self.unit = (un, ue, uu)
        hxy, vz = math.hypot(un, ue), abs(uu)
        speed_z = self.speed_up if uu > 0.0 else self.speed_dn
        speed = accel = jerk = math.inf
        if hxy > 1e-9:
            speed, accel, jerk = self.speed_xy_cms / hxy, self.accel_xy / hxy, self.jerk_xy / hxy
        if vz > 1e-9:
            speed = min(speed, speed_z / vz)
            accel = min(accel, self.accel_z / vz)
            jerk = min(jerk, self.jerk_z / vz, self.jerk_xy / vz)
        self.profile = SpeedProfile(length, speed, accel, jerk, v0)

    # --- the tick ----------------------------------------------------------------------------------
    def update_wpnav(self) -> None:
        """Advance the target along the leg, hand it to the position controllers, check arrival.
        The caller runs pos_xy.update_xy_controller() and pos_z.update_z_controller() after."""
        prof, dt = self.profile, self.dt
        # track time slows down when the vehicle falls behind the target (AC_WPNav)
        s, v, _ = prof.at(self.t)
        if v > 0.0:
            est = self.pos_z.est
            un, ue, uu = self.unit
            tgt = (self.origin[0] + un * s, self.origin[1] + ue * s, self.origin[2] + uu * s)
            err = ((tgt[0] - est.pn * 100.0) * un + (tgt[1] - est.pe * 100.0) * ue
                   + (tgt[2] - est.alt_m * 100.0) * uu)
            vel = (est.vn * un + est.ve * ue + est.climb_m_s * uu) * 100.0
            scaler = min(max(0.05 + (vel - self.pos_xy.kp_pos * err) / v, 0.0), 1.0)
        else:
            scaler = 1.0
        tc = self.accel_xy / self.jerk_xy if self.jerk_xy > 0.0 else 1.0
        self.track_scaler += (scaler - self.track_scaler) * min(dt / max(tc, dt), 1.0)
        self.t = min(self.t + self.track_scaler * dt, prof.duration)
        s, v, a = prof.at(self.t)
        o, (un, ue, uu) = self.origin, self.unit
        self.pos_xy.set_pos_vel_accel_xy(o[0] + un * s, o[1] + ue * s, un * v, ue * v, un * a, ue * a)
        pz = self.pos_z
        pz.pos_target = o[2] + uu * s
        pz.vel_desired = uu * v if v else 0.0
        pz.accel_desired = uu * a if a else 0.0
        if not self.reached and self.path_finished:
            if self.fast_waypoint or self.distance_to_destination_cm() <= self.radius:
                self.reached = True

    # --- read-outs -----------------------------------------------------------------------------------
    @property
    def path_finished(self) -> bool:
        return self.t >= self.profile.duration

    def reached_wp_destination(self) -> bool:
        return self.reached

    def distance_to_destination_cm(self) -> float:
        est = self.pos_z.est
        d = self.destination
        return math.sqrt((d[0] - est.pn * 100.0) ** 2 + (d[1] - est.pe * 100.0) ** 2
                         + (d[2] - est.alt_m * 100.0) ** 2)

    def bearing_to_destination_rad(self) -> float:
        est = self.pos_z.est
        return math.atan2(self.destination[1] - est.pe * 100.0, self.destination[0] - est.pn * 100.0)

    def crosstrack_error_cm(self) -> float:
        est = self.pos_z.est
        un, ue, _ = self.unit
        dn, de = est.pn * 100.0 - self.origin[0], est.pe * 100.0 - self.origin[1]
        return abs(dn * ue - de * un)
