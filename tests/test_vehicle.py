"""Vehicle files: the shipped thesis vehicle, validation of bad files, and its hover point."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from quad_sitl.cli.main import main
from quad_sitl.errors import InputError
from quad_sitl.loop import Simulation
from quad_sitl.sim.plant import Plant
from quad_sitl.vehicle import load_vehicle
from quad_sitl.vehicle.loader import BUILTIN
from quad_sitl.vehicle.schema import FIELDS

SHIPPED = BUILTIN["thesis_f450"]


def test_every_constant_has_units_and_a_source():
    text = SHIPPED.read_text()
    v = load_vehicle()
    for f in FIELDS:
        assert f.key in v.sources, f"{f.section}.{f.key} has no source"
        assert re.search(rf'^{f.key} = {{ value = .*units = "{re.escape(f.units)}"', text, re.M), f.key


def test_thesis_numbers_are_used():
    v = load_vehicle()
    assert v.mass_kg == pytest.approx(0.957)
    # Table 4.2, with the CAD Y axis taken as the vertical one
    assert (v.ixx_kgm2, v.iyy_kgm2, v.izz_kgm2) == pytest.approx((0.0142014, 0.0137221, 0.0194686))
    assert v.izz_kgm2 > max(v.ixx_kgm2, v.iyy_kgm2)  # flat X frame: yaw inertia is the largest
    assert v.capacity_mah == 2600 and v.cells == 3 and v.radius_m == pytest.approx(0.1397)


def test_hover_thrust_demand_is_plausible_at_full_and_nominal_voltage():
    v = load_vehicle()
    full = Plant(v, []).hover_thrust_fraction()
    nominal = full * (v.effects["battery_sag"]["v_ref_v"] / 11.1) ** 2
    assert 0.35 <= full <= 0.55 and 0.35 <= nominal <= 0.55
    assert full == pytest.approx(0.383, abs=0.005)


def test_learned_hover_throttle_in_flight_is_in_the_plausible_band():
    sim = Simulation(seed=3)
    sim.run_for(3.0)
    assert sim.set_mode("ALT_HOLD")[0]
    assert sim.arm()[0]
    sim.set_rc(3, 1750)
    sim.run_until(lambda s: s.altitude_m() > 3.0, 15.0)
    sim.set_rc(3, 1500)
    sim.run_for(25.0)
    learned = sim.fc.motors.get_throttle_hover()
    # Hover learning moves MOT_THST_HOVER from its 0.35 default to what this vehicle needs:
    # 0.383 at full voltage, a little more as the pack sags.
    assert 0.37 <= learned <= 0.45, learned
    assert abs(sim.altitude_m() - 3.0) < 2.0


def _write(tmp_path: Path, old: str, new: str) -> Path:
    text = SHIPPED.read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new))
    return p


@pytest.mark.parametrize("old,new,fragment", [
    ("mass_kg = { value = 0.957", "mass_kg = { value = -1.0", "frame.mass_kg: got -1.0, expected a value in [0.05, 50]"),
    ("mass_kg = { value = 0.957", "mass_kg = { value = \"heavy\"", "frame.mass_kg: got 'heavy', expected a number in kg"),
    ('units = "kg", source = "thesis Appendix C', 'units = "g", source = "thesis Appendix C',
     "frame.mass_kg.units: got 'g', expected units 'kg'"),
    ("[rotor]", "[rotor]\nblades = 2", "rotor.blades: got 2, expected one of"),
    ('frame_layout = "quad_x"', 'frame_layout = "hexa"', "frame_layout: got 'hexa', expected one of quad_x, quad_plus"),
    ("[effects.motor_lag]", "[effects.motor_lagg]", "effects.motor_lagg: got 'motor_lagg', expected an effect name"),
    ("tau_s = { value = 0.04", "tau_s = { value = 5.0", "effects.motor_lag.tau_s: got 5.0, expected a value in [0.002, 0.5]"),
])
def test_bad_vehicle_file_names_key_value_and_range(tmp_path, old, new, fragment):
    p = _write(tmp_path, old, new)
    with pytest.raises(InputError) as exc:
        load_vehicle(p)
    assert fragment in str(exc.value)
    assert str(p) in str(exc.value)


def test_missing_constant_and_broken_toml(tmp_path):
    p = _write(tmp_path, "arm_length_m = {", "# arm_length_m = {")
    with pytest.raises(InputError, match=r"frame\.arm_length_m: got None, expected a value in m \(missing\)"):
        load_vehicle(p)
    q = tmp_path / "broken.toml"
    q.write_text("[frame\nmass_kg = 1")
    with pytest.raises(InputError, match="expected valid TOML"):
        load_vehicle(q)


def test_cli_vehicle_show_bad_file_exit_2_one_line(tmp_path, capsys):
    p = _write(tmp_path, "mass_kg = { value = 0.957", "mass_kg = { value = 0.0")
    assert main(["vehicle", "show", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "frame.mass_kg: got 0.0" in err[0] and "Traceback" not in err[0]


def test_cli_vehicle_show_prints_sources(capsys):
    assert main(["vehicle", "show"]) == 0
    out = capsys.readouterr().out
    assert "0.957" in out and "Table 4.2" in out
