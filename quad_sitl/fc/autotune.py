"""The twitch autotuner of ArduCopter 4.5 (AC_AutoTune + AC_AutoTune_Multi), for AUTOTUNE.

Per axis (AUTOTUNE_AXES: roll, pitch, yaw in that order) it runs the tune sequence
  RD_UP   rate D up until the bounce back after a rate twitch exceeds AUTOTUNE_AGGR,
  RD_DOWN rate D down until it no longer does,
  RP_UP   rate P up until the twitch overshoots the target rate,
  SP_DOWN angle P down until an angle twitch no longer overshoots,
  SP_UP   angle P up until it does (and the measured twitch acceleration becomes ATC_ACCEL_*),
each tune type ending after AUTOTUNE_SUCCESS_COUNT results in a row (the angle P then backs
off by 10 %). A twitch starts from
level (WAITING_FOR_LEVEL: 0.5 s within 2.5 deg and 5 deg/s), steps the rate (or angle)
target of one axis in body frame with the tested gains, measures the filtered rate (or
angle), and UPDATE_GAINS moves the gains with ArduPilot's rules; the direction alternates.
Between twitches the original gains fly, with I at a tenth of P. The texts are 4.5.7's: every
2 s "AutoTune: Roll Rate D Up 50%", per finished axis its gains, then "AutoTune: Success".

Angles are centidegrees and rates centidegrees/s inside, as in ArduPilot, so the texts sent
to the ground station read the same. The gains are set on the attitude controller's PIDs
without touching the parameters; ``save_tuning_gains`` (on disarm in AUTOTUNE) writes them.
"""

from __future__ import annotations

import math

from quad_sitl.fc.pid_kernel import lowpass_alpha

ROLL, PITCH, YAW = 0, 1, 2
AXIS_NAMES = ("Roll", "Pitch", "Yaw")
RD_UP, RD_DOWN, RP_UP, SP_DOWN, SP_UP, TUNE_COMPLETE = range(6)
TUNE_SEQUENCE = (RD_UP, RD_DOWN, RP_UP, SP_DOWN, SP_UP, TUNE_COMPLETE)   # AC_AutoTune_Multi
TYPE_NAMES = ("Rate D Up", "Rate D Down", "Rate P Up", "Angle P Down", "Angle P Up", "Tune Complete")
WAITING_FOR_LEVEL, TESTING, UPDATE_GAINS = range(3)
UNINITIALISED, TUNING, SUCCESS, FAILED = range(4)
GAIN_ORIGINAL, GAIN_INTRA_TEST, GAIN_TEST, GAIN_TUNED = range(4)

SUCCESS_COUNT = 4                       # AUTOTUNE_SUCCESS_COUNT
ANNOUNCE_INTERVAL_S = 2.0               # AUTOTUNE_ANNOUNCE_INTERVAL_MS
LEVEL_ANGLE_CD, LEVEL_RATE_RP_CDS, LEVEL_RATE_Y_CDS = 250.0, 500.0, 750.0
REQUIRED_LEVEL_TIME_S, LEVEL_TIMEOUT_S, LEVEL_WARNING_INTERVAL_S = 0.5, 2.0, 5.0
PILOT_OVERRIDE_TIMEOUT_S = 0.5
TESTING_STEP_TIMEOUT_S = 1.0            # AC_AutoTune_Multi (4.5)
Y_FILT_FREQ_HZ = 10.0
TARGET_ANGLE_RLLPIT_CD, TARGET_RATE_RLLPIT_CDS = 2000.0, 18000.0
TARGET_MIN_ANGLE_RLLPIT_CD, TARGET_MIN_RATE_RLLPIT_CDS = 1000.0, 4500.0
TARGET_ANGLE_YAW_CD, TARGET_RATE_YAW_CDS = 3000.0, 9000.0
TARGET_MIN_ANGLE_YAW_CD, TARGET_MIN_RATE_YAW_CDS = 500.0, 1500.0
RP_ACCEL_MIN, Y_ACCEL_MIN = 4000.0, 1000.0            # cdeg/s^2
RD_STEP = RP_STEP = SP_STEP = 0.05
PI_RATIO_FOR_TESTING, PI_RATIO_FINAL, YAW_PI_RATIO_FINAL = 0.1, 1.0, 0.1
RD_MAX, RLPF_MIN, RLPF_MAX = 0.200, 1.0, 5.0
RP_MIN, RP_MAX, SP_MIN, SP_MAX = 0.01, 2.0, 0.5, 40.0
SP_BACKOFF = 0.9                        # the angle P found is reduced to 90 %
D_UP_DOWN_MARGIN = 0.2
SEV_CRITICAL, SEV_NOTICE, SEV_INFO = 2, 5, 6
RATE_PREFIX = ("ATC_RAT_RLL_", "ATC_RAT_PIT_", "ATC_RAT_YAW_")
ANGLE_P = ("ATC_ANG_RLL_P", "ATC_ANG_PIT_P", "ATC_ANG_YAW_P")
ACCEL_MAX = ("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX")
CD = 100.0 * 180.0 / math.pi           # rad -> centidegrees


