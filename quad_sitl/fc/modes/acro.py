"""ACRO (ArduCopter/mode_acro.cpp): sticks set body rates (ACRO_RP_RATE, ACRO_Y_RATE deg/s at
full stick, with ACRO_RP_EXPO / ACRO_Y_EXPO), manual throttle without angle boost.

ACRO_TRAINER: 0 off; 1 self-levelling (an earth-frame rate pulling the attitude target back
to level, faded out by stick input); 2 (default) self-levelling plus a lean limit at ANGLE_MAX.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from quad_sitl.fc.control_math import euler_rate_to_ang_vel, sqrt_controller, wrap_pi
from quad_sitl.fc.modes.base import Mode
from quad_sitl.fc.motors import SpoolState
from quad_sitl.fc.rc_input import input_expo

LEVEL_MAX_ANGLE = math.radians(30.0)       # ACRO_LEVEL_MAX_ANGLE (3000 cd)
LEVEL_MAX_OVERSHOOT = math.radians(10.0)   # ACRO_LEVEL_MAX_OVERSHOOT (1000 cd)
TRAINER_OFF, TRAINER_LEVELING, TRAINER_LIMITED = 0, 1, 2


class Acro(Mode):
    number = M.ACRO
    name = M.MODES[M.ACRO]
    has_manual_throttle = True

    def init(self, fc, ignore_checks: bool) -> bool:
        p = fc.params
        fc.attitude.rate_rp_tc = float(p.get("ACRO_RP_RATE_TC"))
        fc.attitude.rate_y_tc = float(p.get("ACRO_Y_RATE_TC"))
        return True

    def exit(self, fc) -> None:
        fc.attitude.rate_rp_tc = 0.0
        super().exit(fc)

    def desired_rates(self, fc, roll_in: float, pitch_in: float, yaw_in: float):
        """Normalised sticks -> body rate request (rad/s), trainer included."""
        p = fc.params
        n = math.hypot(roll_in, pitch_in)
        if n > 1.0:   # circular stick limit
            roll_in, pitch_in = roll_in / n, pitch_in / n
        rp_rate = math.radians(float(p.get("ACRO_RP_RATE")))
        rp_expo = float(p.get("ACRO_RP_EXPO"))
        wx = rp_rate * input_expo(roll_in, rp_expo)
        wy = rp_rate * input_expo(pitch_in, rp_expo)
        wz = math.radians(float(p.get("ACRO_Y_RATE"))) * input_expo(yaw_in, float(p.get("ACRO_Y_EXPO")))
        trainer = int(p.get("ACRO_TRAINER"))
        if trainer == TRAINER_OFF:
            return wx, wy, wz
        att = fc.attitude
        roll, pitch, _ = att.get_att_target_euler_rad()
        roll, pitch = wrap_pi(roll), wrap_pi(pitch)
        lim = LEVEL_MAX_ANGLE
        ex = -max(-lim, min(lim, roll)) * float(p.get("ACRO_BAL_ROLL"))
        ey = -max(-lim, min(lim, pitch)) * float(p.get("ACRO_BAL_PITCH"))
        if trainer == TRAINER_LIMITED:
            amax = att.lean_angle_max_rad()
            k, acc = rp_rate / LEVEL_MAX_OVERSHOOT, att.accel_max
            if roll > amax:
                ex += sqrt_controller(amax - roll, k, acc[0], fc.dt)
            elif roll < -amax:
                ex += sqrt_controller(-amax - roll, k, acc[0], fc.dt)
            if pitch > amax:
                ey += sqrt_controller(amax - pitch, k, acc[1], fc.dt)
            elif pitch < -amax:
                ey += sqrt_controller(-amax - pitch, k, acc[1], fc.dt)
        lx, ly, lz = euler_rate_to_ang_vel(roll, pitch, ex, ey, 0.0)
        if trainer == TRAINER_LIMITED:
            return wx + lx, wy + ly, wz + lz
        # levelling: fade out with stick input, never let it push the rate through zero
        mix = max(0.0, min(1.0, 1.0 - max(abs(roll_in), abs(pitch_in), abs(yaw_in)))) * math.cos(fc.est.pitch)
        out = []
        for req, lev in ((wx, lx * mix), (wy, ly * mix), (wz, lz * mix)):
            cap = abs(abs(req) - abs(lev))
            out.append(max(-cap, min(cap, req + lev)))
        return tuple(out)

    def run(self, fc) -> None:
        rc, att = fc.rc, fc.attitude
        wx, wy, wz = self.desired_rates(fc, rc.roll, rc.pitch, rc.yaw)
        if rc.no_input():
            wx = wy = wz = 0.0
        mid = float(fc.params.get("ACRO_THR_MID"))
        hover = mid if mid > 0.0 else fc.motors.get_throttle_hover()
        thr = self.manual_spool_and_resets(fc, rc.get_pilot_desired_throttle(hover))
        if fc.motors.spool_state in (SpoolState.SHUT_DOWN, SpoolState.GROUND_IDLE):
            att.reset_target_and_rate()   # on the ground the rate-integrated target follows the body
        att.input_rate_bf_roll_pitch_yaw(wx, wy, wz)
        att.set_throttle_out(thr, False, float(fc.params.get("PILOT_THR_FILT")))
