"""Contract test over every effect in quad_sitl.sim.effects.REGISTRY (auto-discovering).

A new effect file that registers itself is picked up here without editing this file:
identity fields, instantiation, float/array agreement of every hook, no mutation of
caller-owned arrays, determinism of random effects, and a 2 s run in the plant. Below
the generic part are numeric physics checks of the individual effects.
"""

from __future__ import annotations

import math
import random
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quad_sitl.errors import InputError
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.effects.base import ARRAY_MATH, CHANNELS, FLOAT_MATH, HOOKS, Effect, EffectParam
from quad_sitl.sim.motors import rotor_geometry
from quad_sitl.sim.plant import Plant
from quad_sitl.sim.rigid_body import quat_from_euler, rotation
from quad_sitl.sim.snapshot import PlantSnapshot
from quad_sitl.vehicle.loader import load_vehicle

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = load_vehicle("thesis_f450")
NAMES = sorted(REGISTRY)
N = 50
DT = 1.0 / 1200.0

# Effects whose simulation output depends on self.rng. The test detects randomness itself
# (two seeds, same states) and asserts that the detected set is exactly this one, so an
# effect that silently ignores its rng, or one that is random without saying so, fails.
RANDOM_EFFECTS = {"wind", "vibration"}
# Parameter values that make a random effect deterministic (for float/array agreement).
DETERMINISTIC = {"wind": {"turb_m_s": 0.0, "gust_m_s": 0.0}}
# Effects whose array (analysis) mode is deliberately a no-op (documented in the effect).
ARRAY_NOOP = {"vibration"}
# Effects that mutate caller-owned numpy arrays in array mode (``x *= k`` on a shared array,
# or keeping references to the caller's arrays as filter state). Not fixed here because
# these files belong to other owners; xfail so the bug stays visible.
KNOWN_ALIASING: dict[str, str] = {}
# Values that make neutral-default effects do something in the plant test.
ACTIVE = {
    "thrust_scale": {"scale": 0.1},
    "torque_scale": {"scale": 0.2},
    "motor_mismatch": {"eps1": 0.05, "eps3": -0.03},
}

PER_ROTOR = ("pwm_us", "omega_cmd_rad_s", "omega_rad_s", "thrust_n", "torque_nm")
_IDENT = re.compile(r"^[a-z][a-z0-9_]*$")


# --- helpers --------------------------------------------------------------------------------

def random_states(gen: np.random.Generator, n: int) -> dict:
    """n random plant states as arrays (one row per state); per-rotor fields as 4 arrays."""
    q = gen.normal(size=(4, n))
    q /= np.sqrt((q * q).sum(axis=0))
    rm = rotation(q[0], q[1], q[2], q[3])
    names = ("r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33")
    st = dict(zip(names, rm))
    u = gen.uniform
    st["t_s"] = u(0.0, 100.0, n)
    st["dt_s"] = np.full(n, DT)
    st["pn"], st["pe"] = u(-5.0, 5.0, n), u(-5.0, 5.0, n)
    h = u(0.05, 3.0, n)
    st["pd"], st["height_agl_m"] = -h, h
    st["vn"], st["ve"], st["vd"] = u(-5.0, 5.0, n), u(-5.0, 5.0, n), u(-3.0, 3.0, n)
    st["wn"], st["we"], st["wd"] = u(-3.0, 3.0, n), u(-3.0, 3.0, n), u(-1.0, 1.0, n)

    def to_body(a, b, c):
        return (st["r11"] * a + st["r21"] * b + st["r31"] * c,
                st["r12"] * a + st["r22"] * b + st["r32"] * c,
                st["r13"] * a + st["r23"] * b + st["r33"] * c)

    st["u"], st["v"], st["w"] = to_body(st["vn"], st["ve"], st["vd"])
    st["ua"], st["va"], st["wa"] = to_body(st["vn"] - st["wn"], st["ve"] - st["we"], st["vd"] - st["wd"])
    st["p"], st["q"], st["r"] = u(-3.0, 3.0, (3, n))
    st["voltage_v"], st["current_a"] = u(10.5, 12.6, n), u(0.0, 30.0, n)
    omega = u(200.0, 500.0, (4, n))
    st["omega_rad_s"] = list(omega)
    st["omega_cmd_rad_s"] = list(omega * u(0.9, 1.1, (4, n)))
    st["pwm_us"] = list(u(1100.0, 1900.0, (4, n)))
    st["thrust_n"] = list(VEHICLE.thrust_coeff * omega ** 2)
    st["torque_nm"] = list(VEHICLE.torque_coeff * omega ** 2)
    return st


def _constants(s: PlantSnapshot) -> None:
    v = VEHICLE
    s.mass_kg, s.ixx, s.iyy, s.izz = v.mass_kg, v.ixx_kgm2, v.iyy_kgm2, v.izz_kgm2
    s.arm_length_m, s.radius_m = v.arm_length_m, v.radius_m
    s.thrust_coeff, s.torque_coeff, s.rotor_inertia = v.thrust_coeff, v.torque_coeff, v.inertia_kgm2
    s.gravity, s.air_density = v.gravity_m_s2, v.air_density_kg_m3
    s.rotor_x_m, s.rotor_y_m, s.spin_dir = rotor_geometry(v.frame, v.arm_length_m)


