"""CIRCLE (ArduCopter/mode_circle.cpp with AC_Circle). Needs GPS.

On entry the centre is CIRCLE_RADIUS ahead of the stopping point (CIRCLE_OPTIONS bit 4: the
stopping point itself) and the vehicle starts on the circle, facing the centre. The angle
around the centre (from north, positive clockwise) runs at up to CIRCLE_RATE deg/s, limited so
the speed stays below WPNAV_SPEED and the centripetal acceleration below half WPNAV_ACCEL
(v = sqrt(0.5 a r)); it ramps up at max(WPNAV_ACCEL / r, 2 deg/s^2). The position controller
follows the point on the circle with the tangential velocity and the centripetal acceleration
as feed-forward. Yaw: towards the centre (bit 2: along the direction of travel); the yaw stick
overrides it while held. Throttle stick: climb rate as ALT_HOLD. With bit 1 (the default) the
pitch stick changes the radius (full stick: WPNAV_SPEED cm/s, forward shrinks it) and the roll
stick the rate (1 deg/s per second at full stick, within 0..90 in the current direction).
CIRCLE_RADIUS 0 turns on the spot at CIRCLE_RATE.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from quad_sitl.fc.control_math import wrap_pi
from quad_sitl.fc.modes.nav_base import NavMode
from quad_sitl.fc.motors import DesiredSpoolState

ANGULAR_ACCEL_MIN = math.radians(2.0)     # AC_CIRCLE_ANGULAR_ACCEL_MIN
OPT_MANUAL, OPT_FACE_TRAVEL, OPT_INIT_AT_CENTER = 1, 2, 4
RATE_MAX_DEG_S = 90.0


class Circle(NavMode):
    number = M.CIRCLE
    name = M.MODES[M.CIRCLE]
    allows_arming = False

    def __init__(self):
        super().__init__()
        self.center = (0.0, 0.0)      # NE cm, estimator origin
        self.radius_cm = 0.0
        self.rate_deg_s = 0.0
        self.angle = 0.0              # rad from north, clockwise: where the target is on the circle
        self.angle_total = 0.0        # rad travelled
        self.angular_vel = 0.0
        self.angular_vel_max = 0.0
        self.angular_accel = 0.0

    # --- AC_Circle ----------------------------------------------------------------------------
    def _limits(self, fc) -> None:
        wp = fc.wpnav
        fc.pos_xy.set_max_speed_accel_xy(wp.speed_xy_cms, wp.accel_xy)
        fc.pos_xy.set_correction_speed_accel_xy(wp.speed_xy_cms, wp.accel_xy)
        p = fc.params
        fc.pos_z.set_max_speed_accel_z(-self.pilot_speed_dn(fc), float(p.get("PILOT_SPEED_UP")),
                                       float(p.get("PILOT_ACCEL_Z")))

    def calc_velocities(self, fc, init_velocity: bool) -> None:
        rate = math.radians(self.rate_deg_s)
        wp = fc.wpnav
        if self.radius_cm <= 0.0:
            self.angular_vel_max = rate
            self.angular_accel = max(abs(rate), ANGULAR_ACCEL_MIN)
        else:
            v_max = min(wp.speed_xy_cms, math.sqrt(max(0.5 * wp.accel_xy * self.radius_cm, 0.0)))
            w_max = v_max / self.radius_cm
            self.angular_vel_max = min(max(rate, -w_max), w_max)
            self.angular_accel = max(wp.accel_xy / self.radius_cm, ANGULAR_ACCEL_MIN)
        if init_velocity:
            self.angular_vel = 0.0

    def init(self, fc, ignore_checks: bool) -> bool:
        p = fc.params
        self.options = int(p.get("CIRCLE_OPTIONS"))
        self.radius_cm = max(float(p.get("CIRCLE_RADIUS")), 0.0)
        self.rate_deg_s = float(p.get("CIRCLE_RATE"))
        self._params = (self.radius_cm, self.rate_deg_s)
        self._limits(fc)
        px, pz = fc.pos_xy, fc.pos_z
        px.init_xy_controller_stopping_point()
        if not pz.is_active_z():
            pz.init_z_controller()
        sx, sy = px.pos_target
        yaw = fc.est.yaw
        if self.options & OPT_INIT_AT_CENTER:
            self.center = (sx, sy)
            self.angle = wrap_pi(yaw - math.pi)
        else:
            self.center = (sx + self.radius_cm * math.cos(yaw), sy + self.radius_cm * math.sin(yaw))
            self.angle = wrap_pi(yaw - math.pi)   # on the circle, facing the centre
        self.angle_total = 0.0
        self.calc_velocities(fc, True)
        self.capture_yaw(fc)
        self.pilot_yaw = False
        return True

    def _check_param_change(self, fc) -> None:
        p = fc.params
        now = (max(float(p.get("CIRCLE_RADIUS")), 0.0), float(p.get("CIRCLE_RATE")))
        if now != self._params:
            self._params = now
            self.radius_cm, self.rate_deg_s = now
            self.calc_velocities(fc, False)

    def _pilot_changes(self, fc) -> None:
        rc, dt = fc.rc, fc.dt
        radius = max(self.radius_cm + rc.pitch * fc.wpnav.speed_xy_cms * dt, 0.0)
        if radius != self.radius_cm:
            self.radius_cm = radius
            self.calc_velocities(fc, False)
        if rc.roll:
            step = rc.roll * dt
            if self.rate_deg_s > 0.0:
                rate = min(max(self.rate_deg_s + step, 0.0), RATE_MAX_DEG_S)
            elif self.rate_deg_s < 0.0:
                rate = min(max(self.rate_deg_s + step, -RATE_MAX_DEG_S), 0.0)
            else:
                rate = step
            self.rate_deg_s = rate
            self.calc_velocities(fc, False)

    def update(self, fc) -> None:
        dt = fc.dt
        w, w_max, acc = self.angular_vel, self.angular_vel_max, self.angular_accel
        if w < w_max:
            w = min(w + acc * dt, w_max)
        elif w > w_max:
            w = max(w - acc * dt, w_max)
        self.angular_vel = w
        self.angle = wrap_pi(self.angle + w * dt)
        self.angle_total += w * dt
        cx, cy = self.center
        r, a = self.radius_cm, self.angle
        ca, sa = math.cos(a), math.sin(a)
        v = w * r
        fc.pos_xy.set_pos_vel_accel_xy(cx + r * ca, cy + r * sa, -v * sa, v * ca,
                                       -w * w * r * ca, -w * w * r * sa)
        fc.pos_xy.update_xy_controller(fc.time_s)

    def heading(self, fc) -> float:
        if self.radius_cm <= 0.0:
            return self.angle                              # panorama: turn with the angle
        if self.options & OPT_FACE_TRAVEL and self.angular_vel:
            return wrap_pi(self.angle + math.copysign(math.pi / 2, self.angular_vel))
        return wrap_pi(self.angle + math.pi)               # towards the centre

    # --- the mode -------------------------------------------------------------------------------
    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        rc, pz, p = fc.rc, fc.pos_z, fc.params
        self._limits(fc)
        self._check_param_change(fc)
        climb = 0.0
        if not rc.failsafe:
            if self.options & OPT_MANUAL:
                self._pilot_changes(fc)
            climb = min(max(rc.get_pilot_desired_climb_rate(), -self.pilot_speed_dn(fc)),
                        float(p.get("PILOT_SPEED_UP")))
        if self.is_disarmed_or_landed(fc):
            self.ground(fc)
            return
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        self.update(fc)
        pz.set_pos_target_z_from_climb_rate_cm(climb)
        px = fc.pos_xy
        yaw_rate = 0.0 if rc.failsafe else rc.get_pilot_desired_yaw_rate()
        if yaw_rate:
            self.pilot_yaw = True
        if self.pilot_yaw:
            fc.attitude.input_euler_angle_roll_pitch_euler_rate_yaw(px.roll, px.pitch, yaw_rate)
        else:
            fc.attitude.input_euler_angle_roll_pitch_yaw(px.roll, px.pitch, self.heading(fc), True)
        pz.update_z_controller()
