"""A model = a vehicle file (constants + enabled effects); its predictions over a whole log.

    model = load_model("examples/models/thesis_model.toml")   # or a Vehicle, or a built-in name
    pred = model.predict(ld)          # {"acc_x": array, ..., "gyr_dot_z": array}
    res = residuals(model, ld)        # measured - predicted, same keys
    m2 = model.with_effect("motor_lag", {"tau_s": 0.04})

predict() is the plant pipeline of quad_sitl.sim.plant.Plant.step in array form, one row per
log sample, driven by the LOGGED state (attitude, rates, velocity, height) and RCOU:
ESC map -> effect omega hooks -> k_T w^2, k_Q w^2 -> rotor hooks -> wind -> base wrench +
effect wrenches -> specific force F/m and angular acceleration I^-1 (M - w x I w). The
effects run through their own hooks with ``s.xp = ARRAY_MATH``: the same code as the
simulation. State that an array hook cannot carry (motor lag) is rebuilt over the whole
series: by ``effect.reconstruct(s, omega, dt)`` when the effect has it, else by a
reconstructor registered here under the effect's name (RECONSTRUCTORS).

Measurement model: the logged IMU went through ArduPilot's INS low-pass filters
(INS_ACCEL_FILTER / INS_GYRO_FILTER, from PARM) and gyro_dot through a Savitzky-Golay
derivative; the predictions go through the same filters so that both have the same phase.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np

from quad_sitl.errors import InputError
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.effects.base import ARRAY_MATH, CHANNELS
from quad_sitl.sim.motors import Esc
from quad_sitl.sim.plant_jit import esc_omega_cmd_all
from quad_sitl.sim.snapshot import PlantSnapshot
from quad_sitl.vehicle.loader import Vehicle, load_vehicle
from quad_sitl.vehicle.schema import FIELDS

DEFAULT_INS_FILTER_HZ = 20.0   # ArduPilot's INS_GYRO_FILTER / INS_ACCEL_FILTER default


# --- stateful effects over a whole series ---------------------------------------------------
def _motor_lag_series(effect, s, omega, dt_s):
    """Exact discretisation of d(w)/dt = (w_cmd - w)/tau with the command held per sample:
    w[n] = w[n-1] + a (w_cmd[n] - w[n-1]), a = 1 - exp(-dt/tau); starts at steady state."""
    from scipy.signal import lfilter

    a = 1.0 - math.exp(-dt_s / effect.tau_s)
    for i in range(4):
        x = np.asarray(omega[i], dtype=float)
        omega[i] = lfilter([a], [1.0, a - 1.0], x, zi=[(1.0 - a) * x[0]])[0]


RECONSTRUCTORS = {"motor_lag": _motor_lag_series}


def omega_cmd_array(vehicle, pwm_us: np.ndarray, pwm_range_us=None) -> np.ndarray:
    """quad_sitl.sim.motors.Esc.omega_cmd of each element of a PWM array (the plant's formula,
    compiled: plant_jit.esc_omega_cmd_all). The ESCs are calibrated to the flight controller's
    output range: ``pwm_range_us`` (the log's, see LogData.pwm_range_us) replaces the vehicle's
    pwm_min_us..pwm_max_us when given."""
    v = vehicle
    lo, hi = pwm_range_us or (v.pwm_min_us, v.pwm_max_us)
    esc = Esc(float(lo), float(hi), float(v.cmd_min), float(v.thrust_expo), float(v.omega_max_rad_s))
    pwm = np.array(pwm_us, dtype=np.float64)
    out = np.empty(pwm.size)
    esc_omega_cmd_all(pwm.reshape(-1), out, esc.pwm_min_us, esc.inv_range, esc.cmd_min, esc.inv_live, esc.expo,
                      esc.omega_max)
    return out.reshape(pwm.shape)


def log_state(ld) -> dict[str, np.ndarray | list]:
    """The snapshot attributes that depend on the log alone, once per log (every prediction
    needs them), each a contiguous read-only array: the columns of the log's (N, k) arrays
    are strided, which slows every operation on them."""
    def make():
        n = len(ld)
        col = lambda a, i: np.ascontiguousarray(a[:, i])      # noqa: E731
        pos = ld.pos_ned if ld.pos_ned is not None else np.zeros((n, 3))
        vel = ld.vel_ned if ld.vel_ned is not None else np.zeros((n, 3))
        st = dict(pn=col(pos, 0), pe=col(pos, 1), pd=col(pos, 2), vn=col(vel, 0), ve=col(vel, 1), vd=col(vel, 2))
        r = ld.rot
        for i in range(3):
            for j in range(3):
                st[f"r{i + 1}{j + 1}"] = np.ascontiguousarray(r[:, i, j])
        st["u"] = st["r11"] * st["vn"] + st["r21"] * st["ve"] + st["r31"] * st["vd"]
        st["v"] = st["r12"] * st["vn"] + st["r22"] * st["ve"] + st["r32"] * st["vd"]
        st["w"] = st["r13"] * st["vn"] + st["r23"] * st["ve"] + st["r33"] * st["vd"]
        st["p"], st["q"], st["r"] = col(ld.gyro, 0), col(ld.gyro, 1), col(ld.gyro, 2)
        h = ld.height_agl_m if ld.height_agl_m is not None else np.full(n, 100.0)
        st["height_agl_m"] = np.maximum(h, 0.0)
        st["on_ground"] = ground_mask(ld)
        st["pwm_us"] = [col(ld.pwm, i) for i in range(4)]
        for a in list(st.values()) + st["pwm_us"]:
            if isinstance(a, np.ndarray):
                a.setflags(write=False)
        return st
    return ld.derived(("log_state",), make)


def _omega_cmd_rows(ld, v) -> list[np.ndarray]:
    """omega_cmd_array of the log's PWM per rotor, once per log and ESC constants."""
    lo, hi = ld.pwm_range_us or (v.pwm_min_us, v.pwm_max_us)
    key = ("omega_cmd", float(lo), float(hi), float(v.cmd_min), float(v.thrust_expo), float(v.omega_max_rad_s))

    def make():
        rows = omega_cmd_array(v, ld.pwm.T, ld.pwm_range_us)
        rows.setflags(write=False)
        return list(rows)
    return ld.derived(key, make)


def lpf2p(x: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """ArduPilot LowPassFilter2p (as quad_sitl.sim.sensors) along axis 0, started at rest on x[0]."""
    from scipy.signal import lfilter, lfilter_zi

    if cutoff_hz <= 0.0 or cutoff_hz >= 0.5 * rate_hz:
        return x
    ohm = math.tan(math.pi * cutoff_hz / rate_hz)
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    b = [b0, 2.0 * b0, b0]
    a = [1.0, 2.0 * (ohm * ohm - 1.0) / c, (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c]
    zi = lfilter_zi(b, a)
    zi = np.outer(zi, x[0]) if x.ndim > 1 else zi * x[0]
    return lfilter(b, a, x, axis=0, zi=zi)[0]


class Model:
    """Vehicle constants + effects, evaluated over a log in array form."""

    def __init__(self, vehicle: Vehicle, name: str | None = None):
        self.vehicle = vehicle
        self.name = name or vehicle.name
        self.path = vehicle.path

    # --- identity and variants ------------------------------------------------------------
    @property
    def effects(self) -> dict[str, dict[str, float]]:
        return {k: dict(v) for k, v in self.vehicle.effects.items()}

    def build_effects(self, seed: int = 0):
        """Fresh effect instances (hooks may keep state; never share them between runs)."""
        return [REGISTRY[n](rng=random.Random(seed), **p) for n, p in self.vehicle.effects.items()]

    def with_effect(self, name: str, params: dict | None = None) -> "Model":
        """A new model with effect ``name`` on (params merged over the current or default values)."""
        if name not in REGISTRY:
            raise InputError("effect", None, name, "an effect name, one of " + ", ".join(sorted(REGISTRY)))
        cls = REGISTRY[name]
        v = self.vehicle.copy()
        values = dict(v.effects.get(name) or {p.name: p.default for p in cls.params})
        specs = {p.name: p for p in cls.params}
        for k, val in (params or {}).items():
            if k not in specs:
                raise InputError(f"effects.{name}", k, val, "a parameter of " + name + ": " + ", ".join(specs))
            values[k] = float(val)
        v.effects[name] = values
        return Model(v, self.name)

    def without_effect(self, name: str) -> "Model":
        v = self.vehicle.copy()
        v.effects.pop(name, None)
        return Model(v, self.name)

    def with_values(self, **values: float) -> "Model":
        """A new model with vehicle constants replaced (e.g. thrust_coeff=2.2e-5)."""
        v = self.vehicle.copy()
        for k, val in values.items():
            if k not in v.values:
                raise InputError("vehicle", k, val, "a vehicle constant")
            v.values[k] = float(val)
        return Model(v, self.name)

    def describe(self) -> dict:
        return {"name": self.name, "path": self.path, "effects": self.effects}

    def check_log(self, ld) -> list[str]:
        """Mismatches between model and log: InputError for the fatal ones, else warnings."""
        out = []
        layout, what = log_frame(ld)
        if layout is not None and layout != self.vehicle.frame:
            raise InputError(ld.path, "frame", what, f"the model's motor layout {self.vehicle.frame} "
                             f"({self.path}): give --model a model of this vehicle, with frame_layout = "
                             f'"{layout}" (quad-sitl model init LOG makes one)')
        out += self.wrong_vehicle(ld)
        rng = ld.pwm_range_us
        if rng is not None:
            model_rng = (self.vehicle.values["pwm_min_us"], self.vehicle.values["pwm_max_us"])
            if max(abs(a - b) for a, b in zip(rng, model_rng)) > 25.0:
                out.append(f"model PWM range {model_rng[0]:g}..{model_rng[1]:g} us but the log's output range is "
                           f"{ld.pwm_range_source}: RCOU is mapped with the log's range (the ESCs are "
                           "calibrated to it)")
        return out

    def hover_command(self) -> float:
        """The ESC command (fraction of the PWM range) at which this model's four rotors carry
        its weight: the inverse of omega_cmd_array's map."""
        v = self.vehicle
        ratio = v.mass_kg * v.gravity_m_s2 / (4.0 * v.thrust_coeff * v.omega_max_rad_s ** 2)   # T / Tmax
        e = v.thrust_expo
        live = ratio if e == 0.0 else (-(1.0 - e) + math.sqrt((1.0 - e) ** 2 + 4.0 * e * ratio)) / (2.0 * e)
        return v.cmd_min + (1.0 - v.cmd_min) * live

    def wrong_vehicle(self, ld, acc_z_bias_m_s2: float | None = None) -> list[str]:
        """One warning when the log is clearly from another vehicle than this model: its hover
        command (the logged PWM in steady hover, else MOT_THST_HOVER through the log's thrust
        curve) is far from the command this model needs to hover, or (after an evaluation) the
        model's vertical acceleration is biased in hover."""
        signs = []
        want = self.hover_command()
        got, how = hover_command_of_log(ld)
        if got is not None and abs(got - want) > WRONG_HOVER_CMD:
            signs.append(f"it hovers at {100 * got:.0f} % of the PWM range ({how}) where model {self.name} "
                         f"needs {100 * want:.0f} %")
        if acc_z_bias_m_s2 is not None and abs(acc_z_bias_m_s2) > WRONG_ACC_Z_BIAS:
            signs.append(f"the model's acc_z is off by {acc_z_bias_m_s2:+.2f} m/s^2 on average in flight "
                         f"({'too little' if acc_z_bias_m_s2 < 0 else 'too much'} thrust)")
        if not signs:
            return []
        return [f"this log looks like another vehicle than model {self.name}: " + "; ".join(signs)
                + ". Make this vehicle's model with `quad-sitl model init LOG --out MY.toml` and pass it with --model"]

    # --- the array pipeline -------------------------------------------------------------------
    def snapshot(self, ld) -> PlantSnapshot:
        """A PlantSnapshot whose state attributes are arrays (one row per log sample)."""
        v = self.vehicle
        n = len(ld)
        s = PlantSnapshot()
        s.xp = ARRAY_MATH
        s.t_s, s.dt_s = ld.t_s, ld.dt_s
        s.set_vehicle(v)
        for name, value in log_state(ld).items():
            setattr(s, name, value)
        s.ua, s.va, s.wa = s.u, s.v, s.w
        s.wn = s.we = s.wd = np.zeros(n)
        s.omega_cmd_rad_s = _omega_cmd_rows(ld, v)
        s.omega_rad_s = list(s.omega_cmd_rad_s)
        s.thrust_n = [s.wn] * 4
        s.torque_nm = [s.wn] * 4
        volt = ld.voltage_v
        s.voltage_v = volt if volt is not None else np.full(n, v.cells * v.cell_full_v)
        cur = ld.current_a
        s.current_a = cur if cur is not None else s.wn
        return s

    def wrench(self, ld, s: PlantSnapshot | None = None, effects=None):
        """Body force (N) and moment (N.m), (N, 6), and the filled snapshot: Plant.step in arrays."""
        s = self.snapshot(ld) if s is None else s
        effects = self.build_effects() if effects is None else effects
        dt = ld.dt_s
        omega = list(s.omega_cmd_rad_s)
        for e in effects:
            if "omega" not in e.hooks():
                continue
            fn = getattr(e, "reconstruct", None) or (
                (lambda s_, w_, d_, e=e: RECONSTRUCTORS[e.name](e, s_, w_, d_)) if e.name in RECONSTRUCTORS else None)
            (fn or e.omega)(s, omega, dt)
        s.omega_rad_s = omega
        kt, kq = s.thrust_coeff, s.torque_coeff
        thrust = [kt * w * w for w in omega]
        torque = [kq * w * w for w in omega]
        for e in effects:
            if "rotor" in e.hooks():
                e.rotor(s, thrust, torque)
        s.thrust_n, s.torque_nm = thrust, torque
        wn = we = wd = 0.0
        for e in effects:
            if "wind" in e.hooks():
                a, b, c = e.wind(s)
                wn, we, wd = wn + a, we + b, wd + c
        n = len(ld)
        s.wn, s.we, s.wd = (np.broadcast_to(np.asarray(x, float), (n,)) for x in (wn, we, wd))
        rn, re, rd = s.vn - s.wn, s.ve - s.we, s.vd - s.wd
        s.ua = s.r11 * rn + s.r21 * re + s.r31 * rd
        s.va = s.r12 * rn + s.r22 * re + s.r32 * rd
        s.wa = s.r13 * rn + s.r23 * re + s.r33 * rd
        xs, ys, dirs = s.rotor_x_m, s.rotor_y_m, s.spin_dir
        out = np.zeros((n, 6))
        out[:, 2] = -(thrust[0] + thrust[1] + thrust[2] + thrust[3])
        out[:, 3] = -sum(ys[i] * thrust[i] for i in range(4))
        out[:, 4] = sum(xs[i] * thrust[i] for i in range(4))
        out[:, 5] = sum(dirs[i] * torque[i] for i in range(4))
        for e in effects:
            if "wrench" in e.hooks():
                for k, val in enumerate(e.wrench(s)):
                    out[:, k] += val
        return out, s

    def accelerations(self, ld, effects=None) -> np.ndarray:
        """(N, 6): specific force (m/s^2, body) and angular acceleration (rad/s^2), unfiltered,
        with the plant's ground contact (at rest on the ground: f = (0, 0, -g), w_dot = 0)."""
        w, s = self.wrench(ld, effects=effects)
        v = self.vehicle
        out = np.empty_like(w)
        out[:, :3] = w[:, :3] / v.mass_kg
        p, q, r = s.p, s.q, s.r
        ixx, iyy, izz = v.ixx_kgm2, v.iyy_kgm2, v.izz_kgm2
        out[:, 3] = (w[:, 3] - (izz - iyy) * q * r) / ixx
        out[:, 4] = (w[:, 4] - (ixx - izz) * p * r) / iyy
        out[:, 5] = (w[:, 5] - (iyy - ixx) * p * q) / izz
        up = -(s.r31 * out[:, 0] + s.r32 * out[:, 1] + s.r33 * out[:, 2])
        s.on_ground = ground_mask(ld, up, v.gravity_m_s2)
        self.last_ground = s.on_ground
        rest = s.on_ground & (up <= v.gravity_m_s2)
        out[rest] = (0.0, 0.0, -v.gravity_m_s2, 0.0, 0.0, 0.0)
        return out

    def predict(self, ld, filtered: bool = True, effects=None) -> dict[str, np.ndarray]:
        """The six channels as the log measures them (INS filters and the same derivative)."""
        a = self.accelerations(ld, effects=effects)
        if filtered:
            rate = ld.rate_hz     # ArduPilot filters at the sensor rate; the grid is the IMU rate
            a[:, :3] = lpf2p(a[:, :3], rate, ins_filter_hz(ld, "INS_ACCEL_FILTER"))
            wd = lpf2p(a[:, 3:], rate, ins_filter_hz(ld, "INS_GYRO_FILTER"))
            # the SG derivative of the integral: the same operator the gyro went through
            integ = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (wd[1:] + wd[:-1]), axis=0) * ld.dt_s])
            a[:, 3:] = ld.deriv(integ)
        return {ch: a[:, i] for i, ch in enumerate(CHANNELS)}


