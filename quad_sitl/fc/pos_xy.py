"""Horizontal (NE) position controller with the structure and units of ArduPilot's AC_PosControl (XY).

Units are ArduPilot's: cm, cm/s, cm/s^2, x = North, y = East, so the default PSC_* gains work:

  kinematic path:  pos_target, vel_desired, accel_desired, either set directly by a planner
                   (``set_pos_vel_accel_xy``: WPNav, Loiter) or shaped from a requested velocity
                   with the accel limit and the jerk limit PSC_JERK_XY (``input_vel_accel_xy``:
                   Brake, Guided velocity, Land; AP_Math shape_vel_accel_xy)
  position:        vel_target   = sqrt_controller(pos_err, PSC_POSXY_P, correction accel) + vel_desired
                   (the error is bounded so that the correction never asks beyond the
                   correction speed; the target is pulled back when it is)
  velocity:        accel_target = PID_VELXY(vel_target, vel) + accel_desired   (AC_PID_2D: error
                   and derivative filters FLTE/FLTD, FF on the target, |I| <= IMAX; the I term
                   does not grow towards an accel limit)
  acceleration:    limited to g*tan(min(PSC_ANGLE_MAX or ANGLE_MAX, the alt-hold lean limit)),
                   along-track sacrificed first (limit_accel_xy), then rotated through the
                   current yaw into lean angles: pitch = atan(-a_fwd/g), roll = atan(a_right*cos(pitch)/g)

Outputs: ``roll``, ``pitch`` (rad) for attitude.input_euler_angle_roll_pitch_*; ``yaw_target()``
gives the direction of travel for "face next waypoint" yaw. ``now_s`` must be advanced by the
caller (``update_xy_controller(now_s)``) so that ``is_active_xy`` can tell whether the
controller ran in the last 200 ms, as the Z controller does.
"""

from __future__ import annotations

import math

from quad_sitl.fc.control_math import inv_sqrt_controller, lowpass_alpha, sqrt_controller

GRAVITY_CMSS = 980.665
ACTIVE_TIMEOUT_S = 0.2          # POSCONTROL_ACTIVE_TIMEOUT_MS
RELAX_TC = 0.16                 # POSCONTROL_RELAX_TC
YAW_VEL_FRACTION = 0.05         # yaw follows the velocity above 5 % of the speed limit
_hypot = math.hypot


def _limit_length(x: float, y: float, lim: float):
    n = _hypot(x, y)
    if lim > 0.0 and n > lim:
        k = lim / n
        return x * k, y * k, True
    return x, y, False


def sqrt_controller_xy(ex: float, ey: float, p: float, accel_max: float, dt: float):
    """2D sqrt_controller: along the error vector, its length through the scalar controller."""
    n = _hypot(ex, ey)
    if n <= 0.0:
        return 0.0, 0.0
    k = sqrt_controller(n, p, accel_max, dt) / n
    return ex * k, ey * k


def limit_accel_xy(vx: float, vy: float, ax: float, ay: float, accel_max: float):
    """Limit |accel| to accel_max keeping the cross-track part first (AP_Math limit_accel_xy).
    Returns (ax, ay, limited)."""
    if accel_max <= 0.0 or ax * ax + ay * ay <= accel_max * accel_max:
        return ax, ay, False
    vn = _hypot(vx, vy)
    if vn <= 0.0:
        return _limit_length(ax, ay, accel_max)
    ux, uy = vx / vn, vy / vn
    along = ux * ax + uy * ay
    cx, cy = ax - ux * along, ay - uy * along
    cx, cy, cut = _limit_length(cx, cy, accel_max)
    if cut:
        along = 0.0
    else:
        amax_along = math.sqrt(max(accel_max * accel_max - cx * cx - cy * cy, 0.0))
        along = max(-amax_along, min(amax_along, along))
    return cx + ux * along, cy + uy * along, True


