"""The uniform flight-mode interface (ArduCopter/mode.h ``class Mode``) and shared helpers.

A mode is a small class. Identity is class data:
  number, name          ArduCopter custom_mode number and name (mavlink_defs.modes);
                        display_name the firmware's own spelling when it differs (SMARTRTL)
  requires_gps          needs a position estimate (refused without GPS when armed)
  has_manual_throttle   the pilot's stick sets the throttle directly
  allows_arming         the vehicle may be armed in this mode
  is_landing            the mode is landing (land detector / throttle mix logic)
  needs_flight          entered only when armed and flying, from ALT_HOLD (AUTOTUNE, FLIP)
Behaviour is three hooks, all taking the FlightController ``fc``:
  init(fc, ignore_checks) -> bool   on entry; False refuses the mode change
  run(fc)                           every 400 Hz tick, after the estimator and RC read;
                                    sets the attitude and throttle requests
  exit(fc)                          on leaving

What a mode may use from ``fc``: rc (RcInput), attitude, motors, pos_z, est, params, dt,
land_complete, land_complete_maybe, auto_armed, set_land_complete(b), disarm(...), set_mode(...).
"""

from __future__ import annotations

from quad_sitl.fc.control_math import sqrt_controller
from quad_sitl.fc.motors import DesiredSpoolState, SpoolState

TAKEOFF_THROTTLE_SLEW_S = 2.0   # TKOFF_SLEW_TIME default: 0 -> 1 throttle ramp while on the ground
TAKEOFF_THROTTLE_MAX = 0.9      # TKOFF_THR_MAX default


class AltHoldState:
    MOTOR_STOPPED, LANDED_GROUND_IDLE, LANDED_PRE_TAKEOFF, TAKEOFF, FLYING = range(5)
    NAMES = ("MotorStopped", "Landed_Ground_Idle", "Landed_Pre_Takeoff", "Takeoff", "Flying")


class TakeOff:
    """Pilot takeoff (Mode::_TakeOff): ramp the throttle on the ground until the vehicle is
    clearly climbing, then climb to PILOT_TKOFF_ALT (cm above the start) if set."""

    def __init__(self):
        self.running = False
        self.start_alt = self.complete_alt = 0.0

    def start(self, fc, alt_cm: float) -> None:
        self.running = True
        self.start_alt = fc.pos_z.pos_target
        self.complete_alt = self.start_alt + alt_cm

    def stop(self) -> None:
        self.running = False

    @staticmethod
    def triggered(fc, target_climb_rate: float) -> bool:
        return (fc.land_complete and target_climb_rate > 0.0
                and fc.motors.spool_state == SpoolState.THROTTLE_UNLIMITED)

    def do_pilot_takeoff(self, fc, pilot_climb_cms: float) -> None:
        if not self.running:
            return
        pz, att = fc.pos_z, fc.attitude
        if fc.land_complete:
            thr = min(max(att.get_throttle_in() + fc.dt / TAKEOFF_THROTTLE_SLEW_S, 0.0), 1.0)
            att.set_throttle_out(thr, True, 0.0)
            pz.init_z_controller()      # targets follow the vehicle; accel I set to this throttle
            up = pz.max_speed_up_cms
            vel_gate = min(max(pilot_climb_cms, up * 0.1), up * 0.5)
            span = self.complete_alt - self.start_alt
            # ArduPilot's lift-off tests: throttle high, accelerating up, climbing, or half way
            if (thr >= TAKEOFF_THROTTLE_MAX or pz.measured_accel_z_cmss() >= 0.5 * pz.max_accel_z_cmss
                    or pz.vel_desired >= vel_gate
                    or (span > 0.0 and pz.pos_target - self.start_alt > 0.5 * span)):
                fc.set_land_complete(False)
            return
        rate = pilot_climb_cms
        remaining = self.complete_alt - pz.pos_target
        if remaining > 0.0 and pilot_climb_cms >= 0.0:
            # simplified input_pos_vel_accel_z: climb to the takeoff altitude at most at PILOT_SPEED_UP
            auto = min(sqrt_controller(remaining, pz.kp_pos, pz.max_accel_z_cmss, fc.dt), pz.max_speed_up_cms)
            rate = max(rate, auto)
        pz.set_pos_target_z_from_climb_rate_cm(rate)
        if pilot_climb_cms < 0.0 or remaining <= 0.0:
            self.stop()