# ArduCopter FRAME_CLASS / FRAME_TYPE (AP_Motors_Class.h); 3.1-3.4 had one FRAME param (0 +, 1 X)
FRAME_CLASSES = {0: "UNDEFINED", 1: "QUAD", 2: "HEXA", 3: "OCTA", 4: "OCTAQUAD", 5: "Y6", 6: "HELI",
                 7: "TRI", 8: "SINGLE", 9: "COAX", 10: "TAILSITTER", 11: "HELI_DUAL", 12: "DODECAHEXA",
                 13: "HELI_QUAD", 14: "DECA", 15: "SCRIPTING", 16: "6DOF", 17: "DYNAMIC"}
QUAD_LAYOUTS = {0: "quad_plus", 1: "quad_x"}     # FRAME_TYPE -> the motor layouts modelled here


def log_frame(ld) -> tuple[str | None, str]:
    """The log's motor layout (quad_x / quad_plus) and how the log names it; (None, ...) when the
    log does not say. A frame no layout here models (HEXA, a V quad, ...) is refused."""
    p = ld.params
    cls = p.get("FRAME_CLASS")
    ftype = p.get("FRAME_TYPE", p.get("FRAME") if cls is None else None)
    if cls is not None and int(cls) not in (0, 1):
        raise InputError(ld.path, "FRAME_CLASS", f"{cls:g} ({FRAME_CLASSES.get(int(cls), 'unknown')})",
                         "a quadcopter log (FRAME_CLASS 1): the model tools have the quad X and plus motor "
                         "layouts only, no --model can read this frame")
    if ftype is None:
        return None, "unknown"
    what = f"QUAD/{'PLUS' if ftype == 0 else 'X' if ftype == 1 else int(ftype)} " + (
        f"(FRAME_CLASS {cls:g}, FRAME_TYPE {ftype:g})" if cls is not None else f"(FRAME {ftype:g})")
    if int(ftype) not in QUAD_LAYOUTS:
        raise InputError(ld.path, "FRAME_TYPE", what, "a quad X (1) or plus (0) frame: the model tools have "
                         "those two motor layouts only, no --model can read this one")
    return QUAD_LAYOUTS[int(ftype)], what


