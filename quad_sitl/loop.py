"""Lockstep scheduler: the ordered 400 Hz tick over the 1200 Hz plant.

Sim time is integer microseconds and never reads the wall clock. Pacing to a speedup
is a separate object (Pacer) that sleeps off the difference, like ArduPilot's
sleep-debt pacer in SIM_Aircraft.
"""

from __future__ import annotations

import math
import random
import time

from quad_sitl.errors import InputError
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.plant import Plant
from quad_sitl.vehicle import Vehicle, load_vehicle

CONTROL_RATE_HZ = 400
CONTROL_PERIOD_US = 1_000_000 // CONTROL_RATE_HZ


def derive_seed(seed: int, label: str) -> int:
    """Independent, deterministic child seed per component (no global RNG)."""
    h = 1469598103934665603
    for ch in f"{seed}:{label}".encode():
        h = ((h ^ ch) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def build_effects(vehicle: Vehicle, seed: int):
    return [REGISTRY[name](rng=random.Random(derive_seed(seed, "effect:" + name)), **params)
            for name, params in vehicle.effects.items()]


class Simulation:
    """Vehicle + sensors + flight controller, stepped in lockstep.

    ``tick()`` runs one 400 Hz control period: sensors -> FC (estimator, mode, control,
    mixer, PWM) -> SIM_RATE_HZ/400 plant steps -> logger -> tick hooks.
    """

    def __init__(self, vehicle: Vehicle | str | None = None, params=None, seed: int = 0,
                 logger=None, initial_state: dict | None = None):
        from quad_sitl.fc.controller import FlightController
        from quad_sitl.params.store import ParamStore
        from quad_sitl.sim.sensors import SensorSuite
        from quad_sitl.sim.sim_faults import SimFaults

        if not isinstance(vehicle, Vehicle):
            vehicle = load_vehicle(vehicle)
        self.vehicle = vehicle
        self.params = params if params is not None else ParamStore()
        self.seed = int(seed)
        rate = int(self.params.get("SIM_RATE_HZ"))
        self.physics_rate_hz = rate
        # a multiple of 400 Hz runs the same number of steps every tick; any other rate runs
        # the steps that fall due in the tick (1000 Hz: 2, 3, 2, 3, ...), as ArduPilot's 400 Hz
        # scheduler does over SITL's fixed physics step
        self.substeps = rate // CONTROL_RATE_HZ if rate % CONTROL_RATE_HZ == 0 else None
        self.physics_dt_s = 1.0 / rate
        self.plant = Plant(vehicle, build_effects(vehicle, self.seed))
        if initial_state:
            self.plant.set_state(**initial_state)
        self.sim_faults = SimFaults(self.params, self.plant, derive_seed(self.seed, "sim_faults") & 0x7FFFFFFF)
        self.sensors = SensorSuite(vehicle, self.params, derive_seed(self.seed, "sensors") & 0x7FFFFFFF)
        notch = self.sensors.notch           # configured at boot (INS_HNTCH_ENABLE needs a reboot)
        self._notch = notch if notch.enabled else None
        home = (vehicle.home_lat_deg, vehicle.home_lon_deg, vehicle.home_alt_m)
        self.fc = FlightController(self.params, home=home)
        # RC in (us): sticks centred, throttle low, mode switch at position 1.
        self.rc_channels = [1500, 1500, 1000, 1500, 1000] + [1500] * 11
        self.time_us = 0
        self.logger = logger
        self.tick_hooks = []
        self.fc_sinks = []
        self.frame = None
        self._fc_pwm_us = None       # the FC's PWM when a SIM_ENGINE fault scales what the ESC gets
        if logger is not None:
            self.add_fc_sink(logger.fc_events)

    # --- the tick ----------------------------------------------------------------------
    def tick(self) -> None:
        t = self.time_us
        self.frame = frame = self.sensors.sample(t, self.plant)
        pwm = self.fc.update(t, frame, self._rc_seen_by_fc())
        if self._notch is not None:         # the vehicle moves the gyro notch (update_dynamic_notch)
            self._notch.track(t, self.fc.motors.throttle_out, self.plant.snap.omega_rad_s)
        self._publish_fc_queues()
        t_end = t + CONTROL_PERIOD_US
        self.plant.control_tick(self._esc_pwm(pwm), self.physics_dt_s, self.substeps or self._steps_due(), t_end)
        self.time_us = t_end
        if self.logger is not None:
            self.logger.tick(self)
        for hook in self.tick_hooks:
            hook(self)
            self._publish_fc_queues()  # a hook may arm, change mode, ...

    def _rc_seen_by_fc(self) -> list:
        faults = self.sim_faults
        return self.rc_channels if faults.quiet or not faults.rc_fail else faults.rc_seen_by_fc(self.rc_channels)

    def _esc_pwm(self, pwm) -> list:
        """What a SIM_ fault does between the FC's output and the physics: the ESC input (the
        FC's PWM unless SIM_ENGINE_FAIL/MUL scales one), the wind at the vehicle's height, the
        shove and twist."""
        faults = self.sim_faults
        if faults.quiet:
            self._fc_pwm_us = None
            return pwm
        if faults.wind_effect is not None:
            faults.update_wind()
        if faults.push is not None:
            faults.update_push(self.time_us)
        if faults.engine is None:
            self._fc_pwm_us = None
            return pwm
        self._fc_pwm_us = [float(round(p)) for p in pwm]
        return faults.esc_pwm(pwm)

    def _steps_due(self) -> int:
        """Physics steps whose time falls in this tick (SIM_RATE_HZ not a multiple of 400)."""
        rate, t = self.physics_rate_hz, self.time_us
        return ((t + CONTROL_PERIOD_US) * rate) // 1_000_000 - (t * rate) // 1_000_000

    def add_fc_sink(self, sink) -> None:
        """sink(fc, time_us) is called whenever the FC has queued messages, events, mode
        changes, errors or ARM records; the queues are emptied after every sink has run."""
        self.fc_sinks.append(sink)

    def _publish_fc_queues(self) -> None:
        fc = self.fc
        if not (fc.messages or fc.events or fc.mode_changes or fc.errors or fc.arm_records):
            return  # the usual tick: no tuple, no any()
        queues = (fc.messages, fc.events, fc.mode_changes, fc.errors, fc.arm_records)
        for sink in self.fc_sinks:
            sink(fc, self.time_us)
        for queue in queues:
            queue.clear()

    def run_for(self, seconds: float) -> None:
        end = self.time_us + int(round(seconds * 1e6))
        while self.time_us < end:
            self.tick()

    def run_until(self, predicate, timeout_s: float) -> bool:
        """Tick until predicate(sim) is true; False on sim-time timeout."""
        end = self.time_us + int(round(timeout_s * 1e6))
        while self.time_us < end:
            if predicate(self):
                return True
            self.tick()
        return bool(predicate(self))

    # --- convenience for scripts and tests ---------------------------------------------
    @property
    def time_s(self) -> float:
        return self.time_us * 1e-6

    def set_rc(self, channel: int, pwm_us: int) -> None:
        self.rc_channels[channel - 1] = int(pwm_us)

    def arm(self, force: bool = False):
        return self.fc.arm(force=force, method="scenario")

    def disarm(self, force: bool = False):
        return self.fc.disarm(force=force, reason="scenario")

    def set_mode(self, mode):
        return self.fc.set_mode(mode, reason="scenario")

    @property
    def servo_out_us(self) -> list:
        """The FC's motor outputs (us) as SERVO_OUTPUT_RAW and RCOU report them: what the ESCs
        get, unless SIM_ENGINE_FAIL/MUL scales one of those."""
        return self.plant.snap.pwm_us if self._fc_pwm_us is None else self._fc_pwm_us

    def altitude_m(self) -> float:
        return -self.plant.snap.pd

    def close(self) -> None:
        if self.logger is not None:
            self.logger.close()


class Pacer:
    """Sleep so sim time advances at ``speedup`` x wall time (None = flat out)."""

    def __init__(self, speedup: float | None):
        if speedup is not None and (not math.isfinite(speedup) or speedup <= 0):
            raise InputError("--speedup", None, speedup, "a positive number or 'max'")
        self.speedup = speedup
        self.wall_start = time.perf_counter()
        self.sim_start_us = None

    def pace(self, sim_time_us: int) -> None:
        if self.sim_start_us is None:
            self.sim_start_us = sim_time_us
            self.wall_start = time.perf_counter()
            return
        if self.speedup is None:
            return
        target_wall = (sim_time_us - self.sim_start_us) * 1e-6 / self.speedup
        ahead = target_wall - (time.perf_counter() - self.wall_start)
        if ahead > 0.002:
            time.sleep(ahead)
        elif ahead < -0.1:
            # Too far behind (slow machine): forget the debt rather than sprint later.
            self.wall_start = time.perf_counter() - target_wall - 0.1

    def achieved(self, sim_time_us: int) -> float:
        if self.sim_start_us is None:
            return 0.0
        wall = time.perf_counter() - self.wall_start
        return (sim_time_us - self.sim_start_us) * 1e-6 / wall if wall > 0 else float("inf")
