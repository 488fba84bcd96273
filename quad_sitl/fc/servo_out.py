"""The 16 PWM outputs (ArduPilot SRV_Channels): what each output carries, per SERVOn_FUNCTION.

``output(motor_pwm, rc_in)`` runs at the end of every FC tick and returns the PWMs of the
outputs wired to the simulated motors (outputs 1..4 drive motors 1..4). ``outputs_us()`` gives all
16 for SERVO_OUTPUT_RAW. As SRV_Channel does:
- 33..36 (motor 1..4) and the pass-throughs (1 = same input channel, 51..66 = RCIN1..16) write
  the PWM unchanged: SERVOn_MIN/MAX/TRIM/REVERSED do not apply (the motor range is MOT_PWM_MIN/MAX);
- 140..155 (RCIN1..16 scaled) put the input's -4500..4500 (RCn dead zone and trim) onto
  SERVOn_MIN/TRIM/MAX, mirrored by SERVOn_REVERSED (pwm_from_angle);
- 0 (disabled) sends no pulses: 0 us (as 4.5.7 SITL reports unassigned outputs);
- any other function is not emulated and holds SERVOn_TRIM.
With the default map (motors on 1..4, nothing else assigned) ``output`` returns the motor PWMs
as they are.
"""

from __future__ import annotations

from mavlink_defs.params import group
from mavlink_defs.params.servo import MOTOR_FUNCTION_1, NUM_OUTPUTS
from quad_sitl.fc.rc_input import ROLL_PITCH_YAW_INPUT_MAX, RcChannel

F_DISABLED, F_RC_PASSTHRU = 0, 1
F_RCIN1, F_RCIN1_SCALED = 51, 140
NUM_MOTORS = 4
PARAM_GROUP = group("SERVO", "RC")      # what _load reads: SERVOn_*, RCn_* of the scaled pass-throughs


class _Output:
    """One output's source: ('motor', i) | ('rc', channel index) | ('scaled', RcChannel) | ('fixed', pwm)."""

    __slots__ = ("kind", "arg", "lo", "trim", "hi", "rev")

    def __init__(self, params, n: int):
        g = lambda s: int(params.get(f"SERVO{n}_{s}"))  # noqa: E731
        f = g("FUNCTION")
        self.lo, self.trim, self.hi, self.rev = g("MIN"), g("TRIM"), g("MAX"), bool(g("REVERSED"))
        if MOTOR_FUNCTION_1 <= f < MOTOR_FUNCTION_1 + NUM_MOTORS:
            self.kind, self.arg = "motor", f - MOTOR_FUNCTION_1
        elif f == F_RC_PASSTHRU:
            self.kind, self.arg = "rc", n - 1
        elif F_RCIN1 <= f < F_RCIN1 + 16:
            self.kind, self.arg = "rc", f - F_RCIN1
        elif F_RCIN1_SCALED <= f < F_RCIN1_SCALED + 16:
            self.kind, self.arg = "scaled", RcChannel(params, f - F_RCIN1_SCALED + 1)
        else:
            self.kind, self.arg = "fixed", 0 if f == F_DISABLED else self.trim

    def pwm(self, motor_pwm, rc_in) -> float:
        kind = self.kind
        if kind == "motor":
            return motor_pwm[self.arg]
        if kind == "rc":
            return rc_in[self.arg]
        if kind == "scaled":
            return self.from_angle(self.arg.angle(rc_in[self.arg.n - 1]))
        return self.arg

    def from_angle(self, angle: float) -> int:
        """SRV_Channel::pwm_from_angle with a +-4500 range."""
        high = ROLL_PITCH_YAW_INPUT_MAX
        if self.rev:
            angle = -angle
        angle = min(max(angle, -high), high)
        if angle > 0:
            return int(self.trim + angle * (self.hi - self.trim) / high)
        return int(self.trim - (-angle) * (self.trim - self.lo) / high)


class ServoOutputs:
    def __init__(self, params):
        self.params = params
        self._motor_pwm = [0.0] * NUM_MOTORS
        self._rc_in = [0] * 16
        self._set_by_command: dict[int, int] = {}
        self._load()
        params.subscribe_group(PARAM_GROUP, self._load)

    def _load(self) -> None:
        self._outs = [_Output(self.params, n) for n in range(1, NUM_OUTPUTS + 1)]
        for n, pwm in self._set_by_command.items():        # DO_SET_SERVO values stay
            if self._outs[n - 1].kind == "fixed":
                self._outs[n - 1].arg = pwm
        # the default map: outputs 1..4 carry motors 1..4 unchanged
        self._identity = all(o.kind == "motor" and o.arg == i for i, o in enumerate(self._outs[:NUM_MOTORS]))

    def output(self, motor_pwm, rc_in) -> list:
        """PWM of outputs 1..4 (the motors' wires) for this tick's motor PWMs and RC input."""
        self._motor_pwm, self._rc_in = motor_pwm, rc_in
        if self._identity:
            return motor_pwm
        return [float(o.pwm(motor_pwm, rc_in)) for o in self._outs[:NUM_MOTORS]]

    def set_servo(self, n: int, pwm_us: int) -> bool:
        """DO_SET_SERVO (ServoRelayEvents::do_set_servo): only an output carrying no function
        (SERVOn_FUNCTION 0 or not emulated) takes a fixed PWM; False when output n is in use."""
        if not 1 <= n <= NUM_OUTPUTS or self._outs[n - 1].kind != "fixed":
            return False
        self._set_by_command[n] = int(pwm_us)
        self._outs[n - 1].arg = int(pwm_us)
        return True

    def outputs_us(self) -> list[int]:
        """All 16 outputs of the last tick, us (0 = no pulses)."""
        return [int(round(o.pwm(self._motor_pwm, self._rc_in))) for o in self._outs]