def _wrap_180_cd(a: float) -> float:
    return (a + 18000.0) % 36000.0 - 18000.0


def _set(pid, **gains) -> None:
    """Set the PID gains that differ (a new filter cut-off makes the PID recompute its filter)."""
    for name, value in gains.items():
        if getattr(pid, name) != value:
            setattr(pid, name, value)


class Gains:
    """The tunable gains of one axis (rate P, I, D, FF, FLTT, SMAX, FLTE; angle P; accel cdeg/s^2)."""
    __slots__ = ("rp", "ri", "rd", "rff", "fltt", "smax", "flte", "sp", "accel")

    @classmethod
    def from_params(cls, params, axis: int) -> "Gains":
        g, pre = cls(), RATE_PREFIX[axis]
        g.rp, g.ri, g.rd, g.rff = (float(params.get(pre + k)) for k in ("P", "I", "D", "FF"))
        g.fltt, g.smax, g.flte = (float(params.get(pre + k)) for k in ("FLTT", "SMAX", "FLTE"))
        g.sp, g.accel = float(params.get(ANGLE_P[axis])), float(params.get(ACCEL_MAX[axis]))
        return g

    def copy(self) -> "Gains":
        g = Gains()
        for k in self.__slots__:
            setattr(g, k, getattr(self, k))
        return g