def array_snapshot(st: dict) -> PlantSnapshot:
    s = PlantSnapshot()
    _constants(s)
    s.xp = ARRAY_MATH
    for k, val in st.items():
        setattr(s, k, [a.copy() for a in val] if k in PER_ROTOR else val.copy())
    s.on_ground = np.zeros(len(st["pn"]), dtype=bool)
    return s


def float_snapshot(st: dict, i: int) -> PlantSnapshot:
    s = PlantSnapshot()
    _constants(s)
    for k, val in st.items():
        setattr(s, k, [float(a[i]) for a in val] if k in PER_ROTOR else float(val[i]))
    s.on_ground = False
    return s


def level_snapshot(height=2.0, omega=330.0) -> PlantSnapshot:
    """A float snapshot of a level vehicle at rest, all rotors at ``omega``."""
    s = PlantSnapshot()
    _constants(s)
    s.height_agl_m, s.pd = height, -height
    s.on_ground = False
    s.omega_rad_s = [omega] * 4
    s.omega_cmd_rad_s = [omega] * 4
    s.thrust_n = [s.thrust_coeff * omega * omega] * 4
    s.torque_nm = [s.torque_coeff * omega * omega] * 4
    s.dt_s = DT
    return s


def set_attitude(s: PlantSnapshot, roll=0.0, pitch=0.0, yaw=0.0) -> None:
    (s.r11, s.r12, s.r13, s.r21, s.r22, s.r23, s.r31, s.r32, s.r33) = rotation(*quat_from_euler(roll, pitch, yaw))


def evaluate(eff: Effect, s: PlantSnapshot, steps: int = 2) -> list:
    """Run every hook of ``eff`` ``steps`` times (state carried over) and collect the outputs.

    Inputs are fresh copies each step, different between steps, so stateful hooks see a
    change; the snapshot time advances by dt per step and is restored afterwards. Outputs
    are copied as collected (aliasing is test_no_mutation_of_caller_arrays' business).
    """
    hooks = eff.hooks()
    collected = []

    class _Out:
        def __iadd__(self, items):
            collected.extend(x.copy() if isinstance(x, np.ndarray) else x for x in items)
            return self

    out = _Out()
    t0 = s.t_s
    for k in range(steps):
        f = 1.0 - 0.1 * k
        if "omega" in hooks:
            w = [x * f for x in s.omega_cmd_rad_s]
            eff.omega(s, w, DT)
            out += w
        if "rotor" in hooks:
            thrust = [x * f for x in s.thrust_n]
            torque = [x * (2.0 - f) for x in s.torque_nm]
            eff.rotor(s, thrust, torque)
            out += thrust + torque
        if "wind" in hooks:
            out += list(eff.wind(s))
        if "wrench" in hooks:
            out += list(eff.wrench(s))
        if "imu" in hooks:
            acc = [s.u * f, s.v * f, s.w * f - 9.8]
            gyro = [s.p * f, s.q * f, s.r * f]
            eff.imu(s, acc, gyro)
            out += acc + gyro
        s.t_s = s.t_s + DT
    s.t_s = t0
    return collected


def random_params(cls, seed: int) -> dict:
    r = random.Random(seed)
    return {p.name: r.uniform(p.lo, p.hi) for p in cls.params}


def defaults(cls) -> dict:
    return {p.name: p.default for p in cls.params}


def float_sequence(cls, params: dict, rng, steps: int = 30) -> list:
    """Outputs of ``steps`` consecutive float steps of one instance (time advancing)."""
    eff = cls(rng=rng, **params)
    s = float_snapshot(random_states(np.random.default_rng(7), 1), 0)
    out = []
    for k in range(steps):
        s.t_s = k * 0.01
        out += evaluate(eff, s, steps=1)
    return out


def hover_pwm(v=VEHICLE) -> float:
    """PWM at which the four rotors (no effects) carry the weight: invert the ESC curve."""
    t_frac = v.mass_kg * v.gravity_m_s2 / (4.0 * v.thrust_coeff * v.omega_max_rad_s ** 2)
    e = v.thrust_expo
    c_live = (-(1.0 - e) + math.sqrt((1.0 - e) ** 2 + 4.0 * e * t_frac)) / (2.0 * e)
    c = v.cmd_min + c_live * (1.0 - v.cmd_min)
    return v.pwm_min_us + c * (v.pwm_max_us - v.pwm_min_us)


def _state_ok(plant) -> bool:
    return all(math.isfinite(x) for x in plant.body.state)


# --- identity -------------------------------------------------------------------------------

def test_registry_holds_the_fixed_names():
    expected = {"motor_lag", "battery_sag", "ground_effect", "rotor_drag", "parasitic_drag", "gyroscopic",
                "cg_offset", "motor_mismatch", "tether", "wind", "vibration", "thrust_scale", "torque_scale"}
    assert expected <= set(REGISTRY)


