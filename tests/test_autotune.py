"""AUTOTUNE: entry rules, a full roll tune of the thesis vehicle from its Table 3.2 gains, the
STATUSTEXT reports, and the gains written on disarm (and only then)."""

from __future__ import annotations

import pytest

from mavlink_defs import modes as M
from quad_sitl.fc import autotune as at
from quad_sitl.loop import Simulation
from quad_sitl.params.convert32 import convert_table
from quad_sitl.params.store import ParamStore

THESIS_TABLE_3_2 = {   # thesis Table 3.2 (ArduCopter 3.2 names)
    "RATE_RLL_P": 0.164, "RATE_RLL_I": 0.05, "RATE_RLL_D": 0.004,
    "RATE_PIT_P": 0.164, "RATE_PIT_I": 0.085, "RATE_PIT_D": 0.0045,
    "RATE_YAW_P": 0.2, "RATE_YAW_I": 0.002, "RATE_YAW_D": 0.0,
}
TUNED = ("ATC_RAT_RLL_P", "ATC_RAT_RLL_I", "ATC_RAT_RLL_D", "ATC_ANG_RLL_P", "ATC_ACCEL_R_MAX")


def thesis_sim(axes: int = 1, seed: int = 3):
    params = ParamStore()
    for name, value in convert_table(THESIS_TABLE_3_2).items():
        params.set(name, value)
    params.set("AUTOTUNE_AXES", axes)
    sim = Simulation(params=params, seed=seed)
    sim.texts = []
    sim.add_fc_sink(lambda fc, t_us: sim.texts.extend((t_us * 1e-6, text) for _, text in fc.messages))
    return sim


def hover_in(sim, mode: str = "ALT_HOLD") -> None:
    sim.run_for(2.0)
    assert sim.set_mode(mode)[0]
    assert sim.arm()[0]
    sim.set_rc(3, 1700)
    sim.run_for(4.0)
    sim.set_rc(3, 1500)
    sim.run_for(3.0)
    assert sim.altitude_m() > 1.5


def said(sim, fragment: str) -> list[str]:
    return [text for _, text in sim.texts if fragment in text]


def test_autotune_is_refused_on_the_ground_and_from_stabilize():
    sim = thesis_sim()
    sim.run_for(2.0)
    assert not sim.set_mode("AUTOTUNE")[0]              # disarmed: AutoTune::init needs flying
    assert sim.fc.mode.number == M.STABILIZE
    sim.set_rc(3, 1700)
    assert sim.arm()[0]
    sim.run_for(3.0)
    ok, why = sim.set_mode("AUTOTUNE")                   # STABILIZE does not allow autotune
    assert not ok and "AUTOTUNE failed" in why


def test_roll_tune_of_the_thesis_vehicle_finishes_and_saves_on_disarm():
    sim = thesis_sim(axes=1)
    hover_in(sim)
    before = {n: float(sim.params.get(n)) for n in TUNED}
    assert sim.set_mode("AUTOTUNE")[0]
    sim.run_for(0.01)                                     # the tick hands the texts on
    assert said(sim, "AutoTune: Started")
    done = sim.run_until(lambda s: bool(said(s, "AutoTune: Success")), 400.0)
    assert done, said(sim, "AutoTune:")[-8:]
    tuner = sim.fc.modes[M.AUTOTUNE].tuner
    roll = tuner.tune[at.ROLL]
    # the tune moved the gains from Table 3.2 and kept them inside ArduPilot's bounds
    assert roll.rd != pytest.approx(before["ATC_RAT_RLL_D"], rel=0.02)
    assert tuner.min_d <= roll.rd <= at.RD_MAX and at.RP_MIN <= roll.rp <= at.RP_MAX
    assert at.SP_MIN <= roll.sp <= at.SP_MAX and roll.accel >= at.RP_ACCEL_MIN
    assert tuner.axes_completed == 1
    # the reports a ground station shows (4.5.7's texts): every 2 s while tuning, then the gains
    assert said(sim, "AutoTune: Roll Rate D Up 0%") and said(sim, "AutoTune: Roll Angle P Up")
    assert said(sim, "AutoTune: Roll complete")
    assert said(sim, "AutoTune: Roll Rate: P:")[0] == \
        f"AutoTune: Roll Rate: P:{roll.rp:0.3f}, I:{roll.rp:0.3f}, D:{roll.rd:0.4f}"
    assert said(sim, "AutoTune: Roll Angle P:")[0] == f"AutoTune: Roll Angle P:{roll.sp:0.3f}, Max Accel:{roll.accel:0.0f}"
    # nothing is written before the disarm
    assert {n: float(sim.params.get(n)) for n in TUNED} == before
    sim.set_rc(3, 1100)                                   # descend and land in AUTOTUNE
    assert sim.run_until(lambda s: s.fc.land_complete, 90.0)
    assert sim.fc.mode.number == M.AUTOTUNE
    assert sim.disarm()[0]
    sim.run_for(0.01)
    assert said(sim, "AutoTune: Saved gains for Roll")
    assert float(sim.params.get("ATC_RAT_RLL_P")) == pytest.approx(roll.rp, rel=1e-6)
    assert float(sim.params.get("ATC_RAT_RLL_I")) == pytest.approx(roll.rp * at.PI_RATIO_FINAL, rel=1e-6)
    assert float(sim.params.get("ATC_RAT_RLL_D")) == pytest.approx(roll.rd, rel=1e-6)
    assert float(sim.params.get("ATC_ANG_RLL_P")) == pytest.approx(roll.sp, rel=1e-6)
    assert float(sim.params.get("ATC_ACCEL_R_MAX")) == pytest.approx(roll.accel, rel=1e-6)
    assert float(sim.params.get("ATC_RAT_PIT_P")) == pytest.approx(convert_table(THESIS_TABLE_3_2)["ATC_RAT_PIT_P"])


def test_leaving_autotune_restores_the_original_gains_and_disarming_elsewhere_forgets():
    sim = thesis_sim(axes=1)
    hover_in(sim)
    assert sim.set_mode("AUTOTUNE")[0]
    table = convert_table(THESIS_TABLE_3_2)
    pid = sim.fc.attitude.rate_pid(at.ROLL)
    tuner = sim.fc.modes[M.AUTOTUNE].tuner
    assert sim.run_until(lambda s: tuner.step == at.TESTING, 30.0)      # a twitch began
    sim.run_for(8.0)
    # while tuning, I is a tenth of the original P between twitches, a hundredth during one
    assert pid.ki <= at.PI_RATIO_FOR_TESTING * table["ATC_RAT_RLL_P"] * (1 + 1e-9)
    assert pid.ki < table["ATC_RAT_RLL_I"] / 3
    assert sim.set_mode("ALT_HOLD")[0]
    sim.run_for(0.01)
    assert said(sim, "AutoTune: Stopped")
    assert (pid.kp, pid.ki, pid.kd) == pytest.approx(
        (table["ATC_RAT_RLL_P"], table["ATC_RAT_RLL_I"], table["ATC_RAT_RLL_D"]), rel=1e-9)
    sim.set_rc(3, 1100)
    assert sim.run_until(lambda s: s.fc.land_complete, 90.0)
    assert sim.disarm()[0]
    assert sim.fc.modes[M.AUTOTUNE].tuner.mode == at.UNINITIALISED
    assert not said(sim, "Saved gains")
    assert float(sim.params.get("ATC_RAT_RLL_D")) == pytest.approx(table["ATC_RAT_RLL_D"], rel=1e-9)
