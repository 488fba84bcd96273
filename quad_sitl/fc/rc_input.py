"""Pilot input as ArduCopter reads it (RC_Channel, radio.cpp, mode.cpp, AP_Math/control.cpp).

Channels are 16 PWM values (us); 0 means "no pulse". RCMAP_* picks the roll/pitch/throttle/yaw
channels. Roll, pitch and yaw are ANGLE channels: ``control_in`` in -4500..4500 with a dead
zone RCn_DZ around RCn_TRIM (``norm`` is the same as -1..1). Throttle is a RANGE channel:
0..1000 above RCn_MIN + RCn_DZ. RCn_REVERSED flips a channel.

The pilot-demand helpers reproduce ArduCopter's shapes:
- lean angles: stick -> tan(angle) thrust vector, circular limit, -> euler (rc_input_to_roll_pitch)
- yaw rate: PILOT_Y_RATE x input_expo(stick, PILOT_Y_EXPO)
- throttle: piecewise-linear around mid stick, then a cubic expo that puts MOT_THST_HOVER at
  mid stick (Mode::get_pilot_desired_throttle)
- climb rate: THR_DZ dead band around mid stick, PILOT_SPEED_UP / PILOT_SPEED_DN outside

The radio failsafe follows radio.cpp: three consecutive throttle PWMs below FS_THR_VALUE set
it (only once a receiver has been seen or while armed), three good ones clear it.
"""

from __future__ import annotations

import math

from mavlink_defs.params import group

ROLL_PITCH_YAW_INPUT_MAX = 4500.0
THROTTLE_RANGE = 1000
FS_COUNTER = 3                 # radio.cpp: low throttle samples before the failsafe
SWITCH_DEBOUNCE_S = 0.2        # RC_Channel SWITCH_DEBOUNCE_TIME_MS
THROTTLE_ZERO_DEBOUNCE_S = 0.4  # radio.cpp THROTTLE_ZERO_DEBOUNCE_TIME_MS
# Mode switch PWM bands (RC_Channel::read_mode_switch): upper edges of positions 0..4.
MODE_SWITCH_EDGES = (1231, 1361, 1491, 1621, 1750)
# what _refresh reads (RC: RCn_* of the mapped channels and RCMAP_*)
PARAM_GROUP = group("RC", "FLTMODE_CH", "FS_THR_", "THR_DZ", "PILOT_SPEED_", "PILOT_Y_")


def input_expo(x: float, expo: float) -> float:
    """AP_Math input_expo: (1-e) x / (1 - e|x|), identity for e >= 0.95."""
    x = -1.0 if x < -1.0 else 1.0 if x > 1.0 else x
    if expo < 0.95:
        return (1.0 - expo) * x / (1.0 - expo * abs(x))
    return x


def stick_lean(roll_in: float, pitch_in: float, angle_max_deg: float) -> tuple:
    """The part of rc_input_to_roll_pitch that depends only on the sticks and ANGLE_MAX (deg):
    (angle max, thrust-vector x and y, their length, roll, pitch unlimited, tan(angle max))."""
    amax = 85.0 if 85.0 < angle_max_deg else angle_max_deg
    k = math.radians(amax)
    tx = -math.tan(k * pitch_in)
    ty = math.tan(k * roll_in)
    pitch = -math.atan(tx)
    n = math.hypot(tx, ty)
    roll = math.atan(math.cos(pitch) * ty)
    return amax, tx, ty, n, roll, pitch, math.tan(k)


def limit_lean(lean: tuple, angle_limit_deg: float):
    """(roll, pitch) rad of a ``stick_lean`` with the thrust vector cut to the lean limit
    (clamped to 10 deg .. ANGLE_MAX)."""
    amax, tx, ty, n, roll, pitch, tan_amax = lean
    lim = 10.0 if 10.0 > angle_limit_deg else angle_limit_deg
    lim = tan_amax if amax < lim else math.tan(math.radians(lim))
    if n > lim:
        tx *= lim / n
        ty *= lim / n
        pitch = -math.atan(tx)
        roll = math.atan(math.cos(pitch) * ty)
    return roll, pitch


def rc_input_to_roll_pitch(roll_in: float, pitch_in: float, angle_max_deg: float,
                           angle_limit_deg: float):
    """Normalised sticks -> (roll, pitch) rad. Sticks set the thrust vector's horizontal
    components (tan of the angle) so a diagonal stick leans no further than angle_limit."""
    return limit_lean(stick_lean(roll_in, pitch_in, angle_max_deg), angle_limit_deg)


