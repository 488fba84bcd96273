"""The motor mixer and the failed-motor filter of MotorsMatrix on their own, for four motors.

Both now live in the compiled output kernel (quad_sitl.fc.motors_kernel), which is written for
the four motors of every frame in ``motors.FRAMES``; these names stay for the callers that run
one step by itself on a MotorsMatrix's attributes (tests/test_fc_golden.py). ``m`` is the
MotorsMatrix.
"""

from __future__ import annotations

from quad_sitl.fc import motors_kernel as K


def output_armed_stabilizing_quad(m) -> None:
    """The mixer (MotorsMatrix.output_armed_stabilizing)."""
    m.output_armed_stabilizing()


def check_for_failed_motor_quad(m, alpha: float) -> None:
    """Filtered thrust per motor and the thrust balance (``alpha`` = 1 / (1 + 0.5 / dt))."""
    s = m._s
    s[K.BALANCED] = float(m.thrust_balanced)
    K.check_for_failed_motor(s, alpha)
    m.thrust_balanced = bool(s[K.BALANCED])
