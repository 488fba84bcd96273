"""Flight controller + modes flown closed loop on the real plant and sensors.

Local loop as docs/ARCHITECTURE.md's tick: control 400 Hz, physics 1200 Hz
(sensors.sample -> fc.update -> plant.set_pwm -> 3 x plant.step(1/1200)). All checks are on
truth (plant) values unless they are about the FC's own state. RC in us: roll/pitch/yaw
1100..1900 (trim 1500, dead zone 20), throttle 1100..1900 (dead zone 30, mid 1500).
"""

from __future__ import annotations

import math

import pytest

from mavlink_defs import modes as M
from mavlink_defs.log_formats import LogEvent
from quad_sitl.fc.controller import FlightController
from quad_sitl.fc.modes import IMPLEMENTED, REGISTRY, Mode
from quad_sitl.params.convert32 import convert_table
from quad_sitl.params.store import ParamStore
from quad_sitl.sim.effects import REGISTRY as EFFECTS
from quad_sitl.sim.plant import Plant
from quad_sitl.sim.sensors import SensorSuite
from quad_sitl.vehicle.loader import load_vehicle

THR_LOW, THR_MID, THR_HIGH = 1100, 1500, 1900
THESIS_TABLE_3_2 = {   # thesis Table 3.2 (ArduCopter 3.2 names)
    "RATE_RLL_P": 0.164, "RATE_RLL_I": 0.05, "RATE_RLL_D": 0.004,
    "RATE_PIT_P": 0.164, "RATE_PIT_I": 0.085, "RATE_PIT_D": 0.0045,
    "RATE_YAW_P": 0.2, "RATE_YAW_I": 0.002, "RATE_YAW_D": 0.0,
}


class Sim:
    def __init__(self, seed: int = 1, **param_values):
        v = load_vehicle()
        self.params = ParamStore()
        for k, val in param_values.items():
            self.params.set(k, val)
        self.plant = Plant(v, [EFFECTS[n](**p) for n, p in v.effects.items()])
        self.sensors = SensorSuite(v, self.params, seed)
        self.fc = FlightController(self.params, (v.home_lat_deg, v.home_lon_deg, v.home_alt_m))
        self.rc = [1500] * 16
        self.rc[2] = THR_LOW
        self.rc[4] = 0          # no flight-mode switch signal: modes are set by command
        self.t_us = 0

    @property
    def t(self) -> float:
        return self.t_us * 1e-6

    def run(self, seconds: float, each=None) -> None:
        fc, plant, sens, rc = self.fc, self.plant, self.sensors, self.rc
        for _ in range(int(round(seconds * 400))):
            f = sens.sample(self.t_us, plant)
            plant.set_pwm(fc.update(self.t_us, f, rc))
            for _ in range(3):
                plant.step(1.0 / 1200.0)
            self.t_us += 2500
            if each is not None:
                each(self)

    # truth helpers
    @property
    def alt(self) -> float:
        return -self.plant.body.state[2]

    @property
    def climb(self) -> float:
        return -self.plant.body.state[5]

    def euler_deg(self):
        return tuple(math.degrees(a) for a in self.plant.euler())

    def boot_and_arm(self, mode: str = "STABILIZE") -> None:
        self.run(2.0)                       # estimator boot / gyro calibration
        assert self.fc.set_mode(mode)[0]
        ok, why = self.fc.arm(method="mavlink")
        assert ok, why

    def takeoff_to(self, alt_m: float, mode: str = "ALT_HOLD") -> None:
        """Arm in ALT_HOLD at mid stick, take off and climb on full stick (2.5 m/s), centre the
        stick one stopping distance early, then hand over to ``mode``."""
        self.rc[2] = THR_MID
        self.boot_and_arm("ALT_HOLD")
        self.run(0.5)
        self.rc[2] = THR_HIGH
        for _ in range(int(60 * 40)):
            self.run(0.025)
            if self.alt >= alt_m - 1.2:     # v^2 / (2 PILOT_ACCEL_Z) = 1.25 m
                break
        self.rc[2] = THR_MID
        self.run(3.0)                       # stop the climb, settle
        assert abs(self.alt - alt_m) < 1.0, f"takeoff ended at {self.alt:.2f} m"
        assert self.fc.set_mode(mode)[0]


