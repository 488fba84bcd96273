"""AC_Loiter's per-tick arithmetic as compiled kernels over the float64 state ``s`` that the
LOITER mode owns (layout below; POSHOLD shares it through its LOITER part).

``pilot_accel``: the pilot's lean angles -> desired NE acceleration, and the predicted attitude
response to them (AC_AttitudeControl::input_shaping_rate_predictor: the attitude kernel's
input_shaping_angle with the attitude controller's gains, read from its kernel state
``att_s``) -> predicted acceleration.
``desired_velocity``: AC_Loiter::calc_desired_velocity: the desired velocity integrates the
predicted acceleration less a drag (full stick settles at LOIT_SPEED), braking after
LOIT_BRK_DELAY with the sticks centred (sqrt controller, jerk LOIT_BRK_JERK, at most
LOIT_BRK_ACCEL); it writes the path (position, velocity, acceleration) into PosControlXY's
kernel state.
Python's min/max are written out as comparisons (the same results) and ``hypot`` is
pos_xy_kernel's, equal to CPython's math.hypot to the last bit.
"""

from __future__ import annotations

import math

from quad_sitl import jit
from quad_sitl.fc import attitude_kernel as ak
from quad_sitl.fc.attitude_kernel import input_shaping_angle, sqrt_controller, wrap_pi
from quad_sitl.fc import pos_xy_kernel as xk
from quad_sitl.fc.pos_xy_kernel import GRAVITY_CMSS, _hypot, lean_angles_to_accel_xy

# --- layout of the state ``s`` ----------------------------------------------------------------
DESIRED_ACCEL, PREDICTED_ACCEL, PRED_ANGLE, PRED_RATE = 0, 2, 4, 6    # pairs: NE cm/s^2, roll/pitch rad
BRAKE_ACCEL, BRAKE_T = 8, 9                # cm/s^2; s: when the sticks were last off centre
SPEED_MAX, BRK_ACCEL, BRK_JERK, BRK_DELAY = 10, 11, 12, 13     # LOIT_SPEED (>= 20), LOIT_BRK_*
SIZE = 14


def _pilot_accel(s, att_s, roll, pitch, yaw, dt):
    """set_pilot_desired_acceleration: desired accel of the lean angles (rad), the predicted
    attitude one step on, and its acceleration."""
    s[DESIRED_ACCEL], s[DESIRED_ACCEL + 1] = lean_angles_to_accel_xy(roll, pitch, yaw)
    rate_ff = att_s[ak.RATE_FF] != 0.0
    for i in range(2):
        err = (roll if i == 0 else pitch) - s[PRED_ANGLE + i]
        if rate_ff:
            s[PRED_RATE + i] = input_shaping_angle(err, att_s[ak.INPUT_TC], att_s[ak.ACCEL_MAX + i],
                                                   s[PRED_RATE + i], dt)
        else:
            s[PRED_RATE + i] = att_s[ak.ANG_P + i] * wrap_pi(err)
        s[PRED_ANGLE + i] += s[PRED_RATE + i] * dt
    s[PREDICTED_ACCEL], s[PREDICTED_ACCEL + 1] = lean_angles_to_accel_xy(s[PRED_ANGLE], s[PRED_ANGLE + 1], yaw)


def _desired_velocity(s, xy_s, now_s, angle_max_rad, dt):
    """calc_desired_velocity: the new path (position, velocity, acceleration) of PosControlXY,
    whose kernel state ``xy_s`` holds it (and the velocity P gain of the braking)."""
    speed_max, brk_accel, brk_jerk = s[SPEED_MAX], s[BRK_ACCEL], s[BRK_JERK]
    vdx, vdy = xy_s[xk.VEL_DESIRED], xy_s[xk.VEL_DESIRED + 1]
    pilot_amax = GRAVITY_CMSS * math.tan(angle_max_rad)
    vx = vdx + s[PREDICTED_ACCEL] * dt
    vy = vdy + s[PREDICTED_ACCEL + 1] * dt
    ax, ay = s[DESIRED_ACCEL], s[DESIRED_ACCEL + 1]
    speed = _hypot(vx, vy)
    if speed > 0.0:
        ux, uy = vx / speed, vy / speed
        drag = pilot_amax * speed / speed_max
        brake = 0.0
        if ax == 0.0 and ay == 0.0:
            if now_s - s[BRAKE_T] > s[BRK_DELAY]:
                b = sqrt_controller(speed, xy_s[xk.KP] * 0.5, brk_jerk, dt)
                b = 0.0 if 0.0 > b else b
                brake = brk_accel if brk_accel < b else b
        else:
            s[BRAKE_T] = now_s
        step = brk_jerk * dt
        d = brake - s[BRAKE_ACCEL]
        d = -step if -step > d else d
        s[BRAKE_ACCEL] += step if step < d else d
        brake_accel = s[BRAKE_ACCEL]
        ax -= ux * brake_accel
        ay -= uy * brake_accel
        speed = speed - (drag + brake_accel) * dt
        speed = 0.0 if 0.0 > speed else speed
        vx, vy = ux * speed, uy * speed
    elif ax != 0.0 or ay != 0.0:
        s[BRAKE_T] = now_s
    if speed > speed_max:
        vx, vy = vx * speed_max / speed, vy * speed_max / speed
    xy_s[xk.POS_TARGET] += vx * dt
    xy_s[xk.POS_TARGET + 1] += vy * dt
    xy_s[xk.VEL_DESIRED], xy_s[xk.VEL_DESIRED + 1] = vx, vy
    xy_s[xk.ACCEL_DESIRED], xy_s[xk.ACCEL_DESIRED + 1] = ax, ay


pilot_accel = jit.kernel(_pilot_accel)
desired_velocity = jit.kernel(_desired_velocity)