@pytest.mark.parametrize("name", NAMES)
def test_identity_fields(name):
    cls = REGISTRY[name]
    assert issubclass(cls, Effect)
    assert cls.name == name and _IDENT.match(name)
    assert isinstance(cls.doc, str) and cls.doc.strip()
    assert isinstance(cls.excited_by, str) and cls.excited_by.strip()
    assert isinstance(cls.params, tuple)
    seen = set()
    for p in cls.params:
        assert isinstance(p, EffectParam)
        assert p.name.isidentifier() and p.name not in seen, p.name
        seen.add(p.name)
        assert isinstance(p.units, str) and p.units.strip(), f"{name}.{p.name} has no units"
        assert isinstance(p.doc, str) and p.doc.strip(), f"{name}.{p.name} has no doc"
        assert all(math.isfinite(x) for x in (p.lo, p.hi, p.default))
        assert p.lo < p.hi and p.lo <= p.default <= p.hi, f"{name}.{p.name}: default outside bounds"
    assert cls.channels and len(set(cls.channels)) == len(cls.channels)
    assert set(cls.channels) <= set(CHANNELS), set(cls.channels) - set(CHANNELS)


@pytest.mark.parametrize("name", NAMES)
def test_confused_with_policy(name):
    """An identifier-like entry must be another registered effect (typos fail); anything
    else must be a descriptive phrase of at least two words."""
    cls = REGISTRY[name]
    assert isinstance(cls.confused_with, tuple)
    for entry in cls.confused_with:
        assert isinstance(entry, str) and entry.strip()
        if _IDENT.match(entry):
            assert entry in REGISTRY, f"{name}: confused_with {entry!r} is not a registered effect"
            assert entry != name
        else:
            assert len(entry.split()) >= 2, f"{name}: {entry!r} is neither an effect name nor a description"


@pytest.mark.parametrize("name", NAMES)
def test_hooks_declared(name):
    hooks = REGISTRY[name].hooks()
    assert hooks and set(hooks) <= set(HOOKS)


@pytest.mark.parametrize("name", NAMES)
def test_instantiation(name):
    cls = REGISTRY[name]
    assert cls().param_values() == pytest.approx(defaults(cls))
    for seed in range(5):
        params = random_params(cls, seed)
        assert cls(rng=random.Random(seed), **params).param_values() == pytest.approx(params)
    with pytest.raises(KeyError):
        cls(no_such_parameter=1.0)


@pytest.mark.parametrize("name", NAMES)
def test_vehicle_loader_accepts_defaults_and_rejects_out_of_bounds(name):
    cls = REGISTRY[name]
    v = VEHICLE.with_overrides({f"effects.{name}": {"enabled": True, **defaults(cls)}}, "test")
    assert v.effects[name] == pytest.approx(defaults(cls))
    for p in cls.params:
        with pytest.raises(InputError):
            VEHICLE.with_overrides({f"effects.{name}": {p.name: p.hi + abs(p.hi - p.lo) + 1.0}}, "test")


# --- one formula for floats and arrays ------------------------------------------------------

def _agreement_params(name):
    cls = REGISTRY[name]
    base = DETERMINISTIC.get(name, {})
    sets = [dict(defaults(cls), **base)]
    sets += [dict(random_params(cls, 100 + k), **base) for k in range(3)]
    return sets


@pytest.mark.parametrize("name", NAMES)
def test_float_and_array_agree(name):
    if name in ARRAY_NOOP:
        pytest.skip("array mode is a documented no-op (see test_array_noop_effects)")
    if name in RANDOM_EFFECTS and name not in DETERMINISTIC:
        pytest.skip("random effect without deterministic parameters")
    cls = REGISTRY[name]
    st = random_states(np.random.default_rng(2024), N)
    for params in _agreement_params(name):
        out_a = evaluate(cls(rng=random.Random(1), **params), array_snapshot(st))
        rows = [evaluate(cls(rng=random.Random(1), **params), float_snapshot(st, i)) for i in range(N)]
        fl = np.array(rows, dtype=float)  # N x M
        ar = np.stack([np.broadcast_to(np.asarray(x, dtype=float), (N,)) for x in out_a], axis=1)
        assert ar.shape == fl.shape and fl.shape[1] > 0
        assert np.all(np.isfinite(fl)), (name, params)
        np.testing.assert_allclose(ar, fl, rtol=1e-9, atol=1e-12, err_msg=f"{name} {params}")


@pytest.mark.parametrize("name", sorted(ARRAY_NOOP))
def test_array_noop_effects(name):
    st = random_states(np.random.default_rng(5), N)
    s = array_snapshot(st)
    out = evaluate(REGISTRY[name](rng=random.Random(3)), s)
    ref = evaluate_reference_imu(s)
    for a, b in zip(out, ref):
        np.testing.assert_array_equal(a, b)
    # ... while the simulation (float) mode does change the IMU
    s1 = float_snapshot(st, 0)
    assert evaluate(REGISTRY[name](rng=random.Random(3)), s1) != evaluate_reference_imu(s1)


def evaluate_reference_imu(s):
    out = []
    for k in range(2):
        f = 1.0 - 0.1 * k
        out += [s.u * f, s.v * f, s.w * f - 9.8, s.p * f, s.q * f, s.r * f]
    return out