class AutoTune:
    """The tuner's state across AUTOTUNE entries (ArduPilot keeps it in the mode object)."""

    def __init__(self):
        self.mode = UNINITIALISED
        self.axes_completed = 0
        self.counter = 0
        self.messages: list[tuple[int, str]] = []

    # --- entry, exit, disarm ---------------------------------------------------------------------
    def start(self, fc, use_poshold: bool) -> None:
        """init_internals: a new tune, a resumed one, or the pilot testing the tuned gains."""
        self.use_poshold, self.have_position = use_poshold, False
        self._read_options(fc.params)
        now = fc.time_s
        if self.mode in (UNINITIALISED, FAILED):
            self._backup_gains_and_initialise(fc)
            self.mode = TUNING
            self._say(SEV_INFO, "AutoTune: Started")
        elif self.mode == TUNING:
            self.step = WAITING_FOR_LEVEL
            self.step_start_s = self.level_start_s = now
            self._load_gains(fc, GAIN_INTRA_TEST)
            self._say(SEV_INFO, "AutoTune: Started")
        else:
            self._load_gains(fc, GAIN_TUNED)
            self._say(SEV_NOTICE, "AutoTune: Pilot Testing")

    def stop(self, fc) -> None:
        """Leaving AUTOTUNE: the original gains fly again (the tune state is kept)."""
        if self.mode == UNINITIALISED:
            return
        self._load_gains(fc, GAIN_ORIGINAL)
        fc.attitude.use_sqrt_controller = True
        self._say(SEV_INFO, "AutoTune: Stopped")

    def reset(self) -> None:
        self.mode = UNINITIALISED
        self.axes_completed = 0

    def save_tuning_gains(self, fc) -> list[str]:
        """Disarmed in AUTOTUNE: write the tuned gains of the completed axes; the names set."""
        if self.mode == UNINITIALISED or self.axes_completed == 0:
            return []
        p, done = fc.params, []

        def put(name, value):
            p.set(name, float(value), source="autotune")
            done.append(name)

        if not self.orig_ff_enabled:
            put("ATC_RATE_FF_ENAB", 1)
        for axis in self._enabled_axes():
            t, o = self.tune[axis], self.orig[axis]
            if not self.axes_completed & (1 << axis) or t.rp == 0.0:
                continue
            pre = RATE_PREFIX[axis]
            put(pre + "P", t.rp)
            put(pre + "I", t.rp * (YAW_PI_RATIO_FINAL if axis == YAW else PI_RATIO_FINAL))
            put(pre + "D", 0.0 if axis == YAW else t.rd)
            if axis == YAW:
                put(pre + "FLTE", t.flte)
            put(pre + "FF", o.rff)
            put(ANGLE_P[axis], t.sp)
            put(ACCEL_MAX[axis], t.accel)
            self.orig[axis] = t.copy()
        names = "".join(n for i, n in enumerate(("Roll ", "Pitch ", "Yaw")) if self.axes_completed & (1 << i))
        self._say(SEV_NOTICE, f"AutoTune: Saved gains for {names}")
        self.reset()
        return done

    # --- the 400 Hz step -------------------------------------------------------------------------
    def run(self, fc, roll_rad: float, pitch_rad: float, yaw_rate_rad_s: float, climb_cms: float) -> None:
        """AC_AutoTune::run minus the throttle: pilot override, leveling, twitches, gains."""
        att, now = fc.attitude, fc.time_s
        roll_cd, pitch_cd, yaw_rate_cds = roll_rad * CD, pitch_rad * CD, yaw_rate_rad_s * CD
        zero_rp = roll_cd == 0.0 and pitch_cd == 0.0
        if not zero_rp or yaw_rate_cds != 0.0 or climb_cms != 0.0:
            if not self.pilot_override:
                self.pilot_override = True
                self._load_gains(fc, GAIN_ORIGINAL)
                att.use_sqrt_controller = True
            self.override_time_s = now
            if not zero_rp:
                self.have_position = False
        elif self.pilot_override and now - self.override_time_s > PILOT_OVERRIDE_TIMEOUT_S:
            self.pilot_override = False
            self.step = WAITING_FOR_LEVEL
            self.step_start_s = self.level_start_s = now
            self.desired_yaw_cd = self._yaw_cd(fc)
        if self.pilot_override and now - self.last_override_warning_s > 1.0:
            self._say(SEV_INFO, "AutoTune: pilot overrides active")
            self.last_override_warning_s = now
        if self.pilot_override or self.mode != TUNING:
            att.input_euler_angle_roll_pitch_euler_rate_yaw(roll_rad, pitch_rad, yaw_rate_rad_s)
        else:
            self._control_attitude(fc)
            self._announce(fc)

    def drain_messages(self) -> list[tuple[int, str]]:
        out, self.messages = self.messages, []
        return out

    # --- set-up ---------------------------------------------------------------------------------------
    def _read_options(self, params) -> None:
        self.axis_bitmask = int(params.get("AUTOTUNE_AXES"))
        self.aggressiveness = min(max(float(params.get("AUTOTUNE_AGGR")), 0.05), 0.2)
        self.min_d = float(params.get("AUTOTUNE_MIN_D"))

    def _enabled_axes(self) -> list[int]:
        return [a for a in (ROLL, PITCH, YAW) if self.axis_bitmask & (1 << a)]

    def _backup_gains_and_initialise(self, fc) -> None:
        axes = self._enabled_axes()
        self.axis = axes[0] if axes else ROLL
        self.axes_completed = 0
        self.tune_seq_curr = 0
        self.tune_type = TUNE_SEQUENCE[0]
        self.positive_direction = False
        self.step = WAITING_FOR_LEVEL
        self.step_start_s = self.level_start_s = fc.time_s
        self.step_scaler = 1.0
        self.desired_yaw_cd = self._yaw_cd(fc)
        self.orig_ff_enabled = bool(fc.params.get("ATC_RATE_FF_ENAB"))
        self.orig = [Gains.from_params(fc.params, a) for a in (ROLL, PITCH, YAW)]
        self.tune = [g.copy() for g in self.orig]
        self.counter, self.ignore_next = 0, False
        self.pilot_override, self.override_time_s = False, 0.0
        self.last_override_warning_s = self.announce_s = self.level_fail_warning_s = -1e9
        self.step_time_limit_s, self.test_accel_max = REQUIRED_LEVEL_TIME_S, 0.0
        self.rotation_rate = self.lean_angle = 0.0
        self._rate_filt_alpha_hz, self._rate_filt = 0.0, 0.0

    # --- gains on the attitude controller ---------------------------------------------------------
    def _load_gains(self, fc, kind: int) -> None:
        att = fc.attitude
        if kind == GAIN_TEST:
            a, t = self.axis, self.tune[self.axis]
            pid = att.rate_pid(a)
            # AC_AutoTune_Multi::load_test_gains: I at P/100, no FF, target filter or slew limit
            _set(pid, kp=t.rp, kd=0.0 if a == YAW else t.rd, ki=t.rp * 0.01, kff=0.0, filt_t_hz=0.0,
                 slew_max=0.0, **({"filt_e_hz": t.flte} if a == YAW else {}))
            att.set_angle_p(a, t.sp)
            return
        att.set_rate_ff_enabled(True if kind != GAIN_ORIGINAL else self.orig_ff_enabled)
        for a in self._enabled_axes():
            o = self.orig[a]
            g = self.tune[a] if kind == GAIN_TUNED else o
            if g.rp == 0.0:
                continue
            if kind == GAIN_INTRA_TEST:
                ki = o.rp * PI_RATIO_FOR_TESTING
            elif kind == GAIN_TUNED:
                ki = g.rp * (YAW_PI_RATIO_FINAL if a == YAW else PI_RATIO_FINAL)
            else:
                ki = o.ri
            filters = {} if kind == GAIN_TUNED else {"filt_t_hz": o.fltt, "slew_max": o.smax}
            kd = 0.0 if kind == GAIN_TUNED and a == YAW else g.rd
            _set(att.rate_pid(a), kp=g.rp, kd=kd, kff=o.rff, ki=ki, filt_e_hz=g.flte, **filters)
            att.set_angle_p(a, g.sp)
            att.set_accel_max_cdss(a, g.accel)

    # --- the state machine ----------------------------------------------------------------------------
    def _control_attitude(self, fc) -> None:
        att, now = fc.attitude, fc.time_s
        self.rotation_rate = self.lean_angle = 0.0
        sign = 1.0 if self.positive_direction else -1.0
        if self.step == WAITING_FOR_LEVEL:
            att.use_sqrt_controller = True
            roll_cd, pitch_cd = self._poshold_attitude(fc)
            att.input_euler_angle_roll_pitch_yaw(roll_cd / CD, pitch_cd / CD, self.desired_yaw_cd / CD, True)
            if not self._currently_level(fc, roll_cd, pitch_cd):
                self.step_start_s = now
            if now - self.step_start_s > REQUIRED_LEVEL_TIME_S:
                self.step, self.step_start_s = TESTING, now
                self.step_time_limit_s = TESTING_STEP_TIMEOUT_S
                self.twitch_first_iter = True
                self.test_rate_max = self.test_rate_min = self.test_angle_max = self.test_angle_min = 0.0
                self._rate_filt = self.rate_max = 0.0
                self._load_gains(fc, GAIN_TEST)
            else:
                self._load_gains(fc, GAIN_INTRA_TEST)
            est = fc.est
            rates = (est.gyro_x, est.gyro_y, est.gyro_z)
            self.abort_angle = TARGET_ANGLE_YAW_CD if self.axis == YAW else TARGET_ANGLE_RLLPIT_CD
            self.start_rate = rates[self.axis] * CD
            self.start_angle = self._angles_cd(fc)[self.axis]
            self._twitch_test_init(fc)
        elif self.step == TESTING:
            self._load_gains(fc, GAIN_TEST)
            self._twitch_test_run(fc, sign)
            if self.lean_angle <= -TARGET_MIN_ANGLE_RLLPIT_CD:    # the response went the wrong way
                self.step = WAITING_FOR_LEVEL
        else:
            att.use_sqrt_controller = True
            self._update_gains()
            if self.counter >= SUCCESS_COUNT:
                self._next_tune_type()
            self.positive_direction = not self.positive_direction   # twitch_reverse_direction
            if self.axis == YAW:
                att.input_euler_angle_roll_pitch_yaw(0.0, 0.0, self._yaw_cd(fc) / CD, False)
            self._load_gains(fc, GAIN_INTRA_TEST)
            self.step, self.step_start_s, self.level_start_s = WAITING_FOR_LEVEL, now, now
            self.step_time_limit_s = REQUIRED_LEVEL_TIME_S

    def _next_tune_type(self) -> None:
        self.counter, self.step_scaler = 0, 1.0
        t = self.tune[self.axis]
        if self.tune_type == RD_DOWN:       # the backoffs are 1.0 in 4.x: bounds only
            if self.axis == YAW:
                t.flte = max(RLPF_MIN, t.flte)
            else:
                t.rd = max(self.min_d, t.rd)
            t.rp = max(RP_MIN, t.rp)
        elif self.tune_type == RP_UP:
            t.rp = max(RP_MIN, t.rp)
        elif self.tune_type == SP_UP:
            t.sp = max(SP_MIN, t.sp * SP_BACKOFF)
            t.accel = max(Y_ACCEL_MIN if self.axis == YAW else RP_ACCEL_MIN, self.test_accel_max)
        self.tune_seq_curr += 1
        self.tune_type = TUNE_SEQUENCE[self.tune_seq_curr]
        if self.tune_type != TUNE_COMPLETE:
            return
        self.tune_seq_curr, self.tune_type = 0, TUNE_SEQUENCE[0]
        self._report_final_gains()
        self.axes_completed |= 1 << self.axis
        later = [a for a in self._enabled_axes() if a > self.axis]
        if later:
            self.axis = later[0]
        else:
            self.mode = SUCCESS
            self._say(SEV_NOTICE, "AutoTune: Success")

    def _currently_level(self, fc, roll_cd: float, pitch_cd: float) -> bool:
        now = fc.time_s
        mul = 2.0 if now - self.level_start_s > LEVEL_TIMEOUT_S else 1.0
        if now - self.level_start_s > LEVEL_WARNING_INTERVAL_S and \
                now - self.level_fail_warning_s > LEVEL_WARNING_INTERVAL_S:
            self._say(SEV_CRITICAL, "AutoTune: failing to level, please tune manually")
            self.level_fail_warning_s = now
        r, p, y = self._angles_cd(fc)
        est = fc.est
        # the rates are compared signed, as ArduPilot's check_level does
        checks = ((abs(r - roll_cd), LEVEL_ANGLE_CD), (abs(p - pitch_cd), LEVEL_ANGLE_CD),
                  (abs(_wrap_180_cd(y - self.desired_yaw_cd)), LEVEL_ANGLE_CD),
                  (est.gyro_x * CD, LEVEL_RATE_RP_CDS), (est.gyro_y * CD, LEVEL_RATE_RP_CDS),
                  (est.gyro_z * CD, LEVEL_RATE_Y_CDS))
        return all(current <= mul * maximum for current, maximum in checks)

    # --- the twitch ---------------------------------------------------------------------------------
    def _twitch_test_init(self, fc) -> None:
        att, a = fc.attitude, self.axis
        if a == YAW:
            top = max(TARGET_MIN_RATE_RLLPIT_CDS, self.step_scaler * TARGET_RATE_YAW_CDS)
            self.target_rate = min(max(att.max_rate_step_bf(a) * 0.75 * CD, TARGET_MIN_RATE_YAW_CDS), top)
            self.target_angle = min(max(att.max_angle_step_bf(a) * 0.75 * CD, TARGET_MIN_ANGLE_YAW_CD),
                                    TARGET_ANGLE_YAW_CD)
            self._rate_filt_alpha_hz = Y_FILT_FREQ_HZ
        else:
            top = max(TARGET_MIN_RATE_RLLPIT_CDS, self.step_scaler * TARGET_RATE_RLLPIT_CDS)
            self.target_rate = min(max(att.max_rate_step_bf(a) * CD, TARGET_MIN_RATE_RLLPIT_CDS), top)
            self.target_angle = min(max(att.max_angle_step_bf(a) * CD, TARGET_MIN_ANGLE_RLLPIT_CD),
                                    TARGET_ANGLE_RLLPIT_CD)
            self._rate_filt_alpha_hz = att.rate_pid(a).filt_d_hz * 2.0
        self._rate_filt = self.start_rate if self.tune_type in (SP_DOWN, SP_UP) else 0.0

    def _twitch_test_run(self, fc, sign: float) -> None:
        att, a, now = fc.attitude, self.axis, fc.time_s
        att.use_sqrt_controller = False
        att.input_rate_bf_roll_pitch_yaw(0.0, 0.0, 0.0)          # hold the current attitude target
        angle_test = self.tune_type in (SP_DOWN, SP_UP)
        if angle_test:
            if self.twitch_first_iter:
                self.twitch_first_iter = False
                step = [0.0, 0.0, 0.0]
                step[a] = sign * self.target_angle / CD
                att.input_angle_step_bf_roll_pitch_yaw(*step)
        else:
            att.set_rate_bf_target(a, (sign * self.target_rate + self.start_rate) / CD)
        est = fc.est
        gyro_cds = (est.gyro_x, est.gyro_y, est.gyro_z)[a] * CD
        ang = self._angles_cd(fc)[a]
        self.lean_angle = sign * (_wrap_180_cd(ang - self.start_angle) if a == YAW else ang - self.start_angle)
        value = sign * gyro_cds if angle_test else sign * (gyro_cds - self.start_rate)
        self._rate_filt += (value - self._rate_filt) * lowpass_alpha(fc.dt, self._rate_filt_alpha_hz)
        self.rotation_rate = rate = self._rate_filt
        elapsed = now - self.step_start_s
        if angle_test:
            self._test_angle(self.lean_angle, rate, self.target_angle * (1.0 + 0.5 * self.aggressiveness), elapsed)
            self._measure_acceleration(rate - sign * self.start_rate, elapsed)
        else:
            top = self.target_rate if self.tune_type != RP_UP else self.target_rate * (1.0 + 0.5 * self.aggressiveness)
            self._test_rate(rate, top, elapsed)
            self._measure_acceleration(rate, elapsed)
            self._abort_rate(self.lean_angle, rate)

    def _test_rate(self, rate: float, target_max: float, elapsed: float) -> None:
        if rate > self.test_rate_max:
            self.test_rate_max = self.test_rate_min = rate
        if rate < self.test_rate_min and self.test_rate_max > target_max * 0.5:
            self.test_rate_min = rate                       # bouncing back
        if self.test_rate_max < target_max * 0.75:
            self.step_time_limit_s = min(elapsed * 3.0, TESTING_STEP_TIMEOUT_S)
        if (self.test_rate_max > target_max or elapsed >= self.step_time_limit_s
                or self.test_rate_max - self.test_rate_min > self.test_rate_max * self.aggressiveness):
            self.step = UPDATE_GAINS

    def _test_angle(self, angle: float, rate: float, target_max: float, elapsed: float) -> None:
        if angle > self.test_angle_max:
            self.test_angle_max = self.test_angle_min = angle
        if angle < self.test_angle_min and self.test_angle_max > target_max * 0.5:
            self.test_angle_min = angle
        if rate > self.test_rate_max:
            self.test_rate_max = self.test_rate_min = rate
        if rate < self.test_rate_min:
            self.test_rate_min = rate
        if self.test_angle_max < target_max * 0.75:
            self.step_time_limit_s = min(elapsed * 3.0, TESTING_STEP_TIMEOUT_S)
        if (self.test_angle_max > target_max or elapsed >= self.step_time_limit_s
                or self.test_angle_max - self.test_angle_min > self.test_angle_max * self.aggressiveness):
            self.step = UPDATE_GAINS

    def _measure_acceleration(self, rate: float, elapsed: float) -> None:
        if self.rate_max < rate:
            self.rate_max = rate
            self.test_accel_max = rate / elapsed if elapsed > 0.0 else 0.0

    def _abort_rate(self, angle: float, rate: float) -> None:
        if angle >= self.abort_angle:
            if rate == self.test_rate_min and self.step_scaler > 0.5:
                self.step_scaler *= 0.9             # the angle limit came first: a smaller twitch
                self.step = WAITING_FOR_LEVEL
            else:
                self.step = UPDATE_GAINS

    # --- the gain rules (AC_AutoTune_Multi::updating_*) ----------------------------------------------
    def _update_gains(self) -> None:
        t, a = self.tune[self.axis], self.axis
        d_name, d_min, d_max = ("flte", RLPF_MIN, RLPF_MAX) if a == YAW else ("rd", self.min_d, RD_MAX)
        if self.tune_type == RD_UP:
            self._rate_d_up(t, d_name, d_min, d_max)
        elif self.tune_type == RD_DOWN:
            self._rate_d_down(t, d_name, d_min)
        elif self.tune_type == RP_UP:
            self._rate_p_up_d_down(t, d_name, d_min)
        elif self.tune_type == SP_DOWN:
            self._angle_p_down(t)
        elif self.tune_type == SP_UP:
            self._angle_p_up(t)

    def _good(self) -> None:
        """A result in the goal: it counts, unless the previous one asked to ignore it."""
        if self.ignore_next:
            self.ignore_next = False
        else:
            self.counter += 1

    def _shrink(self, t, name: str, step: float, lo: float) -> None:
        """Lower a gain by ``step``; at ``lo`` the tune type ends (it cannot go further)."""
        v = getattr(t, name)
        v -= v * step
        if v <= lo:
            v, self.counter = lo, SUCCESS_COUNT
        setattr(t, name, v)

    def _grow(self, t, name: str, step: float, hi: float) -> None:
        v = getattr(t, name)
        v += v * step
        if v >= hi:
            v, self.counter = hi, SUCCESS_COUNT
        setattr(t, name, v)

    def _peak_out_of_band(self, t, d_name: str, d_min: float) -> bool:
        """RD_UP/RD_DOWN: a peak above the target lowers P (then D); one below 80 % raises P."""
        hi, target = self.test_rate_max, self.target_rate
        if hi > target:
            t.rp -= t.rp * RP_STEP
            if t.rp < RP_MIN:
                t.rp = RP_MIN
                self._shrink(t, d_name, RD_STEP, d_min)
            return True
        if hi < target * (1.0 - D_UP_DOWN_MARGIN) and t.rp <= RP_MAX:
            t.rp = min(t.rp + t.rp * RP_STEP, RP_MAX)
            return True
        return False

    def _rate_d_up(self, t, d_name: str, d_min: float, d_max: float) -> None:
        if self._peak_out_of_band(t, d_name, d_min):
            return
        hi = self.test_rate_max
        if hi - self.test_rate_min > hi * self.aggressiveness:     # bounce back: D is high enough
            self.ignore_next = True
            self.counter += 1
        elif not self.ignore_next:
            self.counter = max(self.counter - 1, 0)
            self._grow(t, d_name, RD_STEP * 2.0, d_max)
        else:
            self.ignore_next = False

    def _rate_d_down(self, t, d_name: str, d_min: float) -> None:
        if self._peak_out_of_band(t, d_name, d_min):
            return
        hi = self.test_rate_max
        if hi - self.test_rate_min < hi * self.aggressiveness:     # no bounce back: done
            self._good()
        else:
            self.ignore_next = True
            self.counter = max(self.counter - 1, 0)
            self._shrink(t, d_name, RD_STEP, d_min)

    def _rate_p_up_d_down(self, t, d_name: str, d_min: float) -> None:
        lo, hi, target, aggr = self.test_rate_min, self.test_rate_max, self.target_rate, self.aggressiveness
        d = getattr(t, d_name)
        if hi > target * (1.0 + 0.5 * aggr):
            self.ignore_next = True
            self.counter += 1
        elif target > hi > target * (1.0 - D_UP_DOWN_MARGIN) and hi - lo > hi * aggr and d > d_min:
            self.counter = max(self.counter - 1, 0)
            setattr(t, d_name, max(d - d * RD_STEP, d_min))
            t.rp = max(t.rp - t.rp * RP_STEP, RP_MIN)
            self.positive_direction = not self.positive_direction   # cancel the change of direction
        elif not self.ignore_next:
            self.counter = max(self.counter - 1, 0)
            self._grow(t, "rp", RP_STEP, RP_MAX)
        else:
            self.ignore_next = False

    def _angle_p_down(self, t) -> None:
        if self.test_angle_max < self.target_angle * (1.0 + 0.5 * self.aggressiveness):
            self._good()
        else:
            self.ignore_next = True
            self.counter = max(self.counter - 1, 0)
            self._shrink(t, "sp", SP_STEP, SP_MIN)

    def _angle_p_up(self, t) -> None:
        aggr, amax = self.aggressiveness, self.test_angle_max
        if amax > self.target_angle * (1.0 + 0.5 * aggr) or \
                (amax > self.target_angle and self.test_rate_min < -self.test_rate_max * aggr):
            self.ignore_next = True
            self.counter += 1
        elif not self.ignore_next:
            self.counter = max(self.counter - 1, 0)
            self._grow(t, "sp", SP_STEP, SP_MAX)
        else:
            self.ignore_next = False

    # --- helpers -----------------------------------------------------------------------------------------
    def _angles_cd(self, fc):
        est = fc.est
        return est.roll * CD, est.pitch * CD, (est.yaw * CD) % 36000.0

    def _yaw_cd(self, fc) -> float:
        return self._angles_cd(fc)[2]

    def _poshold_attitude(self, fc):
        """get_poshold_attitude: up to 10 deg of lean back towards where the tune started."""
        if not self.use_poshold or not fc.est.gps_ok:
            return 0.0, 0.0
        est = fc.est
        if not self.have_position:
            self.have_position, self.start_ne_cm = True, (est.pn * 100.0, est.pe * 100.0)
        dn, de = est.pn * 100.0 - self.start_ne_cm[0], est.pe * 100.0 - self.start_ne_cm[1]
        dist = math.hypot(dn, de)
        if dist < 10.0:
            return 0.0, 0.0
        scale = min(max(1000.0 * dist / 2000.0, 0.0), 1000.0) / dist
        an, ae = dn * scale, de * scale
        cy, sy = math.cos(est.yaw), math.sin(est.yaw)
        pitch_cd = an * cy + ae * sy
        roll_cd = an * sy - ae * cy
        if dist >= 500.0:                   # drifted > 5 m: twitch across the wind
            target = math.degrees(math.atan2(de, dn)) * 100.0 + (9000.0 if self.axis == PITCH else 0.0)
            if abs(self.desired_yaw_cd - target) > 9500.0:
                target += 18000.0
            self.desired_yaw_cd = target
        return roll_cd, pitch_cd

    def _announce(self, fc) -> None:
        now = fc.time_s
        if now - self.announce_s < ANNOUNCE_INTERVAL_S:
            return
        self.announce_s = now
        self._say(SEV_INFO, f"AutoTune: {AXIS_NAMES[self.axis]} {TYPE_NAMES[self.tune_type]} "
                            f"{self.counter * (100 // SUCCESS_COUNT)}%")

    def _report_final_gains(self) -> None:
        a, t = self.axis, self.tune[self.axis]
        name = AXIS_NAMES[a]
        ri = t.rp * (YAW_PI_RATIO_FINAL if a == YAW else PI_RATIO_FINAL)
        self._say(SEV_NOTICE, f"AutoTune: {name} complete")
        self._say(SEV_NOTICE, f"AutoTune: {name} Rate: P:{t.rp:0.3f}, I:{ri:0.3f}, D:{0.0 if a == YAW else t.rd:0.4f}")
        self._say(SEV_NOTICE, f"AutoTune: {name} Angle P:{t.sp:0.3f}, Max Accel:{t.accel:0.0f}")

    def _say(self, severity: int, text: str) -> None:
        self.messages.append((severity, text))
