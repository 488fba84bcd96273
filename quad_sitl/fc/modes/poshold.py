"""POSHOLD (ArduCopter/mode_poshold.cpp). Needs GPS.

Per axis (roll against the rightward velocity, pitch against the forward one), a small state
machine:
  PILOT_OVERRIDE  the stick's lean angle goes to the attitude controller (up to ANGLE_MAX, as
                  STABILIZE), no position hold; a lean the stick gives back decays by 1.25 % per
                  tick or the brake rate, whichever is faster, unless the stick is past 18 deg;
  BRAKE           stick centred: a brake angle from the velocity, -g v (1 + 500 / (|v| + 60))
                  (cdeg, v in cm/s, g = (15 PHLD_BRAKE_RATE + 95) / 100), slewed at
                  PHLD_BRAKE_RATE deg/s and limited to PHLD_BRAKE_ANGLE; it ends when the speed
                  is below 10 cm/s or when the brake has had the time to unwind from its peak
                  (15 |peak| / (10 PHLD_BRAKE_RATE) cs);
  BRAKE_TO_LOITER both axes braked: the loiter controller starts at the current position and
                  its lean angles are blended in over 1.5 s;
  LOITER          the loiter controller (AC_Loiter, no pilot input) holds the position;
  CONTROLLER_TO_PILOT_OVERRIDE a stick moved in LOITER: 0.5 s blend from the controller's
                  angle to the pilot's, then PILOT_OVERRIDE.
Throttle and yaw as LOITER (climb rate from the stick, the same ground/takeoff state machine).
The wind compensation of ArduPilot's PosHold (the loiter lean remembered and re-applied in
PILOT_OVERRIDE and BRAKE) is not emulated.
"""

from __future__ import annotations

import math

from mavlink_defs import modes as M
from mavlink_defs.params import group
from quad_sitl.fc.modes.loiter import Loiter

PILOT_OVERRIDE, BRAKE, BRAKE_READY_TO_LOITER, BRAKE_TO_LOITER, LOITER, CONTROLLER_TO_PILOT = range(6)
SPEED_0_CMS = 10.0                 # POSHOLD_SPEED_0: braking is over below this speed
BRAKE_TO_LOITER_S = 1.5            # POSHOLD_BRAKE_TO_LOITER_TIMER
CONTROLLER_TO_PILOT_S = 0.5        # POSHOLD_CONTROLLER_TO_PILOT_MIX_TIMER
BRAKE_TIME_ESTIMATE_MAX_S = 6.0    # POSHOLD_BRAKE_TIME_ESTIMATE_MAX
SMOOTH_RATE_FACTOR = 0.0125       # POSHOLD_SMOOTH_RATE_FACTOR: per-tick decay of a released lean
STICK_RELEASE_SMOOTH_CD = 1800.0   # POSHOLD_STICK_RELEASE_SMOOTH_ANGLE: above it the stick passes at once
CD = math.pi / 18000.0             # rad per centidegree


class Axis:
    """One of the two lean axes (angles in centidegrees, as mode_poshold.cpp keeps them)."""

    def __init__(self):
        self.mode = LOITER
        self.pilot_cd = 0.0            # lean passed through from the stick
        self.brake_cd = 0.0
        self.brake_peak_cd = 0.0
        self.brake_timeout_s = 0.0
        self.mix_from_cd = 0.0          # the angle being blended away from
        self.timer_s = 0.0

    def brake_step(self, velocity_cms: float, gain: float, rate_cd_tick: float, angle_max_cd: float) -> None:
        """update_brake_angle_from_velocity: the brake angle towards the velocity-based lean."""
        lean = -gain * velocity_cms * (1.0 + 500.0 / (abs(velocity_cms) + 60.0))
        b = min(max(lean, self.brake_cd - rate_cd_tick), self.brake_cd + rate_cd_tick)
        self.brake_cd = min(max(b, -angle_max_cd), angle_max_cd)


