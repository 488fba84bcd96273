"""FLIP (ArduCopter/mode_flip.cpp): one 360 deg roll or pitch flip, then back to the mode it
came from.

Entry (else "Mode change to FLIP failed: init failed"): from ACRO, STABILIZE or ALT_HOLD,
armed and flying, roll stick under 40 deg, throttle above zero in ACRO/STABILIZE. Direction
from the sticks at entry: pitch stick back (> 300 cd) flips backwards, forward (< -300) forwards,
else a roll to the right (roll stick >= 0) or the left. The attitude at entry (within ANGLE_MAX)
and heading are kept for the recovery.
  START    400 deg/s body rate on the flip axis, throttle + 0.2, until 45 deg of flip angle
  ROLL     400 deg/s roll, throttle - 0.24, until the roll comes back round into (-90, 45) deg
  PITCH_A  400 deg/s pitch, throttle - 0.24, until the vehicle is upside down (|roll| > 90 deg)
  PITCH_B  the same until |roll| < 90 deg and the flip angle is above -45 deg
  RECOVER  the entry attitude as angle targets, throttle + 0.2; within 5 deg of it the
           previous mode returns (ModeReason FLIP_COMPLETE)
  ABANDON  disarmed, a stick past 40 deg or 2.5 s: back to the previous mode at once
The throttle is the pilot's (as STABILIZE, without angle boost) plus those steps.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from quad_sitl.fc.modes.base import Mode
from quad_sitl.fc.motors import DesiredSpoolState

ROTATION_RATE = math.radians(400.0)    # FLIP_ROTATION_RATE
TIMEOUT_S = 2.5                        # FLIP_TIMEOUT_MS
RECOVERY_ANGLE_DEG = 5.0               # FLIP_RECOVERY_ANGLE
THR_INC, THR_DEC = 0.20, 0.24          # FLIP_THR_INC / FLIP_THR_DEC
STICK_LIMIT_CD = 4000
DIR_STICK_CD = 300
START, ROLL, PITCH_A, PITCH_B, RECOVER, ABANDON = "start", "roll", "pitch_a", "pitch_b", "recover", "abandon"
FROM_MODES = (M.ACRO, M.STABILIZE, M.ALT_HOLD)


class Flip(Mode):
    number = M.FLIP
    name = M.MODES[M.FLIP]
    allows_arming = False
    needs_flight = True

    def __init__(self):
        super().__init__()
        self.state = START
        self.roll_dir = self.pitch_dir = 0
        self.orig_mode = M.STABILIZE
        self.orig_attitude = (0.0, 0.0, 0.0)
        self.start_s = 0.0

    def init(self, fc, ignore_checks: bool) -> bool:
        rc = fc.rc
        if fc.mode.number not in FROM_MODES:
            return False
        if fc.mode.number in (M.ACRO, M.STABILIZE) and rc.throttle_zero:
            return False
        if abs(rc.roll_in) >= STICK_LIMIT_CD or not fc.armed or fc.land_complete:
            return False
        self.orig_mode = fc.mode.number
        self.state, self.start_s = START, fc.time_s
        self.roll_dir = self.pitch_dir = 0
        if rc.pitch_in > DIR_STICK_CD:
            self.pitch_dir = 1                   # FLIP_PITCH_BACK
        elif rc.pitch_in < -DIR_STICK_CD:
            self.pitch_dir = -1                  # FLIP_PITCH_FORWARD
        else:
            self.roll_dir = 1 if rc.roll_in >= 0 else -1
        amax = fc.attitude.lean_angle_max_rad()
        est = fc.est
        self.orig_attitude = (min(max(est.roll, -amax), amax), min(max(est.pitch, -amax), amax), est.yaw)
        return True

    def _back(self, fc) -> None:
        if not fc.set_mode(self.orig_mode, reason="flip_complete")[0]:
            fc.set_mode(M.STABILIZE, reason="unknown")

    def run(self, fc) -> None:
        rc, att, est = fc.rc, fc.attitude, fc.est
        if (not fc.armed or abs(rc.roll_in) >= STICK_LIMIT_CD or abs(rc.pitch_in) >= STICK_LIMIT_CD
                or fc.time_s - self.start_s > TIMEOUT_S):
            self.state = ABANDON
        throttle = rc.get_pilot_desired_throttle(fc.motors.get_throttle_hover())
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        roll_deg, pitch_deg = math.degrees(est.roll), math.degrees(est.pitch)
        flip_deg = roll_deg * self.roll_dir if self.roll_dir else pitch_deg * self.pitch_dir
        st = self.state
        if st == START:
            att.input_rate_bf_roll_pitch_yaw(ROTATION_RATE * self.roll_dir, ROTATION_RATE * self.pitch_dir, 0.0)
            throttle += THR_INC
            if flip_deg >= 45.0:
                self.state = ROLL if self.roll_dir else PITCH_A
        elif st == ROLL:
            att.input_rate_bf_roll_pitch_yaw(ROTATION_RATE * self.roll_dir, 0.0, 0.0)
            throttle = max(throttle - THR_DEC, 0.0)
            if -90.0 < flip_deg < 45.0:
                self.state = RECOVER
        elif st in (PITCH_A, PITCH_B):
            att.input_rate_bf_roll_pitch_yaw(0.0, ROTATION_RATE * self.pitch_dir, 0.0)
            throttle = max(throttle - THR_DEC, 0.0)
            if st == PITCH_A and abs(roll_deg) > 90.0 and flip_deg > 45.0:
                self.state = PITCH_B
            elif st == PITCH_B and abs(roll_deg) < 90.0 and flip_deg > -45.0:
                self.state = RECOVER
        elif st == RECOVER:
            att.input_euler_angle_roll_pitch_yaw(*self.orig_attitude, False)
            throttle += THR_INC
            i = 0 if self.roll_dir else 1
            if abs(math.degrees(self.orig_attitude[i] - (est.roll, est.pitch)[i])) <= RECOVERY_ANGLE_DEG:
                self._back(fc)
        else:
            self._back(fc)
        att.set_throttle_out(throttle, False, float(fc.params.get("PILOT_THR_FILT")))
