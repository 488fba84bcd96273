"""Motor mixer and output stage: ArduPilot AP_MotorsMatrix + AP_MotorsMulticopter behaviour.

Per 400 Hz tick the flight controller calls ``set_roll/set_pitch/set_yaw`` (-1..1, from the
rate controllers), ``set_throttle`` and ``set_throttle_avg_max`` (0..1, from the attitude
controller), then ``output(batt_voltage_v, dt)`` which runs, as AP_MotorsMulticopter::output:
throttle filter -> battery compensation (lift_max) -> spool logic -> mixer
(``output_armed_stabilizing``, sets the ``limit_*`` flags for the I-term anti-windup) ->
thrust linearisation -> PWM list (motor order 1..4).

Quad X (AP_MotorsMatrix setup_quad_matrix, MOTOR_FRAME_TYPE_X): MOT_1 +45 deg (front right,
CCW), MOT_2 -135 (rear left, CCW), MOT_3 -45 (front left, CW), MOT_4 +135 (rear right, CW);
roll factor cos(angle+90), pitch factor cos(angle), yaw +1 CCW / -1 CW, then normalised to
+-0.5; test order 1, 3, 4, 2.
"""

from __future__ import annotations

import math

from quad_sitl.fc.control_math import lowpass_alpha
from quad_sitl.fc.mixer_quad import check_for_failed_motor_quad, output_armed_stabilizing_quad
from quad_sitl.fc.pid import _param
from quad_sitl.fc.thrust_linear import ThrustLinearization

THST_HOVER_MIN = 0.125          # AP_MOTORS_THST_HOVER_MIN
THST_HOVER_MAX = 0.6875         # AP_MOTORS_THST_HOVER_MAX
THST_HOVER_TC = 10.0            # AP_MOTORS_THST_HOVER_TC (s)
HOVER_LEARN_DISABLED, HOVER_LEARN_ONLY, HOVER_LEARN_AND_SAVE = 0, 1, 2

# (angle deg, yaw factor, test order) per motor, in motor order 1..4
FRAMES = {
    "quad_x": ((45.0, 1.0, 1), (-135.0, 1.0, 3), (-45.0, -1.0, 4), (135.0, -1.0, 2)),
    "quad_plus": ((90.0, 1.0, 2), (-90.0, 1.0, 4), (0.0, -1.0, 1), (180.0, -1.0, 3)),
}

DEFAULTS = {
    "MOT_SPIN_ARM": 0.10, "MOT_SPIN_MIN": 0.15, "MOT_SPIN_MAX": 0.95, "MOT_THST_EXPO": 0.65,
    "MOT_THST_HOVER": 0.35, "MOT_HOVER_LEARN": 2, "MOT_BAT_VOLT_MAX": 0.0, "MOT_BAT_VOLT_MIN": 0.0,
    "MOT_PWM_MIN": 1000, "MOT_PWM_MAX": 2000, "MOT_YAW_HEADROOM": 200, "MOT_SPOOL_TIME": 0.5, "MOT_SPOOL_TIM_DN": 0.0,
    "MOT_SAFE_TIME": 1.0, "MOT_SAFE_DISARM": 0, "MOT_SLEW_UP_TIME": 0.0, "MOT_SLEW_DN_TIME": 0.0,
}


class SpoolState:
    SHUT_DOWN, GROUND_IDLE, SPOOLING_UP, THROTTLE_UNLIMITED, SPOOLING_DOWN = 0, 1, 2, 3, 4
    NAMES = ("SHUT_DOWN", "GROUND_IDLE", "SPOOLING_UP", "THROTTLE_UNLIMITED", "SPOOLING_DOWN")


class DesiredSpoolState:
    SHUT_DOWN, GROUND_IDLE, THROTTLE_UNLIMITED = 0, 1, 2
    NAMES = ("SHUT_DOWN", "GROUND_IDLE", "THROTTLE_UNLIMITED")


