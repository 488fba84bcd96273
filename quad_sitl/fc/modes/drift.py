"""DRIFT (ArduCopter/mode_drift.cpp): flown like a car. Needs GPS.

The roll stick turns (yaw rate = roll stick x ACRO_Y_RATE, less at speed: x (1 - v_fwd / 50 m/s)),
the bank follows from the sideways velocity so the turn is coordinated (roll = -8 x the
sideways-velocity error, cdeg per cm/s, velocities capped at 5.6 m/s), the yaw stick asks for a
sideways slide (filtered 0.96/0.04 per tick, 1 cm/s per 8 cdeg of stick); the pitch stick leans
(ANGLE_MAX) and, released, brakes: pitch = forward velocity x a gain ramping 0.03 per tick to 8.
Throttle: the pilot's (manual, with angle boost) plus an assist against vertical speed
(-0.0018 per cm/s, at most 0.3) strongest at mid stick and gone outside 0.213..0.787.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from quad_sitl.fc.modes.nav_base import NavMode

SPEEDGAIN = 8.0           # DRIFT_SPEEDGAIN
SPEEDLIMIT = 560.0        # cm/s: DRIFT_SPEEDLIMIT
THR_ASSIST_GAIN = 0.0018  # DRIFT_THR_ASSIST_GAIN
THR_ASSIST_MAX = 0.3
THR_MIN, THR_MAX = 0.213, 0.787
BRAKE_STEP = 0.03
CD = math.pi / 18000.0


def throttle_assist(climb_cms: float, pilot_throttle: float) -> float:
    """ModeDrift::get_throttle_assist."""
    assist = 0.0
    if THR_MIN < pilot_throttle < THR_MAX:
        assist = min(max(1.2 - abs(pilot_throttle - 0.5) / 0.24, 0.0), 1.0) * -THR_ASSIST_GAIN * climb_cms
        assist = min(max(assist, -THR_ASSIST_MAX), THR_ASSIST_MAX)
    return min(max(pilot_throttle + assist, 0.0), 1.0)


class Drift(NavMode):
    number = M.DRIFT
    name = M.MODES[M.DRIFT]

    def __init__(self):
        super().__init__()
        self.braker = 0.0
        self.roll_input = 0.0

    def run(self, fc) -> None:
        if self.ekf_failsafe(fc):
            return
        rc, att, est = fc.rc, fc.attitude, fc.est
        amax = att.lean_angle_max_rad()
        roll, pitch = rc.get_pilot_desired_lean_angles(amax, amax)
        roll_cd, pitch_cd = roll / CD, pitch / CD
        cy, sy = math.cos(est.yaw), math.sin(est.yaw)
        vn, ve = est.vn * 100.0, est.ve * 100.0
        roll_vel = ve * cy - vn * sy                   # rightwards, cm/s
        pitch_vel = ve * sy + vn * cy                  # forwards
        fwd = min(abs(pitch_vel), 2000.0)
        yaw_rate_cds = roll_cd * (1.0 - fwd / 5000.0) * float(fc.params.get("ACRO_Y_RATE")) / 45.0
        roll_vel = min(max(roll_vel, -SPEEDLIMIT), SPEEDLIMIT)
        pitch_vel = min(max(pitch_vel, -SPEEDLIMIT), SPEEDLIMIT)
        self.roll_input = self.roll_input * 0.96 + rc.yaw_in * 0.04
        roll_cd = min(max((roll_vel - self.roll_input / SPEEDGAIN) * -SPEEDGAIN, -4500.0), 4500.0)
        if pitch_cd == 0.0:                            # sticks released: brake
            self.braker = min(self.braker + BRAKE_STEP, SPEEDGAIN)
            pitch_cd = pitch_vel * self.braker
        else:
            self.braker = 0.0
        thr = rc.get_pilot_desired_throttle(fc.motors.get_throttle_hover())
        thr = self.manual_spool_and_resets(fc, thr)
        att.input_euler_angle_roll_pitch_euler_rate_yaw(roll_cd * CD, pitch_cd * CD, yaw_rate_cds * CD)
        if thr > 0.0:
            thr = throttle_assist(est.climb_m_s * 100.0, thr)
        att.set_throttle_out(thr, True, float(fc.params.get("PILOT_THR_FILT")))