def rms(xs):
    return math.sqrt(sum(x * x for x in xs) / len(xs))


# --- pilot input mapping ------------------------------------------------------------------------------
def test_rc_input_shapes():
    from quad_sitl.fc.rc_input import RcInput
    params = ParamStore()
    rc = RcInput(params)
    ch = [1500] * 16
    ch[2] = 1500
    rc.read(ch, 0.0025, False)
    assert rc.throttle_in == rc.throttle_mid == 480          # (1500 - 1130) * 1000 / 770
    assert rc.get_pilot_desired_throttle(0.39) == pytest.approx(0.39)   # mid stick = hover
    assert rc.get_pilot_desired_climb_rate() == 0.0            # inside THR_DZ
    ch[2] = 1900
    rc.read(ch, 0.0025, False)
    assert rc.get_pilot_desired_climb_rate() == pytest.approx(250.0)    # PILOT_SPEED_UP
    assert rc.get_pilot_desired_throttle(0.39) == pytest.approx(1.0)
    ch[0] = ch[1] = 1900                                       # full diagonal stick
    ch[3] = 1900
    rc.read(ch, 0.0025, False)
    roll, pitch = rc.get_pilot_desired_lean_angles(math.radians(30.0), math.radians(30.0))
    thrust_tilt = math.degrees(math.acos(math.cos(roll) * math.cos(pitch)))
    assert thrust_tilt == pytest.approx(30.0, abs=0.01)       # circular limit on the thrust vector
    assert math.degrees(rc.get_pilot_desired_yaw_rate()) == pytest.approx(202.5)
    params.set("PILOT_Y_EXPO", 0.5)
    ch[3] = 1520 + 190                                          # half stick
    rc.read(ch, 0.0025, False)
    assert math.degrees(rc.get_pilot_desired_yaw_rate()) == pytest.approx(202.5 * 0.25 / 0.75)
    params.set("RC4_REVERSED", 1)
    rc.read(ch, 0.0025, False)
    assert rc.yaw_in == -2250


# --- arming ---------------------------------------------------------------------------------------
def test_prearm_refuses_throttle_high_then_arms_in_stabilize():
    s = Sim()
    s.run(0.5)
    ok, why = s.fc.arm(method="mavlink")
    assert not ok and why == "PreArm: AHRS not healthy"
    s.run(1.5)
    s.rc[2] = THR_MID                       # any throttle in a manual-throttle mode is too high
    s.run(0.05)                             # sticks are read by the next tick
    ok, why = s.fc.arm(method="mavlink")
    assert (ok, why) == (False, "PreArm: Throttle too high")
    assert (2, "PreArm: Throttle too high") in s.fc.messages
    assert not s.fc.armed and not s.fc.motors.armed
    s.fc.set_mode("ALT_HOLD")               # mid stick (inside THR_DZ) is fine in ALT_HOLD ...
    assert s.fc.arm(method="mavlink") == (True, "")
    s.fc.disarm()
    s.rc[2] = THR_HIGH                      # ... above the dead band it is not
    s.run(0.05)
    assert s.fc.arm(method="mavlink") == (False, "PreArm: Throttle too high")
    assert s.fc.arm(force=True, method="mavlink") == (True, "")   # 2989: checks skipped
    s.fc.disarm(force=True)
    s.fc.set_mode("STABILIZE")
    s.rc[2] = THR_LOW
    s.run(0.05)
    assert s.fc.arm(method="mavlink") == (True, "")
    assert s.fc.armed and s.fc.mode_name == "STABILIZE"
    assert int(LogEvent.ARMED) in s.fc.events and (6, "Arming motors") in s.fc.messages