@pytest.mark.parametrize("name", [n for n in NAMES if {"omega", "rotor"} & set(REGISTRY[n].hooks())])
def test_no_mutation_of_caller_arrays(name, request):
    """In array mode the caller's arrays may be shared (list(s.thrust_n) copies the list,
    not the arrays): hooks must rebind list items, never update arrays in place."""
    if name in KNOWN_ALIASING:
        request.node.add_marker(pytest.mark.xfail(reason=KNOWN_ALIASING[name]))
    cls = REGISTRY[name]
    params = dict(defaults(cls), **ACTIVE.get(name, {}))
    eff = cls(rng=random.Random(0), **params)
    st = random_states(np.random.default_rng(11), N)
    s1 = array_snapshot(st)
    s2 = array_snapshot(st)
    for k in PER_ROTOR:
        setattr(s2, k, [a * 0.9 for a in getattr(s2, k)])
    saved = [(s, k, [a.copy() for a in getattr(s, k)]) for s in (s1, s2) for k in PER_ROTOR]
    for s in (s1, s2):
        if "omega" in eff.hooks():
            eff.omega(s, list(s.omega_cmd_rad_s), DT)
        if "rotor" in eff.hooks():
            eff.rotor(s, list(s.thrust_n), list(s.torque_nm))
    for s, k, copies in saved:
        for a, c in zip(getattr(s, k), copies):
            np.testing.assert_array_equal(a, c, err_msg=f"{name} mutated the caller's {k}")


# --- randomness -----------------------------------------------------------------------------

def _is_random(cls, params) -> bool:
    return float_sequence(cls, params, random.Random(1)) != float_sequence(cls, params, random.Random(2))


def test_random_effects_are_the_declared_ones():
    detected = {n for n in NAMES if _is_random(REGISTRY[n], defaults(REGISTRY[n]))}
    assert detected == RANDOM_EFFECTS


@pytest.mark.parametrize("name", sorted(DETERMINISTIC))
def test_deterministic_overrides_remove_randomness(name):
    cls = REGISTRY[name]
    assert not _is_random(cls, dict(defaults(cls), **DETERMINISTIC[name]))


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_sequence(name):
    cls = REGISTRY[name]
    for params in (defaults(cls), random_params(cls, 9)):
        a = float_sequence(cls, params, random.Random(42))
        b = float_sequence(cls, params, random.Random(42))
        assert a == b
        assert all(math.isfinite(x) for x in a)
    # rng=None means random.Random(0)
    assert float_sequence(cls, defaults(cls), None) == float_sequence(cls, defaults(cls), random.Random(0))


# --- integration: each effect in the plant --------------------------------------------------

def _run_plant(effects, seconds=2.0):
    plant = Plant(VEHICLE, effects)
    plant.set_state(pn=0.5, pe=-0.3, pd=-1.0, vn=1.0, ve=0.5, vd=-0.2, p=0.2, q=-0.1, r=0.3)
    h = hover_pwm()
    # CCW motors 1, 2 slightly faster (net rotor momentum for gyroscopic), then a step on
    # motor 1 at half time (excites motor lag).
    pwm = [h + 10.0, h + 10.0, h - 10.0, h - 10.0]
    n = int(round(seconds * 1200))
    for k in range(n):
        if k == n // 2:
            pwm[0] += 30.0
        plant.set_pwm(pwm)
        plant.step(DT)
        if not _state_ok(plant):
            break
    return plant


_BASELINE = {}


def _baseline():
    if "b" not in _BASELINE:
        _BASELINE["b"] = list(_run_plant([]).body.state)
    return _BASELINE["b"]


def test_hover_pwm_balances_weight():
    plant = Plant(VEHICLE, [])
    plant.set_state(pd=-5.0)
    plant.set_pwm([hover_pwm()] * 4)
    plant.step(DT)
    # the ESC takes whole microseconds, as ArduPilot outputs them: within 1 us of hover
    assert plant.snap.pwm_us[0] == round(hover_pwm())
    assert plant.specific_force[2] == pytest.approx(-VEHICLE.gravity_m_s2, rel=2e-3)


@pytest.mark.parametrize("name", NAMES)
def test_effect_runs_in_plant(name):
    cls = REGISTRY[name]
    plant = _run_plant([cls(rng=random.Random(0), **dict(defaults(cls), **ACTIVE.get(name, {})))])
    assert _state_ok(plant), name
    diff = max(abs(a - b) for a, b in zip(plant.body.state, _baseline()))
    if cls.hooks() == ("imu",) or name == "wind":
        # sensor-only effects and wind alone (nothing reads the airspeed) change no dynamics
        assert diff == 0.0
    else:
        assert diff > 1e-6, f"{name} did not change the trajectory"


def test_all_effects_together_in_plant():
    effects = [REGISTRY[n](rng=random.Random(0), **dict(defaults(REGISTRY[n]), **ACTIVE.get(n, {})))
               for n in NAMES]
    plant = _run_plant(effects)
    assert _state_ok(plant)


def test_wind_needs_a_drag_effect():
    drag = _run_plant([REGISTRY["rotor_drag"]()]).body.state
    both = _run_plant([REGISTRY["wind"](rng=random.Random(0)), REGISTRY["rotor_drag"]()]).body.state
    assert max(abs(a - b) for a, b in zip(drag, both)) > 1e-3


