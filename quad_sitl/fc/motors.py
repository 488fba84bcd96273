"""Motor mixer and output stage: ArduPilot AP_MotorsMatrix + AP_MotorsMulticopter behaviour.

Per 400 Hz tick the attitude controller sets the throttle and throttle_avg_max (0..1,
``set_throttle_inputs``), then its rate controller calls ``output_from_rate_pids``: the rate PIDs'
roll/pitch/yaw (-1..1) and ``output`` in one compiled call (``output(batt_voltage_v, dt)`` alone
runs on roll/pitch/yaw given by ``set_rpy``). ``output`` runs, as AP_MotorsMulticopter::output:
throttle filter -> battery compensation (lift_max) -> spool logic -> mixer
(``output_armed_stabilizing``, sets the ``limit_*`` flags for the I-term anti-windup) ->
thrust linearisation -> PWM list (motor order 1..4).

Thrust linearisation and battery-voltage compensation (AP_Motors_Thrust_Linearization.cpp):
each motor's thrust, as a fraction of the full-battery maximum, is taken to follow
``T = (1 - a) u + a u^2`` with ``u = throttle * V/Vmax`` and ``a = MOT_THST_EXPO``, the throttle
spanning MOT_SPIN_MIN..MOT_SPIN_MAX of the output range; V/Vmax is the battery voltage clamped to
[MOT_BAT_VOLT_MIN (>= 0.6 MAX), MOT_BAT_VOLT_MAX], over MAX, low-passed at 0.5 Hz (``bat_volt_filt``),
and ``lift_max = (V/Vmax)(1 - a) + a (V/Vmax)^2``. The formulas are motors_kernel's
(``thrust_to_actuator``, ``actuator_to_thrust``, ``update_lift_max``), run by ``output``.

Quad X (AP_MotorsMatrix setup_quad_matrix, MOTOR_FRAME_TYPE_X): MOT_1 +45 deg (front right,
CCW), MOT_2 -135 (rear left, CCW), MOT_3 -45 (front left, CW), MOT_4 +135 (rear right, CW);
roll factor cos(angle+90), pitch factor cos(angle), yaw +1 CCW / -1 CW, then normalised to
+-0.5; test order 1, 3, 4, 2.
"""

from __future__ import annotations

import math

from mavlink_defs.params import group
from quad_sitl.fc import motors_kernel as K
from quad_sitl.fc import telemetry

THST_HOVER_MIN = 0.125          # AP_MOTORS_THST_HOVER_MIN
THST_HOVER_MAX = 0.6875         # AP_MOTORS_THST_HOVER_MAX
THST_HOVER_TC = 10.0            # AP_MOTORS_THST_HOVER_TC (s)
HOVER_LEARN_DISABLED, HOVER_LEARN_ONLY, HOVER_LEARN_AND_SAVE = 0, 1, 2
PARAM_GROUP = group("MOT_")          # what _refresh reads

# (angle deg, yaw factor, test order) per motor, in motor order 1..4
FRAMES = {
    "quad_x": ((45.0, 1.0, 1), (-135.0, 1.0, 3), (-45.0, -1.0, 4), (135.0, -1.0, 2)),
    "quad_plus": ((90.0, 1.0, 2), (-90.0, 1.0, 4), (0.0, -1.0, 1), (180.0, -1.0, 3)),
}


THROTTLE_RADIO_MIN, THROTTLE_RADIO_MAX = 1100.0, 1900.0   # AP_MotorsMulticopter's start values


def check_mot_pwm_params(pwm_min: float, pwm_max: float) -> bool:
    """AP_MotorsMulticopter::check_mot_pwm_params (4.x): MOT_PWM_MIN >= 1 and below MOT_PWM_MAX.
    4.5.7 refuses to arm otherwise ("PreArm: Motors: Check MOT_PWM_MIN and MOT_PWM_MAX", seen on
    the SITL binary with both at 0, which then outputs 0 us)."""
    return pwm_min >= 1.0 and pwm_min < pwm_max