WRONG_HOVER_CMD = 0.10     # hover command differences beyond this share of the PWM range
WRONG_ACC_Z_BIAS = 1.0     # m/s^2 (10 % of g) of mean acc_z residual in flight


def hover_command_of_log(ld) -> tuple[float | None, str]:
    """The log's hover command as a fraction of its PWM range: the median mean PWM of steady,
    level, airborne samples (>= 2 s of them), else MOT_THST_HOVER through the log's own thrust
    linearisation and MOT_SPIN_MIN/MAX (the emulator's motors with the log's parameters, full
    battery); (None, why) without either."""
    rng = ld.pwm_range_us or (1000.0, 2000.0)
    if ld.pwm is not None and ld.roll is not None:
        steady = ~ground_mask(ld) & (np.abs(ld.roll) < 0.1) & (np.abs(ld.pitch) < 0.1)
        if ld.vel_ned is not None:
            steady &= np.abs(ld.vel_ned[:, 2]) < 0.3
        if steady.sum() * ld.dt_s >= 2.0:
            pwm = float(np.median(ld.pwm[steady].mean(axis=1)))
            return (pwm - rng[0]) / (rng[1] - rng[0]), f"median PWM {pwm:.0f} us in {steady.sum() * ld.dt_s:.0f} s of hover"
    p = ld.params
    if "MOT_THST_HOVER" in p:
        from quad_sitl.analysis.motor_rebuild import log_param_store
        from quad_sitl.fc.motors import MotorsMatrix

        motors = MotorsMatrix(log_param_store(p)[0])
        return motors.thrust_to_actuator(p["MOT_THST_HOVER"]), f"MOT_THST_HOVER {p['MOT_THST_HOVER']:.3f}"
    return None, "no hover and no MOT_THST_HOVER"