class PosHold(Loiter):
    number = M.POSHOLD
    name = M.MODES[M.POSHOLD]
    RUN_PARAMS = Loiter.RUN_PARAMS | group("PHLD_BRAKE_RATE", "PHLD_BRAKE_ANGLE")

    def __init__(self):
        super().__init__()
        self.roll_axis, self.pitch_axis = Axis(), Axis()
        self.stick = (0.0, 0.0)              # the pilot's lean this tick (cd)
        self.to_loiter_s = 0.0

    def load_run_params(self) -> None:
        super().load_run_params()
        p = self.params
        self.brake_rate_dps = max(float(p.get("PHLD_BRAKE_RATE")), 1.0)
        self.brake_angle_max_cd = float(p.get("PHLD_BRAKE_ANGLE"))

    def init(self, fc, ignore_checks: bool) -> bool:
        ok = super().init(fc, ignore_checks)
        r, p, _ = fc.attitude.get_att_target_euler_rad()
        for ax, ang in ((self.roll_axis, r), (self.pitch_axis, p)):
            ax.__init__()
            ax.mode = PILOT_OVERRIDE          # ArduPilot starts in pilot override (then brakes)
            ax.pilot_cd = ang / CD
        return ok

    def pilot_angle_max_rad(self, fc) -> float:
        return fc.attitude.lean_angle_max_rad()

    def pilot_xy(self, fc, roll, pitch) -> None:
        self.stick = (0.0, 0.0) if roll is None else (roll / CD, pitch / CD)
        self.clear_pilot_desired_acceleration(fc)     # the loiter part never sees the sticks

    def init_target(self, fc) -> None:
        super().init_target(fc)
        for ax in (self.roll_axis, self.pitch_axis):          # on the ground: start over
            ax.__init__()

    # --- the axes ---------------------------------------------------------------------------
    def xy_update(self, fc) -> None:
        dt, est = fc.dt, fc.est
        brake_rate = self.brake_rate_dps
        gain = (15.0 * brake_rate + 95.0) * 0.01
        step = brake_rate * 100.0 * dt                                   # cd per tick
        angle_max_cd = self.brake_angle_max_cd
        cy, sy = math.cos(est.yaw), math.sin(est.yaw)
        vel_fw = (est.vn * cy + est.ve * sy) * 100.0
        vel_right = (-est.vn * sy + est.ve * cy) * 100.0
        ra, pa = self.roll_axis, self.pitch_axis
        px = fc.pos_xy
        for ax, stick, vel in ((ra, self.stick[0], vel_right), (pa, self.stick[1], -vel_fw)):
            if ax.mode == PILOT_OVERRIDE:
                f = ax.pilot_cd
                if (f > 0.0 > stick) or (f < 0.0 < stick) or abs(stick) > STICK_RELEASE_SMOOTH_CD:
                    f = stick
                elif f != 0.0:
                    # the stick pulls the lean toward zero: 1.25 % per tick or the brake rate
                    dec = max(abs(f) * SMOOTH_RATE_FACTOR, max(1.0, step))
                    f = max(f - dec, stick) if f > 0.0 else min(f + dec, stick)
                else:
                    f = stick
                ax.pilot_cd = f
                if stick == 0.0 and abs(f) < 2.0 * brake_rate:
                    ax.mode, ax.brake_cd, ax.brake_peak_cd, ax.timer_s = BRAKE, 0.0, 0.0, -1.0
                    ax.brake_timeout_s = BRAKE_TIME_ESTIMATE_MAX_S
            elif ax.mode in (BRAKE, BRAKE_READY_TO_LOITER):
                if stick != 0.0:
                    ax.mode, ax.pilot_cd = PILOT_OVERRIDE, stick
                    continue
                ax.brake_step(vel, gain, step, angle_max_cd)
                if ax.mode == BRAKE:
                    if abs(ax.brake_cd) > ax.brake_peak_cd:
                        ax.brake_peak_cd = abs(ax.brake_cd)
                    elif ax.timer_s < 0.0:           # past the peak: time to unwind it, once
                        ax.brake_timeout_s = dt + 0.15 * ax.brake_peak_cd / (10.0 * brake_rate)
                        ax.timer_s = 0.0
                    ax.brake_timeout_s -= dt
                    if abs(vel) < SPEED_0_CMS or ax.brake_timeout_s <= 0.0:
                        ax.mode = BRAKE_READY_TO_LOITER
            elif ax.mode == CONTROLLER_TO_PILOT:
                ax.pilot_cd = stick
                ax.timer_s -= dt
                if ax.timer_s <= 0.0:
                    ax.mode = PILOT_OVERRIDE
        if ra.mode == BRAKE_READY_TO_LOITER and pa.mode == BRAKE_READY_TO_LOITER:
            super().init_target(fc)                 # the loiter controller from here
            for ax in (ra, pa):
                ax.mix_from_cd = ax.brake_cd
            ra.mode = pa.mode = BRAKE_TO_LOITER
            self.to_loiter_s = BRAKE_TO_LOITER_S
        if ra.mode in (BRAKE_TO_LOITER, LOITER):    # the combined roll + pitch states
            self.loiter_update(fc)
            if ra.mode == BRAKE_TO_LOITER:
                self.to_loiter_s -= dt
                if self.to_loiter_s <= 0.0:
                    ra.mode = pa.mode = LOITER
            elif self.stick != (0.0, 0.0):          # the pilot takes over the axis he moves
                for ax, stick, ctrl in ((ra, self.stick[0], px.roll), (pa, self.stick[1], px.pitch)):
                    if stick != 0.0:
                        ax.mode, ax.timer_s, ax.mix_from_cd = CONTROLLER_TO_PILOT, CONTROLLER_TO_PILOT_S, ctrl / CD
                    else:
                        ax.mode, ax.brake_cd = BRAKE_READY_TO_LOITER, ctrl / CD

    def lean_angles(self, fc):
        px = fc.pos_xy
        out = []
        for ax, ctrl in ((self.roll_axis, px.roll), (self.pitch_axis, px.pitch)):
            if ax.mode == PILOT_OVERRIDE:
                out.append(ax.pilot_cd * CD)
            elif ax.mode in (BRAKE, BRAKE_READY_TO_LOITER):
                out.append(ax.brake_cd * CD)
            elif ax.mode == BRAKE_TO_LOITER:
                k = max(self.to_loiter_s, 0.0) / BRAKE_TO_LOITER_S   # 1 -> 0: brake -> controller
                out.append(k * ax.mix_from_cd * CD + (1.0 - k) * ctrl)
            elif ax.mode == CONTROLLER_TO_PILOT:
                k = max(ax.timer_s, 0.0) / CONTROLLER_TO_PILOT_S     # 1 -> 0: controller -> pilot
                out.append(k * ax.mix_from_cd * CD + (1.0 - k) * ax.pilot_cd * CD)
            else:
                out.append(ctrl)
        return out[0], out[1]
