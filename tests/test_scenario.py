"""Scenario files: schema errors, signals, expectations, replay, the runner and `fly`.

The unit parts (schema, signals, expectations on synthetic samples, the timeline against a
stand-in simulation) run in milliseconds. The flights (`fly` exit codes, determinism, the
example scenarios) run the full emulator with --speedup max.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from quad_sitl.cli.main import main
from quad_sitl.errors import InputError
from quad_sitl.scenario import signals
from quad_sitl.scenario.expectations import DEG, REGISTRY, Outcome, Sample, wrap_deg
from quad_sitl.scenario.loader import parse_scenario, read_rcin_bin, read_rcin_csv
from quad_sitl.scenario.runner import Scenario, Timeline
from quad_sitl.scenario.schema import check, reference_markdown

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "scenarios"

MINIMAL = {"duration_s": 1.0}


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def error_of(doc: dict) -> InputError:
    with pytest.raises(InputError) as info:
        parse_scenario(doc, "bad.toml")
    return info.value


# --- schema -----------------------------------------------------------------------------
def test_minimal_scenario_loads_with_defaults():
    spec = parse_scenario(dict(MINIMAL), "min.toml")
    assert spec.name == "min" and spec.seed == 0 and spec.vehicle.name == "thesis_f450"
    assert spec.timeline == [] and spec.expect == [] and spec.initial is None


@pytest.mark.parametrize("doc, key, fragment", [
    ({"duration_s": 1.0, "durashun": 3}, "durashun", "one of the keys"),
    ({"duration_s": "ten"}, "duration_s", "a number"),
    ({"duration_s": -1.0}, "duration_s", "[0.01, 7200]"),
    ({}, "duration_s", "missing"),
    ({"duration_s": 1.0, "seed": 1.5}, "seed", "a whole number"),
    ({"duration_s": 1.0, "timeline": [{"action": "arm"}, {"action": "fly"}]}, "timeline[1].action", "'arm'"),
    ({"duration_s": 1.0, "timeline": [{"action": "arm", "forse": True}]}, "timeline[0].forse", "force"),
    ({"duration_s": 1.0, "timeline": [{"action": "arm"}] * 3 + [{"action": "rc", "channel": 1, "signal": {
        "kind": "doublet", "amplitude": 900, "width_s": 0.5}}]}, "timeline[3].signal.amplitude", "[0, 700]"),
    ({"duration_s": 1.0, "timeline": [{"action": "rc", "channel": 17, "pwm": 1500}]},
     "timeline[0].channel", "[1, 16]"),
    ({"duration_s": 1.0, "timeline": [{"action": "rc", "channel": 1}]}, "timeline[0]", "exactly one of"),
    ({"duration_s": 1.0, "timeline": [{"action": "rc", "channel": 1, "signal": {"kind": "square"}}]},
     "timeline[0].signal.kind", "'doublet'"),
    ({"duration_s": 1.0, "timeline": [{"action": "wait"}]}, "timeline[0]", "for_s, until"),
    ({"duration_s": 1.0, "timeline": [{"mode": "WARP"}]}, "timeline[0].mode", "ALT_HOLD"),
    ({"duration_s": 1.0, "params": {"RATE_RLL_PP": 0.1}}, "params.RATE_RLL_PP", "parameter name"),
    ({"duration_s": 1.0, "params": {"ANGLE_MAX": 1e9}}, "params.ANGLE_MAX", "a value in"),
    ({"duration_s": 1.0, "vehicle_overrides": {"frame": {"mass_kg": 500.0}}},
     "vehicle_overrides.frame.mass_kg", "[0.05, 50]"),
    ({"duration_s": 1.0, "effects": {"ground_effect": {"kk": 1.0}}}, "effects.ground_effect.kk", "parameter"),
    ({"duration_s": 1.0, "effects": {"warp_drive": {}}}, "effects.warp_drive", "an effect name"),
    ({"duration_s": 1.0, "wind": {"speed_m_s": 99.0}}, "wind.speed_m_s", "[0, 30]"),
    ({"duration_s": 1.0, "faults": [{"at_s": 1.0, "kind": "motor_failure"}]}, "faults[0].motor", "missing"),
    ({"duration_s": 1.0, "expect": [{"kind": "altitude_band", "min_m": 1.0}]}, "expect[0].max_m", "missing"),
    ({"duration_s": 1.0, "expect": [{"kind": "vibes"}]}, "expect[0].kind", "'altitude_band'"),
    ({"duration_s": 1.0, "initial": {"alt_m": 2.0, "pd": -2.0}}, "initial.alt_m", "either pd or alt_m"),
    ({"duration_s": 1.0, "vehicle": "no_such_vehicle"}, "vehicle", "an existing file"),
])
def test_schema_errors_name_file_key_value_and_range(doc, key, fragment):
    e = error_of(doc)
    assert e.source == "bad.toml"
    assert e.key == key
    assert fragment in e.expected, e.message()
    assert "bad.toml: " + key in str(e)


def test_legacy_thesis_gains_are_converted_for_the_x_frame():
    spec = parse_scenario({"duration_s": 1.0, "params": {"RATE_RLL_P": 0.164, "ANGLE_MAX": 4500}}, "t.toml")
    assert dict(spec.params) == {"ATC_RAT_RLL_P": pytest.approx(0.1476), "ANGLE_MAX": 4500}


def test_params_file_initial_state_and_overrides(tmp_path):
    write(tmp_path, "RATE_PIT_P 0.2\nANGLE_MAX 4000\n", "thesis.parm")
    spec = parse_scenario({"duration_s": 1.0, "params_file": "thesis.parm", "params": {"ANGLE_MAX": 4500},
                           "initial": {"alt_m": 2.0, "yaw_deg": 90.0},
                           "vehicle_overrides": {"frame": {"mass_kg": 1.1}, "effects": {"ground_effect": {"k": 2.0}}}},
                          str(tmp_path / "p.toml"), tmp_path)
    store = spec.build_params()
    assert store.get("ATC_RAT_PIT_P") == pytest.approx(0.18) and store.get("ANGLE_MAX") == 4500
    assert spec.initial["pd"] == -2.0 and spec.initial["yaw"] == pytest.approx(math.pi / 2)
    assert spec.vehicle.mass_kg == 1.1 and spec.vehicle.effects["ground_effect"]["k"] == 2.0


def test_wind_table_enables_wind_and_a_drag_effect():
    spec = parse_scenario({"duration_s": 1.0, "wind": {"speed_m_s": 4.0, "direction_deg": 90.0}}, "w.toml")
    assert spec.vehicle.effects["wind"]["speed_m_s"] == 4.0
    assert spec.vehicle.effects["wind"]["gust_m_s"] == 0.0
    assert "parasitic_drag" in spec.vehicle.effects


def test_motor_fault_enables_motor_mismatch():
    spec = parse_scenario({"duration_s": 1.0, "faults": [{"at_s": 0.5, "kind": "thrust_loss", "motor": 2,
                                                          "factor": 0.7}]}, "f.toml")
    assert "motor_mismatch" in spec.vehicle.effects
    assert spec.faults[0]["factor"] == 0.7


def test_key_reference_covers_every_expectation_kind():
    text = reference_markdown()
    for kind in REGISTRY:
        assert f'kind = "{kind}"' in text
    assert "`amplitude`" in text and "`channel`" in text


# --- signals ----------------------------------------------------------------------------
def sig(kind, **kw):
    return signals.from_table({"kind": kind, **kw})


def test_doublet_values():
    s = sig("doublet", center=1500.0, amplitude=100.0, width_s=0.5)
    assert [s.value(t) for t in (0.0, 0.49, 0.5, 0.99, 1.0, 5.0)] == [1600, 1600, 1400, 1400, 1500, 1500]
    assert s.length_s() == 1.0


def test_chirp_values_follow_the_linear_sweep_phase():
    s = sig("chirp", center=1500.0, amplitude=50.0, f0_hz=0.5, f1_hz=4.5, duration_s=4.0)
    for t in (0.0, 0.3, 1.7, 3.99):
        phase = 2 * math.pi * (0.5 * t + 0.5 * (4.0 / 4.0) * t * t)
        assert s.value(t) == pytest.approx(1500 + 50 * math.sin(phase), abs=1e-9)
    assert s.value(0.25) == pytest.approx(1500 + 50 * math.sin(2 * math.pi * (0.125 + 0.03125)))
    assert s.value(4.0) == 1500 and s.value(-1.0) == 1500


def test_sine_step_ramp_constant_values():
    s = sig("sine", center=1500.0, amplitude=200.0, freq_hz=2.0, duration_s=1.0)
    assert s.value(0.125) == pytest.approx(1700.0) and s.value(0.375) == pytest.approx(1300.0)
    assert s.value(1.0) == 1500
    st = sig("step", **{"from": 1500.0, "to": 1800.0, "at_s": 0.2})
    assert (st.value(0.19), st.value(0.2)) == (1500, 1800)
    r = sig("ramp", **{"from": 1000.0, "to": 2000.0, "duration_s": 4.0})
    assert (r.value(-1), r.value(1.0), r.value(4.0), r.value(9.0)) == (1000, 1250, 2000, 2000)
    assert sig("constant", pwm=1234.0).value(3.0) == 1234


def test_signal_rides_on_the_channel_and_is_clamped():
    s = sig("doublet", amplitude=600.0, width_s=1.0).bind(1800)
    assert s.center == 1800 and s.value(0.5) == signals.PWM_MAX_US and s.value(1.5) == 1200
    assert sig("ramp", to=1000.0, duration_s=1.0).bind(1600).value(0.5) == 1300


# --- expectations on synthetic samples ----------------------------------------------------
def sample(t, **kw) -> Sample:
    base = dict(t_s=t, alt_m=0.0, pn=0.0, pe=0.0, roll_deg=0.0, pitch_deg=0.0, yaw_deg=0.0,
                des_roll_deg=0.0, des_pitch_deg=0.0, des_yaw_deg=0.0, p_dps=0.0, q_dps=0.0,
                r_dps=0.0, armed=True, on_ground=False)
    base.update(kw)
    return Sample(**base)


def make(kind, **kw):
    return REGISTRY[kind](check({"kind": kind, **kw}, REGISTRY[kind].keys, "expect[0]", "test"))


@pytest.mark.parametrize("kind", sorted(REGISTRY))
def test_expectation_contract(kind):
    cls = REGISTRY[kind]
    assert cls.kind == kind and cls.doc and cls.units and cls.example["kind"] == kind
    names = [k.name for k in cls.keys]
    assert names[:2] == ["kind", "name"] and len(set(names)) == len(names)
    e = cls(check(dict(cls.example), cls.keys, "expect[0]", "test"))
    before = e.result()
    assert isinstance(before, Outcome) and before.passed is False and isinstance(before.text, str)
    for i in range(200):
        e.observe(sample(i * 0.05, alt_m=1.5, armed=i < 150, on_ground=i >= 150))
    out = e.result()
    assert isinstance(out.passed, bool) and isinstance(out.text, str) and out.text
    assert out.measured is None or isinstance(out.measured, (float, list))


def feed(e, samples):
    for s in samples:
        e.observe(s)
    return e.result()


def test_altitude_band_pass_and_fail():
    ok = feed(make("altitude_band", min_m=4.0, max_m=6.0, from_s=1.0),
              [sample(0.0, alt_m=0.0)] + [sample(1 + i * 0.1, alt_m=5 + 0.5 * math.sin(i)) for i in range(50)])
    assert ok.passed and ok.limit == [4.0, 6.0] and 4.5 <= ok.measured[0] <= ok.measured[1] <= 5.5
    bad = feed(make("altitude_band", min_m=4.0, max_m=6.0), [sample(0.0, alt_m=5.0), sample(1.0, alt_m=6.2)])
    assert not bad.passed and bad.measured == [5.0, 6.2]


def test_attitude_rms_wraps_yaw():
    e = make("attitude_rms", axis="yaw", max_deg=2.0)
    ok = feed(e, [sample(i, des_yaw_deg=179.0, yaw_deg=-179.0) for i in range(10)])
    assert ok.passed and ok.measured == pytest.approx(2.0)
    bad = feed(make("attitude_rms", axis="all", max_deg=2.0),
               [sample(i, des_roll_deg=6.0) for i in range(10)])
    assert not bad.passed and bad.measured == pytest.approx(math.sqrt(36 / 3))


def test_landed_disarmed_pass_and_fail():
    flight = [sample(i * 0.5, armed=i < 10, on_ground=i == 0 or i >= 10) for i in range(20)]
    assert feed(make("landed_disarmed", by_s=6.0), flight).measured == 5.0
    assert not feed(make("landed_disarmed", by_s=4.0), flight).passed
    assert not feed(make("landed_disarmed"), [sample(i, armed=False, on_ground=True) for i in range(5)]).passed
    assert not feed(make("landed_disarmed"), [sample(i, armed=True) for i in range(5)]).passed


def test_max_tilt_and_max_rate():
    assert feed(make("max_tilt", max_deg=30.0), [sample(0, roll_deg=20.0, pitch_deg=20.0)]).passed
    bad = feed(make("max_tilt", max_deg=30.0), [sample(0, roll_deg=25.0, pitch_deg=25.0)])
    assert not bad.passed and bad.measured == pytest.approx(math.degrees(math.acos(math.cos(math.radians(25)) ** 2)))
    assert feed(make("max_rate", axis="yaw", max_dps=100.0), [sample(0, p_dps=500.0, r_dps=-90.0)]).passed
    assert not feed(make("max_rate", max_dps=100.0), [sample(0, p_dps=500.0)]).passed


def test_reaches_absolute_and_relative_yaw():
    roll = [sample(i * 0.1, roll_deg=min(45.0, i * 3.0)) for i in range(40)]
    ok = feed(make("reaches", axis="roll", target_deg=45.0, within_s=2.0, after_s=0.0), roll)
    assert ok.passed and ok.measured == pytest.approx(1.4)   # first within 10 %: 42 deg at t = 1.4
    assert not feed(make("reaches", axis="roll", target_deg=45.0, within_s=1.0), roll).passed
    # yaw from 100 deg turning +180 (through the +-180 wrap) starting at t = 1
    yaw = [sample(i * 0.1, yaw_deg=wrap_deg(100.0 + max(0.0, (i * 0.1 - 1.0)) * 90.0)) for i in range(60)]
    rel = feed(make("reaches", axis="yaw", target_deg=180.0, within_s=3.0, after_s=1.0, relative=True,
                    tol_deg=5.0), yaw)
    assert rel.passed and rel.measured == pytest.approx(1.95, abs=0.06)


def test_final_position():
    assert feed(make("final_position", max_dist_m=1.0), [sample(0, pn=5.0), sample(1, pn=0.6, pe=0.6)]).passed
    bad = feed(make("final_position", max_dist_m=1.0, pn=3.0), [sample(0, pn=0.0)])
    assert not bad.passed and bad.measured == pytest.approx(3.0)


# --- replay and the timeline against a stand-in simulation ---------------------------------
class FakeSim:
    """Just what Timeline touches for rc and replay steps."""

    def __init__(self):
        self.time_us = 0
        self.fc = SimpleNamespace(mode_num=0, mode_name="STABILIZE", armed=False)
        self.rc_channels = [1500, 1500, 1000, 1500, 1000] + [1500] * 11

    def step(self, timeline, seconds):
        for _ in range(int(round(seconds * 400))):
            self.time_us += 2500
            timeline(self)


def csv_file(tmp_path: Path) -> Path:
    rows = ["time_s,C1,C2,C3,C4"] + [f"{10 + i * 0.1:.1f},{1500 + i},{1500 - i},{1100 + 10 * i},1500"
                                       for i in range(21)]
    return write(tmp_path, "\n".join(rows) + "\n", "rc.csv")


def test_read_rcin_csv(tmp_path):
    rec = read_rcin_csv(csv_file(tmp_path))
    assert rec.start_s == 10.0 and rec.end_s == pytest.approx(12.0)
    assert rec.value(3, 10.05) == 1100 and rec.value(3, 10.1) == 1110 and rec.value(3, 99.0) == 1300
    bad = write(tmp_path, "t,C1\n0,1500\n", "bad.csv")
    with pytest.raises(InputError, match="time_s"):
        read_rcin_csv(bad)


def test_replay_from_csv_drives_the_channels(tmp_path):
    csv_file(tmp_path)
    spec = parse_scenario({"duration_s": 5.0, "timeline": [
        {"at_s": 1.0, "action": "replay", "file": "rc.csv", "channels": [1, 3], "time_offset_s": 10.5,
         "wait": True},
        {"action": "rc", "channel": 3, "pwm": 1234}]}, str(tmp_path / "r.toml"), tmp_path)
    sim, tl = FakeSim(), Timeline(spec)
    sim.step(tl, 0.5)
    assert sim.rc_channels[2] == 1000                     # not started yet
    sim.step(tl, 0.5 + 0.25)                              # t = 1.25 -> log 10.75 -> row 7
    assert sim.rc_channels[:3] == [1507, 1500, 1170]      # channel 2 not replayed
    sim.step(tl, 1.5)                                     # t = 2.75 > 1 + 1.5: replay over, rc step
    assert sim.rc_channels[0] == 1520 and sim.rc_channels[2] == 1234 and tl.done


def test_replay_from_bin(tmp_path):
    from mavlink_defs.log_formats import RCIN
    from quad_sitl.logs.dataflash import DataFlashWriter

    path = tmp_path / "00000001.BIN"
    with DataFlashWriter(path, [RCIN]) as w:
        for i in range(50):
            w.write("RCIN", 1_000_000 + i * 20_000, *([1500 + i] + [1000 + 2 * i] * 3 + [1500] * 10))
    rec = read_rcin_bin(path)
    assert len(rec.times_s) == 50 and rec.start_s == pytest.approx(1.0) and rec.value(1, 1.5) == 1525
    spec = parse_scenario({"duration_s": 5.0, "timeline": [{"action": "replay", "file": path.name}]},
                          str(tmp_path / "r.toml"), tmp_path)
    sim, tl = FakeSim(), Timeline(spec)
    sim.step(tl, 0.21)                                    # starts at 2.5 ms: log 1.0 + 0.2075 s
    assert sim.rc_channels[:4] == [1510, 1020, 1020, 1020]


def test_replay_errors(tmp_path):
    csv_file(tmp_path)
    with pytest.raises(InputError, match=r"timeline\[0\].channels"):
        parse_scenario({"duration_s": 1.0, "timeline": [{"action": "replay", "file": "rc.csv", "channels": [5]}]},
                       "r.toml", tmp_path)
    with pytest.raises(InputError, match=r"timeline\[0\].file"):
        parse_scenario({"duration_s": 1.0, "timeline": [{"action": "replay", "file": "missing.bin"}]},
                       "r.toml", tmp_path)


def test_rc_signals_and_sticks_on_the_timeline():
    spec = parse_scenario({"duration_s": 5.0, "timeline": [
        {"action": "rc", "sticks": {"throttle": 1400, "yaw": 1600}},
        {"action": "rc", "channel": 1, "signal": {"kind": "doublet", "amplitude": 100, "width_s": 0.5},
         "wait": True},
        {"action": "rc", "channel": 2, "pwm": 1700}]}, "t.toml")
    sim, tl = FakeSim(), Timeline(spec)
    tl(sim)
    assert sim.rc_channels[:4] == [1600, 1500, 1400, 1600]
    sim.step(tl, 0.6)
    assert sim.rc_channels[0] == 1400 and sim.rc_channels[1] == 1500
    sim.step(tl, 0.5)
    assert sim.rc_channels[:2] == [1500, 1700] and tl.done


def test_finished_signals_and_replays_are_written_once_more_then_dropped(tmp_path):
    csv_file(tmp_path)
    spec = parse_scenario({"duration_s": 5.0, "timeline": [
        {"action": "rc", "sticks": {"throttle": 1400}},
        {"action": "rc", "channel": 1, "signal": {"kind": "ramp", "to": 1800, "duration_s": 0.5}},
        {"action": "replay", "file": "rc.csv", "channels": [2], "time_offset_s": 11.9}]},
        str(tmp_path / "r.toml"), tmp_path)
    sim, tl = FakeSim(), Timeline(spec)
    tl(sim)
    assert sim.rc_channels[:3] == [1500, 1481, 1400] and set(tl.signals) == {1} and len(tl.replays) == 1
    sim.step(tl, 0.2)                                     # t = 0.2 s: the replay's 0.1 s are over
    assert sim.rc_channels[:3] == [1620, 1480, 1400] and len(tl.replays) == 0
    sim.step(tl, 0.3)                                     # t = 0.5 s: the ramp at its end, dropped
    assert sim.rc_channels[0] == 1800 and tl.signals == {}
    sim.rc_channels[0] = 1234                             # nothing drives the channel any more
    sim.step(tl, 1.0)
    assert sim.rc_channels[:3] == [1234, 1480, 1400]


def test_readme_key_reference_is_up_to_date():
    assert reference_markdown() in (EXAMPLES / "README.md").read_text()


# --- flights: `fly` exit codes, determinism, the examples ----------------------------------
SHORT = """
name = "short"
duration_s = 8.0
seed = 7
timeline = [
    { at_s = 0.5, mode = "ALT_HOLD" },
    { at_s = 1.5, action = "arm" },
    { at_s = 2.0, action = "rc", channel = 3, pwm = 1800 },
    { action = "wait", until = "altitude", above_m = 1.0, timeout_s = 5.0 },
    { action = "rc", channel = 3, pwm = 1500 },
]
expect = [
    { kind = "max_tilt", max_deg = 10.0 },
    { kind = "attitude_rms", max_deg = 5.0, from_s = 1.0 },
]
"""


def test_fly_exit_0_and_writes_a_log(tmp_path, capsys):
    path = write(tmp_path, SHORT)
    code = main(["fly", str(path), "--speedup", "max", "--log-dir", str(tmp_path / "logs")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "max_tilt" in out and "achieved speed" in out and "00000001.BIN" in out
    assert (tmp_path / "logs" / "00000001.BIN").stat().st_size > 10_000


def test_fly_exit_1_on_an_impossible_expectation(tmp_path, capsys):
    moon = '{ name = "to the moon", kind = "altitude_band", min_m = 100.0, max_m = 200.0, from_s = 7.0 },'
    path = write(tmp_path, SHORT.replace("expect = [", "expect = [\n    " + moon))
    assert main(["fly", str(path), "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    rows = {r["name"]: r for r in result["rows"]}
    assert result["passed"] is False and rows["to the moon"]["passed"] is False
    assert rows["max_tilt"]["passed"] is True and rows["timeline"]["passed"] is True


@pytest.mark.parametrize("edit, fragment", [
    (("duration_s = 8.0", "duration_s = 8.0\nspeed = 3"), "s.toml: speed: got 3, expected one of the keys"),
    (("max_deg = 5.0", 'max_deg = "five"'), "s.toml: expect[1].max_deg: got 'five', expected a number"),
    (("pwm = 1800", "pwm = 2500"), "s.toml: timeline[2].pwm: got 2500, expected a number in [800, 2200]"),
    (("mode = \"ALT_HOLD\"", "mode = \"ALTHOLD\""), "s.toml: timeline[0].mode: got 'ALTHOLD'"),
])
def test_fly_exit_2_on_bad_input_writes_nothing(tmp_path, capsys, edit, fragment):
    path = write(tmp_path, SHORT.replace(*edit))
    logs = tmp_path / "logs"
    assert main(["fly", str(path), "--log-dir", str(logs)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and fragment in err and err.count("\n") == 1, err
    assert "Traceback" not in err and not logs.exists()


def test_fly_exit_2_on_missing_file_and_bad_speedup(tmp_path, capsys):
    assert main(["fly", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in capsys.readouterr().err
    assert main(["fly", str(write(tmp_path, SHORT)), "--speedup", "fast"]) == 2
    assert "--speedup: got 'fast', expected a positive number or 'max'" in capsys.readouterr().err


def test_rc_loss_fault_triggers_the_radio_failsafe_rtl_and_landing(tmp_path):
    """FS_THR_ENABLE 1 (default) with GPS and home: RTL, which lands at home and disarms."""
    doc = SHORT.replace("duration_s = 8.0", "duration_s = 40.0\nfaults = [{ at_s = 5.0, kind = \"rc_loss\" }]")
    result = Scenario.from_file(write(tmp_path, doc.replace("expect = [", 'expect = [{ kind = "landed_disarmed" },'))).run()
    assert result.passed, result.summary()
    assert (5.0, "fault rc_loss") in result.events and any("FC: now RTL" in e for _, e in result.events)


def numbers(result) -> list:
    return [(r.name, r.passed, r.measured) for r in result.rows] + [result.sim_time_s, result.events]


def test_same_seed_same_numbers_and_identical_logs(tmp_path):
    scenario = Scenario.from_file(write(tmp_path, SHORT))
    a = scenario.run(log_dir=tmp_path / "a")
    b = scenario.run(log_dir=tmp_path / "b")
    c = scenario.run(log_dir=tmp_path / "c", seed=8)
    assert numbers(a) == numbers(b)
    assert Path(a.log_path).read_bytes() == Path(b.log_path).read_bytes()
    assert numbers(a) != numbers(c)
    assert Path(a.log_path).read_bytes() != Path(c.log_path).read_bytes()


def test_replay_of_a_flown_log_reproduces_its_rc_input(tmp_path):
    """Fly with a doublet, then replay that log's RCIN into a fresh run: same RCIN out."""
    flown = Scenario.from_file(write(tmp_path, SHORT.replace('pwm = 1500', 'signal = { kind = "doublet", '
                                                             'center = 1500, amplitude = 100, width_s = 0.5 }')))
    first = flown.run(log_dir=tmp_path / "first")
    replay = Scenario.from_dict({"duration_s": 8.0, "timeline": [
        {"at_s": 0.5, "mode": "ALT_HOLD"}, {"at_s": 1.5, "action": "arm"},
        {"at_s": 2.0, "action": "replay", "file": first.log_path, "channels": [1, 2, 3, 4],
         "time_offset_s": 2.0}]}, source=str(tmp_path / "replay.toml"), base_dir=tmp_path)
    second = replay.run(log_dir=tmp_path / "second")
    a, b = read_rcin_bin(Path(first.log_path)), read_rcin_bin(Path(second.log_path))
    times = [t for t in b.times_s if 2.1 <= t <= 7.9]
    same = sum([a.value(ch, t) for ch in (1, 2, 3, 4)] == [b.value(ch, t) for ch in (1, 2, 3, 4)] for t in times)
    assert len(times) > 200 and same >= 0.97 * len(times)   # edges may shift by one RCIN sample
    assert {a.value(3, t) for t in times} >= {1400, 1500, 1600}   # the throttle doublet is in there


