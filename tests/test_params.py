"""Parameter table, store, files and the Copter 3.2 conversion."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from mavlink_defs.params import BY_NAME, GROUPS, INT_RANGE, MAV_TYPE, PARAMS, Param, _check
from quad_sitl.errors import InputError
from quad_sitl.params import (
    THESIS_TABLE_3_2, ParamError, ParamStore, convert_legacy, load_param_file, parse_param_file,
    save_param_file,
)
from quad_sitl.params.convert32 import DROPPED, LEGACY_NAMES, convert_table
from quad_sitl.params.store import STATE_FILE, float32

ROOT = Path(__file__).resolve().parent.parent
THESIS_FILE = ROOT / "examples" / "params" / "thesis_table_3_2_copter32.parm"


# --- the table ---------------------------------------------------------------------------

@pytest.mark.parametrize("p", PARAMS, ids=lambda p: p.name)
def test_every_param_honours_the_contract(p: Param):
    assert 1 <= len(p.name) <= 16 and p.name == p.name.upper()
    assert p.type in MAV_TYPE
    assert p.lo <= p.default <= p.hi
    assert isinstance(p.units, str) and p.doc
    if p.type in INT_RANGE:
        assert float(p.default).is_integer() and float(p.lo).is_integer() and float(p.hi).is_integer()
        cmin, cmax = INT_RANGE[p.type]
        assert cmin <= p.lo and p.hi <= cmax


def test_table_is_unique_and_grouped():
    assert len(BY_NAME) == len(PARAMS)
    assert sum(len(g) for _, g in GROUPS) == len(PARAMS)
    assert PARAMS[0].name == "SYSID_THISMAV"


@pytest.mark.parametrize("name,default", [
    ("LOG_BITMASK", 442367), ("SCHED_LOOP_RATE", 400), ("SIM_RATE_HZ", 1200), ("FRAME_TYPE", 1),
    ("RC3_TRIM", 1100), ("RC1_TRIM", 1500), ("RC3_DZ", 30), ("RC2_DZ", 20), ("RC5_DZ", 0),
    ("ATC_RAT_RLL_P", 0.135), ("ATC_RAT_YAW_FLTE", 2.5), ("ATC_INPUT_TC", 0.15),
    ("PSC_ACCZ_IMAX", 800), ("MOT_THST_HOVER", 0.35), ("MOT_SPIN_MIN", 0.15), ("ANGLE_MAX", 3000),
    ("PILOT_Y_RATE", 202.5), ("ACRO_RP_RATE", 360), ("RTL_ALT", 1500), ("SR0_EXTRA1", 0),
    ("SR6_ADSB", 0), ("FLTMODE_CH", 5), ("SYSID_MYGCS", 255), ("FS_THR_VALUE", 975),
])
def test_ardupilot_defaults(name, default):
    assert BY_NAME[name].default == default


def test_reboot_flags():
    assert BY_NAME["SCHED_LOOP_RATE"].reboot and BY_NAME["SIM_RATE_HZ"].reboot
    assert not BY_NAME["ATC_RAT_RLL_P"].reboot


@pytest.mark.parametrize("bad,why", [
    (Param("A_NAME_LONGER_THAN_16", "FLOAT", 0, 0, 1, "", "x"), "16"),
    (Param("X_P", "FLOAT", 2, 0, 1, "", "x"), "outside"),
    (Param("X_P", "INT8", 0.5, 0, 1, "", "x"), "integer"),
    (Param("X_P", "UINT8", 0, 0, 1, "", "x"), "type"),
    (Param("X_P", "INT8", 0, 0, 300, "", "x"), "storage"),
])
def test_import_check_rejects_bad_entries(bad, why):
    with pytest.raises(ValueError, match=why):
        _check((bad,))
    with pytest.raises(ValueError, match="twice"):
        _check((PARAMS[0], PARAMS[0]))


# --- the store ---------------------------------------------------------------------------

def test_get_set_and_wire_helpers():
    s = ParamStore()
    shown = [p.name for p in PARAMS if not p.enabled_by]    # no ENABLE is 1 by default
    assert s.count == len(shown) == len(s) and list(s) == shown
    assert s.get("ATC_RAT_RLL_P") == 0.135 and s["ANGLE_MAX"] == 3000
    assert s.set("ATC_RAT_RLL_P", 0.2) == 0.2 and s["ATC_RAT_RLL_P"] == 0.2
    assert s.index_of("SYSID_THISMAV") == 0 and s.name_at(0) == "SYSID_THISMAV"
    assert s.index_of("NOPE") is None and s.name_at(len(PARAMS)) is None and s.name_at(-1) is None
    assert (s.mav_type("FRAME_TYPE"), s.mav_type("ANGLE_MAX"), s.mav_type("LOG_BITMASK"),
            s.mav_type("ATC_RAT_RLL_P")) == (2, 4, 6, 9)
    assert s.values_as_float("ATC_RAT_RLL_P") == float32(0.2) != 0.2
    assert s.defaults_for("ATC_RAT_RLL_P") == 0.135
    assert isinstance(s["LOG_BITMASK"], int) and isinstance(s["ATC_INPUT_TC"], float)


@pytest.mark.parametrize("name,value,text", [
    ("ATC_RAT_RLL_P", 50.0, "mavlink: ATC_RAT_RLL_P: got 50.0, expected a value in [0, 2]"),
    ("ANGLE_MAX", 9000, "ANGLE_MAX: got 9000.0, expected a value in [1000, 8000] cdeg"),
    ("ATC_RAT_RLL_P", float("nan"), "ATC_RAT_RLL_P: got nan, expected a finite number in [0, 2]"),
    ("ATC_RAT_RLL_P", float("inf"), "got inf, expected a finite number"),
    ("ATC_RAT_RLL_P", "0.2", "ATC_RAT_RLL_P: got '0.2', expected a number in [0, 2]"),
    ("ATC_RAT_RLL_P", True, "got True, expected a number"),
    ("ATC_RAT_RLL_Q", 0.1, "ATC_RAT_RLL_Q: got 0.1, expected a known ArduCopter 4.x parameter name "
                           "(did you mean ATC_RAT_RLL_P"),
])
def test_refused_writes_name_param_value_and_range(name, value, text):
    s = ParamStore()
    before = dict(s.values)
    with pytest.raises(ParamError) as info:
        s.set(name, value)
    assert text in str(info.value)
    assert isinstance(info.value, InputError) and info.value.param == name
    assert s.values == before and s.version == 0


def test_unknown_names_are_key_errors_too():
    s = ParamStore()
    with pytest.raises(KeyError):  # consumers fall back on `except KeyError`
        s.get("INS_HNTC2_FREQ")
    with pytest.raises(ParamError, match="INS_HNTC2_FREQ"):
        s.get("INS_HNTC2_FREQ")
    assert s.get("INS_HNTC2_FREQ", None) is None and s.get("ANGLE_MAX", None) == 3000
    with pytest.raises(KeyError):
        s["INS_HNTC2_FREQ"]


def test_integers_round_like_ardupilot():
    s = ParamStore()
    assert s.set("FLTMODE1", 5.999) == 6      # +0.01 then truncate
    assert s.set("FLTMODE2", 2.98) == 2       # truncation, not rounding
    assert s.set("ANGLE_MAX", 4500.7) == 4500
    neg = ParamStore(table=[Param("T_I8", "INT8", 0, -100, 100, "", "test")])
    assert neg.set("T_I8", -1.995) == -2 and neg.set("T_I8", -2.5) == -2


def test_float_bounds_compare_as_c_floats():
    s = ParamStore()  # a GCS echoes float32(0.1), slightly below the 0.1 bound
    assert s.set("ATC_THR_MIX_MIN", float32(0.1)) == float32(0.1)
    with pytest.raises(ParamError):
        s.set("ATC_THR_MIX_MIN", 0.0999)


def test_version_and_subscribers_follow_changes():
    s = ParamStore()
    seen = []
    unsubscribe = s.subscribe(lambda n, v: seen.append((n, v)))
    s.set("ATC_RAT_RLL_P", 0.2)
    s.set("ATC_RAT_RLL_P", 0.2)  # same value: no change
    assert s.version == 1 and seen == [("ATC_RAT_RLL_P", 0.2)]
    s.set_many({"ATC_RAT_PIT_P": 0.3, "ATC_RAT_YAW_P": 0.4})
    assert s.version == 3 and len(seen) == 3
    with pytest.raises(ParamError):
        s.set_many([("ATC_RAT_PIT_P", 0.5), ("ATC_RAT_YAW_P", 99)])
    assert s["ATC_RAT_PIT_P"] == 0.3 and s.version == 3  # all-or-nothing
    unsubscribe()
    s.set("ATC_RAT_RLL_P", 0.25)
    assert len(seen) == 3


def test_persistence_round_trip(tmp_path):
    a = ParamStore(state_dir=tmp_path)
    a.set("ATC_RAT_RLL_P", 0.1476)
    a.set("FLTMODE1", 5)
    a.close()                                   # saving is debounced: close() flushes
    b = ParamStore(state_dir=tmp_path)
    assert b["ATC_RAT_RLL_P"] == 0.1476 and b["FLTMODE1"] == 5 and b.warnings == []
    assert b.is_saved("FLTMODE1") and not b.is_saved("FLTMODE2")
    text = (tmp_path / STATE_FILE).read_text()
    assert "ATC_RAT_RLL_P" in text and "ANGLE_MAX" not in text  # only what was set
    assert not list(tmp_path.glob("*.tmp"))


def test_saving_is_debounced_into_one_write_off_the_setting_thread(tmp_path):
    s = ParamStore(state_dir=tmp_path)
    s.save_delay_s = 0.15
    t0 = time.perf_counter()
    for k in range(200):
        s.set("ATC_RAT_RLL_P", 0.1 + 0.001 * k)
        s.set("FLTMODE1", k % 6)
    took = time.perf_counter() - t0
    assert s.saves == 0 and s.dirty and not (tmp_path / STATE_FILE).exists()
    assert took < 0.15                               # 400 sets, no fsync among them
    deadline = time.monotonic() + 5
    while s.saves == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert s.saves == 1 and not s.dirty              # one write for the whole window
    got = {n: v for n, v, _ in parse_param_file(tmp_path / STATE_FILE)}
    assert got == {"ATC_RAT_RLL_P": s["ATC_RAT_RLL_P"], "FLTMODE1": 199 % 6}
    s.set("FLTMODE1", 5)
    s.close()                                        # flushes the pending set at once
    assert ParamStore(state_dir=tmp_path)["FLTMODE1"] == 5 and s.saves == 2


def test_saved_values_win_over_a_defaults_file(tmp_path):
    with ParamStore(state_dir=tmp_path / "s") as saved:
        saved.set("ATC_RAT_RLL_P", 0.2)
    defaults = tmp_path / "d.parm"
    defaults.write_text("ATC_RAT_RLL_P 0.3\nATC_RAT_PIT_P 0.3\n")
    s = ParamStore(state_dir=tmp_path / "s")
    load_param_file(s, defaults, as_defaults=True)
    assert s["ATC_RAT_RLL_P"] == 0.2 and s["ATC_RAT_PIT_P"] == 0.3
    assert s.defaults_for("ATC_RAT_RLL_P") == 0.3
    s.wipe()
    assert s["ATC_RAT_RLL_P"] == 0.3 and not (tmp_path / "s" / STATE_FILE).exists()
    assert ParamStore(state_dir=tmp_path / "s")["ATC_RAT_RLL_P"] == 0.135


def test_unknown_and_out_of_range_saved_values_become_warnings(tmp_path):
    (tmp_path / STATE_FILE).write_text("ATC_RAT_RLL_P 0.2\nOLD_GONE_PARAM 3\nANGLE_MAX 99999\n")
    (tmp_path / f".{STATE_FILE}.abc.tmp").write_text("half a fi")
    s = ParamStore(state_dir=tmp_path)
    assert s["ATC_RAT_RLL_P"] == 0.2 and s["ANGLE_MAX"] == 3000
    assert len(s.warnings) == 2 and "OLD_GONE_PARAM" in s.warnings[0] and "ANGLE_MAX" in s.warnings[1]
    assert not list(tmp_path.glob("*.tmp"))  # a killed writer's leftovers are cleaned up


def test_wipe_resets_everything(tmp_path):
    s = ParamStore(state_dir=tmp_path)
    s.set("ANGLE_MAX", 4500)
    s.wipe()
    assert s["ANGLE_MAX"] == 3000 and not (tmp_path / STATE_FILE).exists()
    assert ParamStore(state_dir=tmp_path)["ANGLE_MAX"] == 3000


WRITER = textwrap.dedent("""
    import sys
    from quad_sitl.params import ParamStore
    s = ParamStore(state_dir=sys.argv[1])
    s.save_delay_s = 0.01          # save often, so the kill lands in or between writes
    values = [0.01 * k for k in range(1, 100)]
    s.set("ATC_RAT_RLL_P", values[0])
    s.set("ANGLE_MAX", 1000)
    s.flush()                      # the file exists before the first kill can land
    print("ready", flush=True)
    i = 0
    while True:
        s.set("ATC_RAT_RLL_P", values[i % len(values)])
        s.set("ANGLE_MAX", 1000 + i % 7000)
        i += 1