def test_ground_effect_lifts_a_vehicle_resting_just_below_hover_thrust():
    pwm = hover_pwm() - 5.0  # a little under hover thrust: stays on the ground without ground effect
    runs = {}
    for label, effects in (("plain", []), ("ge", [REGISTRY["ground_effect"]()])):
        plant = Plant(VEHICLE, effects)
        plant.set_state(pd=0.0)
        plant.set_pwm([pwm] * 4)
        plant.step(DT)
        first_acc = plant.specific_force[2]
        for _ in range(int(1.0 * 1200) - 1):
            plant.step(DT)
        runs[label] = (first_acc, plant.snap.height_agl_m, plant)
    assert runs["plain"][1] == 0.0 and runs["plain"][2].snap.on_ground
    # first step from the ground: each rotor at z = 0.10 m gets 1/(1 - (R/0.4)^2)
    r = VEHICLE.radius_m
    factor = 1.0 / (1.0 - (r / (4 * 0.10)) ** 2)
    plant = runs["ge"][2]
    t_base = 4.0 * VEHICLE.thrust_coeff * plant.esc.omega_cmd(round(pwm)) ** 2  # whole us
    assert -runs["ge"][0] * VEHICLE.mass_kg == pytest.approx(t_base * factor, rel=1e-9)
    assert factor == pytest.approx(1.139, abs=1e-3)
    # it lifts off; the cushion fades with height, so after 1 s it is still below 1 m (0.27 m)
    assert 0.05 < runs["ge"][1] < 1.0


# --- physics sanity, per effect -------------------------------------------------------------

def _rotor(name, s, **params):
    thrust, torque = list(s.thrust_n), list(s.torque_nm)
    REGISTRY[name](**params).rotor(s, thrust, torque)
    return thrust, torque


def test_ground_effect_magnitudes():
    r = VEHICLE.radius_m
    rh = 0.10
    s = level_snapshot(height=r - rh)  # rotor plane at z = R
    t0 = s.thrust_n[0]
    thrust, torque = _rotor("ground_effect", s)
    assert thrust == pytest.approx([t0 * 16.0 / 15.0] * 4, rel=1e-12)  # +6.67 %
    assert torque == s.torque_nm
    s = level_snapshot(height=2 * r - rh)
    assert _rotor("ground_effect", s)[0][0] / t0 == pytest.approx(1.0 / (1.0 - 1.0 / 64.0), rel=1e-12)
    s = level_snapshot(height=10.0)
    assert _rotor("ground_effect", s)[0][0] / t0 < 1.0002
    s = level_snapshot(height=-0.099)  # rotor almost touching: bracket clamped at 0.6
    assert _rotor("ground_effect", s)[0][0] / t0 == pytest.approx(2.5, rel=1e-12)
    # gain k scales the bracket
    s = level_snapshot(height=r - rh)
    assert _rotor("ground_effect", s, k=2.0)[0][0] / t0 == pytest.approx(1.0 / (1.0 - 2.0 / 16.0), rel=1e-12)
    # nose up: front rotors (1, 3: x > 0) are higher, so they get less ground effect than the rear
    s = level_snapshot(height=0.1)
    set_attitude(s, pitch=math.radians(10))
    thrust, _ = _rotor("ground_effect", s)
    assert thrust[0] < thrust[1] and thrust[2] < thrust[3]
    assert thrust[0] == pytest.approx(thrust[2], rel=1e-12)


def test_rotor_drag_opposes_airspeed_with_expected_magnitude():
    k_d = REGISTRY["rotor_drag"]().k_d
    assert 0.27 < k_d * 4 * 330.0 < 0.33  # ~0.3 N/(m/s) at hover
    s = level_snapshot(omega=330.0)
    s.ua, s.va, s.wa = 2.0, -1.0, 3.0
    fx, fy, fz, mx, my, mz = REGISTRY["rotor_drag"]().wrench(s)
    assert fx == pytest.approx(-k_d * 1320.0 * 2.0, rel=1e-12) and fx < 0
    assert fy == pytest.approx(+k_d * 1320.0 * 1.0, rel=1e-12) and fy > 0
    assert (fz, mx, my, mz) == (0.0, 0.0, 0.0, 0.0)
    # effective drag at this vehicle's hover speed
    omega_hover = math.sqrt(VEHICLE.mass_kg * VEHICLE.gravity_m_s2 / (4 * VEHICLE.thrust_coeff))
    s = level_snapshot(omega=omega_hover)
    s.ua = 1.0
    assert -REGISTRY["rotor_drag"]().wrench(s)[0] == pytest.approx(0.3, abs=0.02)


def test_parasitic_drag_is_quadratic():
    eff = REGISTRY["parasitic_drag"]()
    s = level_snapshot()
    s.ua, s.va, s.wa = 5.0, -3.0, 2.0
    f1 = eff.wrench(s)
    s.ua, s.va, s.wa = 10.0, -6.0, 4.0
    f2 = eff.wrench(s)
    for a, b in zip(f1[:3], f2[:3]):
        assert b == pytest.approx(4.0 * a, rel=1e-12)
    assert f2[0] == pytest.approx(-0.02 * 100.0) and f2[1] == pytest.approx(0.02 * 36.0)
    assert f2[2] == pytest.approx(-0.04 * 16.0)
    assert f2[3:] == (0.0, 0.0, 0.0)