def ins_filter_hz(ld, name: str) -> float:
    v = ld.params.get(name)
    return DEFAULT_INS_FILTER_HZ if v is None else float(v)


TOUCHDOWN_GUARD_S = 0.3   # s before the ground is seen at rest: ~15 gear time constants


def ground_mask(ld, up_accel: np.ndarray | None = None, gravity: float = 9.80665) -> np.ndarray:
    """Samples at rest on the ground.

    Disarmed, or landed (EV LAND_COMPLETE until NOT_LANDED), or low (< 5 cm) and still. With
    ``up_accel`` (the model's upward specific force) also the touchdown before the land
    detector fires: low (< 0.3 m), still, the IMU reads rest (|acc + g| < 0.3) while the
    model makes less than 90 % of the weight -- only the ground can hold it up then. Each
    landing's last TOUCHDOWN_GUARD_S before that counts as ground too (the impact).
    What depends on the log alone is computed once per log (LogData.derived): every model
    prediction asks for it.
    """
    if up_accel is None:
        return ld.derived(("ground_mask",), lambda: _touchdown_guard(ld, _ground_of_log(ld)))
    ground = _ground_of_log(ld)
    if ld.acc is not None:
        ground = ground | (_resting_low(ld, float(gravity)) & (up_accel < 0.9 * gravity))
    return _touchdown_guard(ld, ground)