def test_prearm_battery_and_parameters():
    s = Sim(BATT_ARM_VOLT=13.0)
    s.run(2.0)
    assert s.fc.arm() == (False, "PreArm: Battery 1 below minimum arming voltage")
    s.params.set("BATT_ARM_VOLT", 0.0)
    s.params.set("PSC_ACCZ_P", 0.0)
    assert s.fc.arm() == (False, "PreArm: Bad parameter: PSC_ACCZ_P must be > 0")
    s.params.set("PSC_ACCZ_P", 0.3)
    # 4.5.7 SITL with MOT_PWM_MIN/MAX = 0 (RC3 1100..1900): this text, and 0 us out
    s.params.set("MOT_PWM_MIN", 0)
    s.params.set("MOT_PWM_MAX", 0)
    assert s.fc.arm() == (False, "PreArm: Motors: Check MOT_PWM_MIN and MOT_PWM_MAX")
    s.params.set("MOT_PWM_MIN", 1000)
    s.params.set("MOT_PWM_MAX", 1000)
    assert s.fc.arm() == (False, "PreArm: Motors: Check MOT_PWM_MIN and MOT_PWM_MAX")
    s.params.set("MOT_PWM_MAX", 2000)
    s.params.set("ARMING_CHECK", 0)        # checks off: arms with a warning
    assert s.fc.arm() == (True, "")
    assert (4, "Warning: Arming Checks Disabled") in s.fc.messages


def test_land_mode_not_armable_and_gcs_disarm_refused_in_flight():
    s = Sim()
    s.run(2.0)
    s.fc.set_mode("LAND")
    assert s.fc.arm() == (False, "PreArm: LAND mode not armable")
    s = Sim()
    s.takeoff_to(3.0)
    assert s.fc.disarm(reason="mavlink")[0] is False and s.fc.armed
    assert s.fc.disarm(force=True, reason="mavlink") == (True, "")


# --- flying -----------------------------------------------------------------------------------------
def test_stabilize_takeoff_with_throttle_stick():
    s = Sim()
    s.boot_and_arm("STABILIZE")
    s.run(1.0)
    assert s.fc.land_complete and s.alt < 0.01        # throttle down: ground idle, landed
    s.rc[2] = 1650
    s.run(2.5)
    assert s.alt > 1.0 and s.climb > 0.3
    assert not s.fc.land_complete and int(LogEvent.NOT_LANDED) in s.fc.events
    roll, pitch, _ = s.euler_deg()
    assert abs(roll) < 3.0 and abs(pitch) < 3.0


def test_althold_holds_altitude_for_20s_at_mid_stick():
    s = Sim()
    s.takeoff_to(5.0)
    ref = s.alt
    alts, att = [], []

    def rec(sim):
        alts.append(sim.alt)
        r, p, _ = sim.euler_deg()
        att.append(math.hypot(r, p))
    s.run(20.0, rec)
    err = max(abs(a - ref) for a in alts)
    assert err < 0.5, f"altitude error {err:.2f} m"
    assert rms(att) < 2.0
    assert s.fc.mode_num == M.ALT_HOLD and s.fc.armed


def test_althold_climbs_at_pilot_speed_up():
    s = Sim()
    s.takeoff_to(3.0)
    s.rc[2] = THR_HIGH
    rates = []
    s.run(3.0)                               # accelerate (PILOT_ACCEL_Z 2.5 m/s^2, jerk limited)
    s.run(3.0, lambda sim: rates.append(sim.climb))
    mean = sum(rates) / len(rates)
    assert abs(mean - 2.5) < 0.2 * 2.5, f"climb {mean:.2f} m/s"


def test_land_descends_at_land_speed_and_disarms():
    s = Sim()
    s.takeoff_to(6.0)
    assert s.fc.set_mode("LAND")[0]
    log = []
    touchdown = []

    def rec(sim):
        log.append((sim.t, sim.alt))
        if sim.plant.snap.on_ground and not touchdown:
            touchdown.append(sim.t)
    for _ in range(60 * 4):
        s.run(0.25, rec)
        if not s.fc.armed:
            break
    assert not s.fc.armed, "LAND did not disarm"
    seg = [(t, a) for t, a in log if 1.0 <= a <= 4.0]
    rate = (seg[0][1] - seg[-1][1]) / (seg[-1][0] - seg[0][0])
    assert abs(rate - 0.5) < 0.3 * 0.5, f"descent {rate:.2f} m/s"
    ev = s.fc.events
    assert ev.index(int(LogEvent.LAND_COMPLETE)) < ev.index(int(LogEvent.DISARMED), ev.index(int(LogEvent.ARMED)))
    assert s.fc.arming.last_method == "landed"
    assert touchdown and s.t - touchdown[0] < 5.0  # land detector 1 s + spool-down


