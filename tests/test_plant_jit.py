"""The compiled plant (plant_jit, one kernel per tick) against Plant.step's Python hooks.

Both paths must give the same floats, bit for bit (repr), on a flight that sits on the
ground, climbs and rotates under uneven PWM, and falls back to a touchdown; and the kernel
must give the same numbers compiled and as plain Python (QUAD_SITL_NO_JIT=1).
"""

from __future__ import annotations

import json

import pytest
from jit_script import run_json

from quad_sitl import jit
from quad_sitl.loop import build_effects
from quad_sitl.sim import plant_jit
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.plant import Plant
from quad_sitl.vehicle.loader import load_vehicle

VEHICLE = load_vehicle("thesis_f450")
DT = 1.0 / 1200.0
needs_jit = pytest.mark.skipif(not jit.available(), reason="numba not importable")

SNAP_FIELDS = ("pn", "pe", "pd", "vn", "ve", "vd", "p", "q", "r", "r11", "r12", "r13", "r21", "r22",
               "r23", "r31", "r32", "r33", "u", "v", "w", "ua", "va", "wa", "height_agl_m",
               "on_ground", "omega_rad_s", "thrust_n", "torque_nm", "voltage_v", "current_a", "t_s",
               "dt_s")


def pwm_programme(tick: int):
    """On the ground, a lopsided climb (it rolls, pitches and yaws), then a fall to the ground."""
    if tick < 100:
        return (1000, 1000, 1000, 1000)
    if tick < 500:
        return (1720, 1690, 1735, 1700)
    if tick < 900:
        return (1640, 1655, 1600, 1650)
    return (1150, 1150, 1150, 1150)


def effects(kind: str):
    if kind == "vehicle":
        return build_effects(VEHICLE, 3)
    if kind == "none":
        return []
    return [REGISTRY["thrust_scale"](scale=0.07), REGISTRY["battery_sag"](v_ref_v=11.9),
            REGISTRY["torque_scale"](scale=-0.12), REGISTRY["motor_lag"](tau_s=0.02)]


def record(plant: Plant, ticks: int, python_steps=()):
    """repr of everything the plant exposes, per tick; ticks in python_steps use step()."""
    rows, heights = [], []
    for n in range(ticks):
        plant.set_pwm(pwm_programme(n))
        if n in python_steps:
            for _ in range(3):
                plant.step(DT)
        else:
            plant.advance(DT, 3)
        s = plant.snap
        rows.append(repr((plant.body.state, [getattr(s, f) for f in SNAP_FIELDS], plant.specific_force,
                          plant.wrench, plant.touchdown_speed_m_s, plant.battery.soc)))
        heights.append(s.height_agl_m)
    return rows, max(heights)


@needs_jit
@pytest.mark.parametrize("kind", ["vehicle", "none", "gains"])
def test_compiled_advance_matches_python_hooks(kind):
    fast = Plant(VEHICLE, effects(kind))
    slow = Plant(VEHICLE, effects(kind), compiled=False)
    assert fast._compiled and not slow._compiled
    (a, top), (b, _) = record(fast, 1300), record(slow, 1300)
    first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
    assert first is None, f"tick {first}:\n{a[first]}\n{b[first]}"
    # the flight climbs, rotates and touches down again
    assert slow.touchdown_speed_m_s > 0.2 and slow.snap.on_ground
    assert top > 0.3 and abs(slow.body.state[9]) > 1e-3  # it yawed


@needs_jit
def test_mixed_step_and_advance_hand_over_the_lag_state():
    fast = Plant(VEHICLE, effects("vehicle"))
    slow = Plant(VEHICLE, effects("vehicle"), compiled=False)
    python_steps = set(range(100, 103)) | set(range(300, 340))
    assert record(fast, 500, python_steps) == record(slow, 500, python_steps)


def test_compiled_forms_are_declared():
    assert REGISTRY["motor_lag"].compiled() and REGISTRY["battery_sag"].compiled()
    assert REGISTRY["vibration"].compiled()           # imu hook only: runs in the sensors
    assert not REGISTRY["wind"].compiled() and not REGISTRY["motor_mismatch"].compiled()
    assert not Plant(VEHICLE, [REGISTRY["wind"](), REGISTRY["motor_lag"]()])._compiled