@pytest.mark.parametrize("example", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_example_scenario_passes(example, capsys, request):
    if example == "solar_survey.toml":      # flown once for this and tests/test_survey.py (conftest)
        code, out, _ = request.getfixturevalue("solar_survey_flight")
    else:
        code = main(["fly", str(EXAMPLES / example), "--speedup", "max"])
        out = capsys.readouterr().out
    assert code == 0, out


# --- the trace: observe_block is observe row by row, to the bit ------------------------------
def _synthetic_cols(n):
    """A flight-like trace of n rows: climbs, wraps of yaw through +-180, arming and landing."""
    t = np.arange(n) * 0.0025
    cols = {
        "t_s": t, "alt_m": 5.0 + 3.0 * np.sin(0.7 * t), "pn": 40.0 * np.sin(0.3 * t), "pe": 30.0 * np.cos(0.2 * t),
        "roll_deg": 12.0 * np.sin(3.1 * t), "pitch_deg": 9.0 * np.cos(2.3 * t),
        "yaw_deg": (t * 97.0 + 180.0) % 360.0 - 180.0,
        "des_roll_deg": 11.0 * np.sin(3.1 * t + 0.05), "des_pitch_deg": 9.5 * np.cos(2.3 * t),
        "des_yaw_deg": (t * 97.0 + 181.5) % 360.0 - 180.0,
        "p_dps": 80.0 * np.sin(5.0 * t), "q_dps": -60.0 * np.cos(4.0 * t), "r_dps": 150.0 * np.sin(0.9 * t),
        "armed": ((t > 1.0) & (t < 7.0) | (t > 8.0) & (t < 9.0)).astype(float),
        "on_ground": ((t < 1.2) | (t > 7.1) & (t < 7.9) | (t > 9.3)).astype(float),
        "mission_reached": np.floor(t / 2.0),
    }
    cols["tilt_cos"] = np.array([math.cos(r / DEG) * math.cos(p / DEG)
                                 for r, p in zip(cols["roll_deg"].tolist(), cols["pitch_deg"].tolist())])
    return cols


EXAMPLE_SPECS = [
    ("altitude_band", {"min_m": 2.5, "max_m": 8.5, "from_s": 2.0, "to_s": 6.0}),
    ("attitude_rms", {"axis": "all", "max_deg": 2.0, "from_s": 0.5}),
    ("attitude_rms", {"axis": "yaw", "max_deg": 2.0}),
    ("max_tilt", {"max_deg": 30.0, "from_s": 1.0, "to_s": 5.0}),
    ("max_rate", {"axis": "all", "max_dps": 500.0}),
    ("landed_disarmed", {"by_s": 9.5}),
    ("final_position", {"max_dist_m": 50.0}),
    ("mission_reached", {"item": 3}),
    ("max_distance", {"max_m": 60.0, "from_s": 3.0}),
    ("reaches", {"axis": "roll", "target_deg": 11.0, "within_s": 2.0, "after_s": 1.0, "tol_deg": 0.5}),
]


@pytest.mark.parametrize("kind,spec", EXAMPLE_SPECS)
def test_observe_block_equals_observe_per_row(kind, spec):
    n = 4000                                   # 10 s, fed in blocks of uneven sizes
    cols = _synthetic_cols(n)
    by_row, by_block = make(kind, **spec), make(kind, **spec)
    names = [f for f in Sample.__dataclass_fields__]
    for row in zip(*(cols[c].tolist() for c in names)):
        by_row.observe(Sample.from_row(row))
    start = 0
    for size in (1, 999, 1500, 0, 1500):
        part = {c: v[start:start + size] for c, v in cols.items()}
        by_block.observe_block(part, size)
        start += size
    assert start == n
    a, b = by_row.result(), by_block.result()
    assert a == b and by_row.samples == by_block.samples > 0
    assert a.measured is None or isinstance(a.measured, (float, list)) and not isinstance(a.measured, np.floating)


def test_trace_records_what_sample_from_sim_reads():
    from quad_sitl.loop import Simulation
    from quad_sitl.scenario.trace import Trace

    sim = Simulation(seed=3)
    trace = Trace([])
    sim.run_for(2.0)                           # boot: the AHRS settles
    sim.set_mode("STABILIZE")
    sim.arm(force=True)
    sim.set_rc(3, 1700)
    sim.set_rc(1, 1600)
    rows = []
    for i in range(1200):
        sim.tick()
        trace.record(sim)
        if i % 7 == 0:
            rows.append((Sample.from_sim(sim), trace.last()))
    moved = {round(a.roll_deg, 3) for a, _ in rows}
    assert len(moved) > 50 and max(a.alt_m for a, _ in rows) > 0.05     # it flew and rolled
    for a, b in rows:
        assert a == b
    # a state set between ticks (set_state, as a calibration's place) is published at once
    sim.plant.set_state(pd=-3.0, roll=0.3, pitch=-0.2, yaw=2.5)
    trace.record(sim)
    assert trace.last() == Sample.from_sim(sim)
    assert trace.last().roll_deg == pytest.approx(0.3 * DEG, abs=1e-9)