def _still(ld) -> np.ndarray:
    if ld.gyro is None:
        return np.ones(len(ld), bool)
    return ld.derived(("still",), lambda: np.linalg.norm(ld.gyro, axis=1) < 0.05)


def _height_or_high(ld) -> np.ndarray:
    return ld.height_agl_m if ld.height_agl_m is not None else np.full(len(ld), 100.0)


def _resting_low(ld, gravity: float) -> np.ndarray:
    """Low (< 0.3 m), still, and the IMU reads rest: where only the ground may hold the vehicle."""
    def make():
        rest = np.abs(np.linalg.norm(ld.acc, axis=1) - gravity) < 0.3
        return (_height_or_high(ld) < 0.3) & _still(ld) & rest
    return ld.derived(("resting_low", gravity), make)


def _ground_of_log(ld) -> np.ndarray:
    """Low (< 5 cm) and still, disarmed, or landed: before the touchdown guard."""
    return ld.derived(("ground_of_log",), lambda: _ground_from_records(ld))


def _ground_from_records(ld) -> np.ndarray:
    t = ld.t_s
    still = _still(ld)
    ground = (_height_or_high(ld) < 0.05) & still
    if ld.vel_ned is not None:
        ground &= np.abs(ld.vel_ned[:, 2]) < 0.2
    # event state machines (ArduCopter EV ids; ARM.ArmState)
    events = []
    if ld.has("EV"):
        ev = ld.raw["EV"]
        table = {10: ("armed", 1), 11: ("armed", 0), 18: ("landed", 1), 28: ("landed", 0)}
        events += [(float(ts), *table[int(i)]) for ts, i in zip(ev["t_s"], ev["Id"]) if int(i) in table]
    if ld.has("ARM"):
        events += [(float(ts), "armed", int(a != 0)) for ts, a in zip(ld.raw["ARM"]["t_s"], ld.raw["ARM"]["ArmState"])]
    for key in ("armed", "landed"):
        evs = sorted((ts, val) for ts, k, val in events if k == key)
        if not evs:
            continue
        times = np.array([e[0] for e in evs])
        # records mark changes: before the first one the state was the opposite
        vals = np.array([1 - evs[0][1]] + [e[1] for e in evs])
        state = vals[np.searchsorted(times, t, side="right")]
        ground |= (state == 0) if key == "armed" else (state == 1) & still
    return ground