class _Channel:
    """Calibration of one input channel (RCn_MIN/TRIM/MAX/DZ/REVERSED)."""

    __slots__ = ("n", "rmin", "rtrim", "rmax", "dz", "rev")

    def __init__(self, params, n: int):
        self.n = n
        self.rmin = int(params.get(f"RC{n}_MIN"))
        self.rtrim = int(params.get(f"RC{n}_TRIM"))
        self.rmax = int(params.get(f"RC{n}_MAX"))
        self.dz = int(params.get(f"RC{n}_DZ"))
        self.rev = bool(params.get(f"RC{n}_REVERSED"))

    def angle(self, pwm: int) -> int:
        """pwm_to_angle_dz_trim: -4500..4500 (integer, truncated as the C code does)."""
        r = min(max(pwm, self.rmin), self.rmax)
        hi, lo = self.rtrim + self.dz, self.rtrim - self.dz
        sign = -1 if self.rev else 1
        if r > hi and self.rmax != hi:
            return sign * int(4500 * (r - hi) / (self.rmax - hi))
        if r < lo and lo != self.rmin:
            return sign * int(4500 * (r - lo) / (lo - self.rmin))
        return 0

    def range(self, pwm: int) -> int:
        """pwm_to_range_dz: 0..1000 above RCn_MIN + RCn_DZ."""
        r = min(max(pwm, self.rmin), self.rmax)
        if self.rev:
            r = self.rmax - (r - self.rmin)
        low = self.rmin + self.dz
        if r > low and self.rmax != low:
            return int(THROTTLE_RANGE * (r - low) / (self.rmax - low))
        return 0

    def range_mid(self) -> int:
        """get_control_mid: the control_in of the middle of the PWM range."""
        low = self.rmin + self.dz
        if self.rmax == low:
            return 500
        return int(THROTTLE_RANGE * ((self.rmin + self.rmax) // 2 - low) / (self.rmax - low))


class RcInput:
    """Reads the RC channels once per tick and answers the pilot-demand questions."""
    # CPython 3.11 keeps more than 30 instance attributes in a plain dict (slower loads and
    # stores); the attributes set in __init__ are slots. __dict__ stays for anything else.
    __slots__ = ("params", "roll_in", "pitch_in", "yaw_in", "roll", "pitch", "yaw", "throttle_in",
                 "throttle_pwm", "channels", "has_seen_rc", "failsafe", "_fs_counter", "throttle_zero", "_t",
                 "_last_nonzero_t", "_sw_current", "_sw_debounce", "_sw_edge_t", "_raw", "_sw_pos", "_lean_key",
                 "ch_roll", "ch_pitch", "ch_thr", "ch_yaw", "fltmode_ch", "fs_thr_enable", "fs_thr_value",
                 "thr_dz", "speed_up", "speed_dn", "y_rate", "y_expo", "throttle_mid", "_lean", "_lean_rp", "_lean_free", "_yaw_rate",
                 "_climb", "__dict__")


    def __init__(self, params):
        self.params = params
        self.roll_in = self.pitch_in = self.yaw_in = 0      # control_in, -4500..4500
        self.roll = self.pitch = self.yaw = 0.0             # normalised -1..1 (with dead zone)
        self.throttle_in = 0                                # control_in, 0..1000
        self.throttle_pwm = 0
        self.channels = [0] * 16
        self.has_seen_rc = False       # rc().has_ever_seen_rc_input()
        self.failsafe = False          # failsafe.radio
        self._fs_counter = 0
        self.throttle_zero = True      # ap.throttle_zero (debounced)
        self._t = 0.0
        self._last_nonzero_t = -1e9
        self._sw_current = -1          # mode switch position (-1 = not read yet)
        self._sw_debounce = -1
        self._sw_edge_t = 0.0
        self._raw = None               # the channels last decoded (decoding is skipped while equal)
        self._sw_pos = None            # switch position of those channels (None: no valid signal)
        self._lean_key = None          # get_pilot_desired_lean_angles: ANGLE_MAX of the cache (None: stale)
        self._yaw_rate = self._climb = None   # pilot yaw rate / climb rate of the decoded sticks
        self._refresh()
        params.subscribe_group(PARAM_GROUP, self._refresh)

    def _refresh(self) -> None:
        p = self.params
        self.ch_roll = _Channel(p, int(p.get("RCMAP_ROLL")))
        self.ch_pitch = _Channel(p, int(p.get("RCMAP_PITCH")))
        self.ch_thr = _Channel(p, int(p.get("RCMAP_THROTTLE")))
        self.ch_yaw = _Channel(p, int(p.get("RCMAP_YAW")))
        self.fltmode_ch = int(p.get("FLTMODE_CH"))
        self.fs_thr_enable = int(p.get("FS_THR_ENABLE"))
        self.fs_thr_value = float(p.get("FS_THR_VALUE"))
        self.thr_dz = min(max(int(p.get("THR_DZ")), 0), 400)
        self.speed_up = float(p.get("PILOT_SPEED_UP"))
        dn = float(p.get("PILOT_SPEED_DN"))
        self.speed_dn = abs(dn) if dn != 0.0 else abs(self.speed_up)
        self.y_rate = float(p.get("PILOT_Y_RATE"))
        self.y_expo = float(p.get("PILOT_Y_EXPO"))
        self.throttle_mid = self.ch_thr.range_mid() or 500
        self._raw = self._lean_key = self._yaw_rate = self._climb = None

    # --- per-tick read -------------------------------------------------------------------
    def read(self, channels, dt: float, armed: bool) -> None:
        """Decode the channels (radio.cpp read_radio); ``armed`` gates the failsafe."""
        self._t = t = self._t + dt
        # the sticks rarely move between ticks: decode only when the channels changed
        raw = self._raw
        if raw is None or type(channels) is not type(raw) or channels != raw:
            self._decode(channels)
        thr_pwm = self.throttle_pwm
        if thr_pwm > 0:
            self.has_seen_rc = True
        if thr_pwm >= self.fs_thr_value and self._fs_counter == 0 and self.fs_thr_enable != 0:
            self.failsafe = False           # _update_failsafe's usual outcome: good signal
        else:
            self._update_failsafe(thr_pwm, armed)
        # ap.throttle_zero: immediately false on throttle, true after 400 ms at zero
        if self.throttle_in > 0:
            self._last_nonzero_t = t
            self.throttle_zero = False
        elif t - self._last_nonzero_t > THROTTLE_ZERO_DEBOUNCE_S:
            self.throttle_zero = True

    def _decode(self, channels) -> None:
        """The stateless part of ``read``: channel values -> control_in and normalised sticks."""
        self._raw = channels[:] if type(channels) in (list, tuple) else None
        ch = list(channels[:16])
        if len(ch) < 16:
            ch.extend([0] * (16 - len(ch)))
        self.channels = ch
        thr_pwm = self._pwm(self.ch_thr.n)
        self.throttle_pwm = thr_pwm
        self.roll_in = self.ch_roll.angle(self._pwm(self.ch_roll.n, 1500))
        self.pitch_in = self.ch_pitch.angle(self._pwm(self.ch_pitch.n, 1500))
        self.yaw_in = self.ch_yaw.angle(self._pwm(self.ch_yaw.n, 1500))
        # no pulses: throttle reads as RCn_MIN (control_in 0), as a receiver without signal
        self.throttle_in = self.ch_thr.range(thr_pwm if thr_pwm > 0 else self.ch_thr.rmin)
        k = 1.0 / ROLL_PITCH_YAW_INPUT_MAX
        self.roll, self.pitch, self.yaw = self.roll_in * k, self.pitch_in * k, self.yaw_in * k
        self._yaw_rate = self._climb = self._lean_key = None   # the pilot demands of these sticks
        pos = None
        if self.fltmode_ch > 0:
            pwm = self._pwm(self.fltmode_ch)
            if 900 < pwm < 2200:           # else no signal or out of range: keep the mode
                pos = 5
                for i, edge in enumerate(MODE_SWITCH_EDGES):
                    if pwm < edge:
                        pos = i
                        break
        self._sw_pos = pos

    def _pwm(self, n: int, missing: int = 0) -> int:
        v = int(self.channels[n - 1]) if 1 <= n <= 16 else 0
        return v if v > 0 else missing

    def _update_failsafe(self, thr_pwm: int, armed: bool) -> None:
        if self.fs_thr_enable == 0:
            self.failsafe = False
            self._fs_counter = 0
            return
        if thr_pwm < self.fs_thr_value:
            if self.failsafe or not (self.has_seen_rc or armed):
                return
            self._fs_counter = min(self._fs_counter + 1, FS_COUNTER)
            if self._fs_counter >= FS_COUNTER:
                self.failsafe = True
        else:
            self._fs_counter = max(self._fs_counter - 1, 0)
            if self._fs_counter == 0:
                self.failsafe = False

    def read_mode_switch(self):
        """New switch position 0..5 once it has been stable for 200 ms, else None."""
        pos = self._sw_pos             # decoded with the channels (None: off, no signal, out of range)
        if pos is None:
            return None
        if pos == self._sw_current:
            self._sw_debounce = pos
            return None
        if pos != self._sw_debounce:
            self._sw_debounce = pos
            self._sw_edge_t = self._t
            return None
        if self._t - self._sw_edge_t >= SWITCH_DEBOUNCE_S - 1e-9:
            self._sw_current = pos
            return pos
        return None

    # --- pilot demands ----------------------------------------------------------------------
    def no_input(self) -> bool:
        return self.failsafe or not self.has_seen_rc

    def get_pilot_desired_lean_angles(self, angle_max_rad: float, angle_limit_rad: float):
        """(roll, pitch) rad from the sticks; ANGLE_MAX at full stick, circular limit."""
        if self.failsafe or not self.has_seen_rc:          # no_input()
            return 0.0, 0.0
        if angle_max_rad != self._lean_key:
            self._stick_lean(angle_max_rad)
        if self._lean_free:
            return self._lean_rp
        return limit_lean(self._lean, math.degrees(angle_limit_rad))

    def pilot_lean_angles(self, att):
        """get_pilot_desired_lean_angles(ANGLE_MAX, alt-hold lean limit) of the attitude
        controller ``att``; the limit is only asked for when the sticks may exceed it."""
        if self.failsafe or not self.has_seen_rc:          # no_input()
            return 0.0, 0.0
        angle_max_rad = att.lean_angle_max_rad()
        if angle_max_rad != self._lean_key:
            self._stick_lean(angle_max_rad)
        if self._lean_free:
            return self._lean_rp
        return limit_lean(self._lean, math.degrees(att.get_althold_lean_angle_max_rad()))

    def _stick_lean(self, angle_max_rad: float) -> None:
        """stick_lean cached until the next decode or ANGLE_MAX change (in ALT_HOLD the limit
        moves every tick, the sticks rarely)."""
        self._lean_key = angle_max_rad
        self._lean = lean = stick_lean(self.roll, self.pitch, math.degrees(angle_max_rad))
        amax, n = lean[0], lean[3]
        self._lean_rp = (lean[4], lean[5])
        # below tan(min(ANGLE_MAX, 10 deg)) no limit can cut the lean (the limit is >= 10 deg)
        self._lean_free = n <= (math.tan(math.radians(amax if amax < 10.0 else 10.0)) if amax > 0.0 else 0.0)

    def get_pilot_desired_yaw_rate(self) -> float:
        """rad/s: PILOT_Y_RATE at full stick, shaped by PILOT_Y_EXPO."""
        if self.failsafe or not self.has_seen_rc:          # no_input()
            return 0.0
        r = self._yaw_rate              # a function of the decoded stick and the parameters only
        if r is None:
            r = self._yaw_rate = math.radians(self.y_rate) * input_expo(self.yaw, self.y_expo)
        return r

    def get_pilot_desired_throttle(self, thr_hover: float, mid_stick: float = 0.0) -> float:
        """0..1 throttle for manual-throttle modes; mid stick gives ``thr_hover``."""
        mid = mid_stick if mid_stick > 0.0 else float(self.throttle_mid)
        if mid <= 0.0:
            mid = 500.0
        tc = min(max(self.throttle_in, 0), THROTTLE_RANGE)
        if tc < mid:
            t_in = tc * 0.5 / mid
        else:
            t_in = 0.5 + (tc - mid) * 0.5 / (THROTTLE_RANGE - mid)
        # cubic expo chosen so that t_in = 0.5 maps onto the hover throttle
        expo = min(max(-(thr_hover - 0.5) / 0.375, -0.5), 1.0)
        return t_in * (1.0 - expo) + expo * t_in * t_in * t_in

    def get_pilot_desired_climb_rate(self, throttle_control=None) -> float:
        """cm/s (up positive): zero inside THR_DZ around mid stick."""
        if self.failsafe or not self.has_seen_rc:          # no_input()
            return 0.0
        if throttle_control is None:    # the decoded stick: cached until the next decode
            c = self._climb
            if c is None:
                c = self._climb = self._climb_rate(self.throttle_in)
            return c
        return self._climb_rate(throttle_control)

    def _climb_rate(self, throttle_control) -> float:
        tc = float(throttle_control)
        tc = min(max(tc, 0.0), float(THROTTLE_RANGE))
        mid = float(self.throttle_mid)
        top, bottom = mid + self.thr_dz, mid - self.thr_dz
        if tc < bottom:
            return self.speed_dn * (tc - bottom) / bottom if bottom > 0.0 else 0.0
        if tc > top:
            return self.speed_up * (tc - top) / (THROTTLE_RANGE - top)
        return 0.0
