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

The per-tick arithmetic runs compiled (quad_sitl.fc.pos_xy_kernel): the controller state, the
velocity PID's state, the limits, the kinematic path and the lean-angle outputs live in the
float64 array ``_s``. ``pos_target``, ``vel_desired``, ``accel_desired`` (north, east tuples: set
them whole, or through ``set_pos_vel_accel_xy``), ``roll``, ``pitch``, ``vel_target``,
``accel_target``, ``pos_error`` and ``limit`` read it.
"""

from __future__ import annotations

import math

from mavlink_defs.params import group
from quad_sitl.fc import pos_xy_kernel as K
from quad_sitl.fc.control_math import inv_sqrt_controller
from quad_sitl.fc.pid_kernel import state_value
from quad_sitl.fc.pos_xy_kernel import limit_length

ACTIVE_TIMEOUT_S = 0.2          # POSCONTROL_ACTIVE_TIMEOUT_MS
RELAX_TC = 0.16                 # POSCONTROL_RELAX_TC
YAW_VEL_FRACTION = 0.05         # yaw follows the velocity above 5 % of the speed limit
_hypot = math.hypot
PARAM_GROUP = group("PSC_POSXY_P", "PSC_VELXY_", "PSC_JERK_XY", "PSC_ANGLE_MAX")    # what _refresh reads


def _pair(s, i: int) -> list:
    return [float(s[i]), float(s[i + 1])]


def _path_pair(i: int):
    """A (north, east) pair of the kernel state as a tuple attribute, set whole."""
    def put(self, v):
        self._s[i], self._s[i + 1] = v
    return property(lambda self: (float(self._s[i]), float(self._s[i + 1])), put)


class Pid2D:
    """AC_PID_2D's gains, and its state in the block K.P of the controller's array ``s``
    (filtered error ``ex``/``ey``, I term ``ix``/``iy``); pos_xy_kernel runs it."""

    def __init__(self, s):
        self._s = s
        self.kp = self.ki = self.kd = self.kff = self.imax = 0.0
        self.filt_e_hz = self.filt_d_hz = 0.0
        s[K.RESET] = 1.0
        s[K.PID_DT] = -1.0

    def load(self, params, prefix: str) -> None:
        g, s = params.get, self._s
        self.kp, self.ki, self.kd = float(g(prefix + "P")), float(g(prefix + "I")), float(g(prefix + "D"))
        self.kff, self.imax = float(g(prefix + "FF")), abs(float(g(prefix + "IMAX")))
        self.filt_e_hz, self.filt_d_hz = float(g(prefix + "FLTE")), float(g(prefix + "FLTD"))
        s[K.KP], s[K.KI], s[K.KD], s[K.KFF], s[K.IMAX] = self.kp, self.ki, self.kd, self.kff, self.imax
        s[K.FLT_E], s[K.FLT_D] = self.filt_e_hz, self.filt_d_hz
        s[K.PID_DT] = -1.0                 # the filter alphas are recomputed at the next update

    def reset_filter(self) -> None:
        self._s[K.RESET] = 1.0

    def set_integrator(self, ix: float, iy: float) -> None:
        self._s[K.IX], self._s[K.IY], _ = limit_length(ix, iy, self.imax)

    ex = property(lambda self: float(self._s[K.EX]))
    ey = property(lambda self: float(self._s[K.EY]))
    ix = property(lambda self: float(self._s[K.IX]))
    iy = property(lambda self: float(self._s[K.IY]))


class PosControlXY:
    def __init__(self, params, dt: float):
        self.params = params
        self.dt = dt
        self._s = K.new_state(K.SIZE)
        self._s[K.DT] = dt
        self.vel_pid = Pid2D(self._s)
        self.est = self.attitude = None
        self.now_s = 0.0
        self._last_update_s = -1e9
        self.external_limit = False        # soften_for_landing_xy: no I growth this tick
        self.speed_max = 1000.0            # cm/s, path limits
        self.accel_max = 250.0
        self.jerk_max = 500.0
        self.corr_speed = 1000.0           # cm/s, position-correction limits
        self.corr_accel = 250.0
        self.error_max = 0.0
        self._refresh()
        params.subscribe_group(PARAM_GROUP, self._refresh)

    # kinematic path (cm, cm/s, cm/s^2; x north, y east) and lean-angle targets (rad)
    pos_target = _path_pair(K.POS_TARGET)
    vel_desired = _path_pair(K.VEL_DESIRED)
    accel_desired = _path_pair(K.ACCEL_DESIRED)
    roll = state_value(K.ROLL)
    pitch = state_value(K.PITCH)
    accel_max = state_value(K.ACCEL_MAX)
    jerk_max = state_value(K.JERK_MAX)
    corr_speed = state_value(K.CORR_SPEED)
    corr_accel = state_value(K.CORR_ACCEL)
    error_max = state_value(K.ERROR_MAX)
    # controller targets the kernel keeps, for the occasional reader
    vel_target = property(lambda self: _pair(self._s, K.VEL_TARGET))
    accel_target = property(lambda self: _pair(self._s, K.ACCEL_TARGET))
    pos_error = property(lambda self: _pair(self._s, K.POS_ERROR))
    limit = property(lambda self: _pair(self._s, K.LIMIT))    # accel limit direction (0 when not limited)

    def _refresh(self) -> None:
        p, s = self.params, self._s
        self.kp_pos = s[K.KP_POS] = float(p.get("PSC_POSXY_P"))
        self.vel_pid.load(p, "PSC_VELXY_")
        self.jerk_param = float(p.get("PSC_JERK_XY")) * 100.0
        self.psc_angle_max = s[K.PSC_ANGLE_MAX] = math.radians(float(p.get("PSC_ANGLE_MAX")))
        self.jerk_max = self.jerk_param

    @property
    def kernel_state(self):
        """The kernel state (pos_xy_kernel's layout), for a planner kernel that writes the
        path into it (loiter_kernel)."""
        return self._s

    def bind(self, est, attitude) -> None:
        self.est, self.attitude = est, attitude

    # --- limits ---------------------------------------------------------------------------------
    def set_max_speed_accel_xy(self, speed_cms: float, accel_cmss: float) -> None:
        """Path limits (cm/s, cm/s^2); the jerk is PSC_JERK_XY."""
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
        m = self.attitude.angle_max_rad                  # attitude.lean_angle_max_rad()
        return min(m, self.psc_angle_max) if self.psc_angle_max > 0.0 else m

    def accel_limit_cmss(self) -> float:
        att = self.attitude
        return K.accel_limit_cmss(self._s, att.get_althold_lean_angle_max_rad(), att.angle_max_rad)

    # --- state ------------------------------------------------------------------------------------
    def curr_pos(self):
        return self.est.pn * 100.0, self.est.pe * 100.0

    def curr_vel(self):
        return self.est.vn * 100.0, self.est.ve * 100.0

    def is_active_xy(self) -> bool:
        return self.now_s - self._last_update_s <= ACTIVE_TIMEOUT_S

    # (roll, pitch, yaw) -> NE acceleration (cm/s^2) that the lean angles give at 1 g vertical thrust
    lean_angles_to_accel_xy = staticmethod(K.lean_angles_to_accel_xy)

    def init_xy_controller(self) -> None:
        """Targets to the current position and velocity; the accel target and the I term from
        the current lean-angle targets, so the attitude does not jump."""
        s = self._s
        px, py = self.curr_pos()
        vx, vy = self.curr_vel()
        self.pos_target = (px, py)
        self.vel_desired = (vx, vy)
        s[K.VEL_TARGET], s[K.VEL_TARGET + 1] = vx, vy
        self.accel_desired = (0.0, 0.0)
        r, p, _ = self.attitude.get_att_target_euler_rad()
        self.roll, self.pitch = r, p
        ax, ay = self.lean_angles_to_accel_xy(r, p, self.est.yaw)
        ax, ay, _ = limit_length(ax, ay, self.accel_limit_cmss())
        s[K.ACCEL_TARGET], s[K.ACCEL_TARGET + 1] = ax, ay
        s[K.POS_ERROR] = s[K.POS_ERROR + 1] = s[K.LIMIT] = s[K.LIMIT + 1] = 0.0
        self.vel_pid.reset_filter()
        self.vel_pid.set_integrator(ax, ay)
        self._last_update_s = self.now_s

    def init_xy_controller_stopping_point(self) -> None:
        self.init_xy_controller()
        self.pos_target = self.stopping_point_xy()
        self.vel_desired = (0.0, 0.0)

    def relax_velocity_controller_xy(self) -> None:
        """Targets to the current position and velocity; a running controller's accel target
        (and so the lean) decays to zero with POSCONTROL_RELAX_TC."""
        active = self.is_active_xy()
        decay = 1.0 - self.dt / (self.dt + RELAX_TC)
        ax, ay = self.accel_target
        ax, ay = ax * decay, ay * decay
        self.init_xy_controller()
        if active:
            s = self._s
            s[K.ACCEL_TARGET], s[K.ACCEL_TARGET + 1] = ax, ay
            self.vel_pid.set_integrator(ax, ay)
            self.roll, self.pitch = K.accel_to_lean(ax, ay, self.est.yaw)

    def soften_for_landing_xy(self) -> None:
        """Maybe landed: the position target drifts to the vehicle, the I term stops growing."""
        px, py = self.curr_pos()
        k = self.dt / (self.dt + RELAX_TC)
        s = self._s
        s[K.POS_TARGET] += (px - s[K.POS_TARGET]) * k
        s[K.POS_TARGET + 1] += (py - s[K.POS_TARGET + 1]) * k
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
        s = self._s
        s[K.POS_TARGET], s[K.POS_TARGET + 1], s[K.VEL_DESIRED], s[K.VEL_DESIRED + 1] = px, py, vx, vy
        s[K.ACCEL_DESIRED], s[K.ACCEL_DESIRED + 1] = ax, ay

    def input_vel_accel_xy(self, vx: float, vy: float, ax: float = 0.0, ay: float = 0.0,
                           limit_output: bool = True) -> None:
        """Follow a velocity (cm/s) with a feed-forward accel, jerk limited: the path moves
        forward (update_pos_vel_accel_xy), then its accel is shaped toward the velocity."""
        K.input_vel_accel_xy(self._s, vx, vy, ax, ay, limit_output)

    def vel_step(self, vx: float, vy: float, ax: float, ay: float, limit_output: bool, now_s: float) -> None:
        """``input_vel_accel_xy`` then ``update_xy_controller(now_s)``, in one compiled call."""
        self.now_s = now_s
        if not now_s - self._last_update_s <= ACTIVE_TIMEOUT_S:      # is_active_xy(): rare, two calls
            self.input_vel_accel_xy(vx, vy, ax, ay, limit_output)
            self.update_xy_controller()
            return
        self._last_update_s = now_s
        est, att = self.est, self.attitude
        K.vel_step(self._s, vx, vy, ax, ay, limit_output, est.pn, est.pe, est.vn, est.ve, est.yaw,
                   att.get_althold_lean_angle_max_rad(), att.angle_max_rad, self._take_external_limit())

    def _take_external_limit(self) -> bool:
        """soften_for_landing_xy's flag, for this tick's controller run only."""
        external_limit = self.external_limit
        if external_limit:
            self.external_limit = False
        return external_limit

    # --- the controller -------------------------------------------------------------------------------
    def update_xy_controller(self, now_s: float | None = None) -> None:
        """Position -> velocity -> acceleration -> lean angles (``roll``, ``pitch``)."""
        if now_s is not None:
            self.now_s = now_s
        if not self.now_s - self._last_update_s <= ACTIVE_TIMEOUT_S:      # is_active_xy()
            self.init_xy_controller()
        self._last_update_s = self.now_s
        est, att = self.est, self.attitude
        K.update_xy(self._s, est.pn, est.pe, est.vn, est.ve, est.yaw, att.get_althold_lean_angle_max_rad(),
                    att.angle_max_rad, self._take_external_limit())

    def yaw_target(self):
        """Heading of the desired velocity (rad) when faster than 5 % of the speed limit, else None."""
        vx, vy = self.vel_desired
        if _hypot(vx, vy) > self.speed_max * YAW_VEL_FRACTION and (vx or vy):
            return math.atan2(vy, vx)
        return None

    # --- telemetry (PSCN / PSCE, NAV_CONTROLLER_OUTPUT) ---------------------------------------------
    @property
    def pos_error_m(self) -> float:
        return _hypot(self._s[K.POS_ERROR], self._s[K.POS_ERROR + 1]) * 0.01