def _touchdown_guard(ld, ground: np.ndarray) -> np.ndarray:
    """The touchdown impact (the gear stopping the descent, sim/gear.py) comes just before the
    rest criteria hold, and no airborne model predicts it: a guard before each landing."""
    ground = ground.copy()
    t = ld.t_s
    for i in np.flatnonzero(ground[1:] & ~ground[:-1]) + 1:
        ground[np.searchsorted(t, t[i] - TOUCHDOWN_GUARD_S):i] = True
    return ground


def measured(ld) -> dict[str, np.ndarray]:
    return {"acc_x": ld.acc[:, 0], "acc_y": ld.acc[:, 1], "acc_z": ld.acc[:, 2],
            "gyr_dot_x": ld.gyro_dot[:, 0], "gyr_dot_y": ld.gyro_dot[:, 1], "gyr_dot_z": ld.gyro_dot[:, 2]}


def residuals(model: "Model", ld, pred: dict | None = None) -> dict[str, np.ndarray]:
    """Measured minus predicted, per channel (equation error)."""
    pred = model.predict(ld) if pred is None else pred
    meas = measured(ld)
    return {ch: meas[ch] - pred[ch] for ch in CHANNELS}


def load_model(path_or_vehicle=None) -> Model:
    """A Model from a model/vehicle TOML path, a built-in vehicle name, a Vehicle or a Model."""
    if isinstance(path_or_vehicle, Model):
        return path_or_vehicle
    if isinstance(path_or_vehicle, Vehicle):
        return Model(path_or_vehicle)
    return Model(load_vehicle(path_or_vehicle))