def pwm_output_range(get) -> tuple[float, float]:
    """The output range a log's ArduCopter used: get_pwm_output_min/max as 3.x has them.
    MOT_PWM_MIN/MAX when both are > 0 and MAX > MIN, else the throttle input channel's
    RCn_MIN/RCn_MAX (n = RCMAP_THROTTLE, from set_throttle_range, which keeps 1100/1900 if
    RCn_MAX <= RCn_MIN). 4.x no longer flies with 0 (check_mot_pwm_params; it converts RC3's
    range into MOT_PWM_MIN/MAX once at boot), so a log that flew with 0 is a 3.x log and used
    RC3's range: its RCOU at ground idle is RC3_MIN + MOT_SPIN_ARM * range.
    ``get(name, None)`` gives a parameter's value or None (a dict's get)."""
    def num(name, default):
        v = get(name, None)
        return default if v is None else float(v)

    lo, hi = num("MOT_PWM_MIN", 1000.0), num("MOT_PWM_MAX", 2000.0)
    if lo > 0.0 and hi > 0.0 and hi > lo:
        return lo, hi
    ch = int(num("RCMAP_THROTTLE", 3.0))
    rlo, rhi = num(f"RC{ch}_MIN", THROTTLE_RADIO_MIN), num(f"RC{ch}_MAX", THROTTLE_RADIO_MAX)
    return (rlo, rhi) if rhi > rlo else (THROTTLE_RADIO_MIN, THROTTLE_RADIO_MAX)


class SpoolState:
    SHUT_DOWN, GROUND_IDLE, SPOOLING_UP, THROTTLE_UNLIMITED, SPOOLING_DOWN = 0, 1, 2, 3, 4
    NAMES = ("SHUT_DOWN", "GROUND_IDLE", "SPOOLING_UP", "THROTTLE_UNLIMITED", "SPOOLING_DOWN")


class DesiredSpoolState:
    SHUT_DOWN, GROUND_IDLE, THROTTLE_UNLIMITED = 0, 1, 2
    NAMES = ("SHUT_DOWN", "GROUND_IDLE", "THROTTLE_UNLIMITED")


_SD, _WANT_SD = SpoolState.SHUT_DOWN, DesiredSpoolState.SHUT_DOWN