class Mode:
    number: int = -1
    name: str = ""
    display_name: str = ""      # mode.h name() where it differs from ``name`` (mode-change texts)
    requires_gps: bool = False
    has_manual_throttle: bool = False
    allows_arming: bool = True
    is_landing: bool = False
    needs_flight: bool = False         # init refuses unless armed and flying (AUTOTUNE, FLIP)
    # the parameters ``load_run_params`` caches (mavlink_defs.params.group); empty: none
    RUN_PARAMS: frozenset[str] = frozenset()

    _limits_dn = None       # the pilot descent speed pilot_z_limits last set (None: set again)

    def __init__(self):
        self.takeoff = TakeOff()
        self.params = None

    # --- parameters read every tick -------------------------------------------------------------
    def bind_params(self, params) -> None:
        """Called once by the FlightController: the run parameters are cached now and again
        whenever one of ``RUN_PARAMS`` changes (ParamStore.subscribe_group), never per tick."""
        self.params = params
        if self.RUN_PARAMS:
            self.load_run_params()
            params.subscribe_group(self.RUN_PARAMS, self.load_run_params)

    def load_run_params(self) -> None:
        """Cache, as attributes, the parameters of ``RUN_PARAMS`` that ``run`` reads every tick
        from ``self.params`` (override with ``RUN_PARAMS``)."""

    # --- the interface --------------------------------------------------------------------------
    def init(self, fc, ignore_checks: bool) -> bool:
        return True

    def run(self, fc) -> None:
        raise NotImplementedError

    def exit(self, fc) -> None:
        self.takeoff.stop()

    def on_disarm(self, fc, active: bool) -> None:
        """Called on every mode when the vehicle disarms; ``active``: it is the current one."""

    def is_taking_off(self, fc) -> bool:
        return self.takeoff.running

    def do_user_takeoff(self, fc, alt_m: float) -> bool:
        """Mode::do_user_takeoff (NAV_TAKEOFF in a mode with a pilot takeoff): armed, landed and
        above here; then the pilot-takeoff climb runs to alt_m above its start with the sticks
        centred (throttle stick up climbs faster, down ends it)."""
        alt_cm = float(alt_m) * 100.0
        if not fc.armed or not fc.land_complete or not alt_cm > fc.est.alt_m * 100.0:
            return False
        self.takeoff.start(fc, alt_cm)
        fc.auto_armed = True
        return True

    # --- shared behaviour --------------------------------------------------------------------------
    @staticmethod
    def manual_spool_and_resets(fc, throttle: float) -> float:
        """Stabilize/Acro spool logic; returns the throttle to use (0 while idle or stopped)."""
        m, att = fc.motors, fc.attitude
        if not m.armed:
            m.set_desired_spool_state(DesiredSpoolState.SHUT_DOWN)
        elif fc.rc.throttle_zero:
            m.set_desired_spool_state(DesiredSpoolState.GROUND_IDLE)   # attempting to land
        else:
            m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        st = m.spool_state
        if st == SpoolState.SHUT_DOWN:
            att.reset_yaw_target_and_rate()
            att.reset_rate_controller_I_terms()
            return 0.0
        if st == SpoolState.GROUND_IDLE:
            att.reset_yaw_target_and_rate()
            att.reset_rate_controller_I_terms_smoothly()
            return 0.0
        if st == SpoolState.THROTTLE_UNLIMITED and not m.limit_throttle_lower:
            fc.set_land_complete(False)   # clear the landing flag above zero throttle
        return throttle

    @staticmethod
    def is_disarmed_or_landed(fc) -> bool:
        return not fc.motors.armed or not fc.auto_armed or fc.land_complete

    @staticmethod
    def make_safe_ground_handling(fc, force_throttle_unlimited: bool = False) -> None:
        """On the ground: idle (or keep spinning), I terms decay, throttle decays to zero."""
        m, att = fc.motors, fc.attitude
        m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED if force_throttle_unlimited
                                  else DesiredSpoolState.GROUND_IDLE)
        att.reset_rate_controller_I_terms_smoothly()
        if m.spool_state in (SpoolState.SHUT_DOWN, SpoolState.GROUND_IDLE):
            att.reset_yaw_target_and_rate()
        fc.pos_z.relax_z_controller(0.0)
        fc.pos_z.update_z_controller()
        att.input_euler_angle_roll_pitch_euler_rate_yaw(0.0, 0.0, 0.0)

    def get_alt_hold_state(self, fc, target_climb_rate: float) -> int:
        """Mode::get_alt_hold_state: where an altitude-holding mode is in its ground/air cycle."""
        m = fc.motors
        if m.armed and fc.auto_armed and not self.takeoff.running and not fc.land.land_complete:
            # flying, the usual case (takeoff.triggered needs land_complete)
            m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
            return AltHoldState.FLYING
        if not m.armed:
            m.set_desired_spool_state(DesiredSpoolState.SHUT_DOWN)
            st = m.spool_state
            if st == SpoolState.SHUT_DOWN:
                return AltHoldState.MOTOR_STOPPED
            if st == SpoolState.GROUND_IDLE:
                return AltHoldState.LANDED_GROUND_IDLE
            return AltHoldState.LANDED_PRE_TAKEOFF
        if self.takeoff.running or self.takeoff.triggered(fc, target_climb_rate):
            return AltHoldState.TAKEOFF
        if not fc.auto_armed or fc.land.land_complete:     # skipped in this 400 Hz path)
            if target_climb_rate < 0.0:
                m.set_desired_spool_state(DesiredSpoolState.GROUND_IDLE)
            else:
                m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
            if m.spool_state == SpoolState.GROUND_IDLE:
                return AltHoldState.LANDED_GROUND_IDLE
            return AltHoldState.LANDED_PRE_TAKEOFF
        m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
        return AltHoldState.FLYING

    @staticmethod
    def pilot_speed_dn(fc) -> float:
        return fc.rc.speed_dn

    def pilot_z_limits(self, fc) -> None:
        """PosControlZ limits of a pilot-flown climb rate (PILOT_SPEED_DN, the mode's cached
        ``p_speed_up`` and ``p_accel_z``), set again only when they change: ``init`` and
        ``load_run_params`` forget them (``_limits_dn = None``), other modes set others."""
        dn = fc.rc.speed_dn
        if dn != self._limits_dn:
            fc.pos_z.set_max_speed_accel_z(-dn, self.p_speed_up, self.p_accel_z)
            self._limits_dn = dn