def test_gyroscopic_sign_hand_derived_case():
    # Hand derivation. Give all four rotors CCW spin (spin_dir +1) at 400 rad/s: their
    # angular momentum points up, h = (0, 0, -4 J 400) in FRD (CCW seen from above ->
    # right-hand rule -> toward the viewer above -> -z). Pitch up at q = 2 rad/s, w = (0, 2, 0).
    # The rotors need a torque dh/dt = w x h = (2 * (-1600 J) - 0, 0, 0) = (-3200 J, 0, 0)
    # to follow the body; the reaction on the body is +3200 J about x: a right-roll moment.
    j = 5.1e-5
    s = level_snapshot(omega=400.0)
    s.spin_dir = (1.0, 1.0, 1.0, 1.0)
    s.q = 2.0
    m = REGISTRY["gyroscopic"](j_r_kgm2=j).wrench(s)
    assert m[3] == pytest.approx(3200.0 * j, rel=1e-12) and m[3] > 0
    assert m[:3] == (0.0, 0.0, 0.0) and m[4] == 0.0 and m[5] == 0.0
    # roll right at p = 2: w x h = (0, -2 * (-1600 J), 0) = (0, 3200 J, 0) -> body gets -3200 J about y
    s.q, s.p = 0.0, 2.0
    m = REGISTRY["gyroscopic"](j_r_kgm2=j).wrench(s)
    assert m[4] == pytest.approx(-3200.0 * j, rel=1e-12) and m[3] == 0.0


def test_gyroscopic_matches_minus_w_cross_h_and_cancels_when_balanced():
    gen = np.random.default_rng(3)
    eff = REGISTRY["gyroscopic"]()
    for _ in range(20):
        s = level_snapshot()
        s.omega_rad_s = list(gen.uniform(200, 500, 4))
        s.p, s.q, s.r = gen.uniform(-3, 3, 3)
        h = np.array([0.0, 0.0, -eff.j_r_kgm2 * sum(d * w for d, w in zip(s.spin_dir, s.omega_rad_s))])
        expected = -np.cross([s.p, s.q, s.r], h)
        np.testing.assert_allclose(eff.wrench(s)[3:], expected, rtol=1e-12, atol=1e-15)
    s = level_snapshot(omega=330.0)  # quad X, equal speeds: CW and CCW momenta cancel
    s.p, s.q = 3.0, -2.0
    assert eff.wrench(s)[3:] == (0.0, 0.0, 0.0)


def test_cg_offset_moment_equals_the_moment_about_the_shifted_cg():
    gen = np.random.default_rng(4)
    for dx, dy in ((0.0, 0.008), (0.01, 0.0), (-0.02, 0.015)):
        s = level_snapshot()
        s.thrust_n = list(gen.uniform(1.0, 4.0, 4))
        t_total = sum(s.thrust_n)
        m = REGISTRY["cg_offset"](dx_m=dx, dy_m=dy).wrench(s)
        assert m[3] == pytest.approx(dy * t_total, rel=1e-12)
        assert m[4] == pytest.approx(-dx * t_total, rel=1e-12)
        # independent check: sum r x F about the displaced CG minus about the centre
        about_cg = sum(np.cross([x - dx, y - dy, 0.0], [0.0, 0.0, -t])
                       for x, y, t in zip(s.rotor_x_m, s.rotor_y_m, s.thrust_n))
        about_centre = sum(np.cross([x, y, 0.0], [0.0, 0.0, -t])
                           for x, y, t in zip(s.rotor_x_m, s.rotor_y_m, s.thrust_n))
        np.testing.assert_allclose(m[3:], about_cg - about_centre, rtol=1e-12, atol=1e-15)
    # CG to the right -> right-roll moment (heavy side drops)
    assert REGISTRY["cg_offset"]().wrench(level_snapshot())[3] > 0


def test_motor_failure_zeroes_that_motor():
    for m in (1, 2, 3, 4):
        plant = Plant(VEHICLE, [REGISTRY["motor_mismatch"](fail_motor=m, fail_factor=0.0)])
        plant.set_state(pd=-5.0)
        plant.set_pwm([hover_pwm()] * 4)
        plant.step(DT)
        s = plant.snap
        assert s.omega_rad_s[m - 1] == 0.0 and s.thrust_n[m - 1] == 0.0 and s.torque_nm[m - 1] == 0.0
        others = [i for i in range(4) if i != m - 1]
        assert all(s.thrust_n[i] > 2.0 for i in others)
    # partial failure: thrust and torque times fail_factor exactly
    s = level_snapshot(omega=300.0)
    w = list(s.omega_rad_s)
    REGISTRY["motor_mismatch"](fail_motor=3, fail_factor=0.25).omega(s, w, DT)
    assert w == [300.0, 300.0, 150.0, 300.0]
    # no failure: untouched
    w = list(s.omega_rad_s)
    REGISTRY["motor_mismatch"]().omega(s, w, DT)
    assert w == s.omega_rad_s


def test_motor_mismatch_scales_each_thrust_only():
    s = level_snapshot(omega=300.0)
    eps = (0.05, -0.03, 0.0, 0.1)
    thrust, torque = _rotor("motor_mismatch", s, eps1=eps[0], eps2=eps[1], eps3=eps[2], eps4=eps[3])
    assert thrust == [t * (1.0 + e) for t, e in zip(s.thrust_n, eps)]
    assert torque == s.torque_nm