def shape_vel_accel_xy(vx_in: float, vy_in: float, ax_in: float, ay_in: float, vx: float, vy: float,
                       ax: float, ay: float, accel_max: float, jerk_max: float, dt: float,
                       limit_total: bool):
    """New desired accel moving (vx, vy) toward the input velocity within the accel and jerk
    limits (AP_Math shape_vel_accel_xy); the accel changes by at most jerk_max*dt."""
    if accel_max <= 0.0 or jerk_max <= 0.0:
        return ax, ay
    tx, ty = sqrt_controller_xy(vx_in - vx, vy_in - vy, jerk_max / accel_max, jerk_max, dt)
    tx, ty, _ = limit_accel_xy(vx_in, vy_in, tx, ty, accel_max)
    tx += ax_in
    ty += ay_in
    if limit_total:
        tx, ty, _ = limit_accel_xy(vx_in, vy_in, tx, ty, accel_max)
    dx, dy, _ = _limit_length(tx - ax, ty - ay, jerk_max * dt)
    return ax + dx, ay + dy


class Pid2D:
    """AC_PID_2D: error and derivative low-pass filtered, FF on the target, I limited in length."""

    def __init__(self):
        self.kp = self.ki = self.kd = self.kff = self.imax = 0.0
        self.filt_e_hz = self.filt_d_hz = 0.0
        self._ae = self._ad = 1.0
        self._dt = -1.0
        self.ix = self.iy = 0.0
        self.ex = self.ey = 0.0           # filtered error
        self._dx = self._dy = 0.0         # filtered derivative
        self._reset = True
        self.limited = False

    def load(self, params, prefix: str) -> None:
        g = params.get
        self.kp, self.ki, self.kd = float(g(prefix + "P")), float(g(prefix + "I")), float(g(prefix + "D"))
        self.kff, self.imax = float(g(prefix + "FF")), abs(float(g(prefix + "IMAX")))
        self.filt_e_hz, self.filt_d_hz = float(g(prefix + "FLTE")), float(g(prefix + "FLTD"))
        self._dt = -1.0

    def reset_filter(self) -> None:
        self._reset = True

    def set_integrator(self, ix: float, iy: float) -> None:
        self.ix, self.iy, _ = _limit_length(ix, iy, self.imax)

    def update_all(self, tx: float, ty: float, mx: float, my: float, dt: float,
                   lx: float = 0.0, ly: float = 0.0):
        if dt != self._dt:
            self._dt = dt
            self._ae, self._ad = lowpass_alpha(dt, self.filt_e_hz), lowpass_alpha(dt, self.filt_d_hz)
        if self._reset:
            self._reset = False
            self.ex, self.ey = tx - mx, ty - my
            self._dx = self._dy = 0.0
        else:
            lx_, ly_ = self.ex, self.ey
            self.ex += self._ae * (tx - mx - self.ex)
            self.ey += self._ae * (ty - my - self.ey)
            if dt > 0.0:
                self._dx += self._ad * ((self.ex - lx_) / dt - self._dx)
                self._dy += self._ad * ((self.ey - ly_) / dt - self._dy)
        # integrator: may not grow in length while pushing into the limit direction
        dix, diy = self.ex * self.ki * dt, self.ey * self.ki * dt
        n0 = _hypot(self.ix, self.iy)
        ix, iy = self.ix + dix, self.iy + diy
        self.limited = False
        if dix * lx + diy * ly > 0.0:
            ix, iy, self.limited = _limit_length(ix, iy, n0)
        self.ix, self.iy, _ = _limit_length(ix, iy, self.imax)
        return (self.ex * self.kp + self.ix + self._dx * self.kd + tx * self.kff,
                self.ey * self.kp + self.iy + self._dy * self.kd + ty * self.kff)


