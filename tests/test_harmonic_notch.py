"""The gyro harmonic notch (INS_HNTCH_*, quad_sitl/sim/harmonic_notch.py), with numbers.

A motor test spins motor 1 at a steady speed on the ground while SIM_VIB_MOT_MAX shakes the gyro
at that motor's rotation frequency; the same seeded run is made with the notch off and on, so the
plant and the raw gyro are the same and only the filter differs. With the ESC telemetry mode (one
notch per motor) the notch sits on the rotor frequency and the gyro's power there drops by
INS_HNTCH_ATT. The parameters behind INS_HNTCH_ENABLE are hidden until it is 1, as in 4.5.7.
"""

from __future__ import annotations

import math

import pytest

from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore
from quad_sitl.sim import imu_jit

DT_S = 0.0025
OMEGA_MAX_RAD_S = 540.0                 # the thesis vehicle's (vehicle file): vibration = rotor rev/s
ATT_DB = 20.0
# 4.5.7 SITL (binary, instance 3) after INS_HNTCH_ENABLE 1: these names, defaults and MAV types
AP_457_HNTCH = {"INS_HNTCH_FREQ": (80.0, 9), "INS_HNTCH_BW": (40.0, 9), "INS_HNTCH_ATT": (40.0, 9),
                "INS_HNTCH_HMNCS": (3.0, 6), "INS_HNTCH_REF": (0.0, 9), "INS_HNTCH_MODE": (1.0, 2),
                "INS_HNTCH_OPTS": (0.0, 4), "INS_HNTCH_FM_RAT": (1.0, 9)}


def _params(**notch) -> ParamStore:
    p = ParamStore()
    p.set_many([("SIM_VIB_MOT_MAX", OMEGA_MAX_RAD_S / (2.0 * math.pi)), ("SIM_VIB_MOT_MULT", 10.0),
                ("SIM_GYR1_RND", 0.1), ("SIM_ACC1_RND", 0.0)])
    if notch:
        p.set("INS_HNTCH_ENABLE", 1)
        p.set_many([("INS_HNTCH_HMNCS", 1), ("INS_HNTCH_ATT", ATT_DB)] + [(f"INS_HNTCH_{k}", v) for k, v in notch.items()])
    return p


def _spin_and_record(p: ParamStore, seconds: float = 4.0):
    """Boot, spin motor 1 at 30 % by the motor test, then record gyro x (and the rotor speed)."""
    sim = Simulation(params=p, seed=5)
    assert sim.vehicle.omega_max_rad_s == OMEGA_MAX_RAD_S
    sim.run_for(0.5)
    assert sim.fc.motor_test(1, 30.0, 30.0) == (True, "")
    sim.run_for(1.5)                                   # spooled up, the notch settled on it
    gyro, omega = [], []
    for _ in range(int(seconds / DT_S)):
        sim.run_for(DT_S)
        gyro.append(sim.frame.gyro_x)
        omega.append(sim.plant.snap.omega_rad_s[0])
    return sim, gyro, omega


def _power(x, f_hz: float) -> float:
    """Power at one frequency (Hann-windowed single-bin DFT)."""
    n = len(x)
    c = s = 0.0
    for i, v in enumerate(x):
        w = 0.5 - 0.5 * math.cos(2.0 * math.pi * i / (n - 1))
        ph = 2.0 * math.pi * f_hz * i * DT_S
        c += w * v * math.cos(ph)
        s += w * v * math.sin(ph)
    return c * c + s * s


def _drop_db(g_off, g_on, f_hz: float) -> float:
    return 10.0 * math.log10(_power(g_off, f_hz) / _power(g_on, f_hz))


def test_notch_on_the_rotor_frequency_removes_its_attenuation():
    off, g_off, w_off = _spin_and_record(_params())
    rotor_hz = w_off[-1] / (2.0 * math.pi)
    assert max(w_off) - min(w_off) < 1e-6 * w_off[-1] and rotor_hz > 20.0
    # a static notch (MODE 0) put on that frequency: its power drops by ATT, twice it is untouched
    on, g_on, w_on = _spin_and_record(_params(MODE=0, FREQ=rotor_hz, BW=rotor_hz / 2.0))
    assert w_on == w_off                                # the same plant: only the filter differs
    assert on.sensors.notch.enabled and not off.sensors.notch.enabled
    assert on.sensors._imu[imu_jit.NOTCH_N] == 1.0
    assert _drop_db(g_off, g_on, rotor_hz) == pytest.approx(ATT_DB, abs=0.5)
    assert abs(_drop_db(g_off, g_on, 2.0 * rotor_hz)) < 1.0
    # ESC telemetry, one notch per motor (OPTS 2): it finds motor 1's frequency by itself (the
    # stopped motors' notches sit at FREQ and take a little more off)
    esc, g_esc, _ = _spin_and_record(_params(MODE=3, REF=1.0, OPTS=2, FREQ=10.0, BW=5.0))
    assert esc.sensors.notch.centres_hz(0.0, esc.plant.snap.omega_rad_s) == pytest.approx(
        [rotor_hz, 10.0, 10.0, 10.0], rel=1e-12)
    assert esc.sensors._imu[imu_jit.NOTCH_N] == 4.0
    assert ATT_DB - 0.5 < _drop_db(g_off, g_esc, rotor_hz) < ATT_DB + 3.0


def test_enable_shows_the_group_and_the_filter_runs_from_the_next_boot():
    p = ParamStore()
    sim = Simulation(params=p, seed=1)
    before = p.count
    assert "INS_HNTCH_ENABLE" in p and "INS_HNTCH_FREQ" not in p
    p.set("INS_HNTCH_ENABLE", 1)                        # shown at once, as 4.5.7 does
    assert p.count == before + len(AP_457_HNTCH)
    for name, (default, mav_type) in AP_457_HNTCH.items():
        assert name in p and (p.get(name), p.mav_type(name)) == (default, mav_type), name
    sim.run_for(0.1)
    assert not sim.sensors.notch.enabled and sim.sensors._imu[imu_jit.NOTCH_N] == 0.0   # until a reboot
    rebooted = Simulation(params=p, seed=1)
    rebooted.run_for(0.1)
    # throttle mode with REF 0: a static notch at FREQ (80 Hz) and its second harmonic (HMNCS 3)
    assert rebooted.sensors.notch.enabled and rebooted.sensors._imu[imu_jit.NOTCH_N] == 2.0
    assert rebooted.sensors.notch.centres_hz(0.5, [300.0] * 4) == [80.0]
    p.set_many([("INS_HNTCH_REF", 0.25), ("INS_HNTCH_FM_RAT", 0.5)])
    notch = Simulation(params=p, seed=1).sensors.notch
    assert notch.centres_hz(0.5, [0.0] * 4) == pytest.approx([80.0 * math.sqrt(2.0)])
    assert notch.centres_hz(0.0, [0.0] * 4) == pytest.approx([40.0])        # FM_RAT floor
    p.set("INS_HNTCH_ENABLE", 0)
    assert p.count == before and "INS_HNTCH_FREQ" not in p
