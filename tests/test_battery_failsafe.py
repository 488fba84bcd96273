"""Remaining-capacity battery failsafes and the arming capacity check (AP_BattMonitor).

BATT_LOW_MAH / BATT_CRT_MAH trigger at once (no BATT_LOW_TIMER) when less than that is left
of BATT_CAPACITY; BATT_ARM_MAH refuses to arm with less left. The scenario file is the
example users run (quad-sitl fly examples/scenarios/battery_mah_failsafe.toml).
"""

from __future__ import annotations

from pathlib import Path

from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore
from quad_sitl.scenario.runner import Scenario

SCENARIO = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "battery_mah_failsafe.toml"


def test_low_then_critical_capacity_failsafe_scenario():
    r = Scenario.from_file(SCENARIO).run()
    assert r.passed, r.summary()
    at = {text: t for t, text in r.events}
    rtl, land = at["FC: now RTL, armed"], at["FC: now LAND, armed"]
    # 40 mAh then 70 mAh used at ~2.5 mAh/s from arming at 6 s: RTL ~22 s, LAND ~12 s later
    assert 22.0 < rtl < 40.0 and 6.0 < land - rtl < 25.0, (rtl, land)


def boot(**params):
    p = ParamStore()
    p.set_many(params)
    sim = Simulation(params=p, seed=4)
    sim.run_for(3.0)
    return sim


def test_arming_needs_batt_arm_mah_left():
    sim = boot(BATT_CAPACITY=100, BATT_ARM_MAH=150)
    ok, why = sim.arm()
    assert not ok and why == "PreArm: Battery 1 below minimum arming capacity", why
    sim.params.set("BATT_ARM_MAH", 50)
    assert sim.arm() == (True, "")
    sim.close()


def test_arming_refused_below_a_capacity_failsafe_and_on_inverted_thresholds():
    sim = boot(BATT_CAPACITY=100, BATT_LOW_MAH=150)
    assert sim.arm()[1] == "PreArm: Battery 1 low capacity failsafe"
    sim.params.set_many({"BATT_LOW_MAH": 0, "BATT_CRT_MAH": 120})
    sim.tick()                                # the FC reads its parameters in its loop
    assert sim.arm()[1] == "PreArm: Battery 1 critical capacity failsafe"
    sim.params.set_many({"BATT_CAPACITY": 3300, "BATT_LOW_MAH": 500, "BATT_CRT_MAH": 800})
    sim.tick()
    assert sim.arm()[1] == "PreArm: Battery 1 capacity failsafe critical >= low"
    sim.close()


def test_low_voltage_failsafe_scenario_flies_rtl_home():
    path = SCENARIO.with_name("battery_volt_failsafe.toml")
    r = Scenario.from_file(path).run()
    assert r.passed, r.summary()
    at = {text: t for t, text in r.events}
    # below BATT_LOW_VOLT for BATT_LOW_TIMER (10 s) after the sag has built up in hover
    assert 25.0 < at["FC: now RTL, armed"] < 80.0, at