class PosControlXY:
    def __init__(self, params, dt: float):
        self.params = params
        self.dt = dt
        self.vel_pid = Pid2D()
        self.est = self.attitude = None
        self._version = None
        self.now_s = 0.0
        self._last_update_s = -1e9
        # kinematic path and controller targets (cm, cm/s, cm/s^2; x north, y east)
        self.pos_target = [0.0, 0.0]
        self.vel_desired = [0.0, 0.0]
        self.accel_desired = [0.0, 0.0]
        self.vel_target = [0.0, 0.0]
        self.accel_target = [0.0, 0.0]
        self.pos_error = [0.0, 0.0]
        self.limit = [0.0, 0.0]            # accel limit direction (zero when not limited)
        self.roll = self.pitch = 0.0       # lean-angle targets (rad)
        self.external_limit = False        # soften_for_landing_xy: no I growth this tick
        self.speed_max = 1000.0            # cm/s, path limits
        self.accel_max = 250.0
        self.jerk_max = 500.0
        self.corr_speed = 1000.0           # cm/s, position-correction limits
        self.corr_accel = 250.0
        self.error_max = 0.0
        self._refresh()

    def _refresh(self) -> None:
        p = self.params
        self._version = getattr(p, "version", None)
        self.kp_pos = float(p.get("PSC_POSXY_P"))
        self.vel_pid.load(p, "PSC_VELXY_")
        self.jerk_param = float(p.get("PSC_JERK_XY")) * 100.0
        self.psc_angle_max = math.radians(float(p.get("PSC_ANGLE_MAX")))
        self.jerk_max = self.jerk_param

    def bind(self, est, attitude) -> None:
        self.est, self.attitude = est, attitude

    def _check_params(self) -> None:
        if getattr(self.params, "version", None) != self._version:
            self._refresh()

    # --- limits ---------------------------------------------------------------------------------
    def set_max_speed_accel_xy(self, speed_cms: float, accel_cmss: float) -> None:
        """Path limits (cm/s, cm/s^2); the jerk is PSC_JERK_XY."""
        self._check_params()
        self.speed_max = abs(speed_cms)
        self.accel_max = abs(accel_cmss)
        self.jerk_max = self.jerk_param

    def set_correction_speed_accel_xy(self, speed_cms: float, accel_cmss: float,
                                      error_max_cm: float = 0.0) -> None:
        """Limits of the position correction (the sqrt controller on the position error);
        ``error_max_cm`` > 0 bounds the position error further (Loiter: 200 cm)."""
        self.corr_speed = abs(speed_cms)
        self.corr_accel = abs(accel_cmss)
        self.error_max = abs(error_max_cm)

    def lean_angle_max_rad(self) -> float:
        """PSC_ANGLE_MAX (0 = ANGLE_MAX)."""
        m = self.attitude.lean_angle_max_rad()
        return min(m, self.psc_angle_max) if self.psc_angle_max > 0.0 else m

    def accel_limit_cmss(self) -> float:
        a = min(self.attitude.get_althold_lean_angle_max_rad(), self.lean_angle_max_rad())
        return GRAVITY_CMSS * math.tan(a)

    # --- state ------------------------------------------------------------------------------------
    def curr_pos(self):
        return self.est.pn * 100.0, self.est.pe * 100.0

    def curr_vel(self):
        return self.est.vn * 100.0, self.est.ve * 100.0

    def is_active_xy(self) -> bool:
        return self.now_s - self._last_update_s <= ACTIVE_TIMEOUT_S

    def lean_angles_to_accel_xy(self, roll: float, pitch: float, yaw: float):
        """NE acceleration (cm/s^2) that the lean angles give at 1 g vertical thrust."""
        sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
        sy, cy = math.sin(yaw), math.cos(yaw)
        k = GRAVITY_CMSS / max(cr * cp, 0.1)
        return k * (-cy * sp * cr - sy * sr), k * (-sy * sp * cr + cy * sr)

    def init_xy_controller(self) -> None:
        """Targets to the current position and velocity; the accel target and the I term from
        the current lean-angle targets, so the attitude does not jump."""
        self._check_params()
        px, py = self.curr_pos()
        vx, vy = self.curr_vel()
        self.pos_target[:] = (px, py)
        self.vel_desired[:] = (vx, vy)
        self.vel_target[:] = (vx, vy)
        self.accel_desired[:] = (0.0, 0.0)
        r, p, _ = self.attitude.get_att_target_euler_rad()
        self.roll, self.pitch = r, p
        ax, ay = self.lean_angles_to_accel_xy(r, p, self.est.yaw)
        ax, ay, _ = _limit_length(ax, ay, self.accel_limit_cmss())
        self.accel_target[:] = (ax, ay)
        self.pos_error[:] = (0.0, 0.0)
        self.limit[:] = (0.0, 0.0)
        self.vel_pid.reset_filter()
        self.vel_pid.set_integrator(ax, ay)
        self._last_update_s = self.now_s

    def init_xy_controller_stopping_point(self) -> None:
        self.init_xy_controller()
        self.pos_target[:] = self.stopping_point_xy()
        self.vel_desired[:] = (0.0, 0.0)

    def relax_velocity_controller_xy(self) -> None:
        """Targets to the current position and velocity; a running controller's accel target
        (and so the lean) decays to zero with POSCONTROL_RELAX_TC."""
        active = self.is_active_xy()
        decay = 1.0 - self.dt / (self.dt + RELAX_TC)
        ax, ay = self.accel_target[0] * decay, self.accel_target[1] * decay
        self.init_xy_controller()
        if active:
            self.accel_target[:] = (ax, ay)
            self.vel_pid.set_integrator(ax, ay)
            self._accel_to_lean(ax, ay)

    def soften_for_landing_xy(self) -> None:
        """Maybe landed: the position target drifts to the vehicle, the I term stops growing."""
        px, py = self.curr_pos()
        k = self.dt / (self.dt + RELAX_TC)
        self.pos_target[0] += (px - self.pos_target[0]) * k
        self.pos_target[1] += (py - self.pos_target[1]) * k
        self.external_limit = True

    def stopping_point_xy(self):
        """Where the vehicle would stop from its current velocity (cm)."""
        px, py = self.curr_pos()
        vx, vy = self.curr_vel()
        v = _hypot(vx, vy)
        if v <= 0.0:
            return px, py
        d = inv_sqrt_controller(min(v, self.speed_max) if self.speed_max > 0.0 else v,
                                self.kp_pos, self.accel_max)
        if d <= 0.0:
            return px, py
        t = d / v
        return px + vx * t, py + vy * t

    # --- inputs from the modes --------------------------------------------------------------------
    def set_pos_vel_accel_xy(self, px: float, py: float, vx: float, vy: float, ax: float, ay: float) -> None:
        self.pos_target[:] = (px, py)
        self.vel_desired[:] = (vx, vy)
        self.accel_desired[:] = (ax, ay)

    def _advance_path(self) -> None:
        """update_pos_vel_accel_xy: targets move forward, but not further into an accel limit."""
        dt = self.dt
        lx, ly = self.limit
        vx, vy = self.vel_desired
        ax, ay = self.accel_desired
        dpx, dpy = vx * dt + 0.5 * ax * dt * dt, vy * dt + 0.5 * ay * dt * dt
        dvx, dvy = ax * dt, ay * dt
        if lx != 0.0 or ly != 0.0:
            n = _hypot(lx, ly)
            ux, uy = lx / n, ly / n
            ex, ey = self.pos_error
            if dpx * ux + dpy * uy > 0.0 and ex * ux + ey * uy > 0.0:
                d = dpx * ux + dpy * uy
                dpx, dpy = dpx - ux * d, dpy - uy * d
            if dvx * ux + dvy * uy > 0.0 and self.vel_pid.ex * ux + self.vel_pid.ey * uy > 0.0:
                d = dvx * ux + dvy * uy
                dvx, dvy = dvx - ux * d, dvy - uy * d
        self.pos_target[0] += dpx
        self.pos_target[1] += dpy
        self.vel_desired[0] = vx + dvx
        self.vel_desired[1] = vy + dvy

    def input_vel_accel_xy(self, vx: float, vy: float, ax: float = 0.0, ay: float = 0.0,
                           limit_output: bool = True) -> None:
        """Follow a velocity (cm/s) with a feed-forward accel, jerk limited."""
        self._advance_path()
        self.accel_desired[:] = shape_vel_accel_xy(vx, vy, ax, ay, self.vel_desired[0], self.vel_desired[1],
                                                   self.accel_desired[0], self.accel_desired[1],
                                                   self.accel_max, self.jerk_max, self.dt, limit_output)

    # --- the controller -------------------------------------------------------------------------------
    def update_xy_controller(self, now_s: float | None = None) -> None:
        """Position -> velocity -> acceleration -> lean angles (``roll``, ``pitch``)."""
        if now_s is not None:
            self.now_s = now_s
        self._check_params()
        if not self.is_active_xy():
            self.init_xy_controller()
        self._last_update_s = self.now_s
        dt, est = self.dt, self.est
        px, py = est.pn * 100.0, est.pe * 100.0
        # position: bounded error, target pulled back to it
        ex, ey = self.pos_target[0] - px, self.pos_target[1] - py
        emax = inv_sqrt_controller(self.corr_speed, self.kp_pos, self.corr_accel)
        if self.error_max > 0.0:
            emax = min(emax, self.error_max)
        ex, ey, cut = _limit_length(ex, ey, emax)
        if cut:
            self.pos_target[0], self.pos_target[1] = px + ex, py + ey
        self.pos_error[0], self.pos_error[1] = ex, ey
        cx, cy = sqrt_controller_xy(ex, ey, self.kp_pos, self.corr_accel, dt)
        tvx, tvy = cx + self.vel_desired[0], cy + self.vel_desired[1]
        self.vel_target[0], self.vel_target[1] = tvx, tvy
        # velocity
        lx, ly = self.limit
        if self.external_limit:      # any direction counts as limited: the I term may only shrink
            lx, ly = self.vel_pid.ex, self.vel_pid.ey
            self.external_limit = False
        ox, oy = self.vel_pid.update_all(tvx, tvy, est.vn * 100.0, est.ve * 100.0, dt, lx, ly)
        ax, ay = ox + self.accel_desired[0], oy + self.accel_desired[1]
        # acceleration: lean-angle limit, then lean angles through the current yaw
        lim_x, lim_y = ax, ay
        ax, ay, limited = limit_accel_xy(self.vel_desired[0], self.vel_desired[1], ax, ay,
                                         self.accel_limit_cmss())
        self.limit[:] = (lim_x, lim_y) if limited else (0.0, 0.0)
        self.accel_target[0], self.accel_target[1] = ax, ay
        self._accel_to_lean(ax, ay)

    def _accel_to_lean(self, ax: float, ay: float) -> None:
        """accel_to_lean_angles: NE accel (cm/s^2) -> roll, pitch through the current yaw."""
        yaw = self.est.yaw
        sy, cy = math.sin(yaw), math.cos(yaw)
        fwd, right = ax * cy + ay * sy, -ax * sy + ay * cy
        self.pitch = pitch = math.atan(-fwd / GRAVITY_CMSS)
        self.roll = math.atan(right * math.cos(pitch) / GRAVITY_CMSS)

    def yaw_target(self):
        """Heading of the desired velocity (rad) when faster than 5 % of the speed limit, else None."""
        vx, vy = self.vel_desired
        if _hypot(vx, vy) > self.speed_max * YAW_VEL_FRACTION and (vx or vy):
            return math.atan2(vy, vx)
        return None

    # --- telemetry (PSCN / PSCE, NAV_CONTROLLER_OUTPUT) ---------------------------------------------
    @property
    def pos_error_m(self) -> float:
        return _hypot(self.pos_error[0], self.pos_error[1]) * 0.01
