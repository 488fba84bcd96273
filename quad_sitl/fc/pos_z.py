"""Vertical position controller with the structure and units of ArduPilot's AC_PosControl (Z).

Units are ArduPilot's: cm, cm/s, cm/s^2, up positive, so the default PSC_* gains work:

  kinematic path:  pos_target, vel_desired, accel_desired shaped from the requested climb
                   rate with the accel limit (PILOT_ACCEL_Z) and jerk limit (PSC_JERK_Z)
                   (shape_vel_accel + update_pos_vel_accel of AP_Math/control.cpp)
  position:        vel_target   = sqrt_controller(pos_err, PSC_POSZ_P, accel_max) + vel_desired
  velocity:        accel_target = PID_VELZ(vel_target, climb) + accel_desired
  acceleration:    throttle     = PID_ACCZ(accel_target, accel_up) * 0.001 + MOT_THST_HOVER
                   -> attitude.set_throttle_out(throttle, apply_angle_boost=True, 2 Hz)

The accel PID output is in 1/1000 of throttle per cm/s^2 error (PSC_ACCZ_IMAX 800 = 0.8
throttle). The integrators stop growing when the motors report a throttle limit.

The per-tick arithmetic runs compiled (quad_sitl.fc.pos_z_kernel: ``input_vel_accel`` for the
path, ``update_z`` for the controller, ``climb_rate_step`` for both) on the float64 state ``_s``,
which also holds the path, the limits and the targets (the attributes below read and write it);
``vel_pid``/``accel_pid`` are Pid objects on its two PID blocks (gains, resets, integrator), and
``accel_pid.info`` is a view of its info block (PIDA).

``now_s`` must be advanced by the owner (FlightController sets it every tick) so that
``is_active_z`` can tell whether a mode ran the controller in the last 200 ms.
"""

from __future__ import annotations

from mavlink_defs.params import group
from quad_sitl.fc import pos_z_kernel as K
from quad_sitl.fc import telemetry as T
from quad_sitl.fc.pid import Pid
from quad_sitl.fc.pid_kernel import state_value

