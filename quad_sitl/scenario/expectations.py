"""Expectation kinds: one small class each, with one interface.

    exp = REGISTRY[kind](spec)      # spec: the validated [[expect]] table
    exp.observe(sample)             # every tick: a Sample (or a Simulation, converted)
    exp.observe_block(cols, n)      # or n ticks at once: column name -> array (scenario/trace.py)
    exp.result() -> Outcome         # (passed, measured, limit, text)

``observe_block`` gives the same state, to the bit, as ``observe`` of each row in turn: the
kinds the examples use do it with array operations in the same order (min and max are exact,
a sum is a sequential cumsum, a cosine or a hypot is taken per row as observe takes it); the
others fall back to observe per row.

``measured`` and ``limit`` are numbers (or [lo, hi] pairs) in ``units``, or None when there
is nothing to measure; ``text`` says it in words. All judge the truth state of the plant
(not the estimate); the desired attitude is the flight controller's (ATT.DesRoll...).
Adding a kind: one class with ``kind``, ``keys``, ``doc``, ``units``, ``example`` and the
two methods, then one line in REGISTRY; tests/test_scenario.py runs a contract test over
every kind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import attrgetter
from typing import NamedTuple

import numpy as np

from quad_sitl.scenario.schema import MAX_DURATION_S, REQUIRED, Key

DEG = 180.0 / math.pi


class Outcome(NamedTuple):
    passed: bool
    measured: float | list | None
    limit: float | list | None
    text: str


@dataclass(slots=True)
class Sample:
    """What the expectations see of one tick (truth from the plant, targets from the FC)."""

    t_s: float
    alt_m: float
    pn: float
    pe: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    des_roll_deg: float
    des_pitch_deg: float
    des_yaw_deg: float
    p_dps: float
    q_dps: float
    r_dps: float
    armed: bool
    on_ground: bool
    mission_reached: int = 0      # the last mission item AUTO reached (0: none yet)

    @classmethod
    def from_sim(cls, sim) -> "Sample":
        snap = sim.plant.snap
        roll, pitch, yaw = sim.plant.euler()
        tel = sim.fc.telemetry
        return cls(sim.time_us * 1e-6, -snap.pd, snap.pn, snap.pe,
                   roll * DEG, pitch * DEG, yaw * DEG,
                   tel.des_roll_deg, tel.des_pitch_deg, tel.des_yaw_deg,
                   snap.p * DEG, snap.q * DEG, snap.r * DEG,
                   bool(sim.fc.armed), bool(snap.on_ground), sim.fc.mission.last_reached)

    @classmethod
    def from_row(cls, values) -> "Sample":
        """A Sample from a trace row (Python floats, in field order; extra columns ignored)."""
        s = cls(*values[:N_FIELDS])
        s.armed, s.on_ground, s.mission_reached = bool(s.armed), bool(s.on_ground), int(s.mission_reached)
        return s


N_FIELDS = len(Sample.__dataclass_fields__)


def wrap_deg(angle: float) -> float:
    """Angle in [-180, 180)."""
    return (angle + 180.0) % 360.0 - 180.0


def _window_keys() -> tuple[Key, ...]:
    return (Key("from_s", "number", 0.0, MAX_DURATION_S, 0.0, "window start, sim s"),
            Key("to_s", "number", 0.0, MAX_DURATION_S, None, "window end, sim s (default: the end)"))


def _base_keys(kind: str) -> tuple[Key, ...]:
    return (Key("kind", "str", default=REQUIRED, choices=(kind,)),
            Key("name", "str", doc="row label (default: the kind)"))


AXES = ("roll", "pitch", "yaw")
AXIS = Key("axis", "str", default="all", choices=AXES + ("all",))


class Expectation:
    kind = ""
    keys: tuple[Key, ...] = ()
    doc = ""
    units = ""
    example: dict = {}

    def __init__(self, spec: dict):
        self.spec = spec
        self.name = spec.get("name") or self.kind
        self.from_s = spec.get("from_s", 0.0) or 0.0
        to_s = spec.get("to_s")
        self.to_s = math.inf if to_s is None else to_s
        self.samples = 0

    def in_window(self, s: Sample) -> bool:
        return self.from_s <= s.t_s <= self.to_s

    def window_text(self) -> str:
        end = "end" if self.to_s == math.inf else f"{self.to_s:g} s"
        return f"{self.from_s:g} s..{end}"

    def observe(self, s) -> None:
        raise NotImplementedError

    def observe_block(self, cols: dict, n: int) -> None:
        """n ticks at once (columns of scenario/trace.py); by default observe per row."""
        names = list(Sample.__dataclass_fields__)
        for row in zip(*(cols[c].tolist() for c in names)):
            self.observe(Sample.from_row(row))

    def window(self, cols: dict):
        """The rows of a block in the window (from_s <= t_s <= to_s, as in_window)."""
        t = cols["t_s"]
        return (self.from_s <= t) & (t <= self.to_s)

    def result(self) -> Outcome:
        raise NotImplementedError

    def no_data(self, limit) -> Outcome:
        return Outcome(False, None, limit, f"no samples in the window {self.window_text()}")


def as_sample(s) -> Sample:
    return s if isinstance(s, Sample) else Sample.from_sim(s)


class AltitudeBand(Expectation):
    kind = "altitude_band"
    keys = _base_keys(kind) + (Key("min_m", "number", -1e4, 1e4, REQUIRED),
                               Key("max_m", "number", -1e4, 1e4, REQUIRED)) + _window_keys()
    doc = "Truth altitude above ground stays inside [min_m, max_m] over the whole window."
    units = "m"
    example = {"kind": kind, "min_m": 1.0, "max_m": 2.0}

    def __init__(self, spec):
        super().__init__(spec)
        self.lo, self.hi = math.inf, -math.inf

    def observe(self, s):
        s = as_sample(s)
        if self.from_s <= s.t_s <= self.to_s:      # in_window, every tick
            self.samples += 1
            self.lo = min(self.lo, s.alt_m)
            self.hi = max(self.hi, s.alt_m)

    def observe_block(self, cols, n):
        alt = cols["alt_m"][self.window(cols)]
        if alt.size:
            self.samples += alt.size
            self.lo, self.hi = min(self.lo, float(alt.min())), max(self.hi, float(alt.max()))

    def result(self):
        limit = [self.spec["min_m"], self.spec["max_m"]]
        if not self.samples:
            return self.no_data(limit)
        ok = self.lo >= limit[0] and self.hi <= limit[1]
        return Outcome(ok, [self.lo, self.hi], limit,
                       f"altitude {self.lo:.2f}..{self.hi:.2f} m over {self.window_text()}")


class AttitudeRms(Expectation):
    kind = "attitude_rms"
    keys = _base_keys(kind) + (AXIS, Key("max_deg", "number", 0.0, 360.0, REQUIRED)) + _window_keys()
    doc = ("RMS of desired minus actual (truth) attitude over the window; yaw error wrapped to "
           "+-180 deg; axis = all pools the three axes.")
    units = "deg"
    example = {"kind": kind, "axis": "roll", "max_deg": 2.0}

    def __init__(self, spec):
        super().__init__(spec)
        self.axes = AXES if spec["axis"] == "all" else (spec["axis"],)
        # (desired, truth) of each axis in one read, every tick
        self._angles = attrgetter(*(name for a in self.axes for name in ("des_" + a + "_deg", a + "_deg")))
        self.sum_sq = 0.0

    def observe(self, s):
        s = as_sample(s)
        if self.from_s <= s.t_s <= self.to_s:
            self.samples += 1
            v = self._angles(s)                 # des, truth, des, truth, ...
            for i in range(0, len(v), 2):
                err = wrap_deg(v[i] - v[i + 1])
                self.sum_sq += err * err

    def observe_block(self, cols, n):
        m = self.window(cols)
        k = int(m.sum())
        if k:
            self.samples += k
            err = np.stack([wrap_deg(cols["des_" + a + "_deg"][m] - cols[a + "_deg"][m]) for a in self.axes], axis=1)
            # the running sum in observe's order (tick by tick, axis by axis): a sequential cumsum
            self.sum_sq = float(np.cumsum(np.concatenate(([self.sum_sq], (err * err).ravel())))[-1])

    def result(self):
        limit = self.spec["max_deg"]
        if not self.samples:
            return self.no_data(limit)
        rms = math.sqrt(self.sum_sq / (self.samples * len(self.axes)))
        return Outcome(rms <= limit, rms, limit,
                       f"{self.spec['axis']} tracking RMS {rms:.2f} deg over {self.window_text()}")


class LandedDisarmed(Expectation):
    kind = "landed_disarmed"
    keys = _base_keys(kind) + (Key("by_s", "number", 0.0, MAX_DURATION_S, None,
                                   "latest sim time (default: the end of the run)"),)
    doc = "After flying, the vehicle is on the ground and disarmed by by_s, and stays so."
    units = "s"
    example = {"kind": kind, "by_s": 10.0}

    def __init__(self, spec):
        super().__init__(spec)
        self.was_armed = False
        self.down_at = None   # time of the last disarmed-on-the-ground transition

    def observe(self, s):
        s = as_sample(s)
        self.samples += 1
        if s.armed:
            self.was_armed = True
            self.down_at = None
        elif s.on_ground and self.was_armed and self.down_at is None:
            self.down_at = s.t_s

    def observe_block(self, cols, n):
        self.samples += n
        armed, ground, t = cols["armed"] != 0.0, cols["on_ground"] != 0.0, cols["t_s"]
        after = 0
        if armed.any():
            self.was_armed, self.down_at = True, None
            after = int(np.flatnonzero(armed)[-1]) + 1       # every row from here is disarmed
        if self.was_armed and self.down_at is None:
            down = np.flatnonzero(ground[after:])
            if down.size:
                self.down_at = float(t[after + down[0]])

    def result(self):
        by_s = self.spec["by_s"]
        limit = by_s
        if not self.was_armed:
            return Outcome(False, None, limit, "the vehicle never armed")
        if self.down_at is None:
            return Outcome(False, None, limit, "not landed and disarmed at the end")
        ok = by_s is None or self.down_at <= by_s
        return Outcome(ok, self.down_at, limit, f"landed and disarmed at {self.down_at:.2f} s")


class MaxTilt(Expectation):
    kind = "max_tilt"
    keys = _base_keys(kind) + (Key("max_deg", "number", 0.0, 180.0, REQUIRED),) + _window_keys()
    doc = "Truth tilt (angle between body z and vertical) stays below max_deg; a divergence check."
    units = "deg"
    example = {"kind": kind, "max_deg": 30.0}

    def __init__(self, spec):
        super().__init__(spec)
        self.min_cos = 1.0      # cos(roll) cos(pitch) at the largest tilt so far

    @property
    def worst(self) -> float:
        """The largest tilt (deg): acos falls as its argument rises, so the tilt of the
        smallest cosine (acos per tick gave the same float)."""
        return math.acos(max(-1.0, self.min_cos)) * DEG

    def observe(self, s):
        s = as_sample(s)
        if self.from_s <= s.t_s <= self.to_s:      # in_window, every tick
            self.samples += 1
            c = math.cos(s.roll_deg / DEG) * math.cos(s.pitch_deg / DEG)
            if c < self.min_cos:
                self.min_cos = c

    def observe_block(self, cols, n):
        c = cols["tilt_cos"][self.window(cols)]      # the trace takes observe's cosines per row
        if c.size:
            self.samples += c.size
            self.min_cos = min(self.min_cos, float(c.min()))

    def result(self):
        limit = self.spec["max_deg"]
        if not self.samples:
            return self.no_data(limit)
        return Outcome(self.worst <= limit, self.worst, limit,
                       f"max tilt {self.worst:.1f} deg over {self.window_text()}")


class MaxRate(Expectation):
    kind = "max_rate"
    keys = _base_keys(kind) + (AXIS, Key("max_dps", "number", 0.0, 5000.0, REQUIRED)) + _window_keys()
    doc = "Truth body rate magnitude per axis stays below max_dps (catches a yaw spin-up)."
    units = "deg/s"
    example = {"kind": kind, "axis": "yaw", "max_dps": 200.0}
    _FIELD = {"roll": "p_dps", "pitch": "q_dps", "yaw": "r_dps"}

    def __init__(self, spec):
        super().__init__(spec)
        self.fields = [self._FIELD[a] for a in (AXES if spec["axis"] == "all" else (spec["axis"],))]
        self.worst = 0.0

    def observe(self, s):
        s = as_sample(s)
        if self.from_s <= s.t_s <= self.to_s:      # in_window, every tick
            self.samples += 1
            for f in self.fields:
                self.worst = max(self.worst, abs(getattr(s, f)))

    def observe_block(self, cols, n):
        m = self.window(cols)
        k = int(m.sum())
        if k:
            self.samples += k
            self.worst = max(self.worst, *(float(np.abs(cols[f][m]).max()) for f in self.fields))

    def result(self):
        limit = self.spec["max_dps"]
        if not self.samples:
            return self.no_data(limit)
        return Outcome(self.worst <= limit, self.worst, limit,
                       f"max {self.spec['axis']} rate {self.worst:.0f} deg/s over {self.window_text()}")


class Reaches(Expectation):
    kind = "reaches"
    keys = _base_keys(kind) + (
        Key("axis", "str", default=REQUIRED, choices=AXES),
        Key("target_deg", "number", -720.0, 720.0, REQUIRED),
        Key("within_s", "number", 0.0, MAX_DURATION_S, REQUIRED, "allowed time from after_s"),
        Key("after_s", "number", 0.0, MAX_DURATION_S, 0.0, "when the step is commanded"),
        Key("tol_pct", "number", 0.0, 100.0, 10.0, "tolerance, % of |target_deg|"),
        Key("tol_deg", "number", 0.0, 180.0, None, "tolerance in deg (instead of tol_pct)"),
        Key("relative", "bool", default=False,
            doc="target is the change since after_s (yaw unwrapped), not the absolute angle"),
    )
    doc = ("Step response: the truth angle comes within the tolerance of target_deg within "
           "within_s of after_s (thesis Ch. 5: roll 45 deg in 1.47 s, pitch in 2.3 s, yaw 180 deg "
           "in 3.25 s).")
    units = "s"
    example = {"kind": kind, "axis": "roll", "target_deg": 45.0, "within_s": 2.0}

    def __init__(self, spec):
        super().__init__(spec)
        self.field = spec["axis"] + "_deg"
        target = spec["target_deg"]
        self.tol = spec["tol_deg"] if spec["tol_deg"] is not None else spec["tol_pct"] / 100.0 * abs(target)
        self.start = None     # angle at after_s (relative targets)
        self.angle = None     # unwrapped angle
        self.prev_raw = None
        self.reached_at = None
        self.closest = math.inf

    def observe(self, s):
        s = as_sample(s)
        raw = getattr(s, self.field)
        if self.prev_raw is None:
            self.angle = raw
        else:
            self.angle += wrap_deg(raw - self.prev_raw)
        self.prev_raw = raw
        after = self.spec["after_s"]
        if s.t_s < after or self.reached_at is not None:
            return
        if self.start is None:
            self.start = self.angle if self.spec["relative"] else 0.0
        if s.t_s > after + self.spec["within_s"]:
            return
        self.samples += 1
        miss = abs(self.angle - self.start - self.spec["target_deg"])
        self.closest = min(self.closest, miss)
        if miss <= self.tol:
            self.reached_at = s.t_s - after

    def result(self):
        limit = self.spec["within_s"]
        what = f"{self.spec['axis']} {self.spec['target_deg']:g} deg +- {self.tol:.2g}"
        if self.reached_at is not None:
            return Outcome(True, self.reached_at, limit, f"{what} reached {self.reached_at:.2f} s "
                           f"after {self.spec['after_s']:g} s")
        if not self.samples:
            return Outcome(False, None, limit, f"no samples after {self.spec['after_s']:g} s")
        return Outcome(False, None, limit, f"{what} not reached in {limit:g} s "
                       f"(closest {self.closest:.1f} deg away)")


class FinalPosition(Expectation):
    kind = "final_position"
    keys = _base_keys(kind) + (
        Key("max_dist_m", "number", 0.0, 1e5, REQUIRED, "horizontal distance"),
        Key("pn", "number", -1e5, 1e5, 0.0, "target north of home, m"),
        Key("pe", "number", -1e5, 1e5, 0.0, "target east of home, m"),
    )
    doc = "At the end of the run the truth position is within max_dist_m (horizontal) of (pn, pe)."
    units = "m"
    example = {"kind": kind, "max_dist_m": 1.0}

    def __init__(self, spec):
        super().__init__(spec)
        self.last = None

    def observe(self, s):
        s = as_sample(s)
        self.samples += 1
        self.last = (s.pn, s.pe)

    def observe_block(self, cols, n):
        if n:
            self.samples += n
            self.last = (float(cols["pn"][n - 1]), float(cols["pe"][n - 1]))

    def result(self):
        limit = self.spec["max_dist_m"]
        if self.last is None:
            return Outcome(False, None, limit, "no samples")
        d = math.hypot(self.last[0] - self.spec["pn"], self.last[1] - self.spec["pe"])
        return Outcome(d <= limit, d, limit, f"ended {d:.2f} m from ({self.spec['pn']:g}, "
                       f"{self.spec['pe']:g}) m N/E")


class MissionReached(Expectation):
    kind = "mission_reached"
    keys = _base_keys(kind) + (
        Key("item", "int", 1, 649, REQUIRED, "mission item (seq) AUTO must reach"),
        Key("by_s", "number", 0.0, MAX_DURATION_S, None, "latest sim time (default: the end of the run)"),
    )
    doc = ("AUTO reaches mission item `item` (MISSION_ITEM_REACHED) by by_s; a NAV_LAND item is never "
           "reached (touchdown disarms), as in ArduCopter: check landed_disarmed for it.")
    units = "s"
    example = {"kind": kind, "item": 2}

    def __init__(self, spec):
        super().__init__(spec)
        self.at = None

    def observe(self, s):
        s = as_sample(s)
        self.samples += 1
        if self.at is None and s.mission_reached == self.spec["item"]:
            self.at = s.t_s

    def observe_block(self, cols, n):
        self.samples += n
        if self.at is None:
            hit = np.flatnonzero(cols["mission_reached"] == self.spec["item"])
            if hit.size:
                self.at = float(cols["t_s"][hit[0]])

    def result(self):
        by_s = self.spec["by_s"]
        if self.at is None:
            return Outcome(False, None, by_s, f"mission item {self.spec['item']} never reached")
        ok = by_s is None or self.at <= by_s
        return Outcome(ok, self.at, by_s, f"item {self.spec['item']} reached at {self.at:.2f} s")


class MaxDistance(Expectation):
    kind = "max_distance"
    keys = _base_keys(kind) + _window_keys() + (
        Key("max_m", "number", 0.0, 1e5, REQUIRED, "horizontal distance from home"),
    )
    doc = "The truth position stays within max_m (horizontal) of home over the window (a geofence holds)."
    units = "m"
    example = {"kind": kind, "max_m": 55.0}

    def __init__(self, spec):
        super().__init__(spec)
        self.peak = 0.0

    def observe(self, s):
        s = as_sample(s)
        if self.from_s <= s.t_s <= self.to_s:      # in_window, every tick
            self.samples += 1
            self.peak = max(self.peak, math.hypot(s.pn, s.pe))

    def observe_block(self, cols, n):
        m = self.window(cols)
        pn, pe = cols["pn"][m], cols["pe"][m]
        if pn.size:
            self.samples += pn.size
            # math.hypot (observe's) on the rows that can be the farthest, not numpy's hypot
            d2 = pn * pn + pe * pe
            near = np.flatnonzero(d2 >= d2.max() * (1.0 - 1e-9))
            self.peak = max(self.peak, *(math.hypot(float(pn[i]), float(pe[i])) for i in near))

    def result(self):
        limit = self.spec["max_m"]
        if not self.samples:
            return self.no_data(limit)
        return Outcome(self.peak <= limit, self.peak, limit, f"farthest {self.peak:.1f} m from home")


REGISTRY: dict[str, type[Expectation]] = {c.kind: c for c in (
    AltitudeBand, AttitudeRms, LandedDisarmed, MaxTilt, MaxRate, Reaches, FinalPosition, MissionReached,
    MaxDistance)}