def test_acro_tracks_body_rates():
    s = Sim(ACRO_TRAINER=0, ACRO_RP_EXPO=0.0)
    s.takeoff_to(15.0, "ACRO")
    s.run(0.5)
    # stick 95 us past the dead band = 1125/4500 of full -> 0.25 * ACRO_RP_RATE 360 = 90 deg/s
    target = 90.0
    p_right, p_left = [], []
    s.rc[0] = 1520 + 95
    s.run(0.8, lambda sim: p_right.append(math.degrees(sim.plant.gyro[0])))
    s.rc[0] = 1480 - 95
    s.run(0.8, lambda sim: p_left.append(math.degrees(sim.plant.gyro[0])))
    s.rc[0] = 1500
    s.run(1.0)
    right = sum(p_right[200:]) / len(p_right[200:])     # 0.5 .. 0.8 s into each stick step
    left = sum(p_left[200:]) / len(p_left[200:])
    assert abs(right - target) < 0.1 * target, f"roll rate {right:.1f} deg/s"
    assert abs(left + target) < 0.1 * target, f"roll rate {left:.1f} deg/s"
    roll, _, _ = s.euler_deg()
    assert abs(roll) < 10.0 and abs(math.degrees(s.plant.gyro[0])) < 5.0   # stick centred: rate zero


def test_auto_disarm_after_disarm_delay_on_the_ground():
    for delay in (10, 3):
        s = Sim(DISARM_DELAY=delay)
        s.boot_and_arm("STABILIZE")
        t_arm = s.t
        while s.fc.armed and s.t < t_arm + delay + 5:
            s.run(0.1)
        assert not s.fc.armed
        assert delay <= s.t - t_arm <= delay + 1.0, f"disarmed after {s.t - t_arm:.1f} s"
        assert s.fc.arming.last_method == "disarm_delay"
        assert int(LogEvent.DISARMED) in s.fc.events


# --- the mode contract ---------------------------------------------------------------------------------
def test_mode_registry_matches_mavlink_defs():
    assert IMPLEMENTED == tuple(sorted(REGISTRY))
    assert {M.STABILIZE, M.ACRO, M.ALT_HOLD, M.LAND} <= set(IMPLEMENTED)
    for num, cls in REGISTRY.items():
        assert issubclass(cls, Mode)
        assert M.MODES[num] == cls.name and cls.number == num
        assert M.BY_NAME[cls.name] == num
        for attr in ("requires_gps", "allows_arming", "has_manual_throttle", "is_landing", "needs_flight"):
            assert isinstance(getattr(cls, attr), bool)
    assert len(set(M.MODES.values())) == len(M.MODES)


@pytest.mark.parametrize("num", IMPLEMENTED)
def test_mode_contract(num):
    """init/run/exit do not raise, on the ground disarmed and in flight armed. A mode that needs
    flight (FLIP, AUTOTUNE) refuses the ground, with the 4.5.7 binary's text, and is entered from
    ALT_HOLD."""
    s = Sim()
    s.run(1.5)
    if REGISTRY[num].needs_flight:
        text = f"Mode change to {REGISTRY[num].display_name or M.MODES[num]} failed: init failed"
        assert s.fc.set_mode(num) == (False, text) and s.fc.mode_num == M.STABILIZE
    else:
        assert s.fc.set_mode(num) == (True, "")
        assert (s.fc.mode_num, s.fc.mode_name) == (num, M.MODES[num])
    s.run(0.5)
    assert s.fc.set_mode("STABILIZE")[0]
    s.takeoff_to(4.0)
    if num == M.AUTO:       # armed, AUTO needs a mission (ArduCopter: "init failed" without one)
        assert s.fc.set_mode(num)[0] is False
        s.fc.mission.replace([dict(frame=3, command=16, current=0, autocontinue=1, param1=0.0, param2=0.0,
                                   param3=0.0, param4=0.0, x=0, y=0, z=6.0)])
    if REGISTRY[num].needs_flight:
        assert s.fc.set_mode(M.ALT_HOLD)[0]
        s.run(0.5)
    assert s.fc.set_mode(num)[0]
    s.run(1.0)
    assert all(math.isfinite(p) for p in s.plant.snap.pwm_us)
    assert s.fc.set_mode(M.ALT_HOLD)[0]
    s.run(0.5)
    for name in Telemetry_names():
        assert hasattr(s.fc.telemetry, name)