def test_tether_pulls_toward_the_anchor():
    eff = REGISTRY["tether"](anchor_n_m=1.0, anchor_e_m=-2.0)
    s = level_snapshot(height=1.0)
    s.pn, s.pe = 4.0, 2.0  # 3 m north, 4 m east of the anchor
    set_attitude(s, roll=0.1, pitch=-0.2, yaw=1.3)
    f = eff.wrench(s)
    r = np.array([[s.r11, s.r12, s.r13], [s.r21, s.r22, s.r23], [s.r31, s.r32, s.r33]])
    f_world = r @ np.array(f[:3])
    np.testing.assert_allclose(f_world, [-2.0 * 3.0, -2.0 * 4.0, 0.0], atol=1e-12)
    assert f[3:] == (0.0, 0.0, 0.0)
    # damping opposes the velocity
    s2 = level_snapshot(height=1.0)
    s2.pn, s2.pe = 1.0, -2.0
    s2.vn, s2.ve = 1.0, 0.0
    assert eff.wrench(s2)[0] == pytest.approx(-0.5)
    # vertical: nothing below the free line length, k_z * extension above it
    s3 = level_snapshot(height=1.4)
    s3.pn, s3.pe = 1.0, -2.0
    assert eff.wrench(s3)[2] == 0.0
    s3.height_agl_m, s3.pd = 1.7, -1.7
    assert eff.wrench(s3)[2] == pytest.approx(50.0 * 0.2)  # +z body = down
    s3.vd = 5.0  # falling back fast: the rope goes slack, it never pushes up
    assert eff.wrench(s3)[2] == 0.0


def test_thrust_and_torque_scale_are_exact():
    s = level_snapshot(omega=310.0)
    thrust, torque = _rotor("thrust_scale", s, scale=0.125)
    assert thrust == [t * 1.125 for t in s.thrust_n] and torque == s.torque_nm
    thrust, torque = _rotor("torque_scale", s, scale=-0.25)
    assert torque == [q * 0.75 for q in s.torque_nm] and thrust == s.thrust_n


def test_wind_direction_convention_and_mean():
    s = level_snapshot()
    for direction, expected in ((180.0, (4.0, 0.0)), (0.0, (-4.0, 0.0)), (90.0, (0.0, -4.0)), (270.0, (0.0, 4.0))):
        eff = REGISTRY["wind"](speed_m_s=4.0, direction_deg=direction, turb_m_s=0.0, gust_m_s=0.0)
        wn, we, wd = eff.wind(s)
        assert (wn, we, wd) == pytest.approx((*expected, 0.0), abs=1e-12)
    # array mode: the mean, whatever the turbulence settings
    sa = array_snapshot(random_states(np.random.default_rng(0), 5))
    wn, we, wd = REGISTRY["wind"](speed_m_s=4.0, direction_deg=180.0, turb_m_s=2.0).wind(sa)
    assert (wn, we, wd) == pytest.approx((4.0, 0.0, 0.0), abs=1e-12)


def test_wind_with_rotor_drag_pushes_downwind():
    # Wind from the south at 5 m/s blows north; a vehicle hovering still sees air moving
    # north past it (air-relative velocity -5 m/s north) and rotor drag pushes it north.
    k_d = REGISTRY["rotor_drag"]().k_d
    plant = Plant(VEHICLE, [REGISTRY["wind"](speed_m_s=5.0, direction_deg=180.0, turb_m_s=0.0, gust_m_s=0.0),
                            REGISTRY["rotor_drag"]()])
    plant.set_state(pd=-3.0)
    plant.set_pwm([hover_pwm()] * 4)
    plant.step(DT)
    s = plant.snap
    fx, fy = plant.wrench[0], plant.wrench[1]
    assert fx == pytest.approx(k_d * sum(s.omega_rad_s) * 5.0, rel=1e-9) and fx > 0
    assert fy == pytest.approx(0.0, abs=1e-12)
    assert s.vn > 0.0  # starts to drift north


def test_wind_turbulence_statistics_and_gusts():
    s = level_snapshot()
    eff = REGISTRY["wind"](rng=random.Random(5), speed_m_s=2.0, direction_deg=90.0, turb_m_s=1.0, tc_s=0.5,
                           gust_m_s=0.0)
    xs = []
    for k in range(40000):  # 400 s at 100 Hz, 800 correlation times
        s.t_s = k * 0.01
        xs.append(eff.wind(s))
    xs = np.array(xs)
    assert xs[:, 1].mean() == pytest.approx(-2.0, abs=0.15)
    assert xs[:, 0].std() == pytest.approx(1.0, rel=0.15)
    assert xs[:, 2].std() == pytest.approx(0.5, rel=0.15)
    lag1 = np.corrcoef(xs[:-50, 0], xs[50:, 0])[0, 1]  # 0.5 s lag = tc -> exp(-1)
    assert lag1 == pytest.approx(math.exp(-1.0), abs=0.1)

    def gusts(seed):
        e = REGISTRY["wind"](rng=random.Random(seed), speed_m_s=1.0, direction_deg=0.0, turb_m_s=0.0,
                             gust_m_s=3.0, gust_period_s=2.0, gust_interval_s=10.0)
        out = []
        for k in range(12000):  # 120 s at 100 Hz
            s.t_s = k * 0.01
            out.append(-e.wind(s)[0] - 1.0)  # along-wind excess over the mean (from north -> wn < 0)
        return np.array(out)

    g = gusts(1)
    assert g.min() >= -1e-12 and g.max() == pytest.approx(3.0, rel=1e-3)
    n_gusts = int(np.sum((g[1:] > 0) & (g[:-1] == 0)))
    assert 4 <= n_gusts <= 20  # ~120 / (10 + 2) = 10 expected
    assert np.array_equal(g, gusts(1)) and not np.array_equal(g, gusts(2))


