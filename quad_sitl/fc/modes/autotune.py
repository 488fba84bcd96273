"""AUTOTUNE (ArduCopter/mode_autotune.cpp with AC_AutoTune_Multi): twitch-tune the rate and
angle gains in flight, with ALT_HOLD's throttle.

Entered in flight from ALT_HOLD, LOITER or POSHOLD (from the last two it leans gently back to
where the tune began), with the throttle above zero; refused otherwise, and on the ground.
The pilot's sticks pause the tune (the original gains fly) and it resumes 0.5 s after they
centre. Leaving the mode puts the original gains back; coming back resumes the tune, or after
"AutoTune: Success" flies the tuned gains ("AutoTune: Pilot Testing"). Disarming in AUTOTUNE
writes the tuned gains to the parameters; disarming in any other mode forgets the tune.
"""

from __future__ import annotations

from mavlink_defs import modes as M
from quad_sitl.fc.autotune import AutoTune
from quad_sitl.fc.modes.alt_hold import AltHold
from quad_sitl.fc.motors import DesiredSpoolState

ALLOWED_FROM = (M.ALT_HOLD, M.LOITER, M.POSHOLD)    # the modes whose allows_autotune() is true


class AutoTuneMode(AltHold):
    number = M.AUTOTUNE
    name = M.MODES[M.AUTOTUNE]
    allows_arming = False
    needs_flight = True

    def __init__(self):
        super().__init__()
        self.tuner = AutoTune()

    def init(self, fc, ignore_checks: bool) -> bool:
        came_from = fc.mode.number
        if (came_from not in ALLOWED_FROM or fc.rc.throttle_zero or not fc.armed or not fc.auto_armed
                or fc.land_complete):
            return False
        super().init(fc, ignore_checks)                     # the Z controller and its limits
        self.tuner.start(fc, use_poshold=came_from in (M.LOITER, M.POSHOLD))
        self._report(fc)
        return True

    def run(self, fc) -> None:
        att, rc, pz = fc.attitude, fc.rc, fc.pos_z
        self.pilot_z_limits(fc)
        if not fc.motors.armed:
            fc.motors.set_desired_spool_state(DesiredSpoolState.GROUND_IDLE)
            att.set_throttle_out(0.0, True, 0.0)
            pz.relax_z_controller(0.0)
            return
        roll, pitch = rc.pilot_lean_angles(att)
        climb = min(max(rc.get_pilot_desired_climb_rate(), -rc.speed_dn), self.p_speed_up)
        fc.motors.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        self.tuner.run(fc, roll, pitch, rc.get_pilot_desired_yaw_rate(), climb)
        self._report(fc)
        pz.set_pos_target_z_from_climb_rate_cm(climb)
        pz.update_z_controller()

    def exit(self, fc) -> None:
        super().exit(fc)
        self.tuner.stop(fc)
        self._report(fc)

    def on_disarm(self, fc, active: bool) -> None:
        if active:
            self.tuner.save_tuning_gains(fc)
        else:
            self.tuner.reset()
        self._report(fc)

    def _report(self, fc) -> None:
        fc.messages.extend(self.tuner.drain_messages())