""")


@pytest.mark.parametrize("delay_s", [0.05, 0.2, 0.45])
def test_kill_9_during_saves_leaves_a_valid_store(tmp_path, delay_s):
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == b"ready"
        end = time.monotonic() + 20.0      # the first save has landed (slow on a loaded machine)
        while not (tmp_path / STATE_FILE).exists() and time.monotonic() < end:
            time.sleep(0.005)
        time.sleep(delay_s)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    entries = parse_param_file(tmp_path / STATE_FILE)  # parseable, never torn
    assert {n for n, _, _ in entries} <= {"ATC_RAT_RLL_P", "ANGLE_MAX"}
    s = ParamStore(state_dir=tmp_path)
    assert s.warnings == []
    assert any(math.isclose(s["ATC_RAT_RLL_P"], 0.01 * k) for k in range(1, 100))
    assert 1000 <= s["ANGLE_MAX"] < 8000


# --- files -------------------------------------------------------------------------------

def test_parse_mission_planner_mavproxy_and_qgc_lines(tmp_path):
    f = tmp_path / "mixed.parm"
    f.write_text(
        "# header comment\n"
        "\n"
        "ATC_RAT_RLL_P,0.15\n"
        "ATC_RAT_PIT_P\t0.16   # inline comment\n"
        "  angle_max   4000  9  extra fields\n"
        "1\t1\tATC_RAT_YAW_P\t0.2\t9\n"
    )
    assert parse_param_file(f) == [("ATC_RAT_RLL_P", 0.15, 3), ("ATC_RAT_PIT_P", 0.16, 4),
                                   ("ANGLE_MAX", 4000.0, 5), ("ATC_RAT_YAW_P", 0.2, 6)]


@pytest.mark.parametrize("line,fragment", [
    ("ATC_RAT_RLL_P", "got 'ATC_RAT_RLL_P', expected NAME,VALUE (Mission Planner) or NAME VALUE (MAVProxy)"),
    ("ATC_RAT_RLL_P,abc", "ATC_RAT_RLL_P: got 'abc', expected a number"),
    ("ATC_RAT_RLL_P nan", "expected a finite number"),
    ("9BAD 1", "got '9BAD 1'"),
])
def test_bad_lines_name_file_and_line(tmp_path, line, fragment):
    f = tmp_path / "bad.parm"
    f.write_text(f"ANGLE_MAX 3000\n{line}\n")
    with pytest.raises(InputError) as info:
        parse_param_file(f)
    assert f"{f}:2" in str(info.value) and fragment in str(info.value)


def test_a_bad_file_applies_nothing(tmp_path):
    f = tmp_path / "bad.parm"
    f.write_text("ATC_RAT_RLL_P,0.2\nATC_RAT_PIT_P,7\nNOT_A_PARAM,1\nANGLE_MAX,4000\n")
    s = ParamStore(state_dir=tmp_path / "state")
    with pytest.raises(ParamError) as info:
        load_param_file(s, f)
    msg = str(info.value)
    assert f"{f}:2: ATC_RAT_PIT_P: got 7.0, expected a value in [0, 2]" in msg
    assert "1 more bad line(s)" in msg and "nothing was applied" in msg
    assert s["ATC_RAT_RLL_P"] == 0.135 and s["ANGLE_MAX"] == 3000 and s.version == 0
    assert not (tmp_path / "state" / STATE_FILE).exists()


def test_unknown_names_can_be_skipped_on_request(tmp_path):
    f = tmp_path / "dump.parm"
    f.write_text("INS_HNTCH_FREQ 80\nANGLE_MAX 4000\n")
    s = ParamStore()
    r = load_param_file(s, f, ignore_unknown=True)
    assert s["ANGLE_MAX"] == 4000 and "INS_HNTCH_FREQ" in r.warnings[0]


def test_save_param_file_round_trips_every_value(tmp_path):
    a = ParamStore()
    a.set_many({"ATC_RAT_RLL_P": 0.1476, "ATC_RAT_YAW_I": 0.0018, "LOG_BITMASK": 655358, "SIM_WIND_DIR": 40.3322})
    out = tmp_path / "all.parm"
    save_param_file(a, out)
    b = ParamStore()
    load_param_file(b, out)
    assert b.values == a.values
    assert "ATC_RAT_YAW_I    0.0018\n" in out.read_text()


# --- Copter 3.2 conversion ---------------------------------------------------------------

def test_thesis_gains_convert_with_ardupilots_x_frame_factor():
    # ArduPilot convert_pid_parameters(): pid_scaler = 1.27, replaced by 0.9 on X/V/H frames.
    assert convert_legacy("RATE_RLL_P", 0.164) == [("ATC_RAT_RLL_P", 0.1476)]
    assert convert_legacy("RATE_RLL_P", 0.164, frame_x=False) == [("ATC_RAT_RLL_P", 0.20828)]
    assert convert_table(THESIS_TABLE_3_2) == {
        "ATC_RAT_RLL_P": 0.1476, "ATC_RAT_RLL_I": 0.045, "ATC_RAT_RLL_D": 0.0036,
        "ATC_RAT_PIT_P": 0.1476, "ATC_RAT_PIT_I": 0.0765, "ATC_RAT_PIT_D": 0.00405,
        "ATC_RAT_YAW_P": 0.18, "ATC_RAT_YAW_I": 0.0018, "ATC_RAT_YAW_D": 0.0,
    }


@pytest.mark.parametrize("legacy,value,expected", [
    ("RATE_RLL_IMAX", 4500, [("ATC_RAT_RLL_IMAX", 1.0)]),
    ("RATE_YAW_IMAX", 1000, [("ATC_RAT_YAW_IMAX", 0.2222222)]),
    ("STB_PIT_P", 4.5, [("ATC_ANG_PIT_P", 4.5)]),
    ("THR_MIN", 130, [("MOT_SPIN_MIN", 0.13)]),
    ("THR_MID", 500, [("MOT_THST_HOVER", 0.5)]),
    ("RATE_RLL_FILT_HZ", 20, [("ATC_RAT_RLL_FLTD", 20.0), ("ATC_RAT_RLL_FLTT", 20.0)]),
    ("RATE_YAW_FILT_HZ", 5, [("ATC_RAT_YAW_FLTE", 5.0)]),
    ("ACRO_RP_P", 4.5, [("ACRO_RP_RATE", 202.5)]),
    ("RC_FEEL_RP", 100, [("ATC_INPUT_TC", 0.08333334)]),
    ("rate_pit_d", 0.004, [("ATC_RAT_PIT_D", 0.0036)]),
    ("ANGLE_MAX", 3000, []),
])
def test_legacy_conversions(legacy, value, expected):
    got = convert_legacy(legacy, value)
    assert [n for n, _ in got] == [n for n, _ in expected]
    assert [v for _, v in got] == pytest.approx([v for _, v in expected], rel=1e-6)


def test_legacy_names_never_shadow_4x_names():
    assert not (set(LEGACY_NAMES) | set(DROPPED)) & set(BY_NAME)
    s = ParamStore()
    for legacy in LEGACY_NAMES:  # every conversion target exists in the table
        for new, _ in convert_legacy(legacy, 1.0):
            assert new in s


def test_thesis_example_file_loads_as_4x_gains():
    s = ParamStore()
    result = load_param_file(s, THESIS_FILE)
    assert result.warnings == [] and len(result.applied) == 9
    assert s["ATC_RAT_RLL_P"] == 0.1476 and s["ATC_RAT_PIT_D"] == 0.00405 and s["ATC_RAT_YAW_I"] == 0.0018
    assert dict(parse_param_file(THESIS_FILE)[i][:2] for i in range(9)) == THESIS_TABLE_3_2


def test_frame_in_the_file_selects_the_factor_and_4x_names_win(tmp_path):
    f = tmp_path / "plus.parm"
    f.write_text("FRAME,0\nRATE_RLL_P,0.164\nRATE_PIT_P,0.164\nATC_RAT_PIT_P,0.11\nTHR_MAX,1000\n")
    s = ParamStore()
    r = load_param_file(s, f)
    assert s["FRAME_TYPE"] == 0 and s["ATC_RAT_RLL_P"] == 0.20828
    assert s["ATC_RAT_PIT_P"] == 0.11  # explicit 4.x value beats the converted one
    assert "THR_MAX" in r.warnings[0] and "no 4.x equivalent" in r.warnings[0]


def test_converted_value_out_of_range_names_both_names(tmp_path):
    f = tmp_path / "wild.parm"
    f.write_text("RATE_RLL_P,5\n")
    with pytest.raises(ParamError) as info:
        load_param_file(ParamStore(), f)
    assert "RATE_RLL_P 5 -> ATC_RAT_RLL_P" in str(info.value) and "got 4.5" in str(info.value)


# --- docs --------------------------------------------------------------------------------

def test_param_docs_are_generated_and_current():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import gen_param_docs
    finally:
        sys.path.pop(0)
    text = gen_param_docs.render()
    assert all(f"`{p.name}`" in text for p in PARAMS)
    assert gen_param_docs.main(["--check"]) == 0, "run python tools/gen_param_docs.py"