def Telemetry_names():
    return ("des_roll_deg", "des_pitch_deg", "des_yaw_deg", "rate_tar_x", "rate_tar_y", "rate_tar_z",
            "rate_out_x", "rate_out_y", "rate_out_z", "acc_z_des", "acc_z", "thr_out", "pid_roll",
            "pid_pitch", "pid_yaw", "pid_accz", "thr_in", "angle_boost", "thr_hover", "des_alt_m",
            "alt_m", "baro_alt_m", "des_climb_m_s", "climb_m_s", "target_alt_m", "lift_max",
            "bat_volt_filt_v", "th_limit", "thr_av_max", "thr_out_motors", "fail_flags")


def test_set_mode_rejects_unknown_and_unimplemented():
    s = Sim()
    assert s.fc.set_mode("NOT_A_MODE")[0] is False
    num = next(n for n in M.MODES if n not in IMPLEMENTED and n not in M.NOT_BUILT)
    ok, why = s.fc.set_mode(num)
    assert not ok and M.MODES[num] in why and s.fc.mode_num == M.STABILIZE
    # modes the 4.5.7 build lacks answer as unknown numbers do (seen on the binary)
    assert s.fc.set_mode(M.SPORT) == (False, "No such mode 13")
    assert s.fc.set_mode(8) == (False, "No such mode 8")


def test_flight_mode_switch_bands():
    s = Sim(FLTMODE1=M.ACRO, FLTMODE3=M.ALT_HOLD, FLTMODE6=M.LAND)
    s.rc[4] = 1425                          # 1361..1490 us: position 3 -> FLTMODE3
    s.run(0.3)
    assert s.fc.mode_num == M.ALT_HOLD
    s.rc[4] = 1900
    s.run(0.1)
    assert s.fc.mode_num == M.ALT_HOLD      # 200 ms debounce
    s.run(0.2)
    assert s.fc.mode_num == M.LAND
    s.fc.set_mode("STABILIZE")              # a GCS change holds until the switch moves
    s.run(0.5)
    assert s.fc.mode_num == M.STABILIZE
    s.rc[4] = 1000                          # position 1 -> FLTMODE1
    s.run(0.3)
    assert s.fc.mode_num == M.ACRO and s.fc.mode_changes[-1] == (M.ACRO, M.MODE_REASONS["rc"])
    s.rc[4] = 0                             # signal lost: keep the mode
    s.run(0.3)
    assert s.fc.mode_num == M.ACRO


def test_radio_failsafe_lands_with_fs_thr_enable_land():
    s = Sim(FS_THR_ENABLE=3)
    s.takeoff_to(4.0)
    s.rc[2] = 950                           # below FS_THR_VALUE 975
    s.run(0.1)
    assert s.fc.failsafe_radio and s.fc.mode_num == M.LAND
    assert (4, "Radio Failsafe") in s.fc.messages
    assert s.fc.mode_changes[-1] == (M.LAND, M.MODE_REASONS["radio_failsafe"])


def _truth_ne(s):
    return s.plant.body.state[0], s.plant.body.state[1]


def test_land_with_gps_holds_position_after_a_push():
    """LAND from 10 m with GPS: pushed at 1.5 m/s sideways at the start, it stops, returns
    and lands within 1 m of where LAND began; without position control it would drift."""
    s = Sim()
    s.takeoff_to(10.0, "LAND")
    assert s.fc.modes[M.LAND].control_position
    n0, e0 = _truth_ne(s)
    st = s.plant.body.state                  # a gust: 1.5 m/s east
    st[4] += 1.5
    s.plant.body.state = st
    s.run(0.01)
    assert s.plant.snap.ve > 1.3
    drift = []
    t0 = s.t
    while s.fc.armed and s.t < t0 + 40.0:
        s.run(0.1, lambda sim: drift.append(math.hypot(_truth_ne(sim)[0] - n0, _truth_ne(sim)[1] - e0)))
    assert not s.fc.armed and s.alt < 0.3
    assert drift[-1] < 1.0, f"landed {drift[-1]:.2f} m from the LAND point"
    assert max(drift) < 2.0