def _toml_value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float) and x == int(x) and abs(x) < 1e15:
        return f"{x:.1f}"
    return repr(x) if isinstance(x, float) else f'"{x}"' if isinstance(x, str) else str(x)


def model_toml(model: Model, header: str = "") -> str:
    """The model as a model file (vehicle constants with units and sources + effects)."""
    v = model.vehicle
    lines = [f"# {ln}".rstrip() for ln in header.splitlines()] + ([""] if header else [])
    lines += [f"name = {_toml_value(v.name)}", f"description = {_toml_value(v.description)}",
              f"frame_layout = {_toml_value(v.frame)}"]
    section = None
    for f in FIELDS:
        if f.section != section:
            section = f.section
            lines += ["", f"[{section}]"]
        val = v.values[f.key]
        val = int(val) if f.integer else float(val)
        src = v.sources.get(f.key, "")
        src = src.replace("\\", "\\\\").replace('"', '\\"')
        lines.append(f'{f.key} = {{ value = {_toml_value(val)}, units = "{f.units}", source = "{src}" }}')
    for name, params in v.effects.items():
        lines += ["", f"[effects.{name}]", "enabled = true"]
        units = {p.name: p.units for p in REGISTRY[name].params}
        for k, val in params.items():
            lines.append(f'{k} = {{ value = {_toml_value(float(val))}, units = "{units[k]}" }}')
    return "\n".join(lines) + "\n"


def save_model(model: Model, path, header: str = "") -> Path:
    """Write a model file atomically (temp file + rename); it loads back with load_model."""
    from quad_sitl.params.files import atomic_write_text

    path = Path(path)
    atomic_write_text(path, model_toml(model, header))
    return path