class MotorsMatrix:
    # CPython 3.11 keeps more than 30 instance attributes in a plain dict (slower loads and
    # stores); the attributes set in __init__ are slots. __dict__ stays for anything else.
    # The numeric state lives in ``_s`` (motors_kernel layout); the attributes the other FC
    # components read or write every tick are plain slots, mirrored from the kernel's result.
    __slots__ = ("params", "frame", "dt", "roll_factor", "pitch_factor", "yaw_factor", "test_order",
                 "num_motors", "lift_max", "bat_volt_filt", "_s", "_roll_in", "_pitch_in", "_yaw_in", "_throttle_in",
                 "_throttle_avg_max", "_throttle_filter", "_throttle_filter_hz", "_throttle_out", "armed",
                 "interlock", "_spool_desired", "spool_state", "_throttle_thrust_max", "thrust_balanced",
                 "th_limit", "limit_roll_pitch", "limit_yaw", "limit_throttle_lower", "limit_throttle_upper",
                 "pwm", "_hover_param", "_throttle_hover", "spin_arm", "pwm_min", "pwm_max",
                 "yaw_headroom", "spool_time", "spool_down_time", "safe_time", "safe_disarm", "slew_up_time",
                 "slew_dn_time", "hover_learn", "_telemetry_values", "__dict__")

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
        assert self.num_motors == K.NUM_MOTORS, "the output kernel is written for quads"
        self.lift_max = self.bat_volt_filt = 1.0     # (mirrored from the kernel state every output)
        self._telemetry_values = telemetry.new_values(telemetry.SIZE)
        s = self._s = K.new_state(K.SIZE)
        s[K.ROLL_F:K.ROLL_F + 4] = self.roll_factor
        s[K.PITCH_F:K.PITCH_F + 4] = self.pitch_factor
        s[K.YAW_F:K.YAW_F + 4] = self.yaw_factor
        s[K.LIFT_MAX] = s[K.BATT_FILT] = s[K.BALANCED] = 1.0
        # inputs
        self._roll_in = self._pitch_in = self._yaw_in = 0.0
        self._throttle_in = 0.0
        self._throttle_avg_max = 0.0
        self._throttle_filter = 0.0
        self._throttle_filter_hz = 0.0
        self._throttle_out = 0.0
        # state
        self.armed = False
        self.interlock = True
        self._spool_desired = _WANT_SD
        self.spool_state = _SD
        self._throttle_thrust_max = 0.0
        self.thrust_balanced = True
        self.th_limit = 1.0             # (copied into the kernel state by _refresh)
        self.limit_roll_pitch = self.limit_yaw = True
        self.limit_throttle_lower = self.limit_throttle_upper = True
        self.pwm = [1000.0] * self.num_motors
        self._hover_param = None
        self._refresh()
        params.subscribe_group(PARAM_GROUP, self._refresh)

    # --- parameters --------------------------------------------------------------------------
    def _refresh(self):
        params = self.params
        p = lambda name: float(params.get(name))       # noqa: E731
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
        s = self._s
        s[K.SPIN_ARM], s[K.SPIN_MIN], s[K.SPIN_MAX] = self.spin_arm, p("MOT_SPIN_MIN"), p("MOT_SPIN_MAX")
        s[K.EXPO] = max(-1.0, min(1.0, p("MOT_THST_EXPO")))
        s[K.VBAT_MAX], s[K.VBAT_MIN] = p("MOT_BAT_VOLT_MAX"), p("MOT_BAT_VOLT_MIN")
        s[K.PWM_MIN], s[K.PWM_MAX], s[K.YAW_HEADROOM] = self.pwm_min, self.pwm_max, self.yaw_headroom
        s[K.SPOOL_TIME], s[K.SPOOL_DN_TIME] = self.spool_time, self.spool_down_time
        s[K.SAFE_TIME], s[K.SAFE_DISARM] = self.safe_time, float(self.safe_disarm)
        s[K.SLEW_UP_TIME], s[K.SLEW_DN_TIME], s[K.TH_LIMIT] = self.slew_up_time, self.slew_dn_time, self.th_limit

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

    def set_rpy(self, roll: float, pitch: float, yaw: float) -> None:
        """The rate controllers' outputs (-1..1), the three at once."""
        self._roll_in, self._pitch_in, self._yaw_in = roll, pitch, yaw

    def set_throttle_inputs(self, throttle: float, avg_max: float, filt_cutoff_hz: float) -> None:
        """The attitude controller's throttle, throttle_avg_max and filter cutoff, at once."""
        self._throttle_in = throttle
        self._throttle_avg_max = 0.0 if avg_max < 0.0 else 1.0 if avg_max > 1.0 else avg_max
        self._throttle_filter_hz = filt_cutoff_hz

    def set_throttle_filter_cutoff(self, hz: float) -> None:
        self._throttle_filter_hz = hz

    def get_rpy(self):
        return self._roll_in, self._pitch_in, self._yaw_in

    def set_desired_spool_state(self, state) -> None:
        if isinstance(state, str):
            state = DesiredSpoolState.NAMES.index(state.upper())
        if self.armed or state == _WANT_SD:
            self._spool_desired = int(state)

    desired_spool_state = property(lambda self: self._spool_desired)
    spool_state_name = property(lambda self: SpoolState.NAMES[self.spool_state])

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
        return self.lift_max

    def get_compensation_gain(self) -> float:
        """1/lift_max: scales the mixer inputs so attitude gains hold as the battery sags."""
        return K.compensation_gain(self.lift_max)

    def thrust_to_actuator(self, thrust: float) -> float:
        """Actuator (0..1 of the output range) for a thrust demand (0..1), at the current battery."""
        return K.thrust_to_actuator(self._s, float(thrust))

    def actuator_to_thrust(self, actuator: float) -> float:
        return K.actuator_to_thrust(self._s, float(actuator))

    # MOTB: LiftMax (``lift_max``), BatVolt (``bat_volt_filt``: filtered battery voltage /
    # MOT_BAT_VOLT_MAX, 1 with compensation off), ThLimit (``th_limit``), ThrAvMax, ThrOut
    # (``throttle_out``), FailFlags
    throttle_avg_max = property(lambda self: self._throttle_avg_max)
    throttle_out = property(lambda self: self._throttle_out)

    def publish_telemetry_to(self, values) -> None:
        """The telemetry array (fc/telemetry.py) that output_from_rate_pids writes RATE's
        targets, outputs and throttle into (by default one of the motors' own)."""
        self._telemetry_values = values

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
        return self._take(K.output_step(
            self._s, self.armed, self.interlock, self._spool_desired, self._roll_in, self._pitch_in,
            self._yaw_in, self._throttle_in, self._throttle_avg_max, self._throttle_filter_hz, batt_voltage_v,
            self.dt if dt is None else dt))

    def output_from_rate_pids(self, rate_s, target_x: float, target_y: float, target_z: float, gyro_x: float,
                              gyro_y: float, gyro_z: float, ff_scalar: float, batt_voltage_v: float,
                              dt: float) -> list:
        """The rate PIDs of the attitude controller's state ``rate_s`` (body-rate targets and
        gyro, rad/s; held by this tick's limit flags) set roll/pitch/yaw, then ``output``: one
        compiled call. Returns the 4 motor PWM values."""
        (self._roll_in, self._pitch_in, self._yaw_in), out = K.rate_and_output(
            rate_s, self._s, self._telemetry_values, target_x, target_y, target_z, gyro_x, gyro_y, gyro_z, self.limit_roll_pitch,
            self.limit_yaw, ff_scalar, self.armed, self.interlock, self._spool_desired, self._throttle_in,
            self._throttle_avg_max, self._throttle_filter_hz, batt_voltage_v, dt)
        return self._take(out)

    def _take(self, out) -> list:
        """Store what output_step returned; the PWM list."""
        (p0, p1, p2, p3, self._throttle_filter, self._throttle_out, self._throttle_thrust_max, self.spool_state,
         self._spool_desired, self.limit_roll_pitch, self.limit_yaw, self.limit_throttle_lower,
         self.limit_throttle_upper, self.lift_max, self.bat_volt_filt, self.thrust_balanced) = out
        self.pwm = pwm = [p0, p1, p2, p3]
        return pwm

    # the mixer alone, on the current attributes (tests, tools; ``output`` runs it in its kernel)
    def output_armed_stabilizing(self) -> None:
        """The mixer: roll/pitch first, then as much yaw as fits (at least MOT_YAW_HEADROOM),
        RPY scaled down when it cannot fit, throttle moved to give RPY the room it needs."""
        (self._throttle_out, self.limit_roll_pitch, self.limit_yaw, self.limit_throttle_lower,
         self.limit_throttle_upper) = K.mix(
            self._s, self._roll_in, self._pitch_in, self._yaw_in, self._throttle_filter, self._throttle_avg_max,
            self._throttle_thrust_max, self.lift_max, self.limit_roll_pitch, self.limit_yaw,
            self.limit_throttle_lower, self.limit_throttle_upper)

    def mix_series(self, roll, pitch, yaw, throttle, throttle_avg_max, throttle_thrust_max, lift_max,
                   batt_voltage_filt, air_density_ratio=None):
        """The mixer and linearisation of ``output`` in THROTTLE_UNLIMITED over whole series
        (numpy arrays, one row per sample; e.g. a log's RATE and MOTB): the (N, 4) PWM. Runs on
        a copy of the state: the motors' own state is untouched.

        ``air_density_ratio``: ArduCopter's AP_MOTORS_DENSITY_COMP (4.x) multiplies the mixer's
        compensation gain by 1 / ratio (constrained to 0.5..1.25, used when 0.3 < ratio < 1.5).
        The gain multiplies every mixer input alike, so it is applied to the inputs here. (The
        emulator's own flights do not compensate density.)"""
        import numpy as np

        gain = 1.0
        if air_density_ratio is not None:
            r = np.asarray(air_density_ratio, dtype=np.float64)
            gain = np.where((r > 0.3) & (r < 1.5), 1.0 / np.clip(r, 0.5, 1.25), 1.0)
        ins = [np.asarray(x, dtype=np.float64) * gain for x in (roll, pitch, yaw, throttle, throttle_avg_max,
                                                                 throttle_thrust_max)]
        cols = [np.ascontiguousarray(x, dtype=np.float64) for x in ins + [lift_max, batt_voltage_filt]]
        out = np.empty((len(cols[0]), self.num_motors))
        K.mix_series(np.array(self._s, dtype=np.float64), *cols, out)
        return out

    def _floats(self, i: int) -> list:
        return [float(v) for v in self._s[i:i + self.num_motors]]

    # per-motor values of the last output, as lists of floats
    thrust_rpyt_out = property(lambda self: self._floats(K.RPYT))      # mixer output (thrust 0..1)
    actuator = property(lambda self: self._floats(K.ACTUATOR))         # after linearisation (0..1)
    _thrust_filt = property(lambda self: self._floats(K.THRUST_FILT))  # for the balance check
    thrust_boost = property(lambda self: bool(self._s[K.BOOST]))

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
        [0, the PWM output maximum]."""
        hi = self.pwm_max
        self.pwm = [0.0 if p < 0.0 else hi if p > hi else float(p) for p in pwm_us]
        return self.pwm