def test_land_reposition_with_gps_moves_at_half_wpnav_accel():
    s = Sim()
    s.takeoff_to(10.0, "LAND")
    s.rc[1] = 1100                           # full forward (nose down) stick
    s.run(5.0)
    vn, ve = s.plant.body.state[3], s.plant.body.state[4]
    yaw = s.plant.euler()[2]
    forward = vn * math.cos(yaw) + ve * math.sin(yaw)
    assert 1.1 < forward < 1.4               # WPNAV_ACCEL 250 / 2 = 1.25 m/s
    assert abs(-vn * math.sin(yaw) + ve * math.cos(yaw)) < 0.2


def test_radio_failsafe_returns_home_and_lands():
    """FS_THR_ENABLE 1 (default) with GPS and home: RTL from 20 m out, land, disarm."""
    s = Sim()
    s.takeoff_to(10.0, "GUIDED")
    home_n, home_e = _truth_ne(s)
    assert s.fc.guided_goto_ned(home_n + 20.0, home_e, -10.0)[0]
    s.run(20.0)
    n, e = _truth_ne(s)
    assert math.hypot(n - home_n - 20.0, e - home_e) < 1.0
    s.rc[2] = 950                           # radio lost
    s.run(0.1)
    assert s.fc.failsafe_radio and s.fc.mode_num == M.RTL
    assert s.fc.mode_changes[-1] == (M.RTL, M.MODE_REASONS["radio_failsafe"])
    t0 = s.t
    while s.fc.armed and s.t < t0 + 90.0:
        s.run(0.5)
    n, e = _truth_ne(s)
    assert not s.fc.armed and s.fc.arming.last_method == "landed"
    assert math.hypot(n - home_n, e - home_e) < 2.0, f"landed {math.hypot(n - home_n, e - home_e):.2f} m from home"
    assert s.alt < 0.3


def test_radio_failsafe_without_gps_lands():
    s = Sim(FS_THR_ENABLE=1)
    s.takeoff_to(4.0)
    s.params.set("SIM_GPS_DISABLE", 1)       # receiver loses its fix
    s.run(1.5)                               # past the estimator's 1 s GPS timeout
    assert not s.fc.est.gps_ok
    s.rc[2] = 950
    s.run(0.1)
    assert s.fc.mode_num == M.LAND and s.fc.failsafe_radio


def test_battery_failsafe_rtl_action_returns_home():
    s = Sim(BATT_LOW_TIMER=1, BATT_FS_LOW_ACT=2)
    s.takeoff_to(4.0)
    s.params.set("BATT_LOW_VOLT", 12.5)
    s.run(1.6)
    assert s.fc.failsafe_battery == 1 and s.fc.mode_num == M.RTL
    assert s.fc.mode_changes[-1] == (M.RTL, M.MODE_REASONS["battery_failsafe"])


# --- thesis gains (Table 3.2 via the official 3.2 -> 4.x conversion) -------------------------------------
def thesis_sim():
    gains = convert_table(THESIS_TABLE_3_2, frame_x=True)
    assert gains["ATC_RAT_RLL_P"] == pytest.approx(0.1476)
    s = Sim(ANGLE_MAX=4500, **gains)
    s.takeoff_to(20.0)
    return s


def test_thesis_gains_hover_in_althold():
    s = thesis_sim()
    errs = []

    def rec(sim):
        r, p, y = sim.euler_deg()
        t = sim.fc.telemetry
        errs.append(math.hypot(r - t.des_roll_deg, p - t.des_pitch_deg))
    s.run(10.0, rec)
    assert rms(errs) < 2.0, f"attitude error RMS {rms(errs):.2f} deg"


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_thesis_gains_follow_45deg_step(axis):
    s = thesis_sim()
    ch, idx = (0, 0) if axis == "roll" else (1, 1)
    s.rc[ch] = 1900                           # full right / full back (RC2 high = nose up) = 45 deg
    target = 45.0
    trace = []
    s.run(3.0, lambda sim: trace.append((sim.t, sim.euler_deg()[idx])))
    t0 = trace[0][0]
    hit = next((t - t0 for t, a in trace if abs(a - target) <= 0.1 * abs(target)), None)
    assert hit is not None and hit < 2.0, f"{axis} did not reach 45 deg in 2 s"
    late = [a for t, a in trace if t - t0 > hit + 0.5]
    assert max(abs(a - target) for a in late) < 0.1 * abs(target), "diverged after the step"
    s.rc[ch] = 1500
    s.run(3.0)
    assert abs(s.euler_deg()[idx]) < 3.0


