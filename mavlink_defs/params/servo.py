"""Servo/motor output channels SERVO1..16_ (SRV_Channel): what each PWM output carries.

One row template (``_output``) gives all 16 channels. Outputs 1..4 are wired to the simulated
motors 1..4; SERVOn_FUNCTION picks what an output carries (fc/servo_out.py):
0 = disabled (no pulses, 0 on SERVO_OUTPUT_RAW), 1 = RC pass-through of the same input channel,
33..36 = motor 1..4 (PWM range MOT_PWM_MIN/MAX; MIN/MAX/TRIM/REVERSED do not apply, as in
ArduPilot), 51..66 = RC input 1..16 passed through, 140..155 = RC input 1..16 scaled onto
this output's MIN/TRIM/MAX (REVERSED applies). Other functions are not emulated: such an
output holds SERVOn_TRIM.
"""

from mavlink_defs.params.param import Param as P

GROUP = "Servo outputs (SERVOn_)"

NUM_OUTPUTS = 16
MOTOR_FUNCTION_1 = 33  # SRV_Channel::k_motor1; k_motor2..4 follow


def _output(n: int) -> tuple:
    function = MOTOR_FUNCTION_1 + n - 1 if n <= 4 else 0
    what = f"motor {n}" if n <= 4 else "free"
    return (
        P(f"SERVO{n}_MIN", "INT16", 1100, 800, 2200, "PWM", f"output {n} minimum PWM (scaled functions)"),
        P(f"SERVO{n}_MAX", "INT16", 1900, 800, 2200, "PWM", f"output {n} maximum PWM (scaled functions)"),
        P(f"SERVO{n}_TRIM", "INT16", 1500, 800, 2200, "PWM",
          f"output {n} centre PWM (scaled functions; held by functions that are not emulated)"),
        P(f"SERVO{n}_REVERSED", "INT8", 0, 0, 1, "", f"output {n} reversed (scaled functions)"),
        P(f"SERVO{n}_FUNCTION", "INT16", function, -1, 187, "",
          f"output {n} function (default: {what}): 0 = disabled, 1 = RC pass-through, 33..36 = motor 1..4, "
          "51..66 = RCIN1..16, 140..155 = RCIN1..16 scaled"),
    )


PARAMS = sum((_output(n) for n in range(1, NUM_OUTPUTS + 1)), ())
