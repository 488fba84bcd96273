"""Run a scenario headless: timeline and faults as tick hooks, expectations every tick.

    result = Scenario.from_file("examples/scenarios/hover.toml").run(speedup=None)
    assert result.passed, result.summary()

The run ends at duration_s, or earlier once the timeline is done and the vehicle is
disarmed. Besides the [[expect]] rows there is always a "timeline" row: it fails when an
action was refused (arming, mode change), a wait timed out, or the run ended before the
timeline did. A diverged plant (NaN or far away) stops the run and fails a "sim" row.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mavlink_defs import modes as M
from mavlink_defs.modes import MODES
from quad_sitl.errors import InputError
from quad_sitl.scenario.expectations import REGISTRY as EXPECTATIONS
from quad_sitl.scenario.trace import Trace
from quad_sitl.scenario.loader import ScenarioSpec, load_scenario, parse_scenario
from quad_sitl.scenario.schema import STICK_CHANNELS
from quad_sitl.scenario.signals import Signal, clamp_pwm, from_table

DIVERGED_M = 5000.0


@dataclass
class Row:
    name: str
    kind: str
    passed: bool
    measured: float | list | None
    limit: float | list | None
    units: str
    text: str


@dataclass
class ScenarioResult:
    name: str
    source: str
    passed: bool
    rows: list[Row]
    sim_time_s: float
    wall_time_s: float
    speedup: float            # achieved sim s per wall s
    log_path: str | None
    seed: int
    events: list[tuple[float, str]] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)

    def summary(self) -> str:
        lines = [f"{self.name}: {'PASS' if self.passed else 'FAIL'}"]
        lines += [f"  {'ok  ' if r.passed else 'FAIL'} {r.name}: {r.text}" for r in self.rows]
        return "\n".join(lines)


class Timeline:
    """Executes [[timeline]] steps in order as a tick hook, and drives the RC signals."""

    def __init__(self, spec: ScenarioSpec):
        self.spec = spec
        self.steps = spec.timeline
        self.index = 0
        self.step_start_s = None     # when the current (blocking) step began
        self.blocked_until_s = None  # rc/replay with wait = true
        self.signals: dict[int, tuple[Signal, float]] = {}   # channel -> (bound signal, start s)
        self.replays: list[tuple[object, list[int], float, float, float]] = []
        self._seen = None            # (mode, armed) last noted
        self.problems: list[str] = []
        self.events: list[tuple[float, str]] = []

    @property
    def done(self) -> bool:
        return self.index >= len(self.steps)

    def __call__(self, sim) -> None:
        t = sim.time_us * 1e-6
        fc = sim.fc
        self._watch(fc, t)
        while self.index < len(self.steps) and self._advance(sim, t):
            pass
        if self.signals or self.replays:
            self._drive_rc(sim, t)
        self._seen = (fc.mode_num, fc.armed)   # the timeline's own changes are logged

    def _watch(self, fc, t: float) -> None:
        """Note mode and arming changes the FC made itself (failsafes, auto-disarm)."""
        seen = self._seen
        if seen is not None and (seen[0] != fc.mode_num or seen[1] != fc.armed):
            self.log_event(t, f"FC: now {fc.mode_name}, {'armed' if fc.armed else 'disarmed'}")

    def log_event(self, t: float, text: str, problem: bool = False) -> None:
        self.events.append((round(t, 6), text))
        if problem:
            self.problems.append(f"{text} at {t:.2f} s")

    def _advance(self, sim, t: float) -> bool:
        """Run the current step if it is due; True when it finished (go on to the next)."""
        step = self.steps[self.index]
        if step["at_s"] is not None and t + 1e-9 < step["at_s"]:
            return False
        where = f"timeline[{self.index}]"
        if self.blocked_until_s is not None:
            if t + 1e-9 < self.blocked_until_s:
                return False
            self.blocked_until_s = None
            self.index += 1
            return True
        action = step["action"]
        if action == "wait":
            return self._wait(sim, t, step, where)
        if action == "arm":
            ok, reason = sim.arm(force=step["force"])
            self.log_event(t, f"{where} arm: {'armed' if ok else 'refused: ' + str(reason)}", not ok)
        elif action == "disarm":
            ok, reason = sim.disarm(force=step["force"])
            self.log_event(t, f"{where} disarm: {'disarmed' if ok else 'refused: ' + str(reason)}", not ok)
        elif action == "mode":
            ok, reason = sim.set_mode(step["mode"])
            self.log_event(t, f"{where} mode {MODES[step['mode']]}: "
                           f"{sim.fc.mode_name if ok else 'refused: ' + str(reason)}", not ok)
        elif action == "mission_start":
            ok, reason = sim.fc.modes[M.AUTO].mission_start(sim.fc)
            self.log_event(t, f"{where} mission start: {'started' if ok else 'refused: ' + str(reason)}", not ok)
        elif action == "set_param":
            for name, value in step["pairs"]:
                sim.params.set(name, value, source="scenario")
            self.log_event(t, f"{where} set " + ", ".join(f"{n}={v:g}" for n, v in step["pairs"]))
        elif action == "rc":
            length = self._start_rc(sim, t, step)
            if step["wait"] and length > 0:
                self.blocked_until_s = t + length
                return False
        elif action == "replay":
            length = self._start_replay(t, step)
            if step["wait"] and length > 0:
                self.blocked_until_s = t + length
                return False
        self.index += 1
        return True

    def _wait(self, sim, t: float, step: dict, where: str) -> bool:
        if self.step_start_s is None:
            self.step_start_s = t
        elapsed = t - self.step_start_s
        if step["for_s"] is not None:
            finished = elapsed + 1e-9 >= step["for_s"]
        else:
            finished = self._condition(sim, step)
            timeout = step["timeout_s"]
            if not finished and timeout is not None and elapsed + 1e-9 >= timeout:
                self.log_event(t, f"{where} wait until {self._condition_text(step)}: timed out after "
                            f"{timeout:g} s", problem=True)
                finished = True
            elif finished:
                self.log_event(t, f"{where} {self._condition_text(step)} after {elapsed:.2f} s")
        if finished:
            self.step_start_s = None
            self.index += 1
        return finished

    @staticmethod
    def _condition(sim, step: dict) -> bool:
        until = step["until"]
        if until == "altitude":
            alt = sim.altitude_m()
            return alt > step["above_m"] if step["above_m"] is not None else alt < step["below_m"]
        if until == "landed":
            return bool(sim.fc.land_complete) and bool(sim.plant.snap.on_ground)
        if until == "disarmed":
            return not sim.fc.armed
        if until == "armed":
            return bool(sim.fc.armed)
        if until == "mission_complete":
            return sim.fc.mission.state == "complete"
        return sim.fc.mode_num == step["mode"]

    @staticmethod
    def _condition_text(step: dict) -> str:
        if step["until"] == "altitude":
            return (f"altitude above {step['above_m']:g} m" if step["above_m"] is not None
                    else f"altitude below {step['below_m']:g} m")
        if step["until"] == "mode":
            return f"mode {MODES[step['mode']]}"
        return step["until"]

    def _start_rc(self, sim, t: float, step: dict) -> float:
        if step["sticks"] is not None:
            for stick, pwm in step["sticks"].items():
                self.signals[STICK_CHANNELS[stick]] = (Signal("constant", pwm=pwm), t)
            return 0.0
        ch = step["channel"]
        signal = from_table(step["signal"]).bind(sim.rc_channels[ch - 1])
        self.signals[ch] = (signal, t)
        self.replays = [(r, [c for c in chans if c != ch], *rest) for r, chans, *rest in self.replays]
        return signal.length_s()

    def _start_replay(self, t: float, step: dict) -> float:
        rec = self.spec.recordings[self.index]
        start = rec.start_s if step["time_offset_s"] is None else step["time_offset_s"]
        length = rec.end_s - start
        if step["duration_s"] is not None:
            length = min(length, step["duration_s"])
        for ch in step["channels"]:
            self.signals.pop(ch, None)
        self.replays.append((rec, list(step["channels"]), t, start, t + length))
        return length

    def _drive_rc(self, sim, t: float) -> None:
        """Write each signal's and replay's value; one that has reached its final value (a
        signal past its length_s, a replay past its end) is written this once more and dropped:
        the channel holds it, and the ticks after do nothing."""
        rc = sim.rc_channels
        done = []
        for ch, (signal, start) in self.signals.items():
            rc[ch - 1] = int(round(signal.value(t - start)))
            if t - start >= signal.length_s():
                done.append(ch)
        for ch in done:
            del self.signals[ch]
        for rec, chans, start, log_start, end in self.replays:
            log_t = log_start + min(t, end) - start
            for ch in chans:
                rc[ch - 1] = int(round(clamp_pwm(rec.value(ch, log_t))))
        if self.replays:
            self.replays = [r for r in self.replays if t < r[4]]


class Faults:
    """[[faults]]: change effect parameters or SIM_ params at their time (and undo after)."""

    def __init__(self, spec: ScenarioSpec, timeline: Timeline):
        self.pending = sorted(spec.faults, key=lambda f: f["at_s"])
        self.clears: list[tuple[float, dict, dict]] = []  # (time, fault, saved state)
        self.timeline = timeline

    def __call__(self, sim) -> None:
        t = sim.time_us * 1e-6
        while self.pending and t + 1e-9 >= self.pending[0]["at_s"]:
            fault = self.pending.pop(0)
            saved = self._apply(sim, fault)
            self.timeline.log_event(t, f"fault {fault['kind']}" + (f" motor {fault['motor']}" if fault["motor"] else ""))
            if fault["duration_s"] is not None:
                self.clears.append((fault["at_s"] + fault["duration_s"], fault, saved))
        for item in [c for c in self.clears if t + 1e-9 >= c[0]] if self.clears else ():
            self.clears.remove(item)
            self._clear(sim, item[1], item[2])
            self.timeline.log_event(t, f"fault {item[1]['kind']} cleared")

    @staticmethod
    def _mismatch(sim):
        return next(e for e in sim.plant.effects if e.name == "motor_mismatch")

    def _apply(self, sim, fault: dict) -> dict:
        kind = fault["kind"]
        if kind in ("motor_failure", "thrust_loss"):
            e = self._mismatch(sim)
            saved = {"fail_motor": e.fail_motor, "fail_factor": e.fail_factor}
            e.fail_motor, e.fail_factor = float(fault["motor"]), float(fault["factor"])
            return saved
        if kind == "gps_loss":
            saved = {"SIM_GPS_DISABLE": sim.params.get("SIM_GPS_DISABLE")}
            sim.params.set("SIM_GPS_DISABLE", 1, source="scenario")
            return saved
        # SIM_RC_FAIL 1: the FC gets no pulses (sim_faults.py); the timeline's radio goes on
        saved = {"SIM_RC_FAIL": sim.params.get("SIM_RC_FAIL")}
        sim.params.set("SIM_RC_FAIL", 1, source="scenario")
        return saved

    def _clear(self, sim, fault: dict, saved: dict) -> None:
        if fault["kind"] in ("motor_failure", "thrust_loss"):
            e = self._mismatch(sim)
            e.fail_motor, e.fail_factor = saved["fail_motor"], saved["fail_factor"]
        elif fault["kind"] == "gps_loss":
            sim.params.set("SIM_GPS_DISABLE", saved["SIM_GPS_DISABLE"], source="scenario")
        else:
            sim.params.set("SIM_RC_FAIL", saved["SIM_RC_FAIL"], source="scenario")


class Scenario:
    """A validated scenario, ready to run (as often as you like: each run starts afresh)."""

    def __init__(self, spec: ScenarioSpec):
        self.spec = spec

    @classmethod
    def from_file(cls, path: str | Path) -> "Scenario":
        return cls(load_scenario(path))

    @classmethod
    def from_dict(cls, doc: dict, source: str = "<dict>", base_dir: str | Path = ".") -> "Scenario":
        return cls(parse_scenario(doc, source, base_dir))

    @property
    def name(self) -> str:
        return self.spec.name

    def run(self, log_dir=None, speedup: float | None = None, seed: int | None = None,
            progress: bool = False) -> ScenarioResult:
        """Fly it. speedup None = as fast as possible; seed None = the file's seed."""
        from quad_sitl.loop import Pacer, Simulation

        spec = self.spec
        seed = spec.seed if seed is None else int(seed)
        pacer = Pacer(speedup)   # validates speedup before anything is written
        params = spec.build_params()
        logger = None
        if log_dir is not None:
            from quad_sitl.logs.flight_logger import FlightLogger
            try:
                logger = FlightLogger(log_dir, params, spec.vehicle, seed)
            except OSError as exc:
                raise InputError("--log-dir", None, str(log_dir), f"a writable directory ({exc.strerror})") from None
        sim = Simulation(spec.vehicle, params, seed=seed, logger=logger, initial_state=spec.initial)
        if spec.mission is not None:
            sim.fc.mission.replace(spec.mission)
        timeline = Timeline(spec)
        faults = Faults(spec, timeline)
        sim.tick_hooks += [faults, timeline] if spec.faults else [timeline]   # no faults: no per-tick hook
        expectations = [EXPECTATIONS[e["kind"]](e) for e in spec.expect]
        trace = Trace(expectations)
        end_us = int(round(spec.duration_s * 1e6))
        wall0 = time.perf_counter()
        diverged = None
        next_progress = 0.0
        try:
            # The timeline first runs after the first tick, once the FC has booted (read its
            # mode switch), as a ground station's commands would arrive.
            pacer.pace(sim.time_us)
            while sim.time_us < end_us:
                sim.tick()
                if trace.record(sim):             # far out: check for a divergence
                    diverged = _diverged(trace.last())
                    if diverged:
                        break
                pacer.pace(sim.time_us)
                if progress and sim.time_us * 1e-6 >= next_progress:
                    next_progress += 5.0
                    _print_progress(sim, trace.last())
                if timeline.done and not sim.fc.armed:
                    break
        finally:
            trace.flush()
            sim.close()
        wall = time.perf_counter() - wall0
        rows = [_row(e) for e in expectations]
        if not timeline.done:
            step = timeline.index
            timeline.problems.append(f"timeline[{step}] ({spec.timeline[step]['action']}) not reached or "
                                     f"not finished by the end of the run at {sim.time_s:.2f} s")
        n = len(spec.timeline)
        rows.append(Row("timeline", "timeline", not timeline.problems, len(timeline.problems), 0, "problems",
                        "; ".join(timeline.problems) or f"all {n} steps done"))
        if diverged:
            rows.append(Row("sim", "sim", False, None, None, "", diverged))
        return ScenarioResult(
            name=spec.name, source=spec.source, passed=all(r.passed for r in rows), rows=rows,
            sim_time_s=sim.time_s, wall_time_s=wall, speedup=pacer.achieved(sim.time_us),
            log_path=str(logger.path) if logger is not None else None, seed=seed,
            events=timeline.events)


def _diverged(sample) -> str | None:
    if abs(sample.alt_m) < DIVERGED_M and math.hypot(sample.pn, sample.pe) < DIVERGED_M:
        return None
    return f"plant state diverged at {sample.t_s:.2f} s (alt {sample.alt_m:.3g} m)"


def _print_progress(sim, sample) -> None:
    print(f"  t={sample.t_s:6.1f} s  alt={sample.alt_m + 0.0:6.2f} m  {sim.fc.mode_name:<9} "
          f"{'armed' if sim.fc.armed else 'disarmed'}", file=sys.stderr)


def _row(e) -> Row:
    passed, measured, limit, text = e.result()
    return Row(e.name, e.kind, bool(passed), measured, limit, e.units, text)


def run_scenario(path_or_dict, log_dir=None, speedup: float | None = None, seed: int | None = None,
                 progress: bool = False) -> ScenarioResult:
    """Load (a path, or a dict as parsed from TOML), validate and run a scenario."""
    if isinstance(path_or_dict, dict):
        scenario = Scenario.from_dict(path_or_dict)
    else:
        scenario = Scenario.from_file(path_or_dict)
    return scenario.run(log_dir=log_dir, speedup=speedup, seed=seed, progress=progress)