def test_thesis_gains_follow_180deg_yaw():
    s = thesis_sim()
    yaw0 = s.euler_deg()[2]
    hold = 180.0 / 202.5                      # full yaw stick = PILOT_Y_RATE 202.5 deg/s
    s.rc[3] = 1900
    trace = []

    def rec(sim):
        trace.append((sim.t, (sim.euler_deg()[2] - yaw0) % 360.0))
    t0 = s.t
    s.run(hold, rec)
    s.rc[3] = 1500
    s.run(3.0, rec)
    hit = next((t - t0 for t, d in trace if abs(d - 180.0) <= 18.0), None)
    assert hit is not None and hit < 2.0, "heading did not reach 180 +- 18 deg in 2 s"
    errs = [(t - t0, d - 180.0) for t, d in trace]
    peak = max(abs(e) for t, e in errs if t > hit)
    assert peak < 0.35 * 180.0, f"yaw overshoot {peak:.1f} deg"    # yaw authority limits this airframe
    last = [abs(e) for t, e in errs if t > errs[-1][0] - 0.5]
    assert max(last) < 18.0 and max(last) < peak, "yaw did not settle (diverging)"


# --- failsafes and hooks -------------------------------------------------------------------------------
def test_battery_failsafe_lands():
    s = Sim(BATT_LOW_TIMER=1, BATT_FS_LOW_ACT=1)
    s.takeoff_to(4.0)
    assert s.fc.failsafe_battery == 0
    s.params.set("BATT_LOW_VOLT", 12.5)        # hover sags the full pack to ~12.43 V
    t0 = s.t
    while s.fc.mode_num != M.LAND and s.t < t0 + 10.0:
        s.run(0.1)
    assert s.fc.mode_num == M.LAND and s.fc.failsafe_battery == 1
    assert 1.0 < s.t - t0 < 1.5                 # BATT_LOW_TIMER
    assert any(t.startswith("Battery 1 is low") for _, t in s.fc.messages)
    assert s.fc.mode_changes[-1] == (M.LAND, M.MODE_REASONS["battery_failsafe"])
    assert s.fc.modes[M.LAND].land_pause        # failsafe landings hold for 4 s first


def test_crash_check_disarms(monkeypatch):
    s = Sim()
    s.takeoff_to(4.0, "STABILIZE")
    # a vehicle stuck leaning 20 deg with 40 deg attitude error and no acceleration
    monkeypatch.setattr(s.fc.attitude, "get_att_error_angle_rad", lambda: math.radians(40.0))
    s.fc.est.roll = math.radians(20.0)
    s.fc.land.accel_filt[:] = [0.0, 0.0, 0.0]
    for _ in range(int(2.1 * 400)):
        s.fc._crash_check(s.fc.dt)
    assert not s.fc.armed and s.fc.arming.last_method == "crash"
    assert s.fc.messages[-2][1].startswith("Crash: Disarming")


def test_motor_test_hook():
    s = Sim()
    s.run(1.0)
    assert s.fc.motor_test(2, 20.0, 0.5) == (True, "")     # test order 2 = MOT_4 (rear right)
    s.run(0.25)
    assert s.plant.snap.pwm_us == pytest.approx([1000.0, 1000.0, 1000.0, 1200.0])
    s.run(0.5)
    assert not s.fc.motor_test_active and max(s.plant.snap.pwm_us) == 1000.0
    # armed and landed, as 4.5.7 (binary): the test runs, then leaves the vehicle disarmed, silently
    s.boot_and_arm()
    assert s.fc.land_complete
    s.fc.messages.clear()
    assert s.fc.motor_test(1, 20.0, 0.5, count=2) == (True, "")     # seq 1 (MOT_1), then seq 2 (MOT_4)
    s.run(0.25)
    assert s.fc.armed and s.plant.snap.pwm_us == pytest.approx([1200.0, 1000.0, 1000.0, 1000.0])
    s.run(0.5)
    assert s.fc.armed and s.plant.snap.pwm_us == pytest.approx([1000.0, 1000.0, 1000.0, 1200.0])
    texts = []
    for _ in range(4):
        texts += [t for _, t in s.fc.messages]
        s.run(0.1)
    assert not s.fc.armed and not s.fc.motor_test_active and s.fc.arming.last_method == "motortest"
    assert "finished motor test" in texts and "Disarming motors" not in texts