KERNEL_SCRIPT = """
import json
import numpy as np
from quad_sitl.sim import plant_jit
from quad_sitl.sim.motors import rotor_geometry
from quad_sitl.sim.battery import Battery
k, out = plant_jit.new_k(), np.zeros(plant_jit.OUT_SIZE)
pack = np.array(Battery(3, 2600.0, 4.2, 3.3, 0.05, 0.8).state)
k[plant_jit.EFFICIENCY] = 0.7
xs, ys, dirs = rotor_geometry("quad_x", 0.225)
k[plant_jit.KT], k[plant_jit.KQ] = 1.2e-5, 2.1e-7
k[plant_jit.GEO:plant_jit.GEO + 12] = xs + ys + dirs
k[plant_jit.MASS], k[plant_jit.GRAV] = 1.1, 9.80665
k[plant_jit.IXX], k[plant_jit.IYY], k[plant_jit.IZZ] = 0.014, 0.0137, 0.0195
k[plant_jit.LAG_ON], k[plant_jit.ALPHA], k[plant_jit.N_GAINS] = 1.0, 0.02, 2.0
k[plant_jit.GAINS:plant_jit.GAINS + 4] = (0.97, 0.97, 1.05, 1.0)
k[plant_jit.ESC:plant_jit.ESC + 6] = (1000.0, 1.0 / 1000.0, 0.1, 1.0 / 0.9, 0.6, 900.0)
k[plant_jit.GEAR_TC] = 0.02
rows = []
out[plant_jit.O_ON_GROUND] = 1.0
for n in range(900):
    w = (1000.0,) * 4 if n < 50 else (1720.0, 1705.0, 1733.0, 1712.0) if n < 500 else (1250.0,) * 4
    plant_jit.advance(k, out, pack, 1.0 / 1200.0, 3, *w)
    rows.append(repr(out.tolist() + pack.tolist()))
print(json.dumps(rows))
"""


def _kernel_rows(no_jit: bool):
    return run_json(KERNEL_SCRIPT, no_jit)


@needs_jit
def test_kernel_compiled_matches_plain_python():
    compiled, plain = _kernel_rows(False), _kernel_rows(True)
    assert len(compiled) == 900
    first = next((i for i, (x, y) in enumerate(zip(compiled, plain)) if x != y), None)
    assert first is None, f"tick {first}:\n{compiled[first]}\n{plain[first]}"
    last = json.loads(compiled[-1].replace("(", "[").replace(")", "]"))
    assert last[plant_jit.O_ON_GROUND] == 1.0 and last[plant_jit.O_TOUCHDOWN] > 0.2


def test_kernel_layout_fits():
    k, out = plant_jit.new_k(), plant_jit.new_out()
    assert plant_jit.GAINS + 2 * plant_jit.MAX_GAINS == plant_jit.ESC and plant_jit.ESC + 6 == plant_jit.GEAR
    assert plant_jit.GEAR + 3 == plant_jit.GEAR_TC and plant_jit.GEAR_TC + 1 == plant_jit.N_DRAG
    assert plant_jit.N_DRAG + 1 == plant_jit.DRAG and plant_jit.DRAG + 3 * plant_jit.MAX_DRAG == plant_jit.EFFICIENCY
    assert plant_jit.EFFICIENCY + 1 == k.size
    assert plant_jit.O_T + 1 == plant_jit.O_CMD and plant_jit.O_CMD + 4 == plant_jit.O_PWM
    assert plant_jit.O_PWM + 4 == len(out)


@needs_jit
def test_zero_steps_only_settles_the_battery():
    fast = Plant(VEHICLE, effects("vehicle"))
    slow = Plant(VEHICLE, effects("vehicle"), compiled=False)
    for p in (fast, slow):
        record(p, 150)
        p.set_pwm((1600, 1600, 1600, 1600))
        p.advance(DT, 0)
    assert repr(fast.body.state) == repr(slow.body.state)
    assert repr([getattr(fast.snap, f) for f in SNAP_FIELDS[:-2]]) == \
        repr([getattr(slow.snap, f) for f in SNAP_FIELDS[:-2]])