def test_vibration_is_one_per_rev_with_squared_amplitude():
    eff = REGISTRY["vibration"](rng=random.Random(0), accel_amp_m_s2=3.0, gyro_amp_rad_s=0.05,
                                omega_ref_rad_s=330.0)
    fs = 2000.0
    s = level_snapshot(omega=330.0)
    acc_x = []
    for k in range(4000):  # 2 s
        s.t_s = k / fs
        acc, gyro = [0.0, 0.0, -9.8], [0.0, 0.0, 0.0]
        eff.imu(s, acc, gyro)
        acc_x.append(acc[0])
    spec = np.abs(np.fft.rfft(np.array(acc_x) * np.hanning(len(acc_x))))
    freqs = np.fft.rfftfreq(len(acc_x), 1.0 / fs)
    assert freqs[np.argmax(spec[1:]) + 1] == pytest.approx(330.0 / (2 * math.pi), abs=1.0)
    assert abs(np.mean(acc_x)) < 0.1  # no low-frequency content

    # one rotor alone: peak amplitude accel_amp at omega_ref, a quarter of it at half speed
    def peak(omega):
        e = REGISTRY["vibration"](rng=random.Random(1))
        s1 = level_snapshot(omega=0.0)
        s1.omega_rad_s = [omega, 0.0, 0.0, 0.0]
        vals = []
        for k in range(4000):
            s1.t_s = k / fs
            acc, gyro = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            e.imu(s1, acc, gyro)
            vals.append(math.hypot(acc[0], acc[1]))
        return max(vals)

    assert peak(330.0) == pytest.approx(3.0, rel=1e-9)  # in-plane magnitude is constant
    assert peak(165.0) == pytest.approx(0.75, rel=1e-9)


def test_vibration_as_arduPilot_sitl_injects_it_one_shake_fixed_amplitude_jittered_phase():
    """AP_InertialSensor_SITL (SIM_VIB_MOT_MAX): the same sin(phase) per motor on x, y and z,
    amplitude independent of the rotor speed, each sample's phase step times 1 + 0.12 u."""
    fs = 2000.0

    def run(omega, seed=3, **kw):
        """2 s of accel from rotor 1 alone (others at the same speed would beat with it)."""
        kw = dict(dict(accel_amp_m_s2=2.0, gyro_amp_rad_s=0.0, z_ratio=1.0, rotating=0.0, amp_exponent=0.0), **kw)
        e = REGISTRY["vibration"](rng=random.Random(seed), **kw)
        s = level_snapshot(omega=0.0)
        s.omega_rad_s = [omega, 0.0, 0.0, 0.0]
        out = []
        for k in range(4000):
            s.t_s = k / fs
            acc = [0.0, 0.0, 0.0]
            e.imu(s, acc, [0.0, 0.0, 0.0])
            out.append(acc)
        return np.array(out)

    a = run(330.0)
    assert np.array_equal(a[:, 0], a[:, 1]) and np.array_equal(a[:, 0], a[:, 2])   # one shake direction
    assert np.abs(a[:, 0]).max() == pytest.approx(2.0, rel=1e-3)
    assert np.abs(run(165.0)[:, 0]).max() == pytest.approx(2.0, rel=1e-3)         # exponent 0: fixed amplitude
    assert not run(0.0).any()                                                       # a stopped rotor: nothing
    # the jitter walks the phase away from the clean line, reproducibly per seed
    clean, jit = run(330.0, freq_jitter=0.0), run(330.0, freq_jitter=0.12)
    assert np.array_equal(jit, run(330.0, freq_jitter=0.12)) and not np.array_equal(jit, run(330.0, 4, freq_jitter=0.12))
    assert np.corrcoef(clean[:200, 0], jit[:200, 0])[0, 1] > 0.99
    assert abs(np.corrcoef(clean[-1000:, 0], jit[-1000:, 0])[0, 1]) < 0.99
    # in between, x and y are rotating * pi/2 apart: their correlation is cos(rotating pi/2)
    for rot in (0.25, 0.5, 1.0):
        xy = run(330.0, 1, rotating=rot, z_ratio=0.3, amp_exponent=2.0)
        assert np.corrcoef(xy[:, :2].T)[0, 1] == pytest.approx(math.cos(rot * math.pi / 2), abs=0.02), rot


# --- generated docs -------------------------------------------------------------------------

def test_effect_docs_are_up_to_date():
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_effect_docs.py"), "--check"],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