_SD, _GI, _SU, _TU, _SDN = 0, 1, 2, 3, 4      # SpoolState
_WANT_SD, _WANT_GI, _WANT_TU = 0, 1, 2        # DesiredSpoolState


class MotorsMatrix:
    # CPython 3.11 keeps more than 30 instance attributes in a plain dict (slower loads and
    # stores); the attributes set in __init__ are slots. __dict__ stays for anything else.
    __slots__ = ("params", "frame", "dt", "roll_factor", "pitch_factor", "yaw_factor", "test_order",
                 "num_motors", "thr_lin", "_roll_in", "_pitch_in", "_yaw_in", "_throttle_in",
                 "_throttle_avg_max", "_throttle_filter", "_throttle_filter_hz", "_throttle_filter_key",
                 "_throttle_filter_alpha", "_fail_filt_dt", "_fail_filt_alpha", "_throttle_out", "_armed",
                 "interlock", "_spool_desired", "_spool_state", "_spin_up_ratio", "_throttle_thrust_max",
                 "_disarm_safe_timer", "thrust_rpyt_out", "actuator", "_thrust_filt", "thrust_boost",
                 "thrust_balanced", "th_limit", "limit_roll_pitch", "limit_yaw", "limit_throttle_lower",
                 "limit_throttle_upper", "pwm", "_pver", "_hover_param", "_throttle_hover", "spin_arm",
                 "pwm_min", "pwm_max", "yaw_headroom", "spool_time", "spool_down_time", "safe_time",
                 "safe_disarm", "slew_up_time", "slew_dn_time", "hover_learn", "__dict__")

    def __init__(self, params, frame: str = "quad_x", loop_rate_hz: float = 400.0):
        self.params = params
        self.frame = frame
        self.dt = 1.0 / loop_rate_hz
        geo = FRAMES[frame]
        rf = [math.cos(math.radians(a + 90.0)) for a, _, _ in geo]
        pf = [math.cos(math.radians(a)) for a, _, _ in geo]
        yf = [y for _, y, _ in geo]
        norm = lambda f: [0.5 * v / max(abs(x) for x in f) for v in f]   # noqa: E731
        self.roll_factor, self.pitch_factor, self.yaw_factor = norm(rf), norm(pf), norm(yf)
        self.test_order = [o for _, _, o in geo]
        self.num_motors = len(geo)
        self.thr_lin = ThrustLinearization()
        # inputs
        self._roll_in = self._pitch_in = self._yaw_in = 0.0
        self._throttle_in = 0.0
        self._throttle_avg_max = 0.0
        self._throttle_filter = 0.0
        self._throttle_filter_hz = 0.0
        self._throttle_filter_key = None        # (dt, cut-off) of the cached filter coefficient
        self._throttle_filter_alpha = 1.0
        self._fail_filt_dt = None               # dt of the cached failed-motor filter coefficient
        self._fail_filt_alpha = 0.0
        self._throttle_out = 0.0
        # state
        self._armed = False
        self.interlock = True
        self._spool_desired = _WANT_SD
        self._spool_state = _SD
        self._spin_up_ratio = 0.0
        self._throttle_thrust_max = 0.0
        self._disarm_safe_timer = 0.0
        self.thrust_rpyt_out = [0.0] * self.num_motors
        self.actuator = [0.0] * self.num_motors
        self._thrust_filt = [0.0] * self.num_motors
        self.thrust_boost = False
        self.thrust_balanced = True
        self.th_limit = 1.0
        self.limit_roll_pitch = self.limit_yaw = True
        self.limit_throttle_lower = self.limit_throttle_upper = True
        self.pwm = [1000.0] * self.num_motors
        self._pver = None
        self._hover_param = None
        self._throttle_hover = DEFAULTS["MOT_THST_HOVER"]
        self._refresh()

    # --- parameters --------------------------------------------------------------------------
    def _p(self, name):
        v = _param(self.params, name)
        return float(DEFAULTS[name] if v is None else v)

    def _refresh(self):
        self._pver = getattr(self.params, "version", None)
        p = self._p
        self.thr_lin.configure(p("MOT_THST_EXPO"), p("MOT_SPIN_MIN"), p("MOT_SPIN_MAX"),
                               p("MOT_BAT_VOLT_MAX"), p("MOT_BAT_VOLT_MIN"))
        self.spin_arm = p("MOT_SPIN_ARM")
        self.pwm_min, self.pwm_max = p("MOT_PWM_MIN"), p("MOT_PWM_MAX")
        self.yaw_headroom = p("MOT_YAW_HEADROOM") * 0.001
        self.spool_time = max(p("MOT_SPOOL_TIME"), 0.05)
        dn = p("MOT_SPOOL_TIM_DN")
        self.spool_down_time = max(dn, 0.05) if dn > 0.0 else self.spool_time
        self.safe_time = p("MOT_SAFE_TIME")
        self.safe_disarm = bool(p("MOT_SAFE_DISARM"))
        self.slew_up_time = min(max(p("MOT_SLEW_UP_TIME"), 0.0), 0.5)
        self.slew_dn_time = min(max(p("MOT_SLEW_DN_TIME"), 0.0), 0.5)
        self.hover_learn = int(p("MOT_HOVER_LEARN"))
        hover = p("MOT_THST_HOVER")
        if hover != self._hover_param:          # a GCS/param-file change overrides the learnt value
            self._hover_param = hover
            self._throttle_hover = hover

    # --- inputs ----------------------------------------------------------------------------------
    def set_roll(self, v: float) -> None:
        self._roll_in = v

    def set_pitch(self, v: float) -> None:
        self._pitch_in = v

    def set_yaw(self, v: float) -> None:
        self._yaw_in = v

    def set_throttle(self, v: float) -> None:
        self._throttle_in = v

    def set_throttle_avg_max(self, v: float) -> None:
        self._throttle_avg_max = 0.0 if v < 0.0 else 1.0 if v > 1.0 else v

    def set_throttle_filter_cutoff(self, hz: float) -> None:
        self._throttle_filter_hz = hz

    def get_rpy(self):
        return self._roll_in, self._pitch_in, self._yaw_in

    @property
    def armed(self) -> bool:
        return self._armed

    @armed.setter
    def armed(self, value: bool) -> None:
        self._armed = bool(value)

    def set_desired_spool_state(self, state) -> None:
        if isinstance(state, str):
            state = DesiredSpoolState.NAMES.index(state.upper())
        if self._armed or state == _WANT_SD:
            self._spool_desired = int(state)

    spool_state = property(lambda self: self._spool_state)
    desired_spool_state = property(lambda self: self._spool_desired)
    spool_state_name = property(lambda self: SpoolState.NAMES[self._spool_state])

    # --- outputs for the controllers and the logger -------------------------------------------
    def get_throttle(self) -> float:
        """Filtered throttle input (0..1)."""
        return self._throttle_filter

    def get_throttle_in(self) -> float:
        return self._throttle_in

    def get_throttle_out(self) -> float:
        """Average throttle the mixer actually used (harmonic-notch throttle)."""
        return self._throttle_out

    def get_throttle_hover(self) -> float:
        h = self._throttle_hover
        return THST_HOVER_MIN if h < THST_HOVER_MIN else THST_HOVER_MAX if h > THST_HOVER_MAX else h

    def get_throttle_thrust_max(self) -> float:
        return self._throttle_thrust_max

    def get_lift_max(self) -> float:
        return self.thr_lin.lift_max

    # MOTB: LiftMax, BatVolt (filtered battery voltage / MOT_BAT_VOLT_MAX, 1 with compensation off),
    # ThLimit (``th_limit``), ThrAvMax, ThrOut (``throttle_out``), FailFlags
    lift_max = property(lambda self: self.thr_lin.lift_max)
    bat_volt_filt = property(lambda self: self.thr_lin.batt_voltage_filt)
    throttle_avg_max = property(lambda self: self._throttle_avg_max)
    throttle_out = property(lambda self: self._throttle_out)

    @property
    def fail_flags(self) -> int:
        """MOTB.FailFlags: bit 0 thrust boost, bit 1 thrust balanced."""
        return int(self.thrust_boost) | (int(self.thrust_balanced) << 1)

    # --- hover throttle learning --------------------------------------------------------------------
    def update_throttle_hover(self, dt: float) -> None:
        """Slowly learn MOT_THST_HOVER from the throttle in level, steady flight (the FC decides when)."""
        if self.hover_learn != HOVER_LEARN_DISABLED:
            h = self._throttle_hover + (dt / (dt + THST_HOVER_TC)) * (self._throttle_filter - self._throttle_hover)
            self._throttle_hover = THST_HOVER_MIN if h < THST_HOVER_MIN else THST_HOVER_MAX if h > THST_HOVER_MAX else h

    def save_learned_hover(self) -> bool:
        """On disarm: persist the learnt hover throttle if MOT_HOVER_LEARN = 2."""
        if self.hover_learn != HOVER_LEARN_AND_SAVE or self.params is None:
            return False
        value = round(self._throttle_hover, 6)
        stored = self.params.set("MOT_THST_HOVER", value)
        self._hover_param = float(stored) if isinstance(stored, (int, float)) else value
        self._throttle_hover = self._hover_param
        return True

    # --- the output pipeline ------------------------------------------------------------------------
    def output(self, batt_voltage_v: float, dt: float | None = None) -> list:
        """One tick: returns the 4 motor PWM values (us), motor order 1..4."""
        if getattr(self.params, "version", None) != self._pver:
            self._refresh()
        dt = self.dt if dt is None else dt
        # throttle filter
        if self._armed:
            key = (dt, self._throttle_filter_hz)
            if key != self._throttle_filter_key:
                self._throttle_filter_key = key
                self._throttle_filter_alpha = lowpass_alpha(dt, self._throttle_filter_hz)
            f = self._throttle_filter
            f += self._throttle_filter_alpha * (self._throttle_in - f)
            self._throttle_filter = 0.0 if f < 0.0 else 1.0 if f > 1.0 else f
        else:
            self._throttle_filter = 0.0
        self.thr_lin.update_lift_max_from_batt_voltage(batt_voltage_v, dt)
        self._output_logic(dt)
        if self.num_motors == 4:            # every FRAMES entry: the loops written out
            output_armed_stabilizing_quad(self)
            if dt != self._fail_filt_dt:
                self._fail_filt_dt = dt
                self._fail_filt_alpha = 1.0 / (1.0 + 0.5 / dt)
            check_for_failed_motor_quad(self, self._fail_filt_alpha)
        else:
            self.output_armed_stabilizing()
            self._check_for_failed_motor(dt)
        return self._output_to_motors(dt)

    def _output_logic(self, dt: float) -> None:
        if self._armed:
            if self.safe_disarm and self._disarm_safe_timer < self.safe_time:
                self._disarm_safe_timer += dt
            else:
                self._disarm_safe_timer = self.safe_time
        else:
            self._disarm_safe_timer = 0.0
        if not self._armed or not self.interlock:
            self._spool_desired = _WANT_SD
            self._spool_state = _SD
        step, step_dn = dt / self.spool_time, dt / self.spool_down_time
        st, want = self._spool_state, self._spool_desired
        if st == _SD or st == _GI:
            self.limit_roll_pitch = self.limit_yaw = True
            self.limit_throttle_lower = self.limit_throttle_upper = True
            self._throttle_thrust_max = 0.0
            self.thrust_boost = False
            if st == _SD:
                if want != _WANT_SD and self._disarm_safe_timer >= self.safe_time:
                    self._spool_state = _GI
                    return
                self._spin_up_ratio = 0.0
            elif want == _WANT_SD:
                self._spin_up_ratio -= step_dn
                if self._spin_up_ratio <= 0.0:
                    self._spin_up_ratio = 0.0
                    self._spool_state = _SD
            elif want == _WANT_TU:
                self._spin_up_ratio += step
                if self._spin_up_ratio >= 1.0:
                    self._spin_up_ratio = 1.0
                    self._spool_state = _SU
            else:
                ratio = self.spin_arm / self.thr_lin.spin_min if self.thr_lin.spin_min > 0.0 else 0.0
                self._spin_up_ratio += max(-step, min(step, ratio - self._spin_up_ratio))
            return
        self.limit_roll_pitch = self.limit_yaw = False
        self.limit_throttle_lower = self.limit_throttle_upper = False
        self._spin_up_ratio = 1.0
        lim = self.th_limit
        if st == _SU:
            if want != _WANT_TU:
                self._spool_state = _SDN
                return
            self._throttle_thrust_max += step
            if self._throttle_thrust_max >= min(self._throttle_filter, lim):
                self._throttle_thrust_max = lim
                self._spool_state = _TU
        elif st == _TU:
            if want != _WANT_TU:
                self._spool_state = _SDN
                return
            self._throttle_thrust_max = lim
        else:  # SPOOLING_DOWN
            if want == _WANT_TU:
                self._spool_state = _SU
                return
            m = self._throttle_thrust_max - step_dn
            if m <= 0.0:
                m = 0.0
            if m >= lim:
                m = lim
            elif m == 0.0:
                self._spool_state = _GI
            self._throttle_thrust_max = m

    def output_armed_stabilizing(self) -> None:
        """The mixer: roll/pitch first, then as much yaw as fits (at least MOT_YAW_HEADROOM),
        RPY scaled down when it cannot fit, throttle moved to give RPY the room it needs."""
        lift = self.thr_lin.lift_max
        comp = 1.0 / lift if lift > 0.0 else 1.0         # thr_lin.get_compensation_gain()
        roll, pitch, yaw = self._roll_in * comp, self._pitch_in * comp, self._yaw_in * comp
        thr = self._throttle_filter * comp
        avg_max = self._throttle_avg_max * comp
        thr_max = self._throttle_thrust_max * comp
        if thr <= 0.0:
            thr = 0.0
            self.limit_throttle_lower = True
        if thr >= thr_max:
            thr = thr_max
            self.limit_throttle_upper = True
        avg_max = thr if avg_max < thr else thr_max if avg_max > thr_max else avg_max
        best = 0.5 if avg_max > 0.5 else avg_max
        rf, pf, yf = self.roll_factor, self.pitch_factor, self.yaw_factor
        out = self.thrust_rpyt_out
        yaw_allowed = 1.0
        for i in range(self.num_motors):
            o = roll * rf[i] + pitch * pf[i]
            out[i] = o
            y = yf[i]
            if y != 0.0:
                room = 1.0 - (best + o) if yaw * y > 0.0 else best + o
                room = (room if room > 0.0 else 0.0) / abs(y)
                if room < yaw_allowed:
                    yaw_allowed = room
        if yaw_allowed < self.yaw_headroom:
            yaw_allowed = self.yaw_headroom
        if yaw > yaw_allowed:
            yaw = yaw_allowed
            self.limit_yaw = True
        elif yaw < -yaw_allowed:
            yaw = -yaw_allowed
            self.limit_yaw = True
        lo, hi = 1.0, -1.0
        for i in range(self.num_motors):
            o = out[i] + yaw * yf[i]
            out[i] = o
            if o < lo:
                lo = o
            if o > hi:
                hi = o
        scale = 1.0
        if hi - lo > 1.0:
            scale = 1.0 / (hi - lo)
        if avg_max + lo < 0.0:
            scale = min(scale, -avg_max / lo)
        hi *= scale
        lo *= scale
        best = -lo
        adj = thr - best
        if scale < 1.0:
            self.limit_roll_pitch = self.limit_yaw = True
            if adj > 0.0:
                self.limit_throttle_upper = True
            adj = 0.0
        elif adj < 0.0:
            adj = 0.0
        elif adj > 1.0 - (best + hi):
            adj = 1.0 - (best + hi)
            self.limit_throttle_upper = True
        base = best + adj
        for i in range(self.num_motors):
            out[i] = base + scale * out[i]
        self._throttle_out = base / comp

    def _check_for_failed_motor(self, dt: float) -> None:
        if dt != self._fail_filt_dt:
            self._fail_filt_dt = dt
            self._fail_filt_alpha = 1.0 / (1.0 + 0.5 / dt)
        alpha = self._fail_filt_alpha
        filt, out = self._thrust_filt, self.thrust_rpyt_out
        hi = total = 0.0
        for i in range(self.num_motors):
            f = filt[i]
            filt[i] = f = f + alpha * (out[i] - f)
            total += f
            if f > hi:
                hi = f
        balance = hi * self.num_motors / total if total > 0.1 else 1.0
        if self.num_motors >= 6 and balance >= 1.5 and self.thrust_balanced:
            self.thrust_balanced = False
        if balance <= 1.25 and not self.thrust_balanced:
            self.thrust_balanced = True

    def _slew(self, old: float, new: float, dt: float) -> float:
        up = min(old + dt / self.slew_up_time, 1.0) if self.slew_up_time > 0.0 else 1.0
        dn = max(old - dt / self.slew_dn_time, 0.0) if self.slew_dn_time > 0.0 else 0.0
        return dn if new < dn else up if new > up else new

    def _output_to_motors(self, dt: float) -> list:
        st = self._spool_state
        act = self.actuator
        n = self.num_motors
        slew = self.slew_up_time > 0.0 or self.slew_dn_time > 0.0
        if st == _SD:
            for i in range(n):
                act[i] = 0.0
        elif st == _GI:
            r = self._spin_up_ratio
            a = (0.0 if r < 0.0 else 1.0 if r > 1.0 else r) * self.thr_lin.spin_min
            for i in range(n):
                act[i] = self._slew(act[i], a, dt) if slew else a
        elif slew:
            a = self.thr_lin.thrust_to_actuator_list(self.thrust_rpyt_out)
            for i in range(n):
                act[i] = self._slew(act[i], a[i], dt)
        else:
            act[:] = self.thr_lin.thrust_to_actuator_list(self.thrust_rpyt_out)
        lo = self.pwm_min
        if st == _SD:
            v = 0.0 if (self.safe_disarm and not self._armed) else lo
            self.pwm = [v] * n
        else:
            rng = self.pwm_max - lo
            self.pwm = [lo + rng * a for a in act]
        return self.pwm

    # --- test and pass-through outputs ----------------------------------------------------------
    def motor_test(self, motor_seq: int, throttle_pct: float) -> list:
        """MAV_CMD_DO_MOTOR_TEST, throttle type percent: the motor with test order ``motor_seq``
        (1..4 = MOT_1, MOT_4, MOT_2, MOT_3 on quad X) at PWM_MIN + pct% of the range,
        the others at PWM_MIN. Returns (and remembers in ``pwm``) the PWM list."""
        lo, hi = self.pwm_min, self.pwm_max
        pct = max(0.0, min(100.0, throttle_pct))
        pwm = [lo] * self.num_motors
        for i, order in enumerate(self.test_order):
            if order == motor_seq:
                pwm[i] = lo + (hi - lo) * pct * 0.01
        self.pwm = pwm
        return pwm

    def motor_index_for_test_seq(self, motor_seq: int) -> int:
        return self.test_order.index(motor_seq)

    def direct_pwm(self, pwm_us) -> list:
        """Pass PWM straight to the ESCs (ESC calibration, scripted outputs), clipped to
        [0, MOT_PWM_MAX]."""
        hi = self.pwm_max
        self.pwm = [0.0 if p < 0.0 else hi if p > hi else float(p) for p in pwm_us]
        return self.pwm