THROTTLE_CUTOFF_HZ = 2.0      # POSCONTROL_THROTTLE_CUTOFF_FREQ_HZ
RELAX_TC = 0.16               # POSCONTROL_RELAX_TC: throttle decay when relaxed (s)
ACTIVE_TIMEOUT_S = 0.2        # POSCONTROL_ACTIVE_TIMEOUT_MS
PARAM_GROUP = group("PSC_POSZ_", "PSC_VELZ_", "PSC_ACCZ_", "PSC_JERK_Z")   # what _refresh reads
class PosControlZ:
    # kinematic path and controller targets (cm, cm/s, cm/s^2, up positive), limits: kernel state
    pos_target = state_value(K.POS_TARGET)
    vel_desired = state_value(K.VEL_DESIRED)
    accel_desired = state_value(K.ACCEL_DESIRED)
    accel_target = state_value(K.ACCEL_TARGET)
    throttle_out = state_value(K.THROTTLE_OUT)
    speed_up = state_value(K.SPEED_UP)
    speed_down = state_value(K.SPEED_DOWN)      # negative (down)
    accel_max = state_value(K.ACCEL_MAX)
    jerk_max = state_value(K.JERK_MAX)

    def __init__(self, params, dt: float):
        self.params = params
        self.dt = dt
        self._s = s = K.new_state(K.SIZE)
        self.vel_pid = Pid(s, K.V, K.V_INFO)
        self.accel_pid = Pid(s, K.A, K.A_INFO)
        s[K.DT] = dt
        s[K.VEL_Z_RATIO] = 2.0
        self._jerk_key = None        # inputs of the last _update_jerk (modes set limits every tick)
        self.est = self.motors = self.attitude = None
        self.now_s = 0.0
        self._last_update_s = -1e9
        self.speed_up, self.speed_down, self.accel_max = 250.0, -250.0, 250.0
        self._refresh()
        params.subscribe_group(PARAM_GROUP, self._refresh)
        self.set_max_speed_accel_z(-float(params.get("PILOT_SPEED_UP")),
                                   float(params.get("PILOT_SPEED_UP")),
                                   float(params.get("PILOT_ACCEL_Z")))

    def _refresh(self) -> None:
        p = self.params
        self.kp_pos = float(p.get("PSC_POSZ_P"))
        self.vel_pid.load(p, "PSC_VELZ_")
        self.accel_pid.load(p, "PSC_ACCZ_")
        self._s[K.KP_POS] = self.kp_pos
        self.jerk_z = float(p.get("PSC_JERK_Z")) * 100.0
        self._update_jerk()

    def bind(self, est, motors, attitude) -> None:
        """Give the controller its estimator, motors and attitude controller."""
        self.est, self.motors, self.attitude = est, motors, attitude

    # --- limits -------------------------------------------------------------------------------
    def set_max_speed_accel_z(self, speed_down: float, speed_up: float, accel: float) -> None:
        """cm/s (down negative), cm/s^2: limits of the kinematic path."""
        self.speed_down = -abs(float(speed_down)) if speed_down != 0.0 else -abs(float(speed_up))
        self.speed_up = abs(float(speed_up))
        self.accel_max = a = abs(float(accel)) if accel != 0.0 else 250.0
        ap = self.accel_pid
        if (self.jerk_z, a, ap.filt_t_hz, ap.filt_e_hz) != self._jerk_key:    # modes call this every tick
            self._update_jerk()

    def _update_jerk(self) -> None:
        # as AC_PosControl: the jerk must not be limited by the accel PID's filters
        key = (self.jerk_z, self.accel_max, self.accel_pid.filt_t_hz, self.accel_pid.filt_e_hz)
        if key == self._jerk_key:
            return
        self._jerk_key = key
        j = self.jerk_z
        a = min(980.665, self.accel_max)
        for f in (self.accel_pid.filt_t_hz, self.accel_pid.filt_e_hz):
            if f > 0.0:
                j = min(j, a * 6.283185307179586 * f / 5.0)
        self.jerk_max = j

    # --- inputs from the modes -------------------------------------------------------------------
    def input_vel_accel_z(self, vel: float, accel: float = 0.0, limit_output: bool = True) -> None:
        """Move the path forward, then shape its acceleration toward ``vel`` cm/s
        (pos_z_kernel.input_vel_accel: AC_PosControl input_vel_accel_U_cm)."""
        K.input_vel_accel(self._s, float(vel), float(accel), bool(limit_output))

    def set_pos_target_z_from_climb_rate_cm(self, climb_cms: float) -> None:
        """Follow a climb rate (cm/s) smoothly (AC_PosControl set_pos_target_U_from_climb_rate_cm)."""
        self.input_vel_accel_z(climb_cms, 0.0, True)

    # --- state resets --------------------------------------------------------------------------
    def _z_accel_meas(self) -> float:
        return -self.est.accel_ef_z * 100.0  # NED, gravity removed -> cm/s^2 up

    def measured_accel_z_cmss(self) -> float:
        return self._z_accel_meas()

    def init_z_controller(self) -> None:
        """Targets to the current altitude/climb/accel; accel I set to give the current throttle."""
        est, st = self.est, self._s
        self.pos_target = est.alt_m * 100.0
        st[K.POS_ERROR] = 0.0
        v = est.climb_m_s * 100.0
        self.vel_desired = v
        st[K.VEL_TARGET] = v
        self.vel_pid.reset_filter()
        self.vel_pid.set_integrator(0.0)
        a_meas = self._z_accel_meas()
        a = min(max(a_meas, -self.accel_max), self.accel_max)
        self.accel_desired = self.accel_target = a
        self.accel_pid.reset_filter()
        hover = self.motors.get_throttle_hover()
        self._ensure_imax(hover)
        self.accel_pid.set_integrator((self.attitude.get_throttle_in() - hover) * 1000.0
                                      - self.accel_pid.kp * (a - a_meas))
        self._last_update_s = self.now_s

    def relax_z_controller(self, throttle_setting: float) -> None:
        """Hold the controller at the current state and let the throttle decay to the setting."""
        self.init_z_controller()
        hover = self.motors.get_throttle_hover()
        self.accel_pid.relax_integrator((throttle_setting - hover) * 1000.0, self.dt, RELAX_TC)

    def is_active_z(self) -> bool:
        return self.now_s - self._last_update_s <= ACTIVE_TIMEOUT_S

    def _ensure_imax(self, hover: float) -> None:
        # the accel I term must always be able to cancel the hover throttle
        if hover * 1000.0 > self.accel_pid.imax:
            self.accel_pid.imax = hover * 1000.0

    # --- the controller ----------------------------------------------------------------------------
    def update_z_controller(self, est=None, motors=None, attitude=None) -> float:
        """Run position -> velocity -> acceleration -> throttle; returns the throttle sent."""
        if est is not None:
            self.bind(est, motors, attitude)
        if not self.now_s - self._last_update_s <= ACTIVE_TIMEOUT_S:      # is_active_z()
            self.init_z_controller()
        self._last_update_s = self.now_s
        est, motors = self.est, self.motors
        thr = K.update_z(self._s, est.alt_m, est.climb_m_s, est.accel_ef_z, motors.get_throttle_hover(),
                         motors.limit_throttle_lower, motors.limit_throttle_upper)
        self._throttle_to_attitude(thr)
        return thr

    def climb_rate_step(self, climb_cms: float, ignore_descent_limit: bool = False) -> float:
        """``set_pos_target_z_from_climb_rate_cm`` then ``update_z_controller``, in one compiled
        call (a mode flying a climb rate; the path step does not read the controller's
        inputs, so it may follow the mode's attitude request). ``ignore_descent_limit``
        (landing): the path keeps descending at the lower throttle limit so that the throttle
        can reach zero and the land detector trigger. Returns the throttle sent."""
        if not self.now_s - self._last_update_s <= ACTIVE_TIMEOUT_S:      # is_active_z()
            # rare: the controller is re-initialised after the path step, as the two calls do
            K.climb_path(self._s, float(climb_cms), bool(ignore_descent_limit))
            return self.update_z_controller()
        self._last_update_s = self.now_s
        est, motors = self.est, self.motors
        thr = K.climb_rate_step(self._s, float(climb_cms), bool(ignore_descent_limit), est.alt_m, est.climb_m_s,
                                est.accel_ef_z, motors.get_throttle_hover(), motors.limit_throttle_lower,
                                motors.limit_throttle_upper)
        self._throttle_to_attitude(thr)
        return thr

    def _throttle_to_attitude(self, thr: float) -> None:
        self.attitude.set_throttle_out(thr, True, THROTTLE_CUTOFF_HZ)

    # state the kernel keeps, for the occasional reader
    pos_error = property(lambda self: float(self._s[K.POS_ERROR]))
    vel_target = property(lambda self: float(self._s[K.VEL_TARGET]))
    limit_z = property(lambda self: float(self._s[K.LIMIT_Z]))   # +1 throttle at upper limit, -1 lower

    @property
    def vel_z_control_ratio(self) -> float:
        r = float(self._s[K.VEL_Z_RATIO])               # min(max(r, 0), 1), read every tick
        r = 0.0 if 0.0 > r else r
        return 1.0 if 1.0 < r else r

    # --- telemetry (CTUN / PIDA) ------------------------------------------------------------------
    def fill_telemetry(self, values) -> None:
        """RATE.ADes (m/s/s) into the telemetry array (fc/telemetry.py); CTUN reads the rest."""
        values[T.ACC_Z_DES] = self.accel_target * 0.01

    @property
    def des_alt_m(self) -> float:
        return self.pos_target * 0.01

    @property
    def des_climb_m_s(self) -> float:
        return self.vel_desired * 0.01

    @property
    def accel_target_m_s2(self) -> float:
        return self.accel_target * 0.01

    @property
    def max_speed_up_cms(self) -> float:
        return self.speed_up

    @property
    def max_accel_z_cmss(self) -> float:
        return self.accel_max
