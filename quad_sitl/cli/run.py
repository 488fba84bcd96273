"""`quad-sitl run`: the vehicle with MAVLink links, like ArduPilot SITL plus MAVProxy's outputs.

Defaults as ``sim_vehicle.py``: listen on TCP 127.0.0.1:5760 (SERIAL0, channel 0) and send to
UDP 127.0.0.1:14550 (where Mission Planner / QGC listen). Parameters persist in
``--state-dir`` (``--wipe`` forgets them, ``--defaults`` files supply defaults that saved values
override). A DataFlash log is written to ``--log-dir`` (default ``<state-dir>/logs``).
SIGINT/SIGTERM stop cleanly (logs and pending parameter saves flushed, exit 0). ``server.request_reboot()`` (sent by
MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN) rebuilds the vehicle from the saved params; links stay up.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from mavlink_defs.params import group
from quad_sitl.errors import EXIT_BAD_INPUT, EXIT_OK, InputError

DEFAULT_OUT = "udpout:127.0.0.1:14550"
DEFAULT_MASTER = "tcpin:127.0.0.1:5760"
DEFAULT_STATE_DIR = "quad_sitl_state"
KNOWN_PREFIXES = ("udpout:", "udpin:", "udp:", "tcpin:", "tcp:", "serial:", "/")
PANEL_EVERY_TICKS = 100
SPEEDUP_PARAMS = group("SIM_SPEEDUP")      # what _follow_speedup reads


def parse_speedup(text: str):
    """A positive number, or 'max' (None: never sleep)."""
    if str(text).lower() == "max":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a positive number or 'max'") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a positive number or 'max'")
    return v


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `run`; main.py dispatches through args.func."""
    p = subparsers.add_parser("run", help="run the simulated copter with MAVLink links (SITL)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--vehicle", metavar="NAME|PATH", default=None, help="built-in vehicle name or vehicle TOML file")
    p.add_argument("--speedup", metavar="N|max", type=parse_speedup, default=1.0,
                   help="sim time / wall time (default 1; 'max' = as fast as possible)")
    p.add_argument("--out", metavar="ENDPOINT", action="append", default=None,
                   help=f"send telemetry there (repeatable; default {DEFAULT_OUT}; 'none' for no output; "
                        "bare HOST:PORT = udpout)")
    p.add_argument("--master", metavar="ENDPOINT", action="append", default=None,
                   help=f"listen/connect for ground stations (repeatable; default {DEFAULT_MASTER}; 'none'; "
                        "bare HOST:PORT = udpin)")
    p.add_argument("--bind", metavar="HOST", default=None,
                   help="address every listener binds (default: as in the endpoint, else 127.0.0.1)")
    p.add_argument("--state-dir", metavar="DIR", default=DEFAULT_STATE_DIR,
                   help=f"saved parameters and signing key (default ./{DEFAULT_STATE_DIR})")
    p.add_argument("--wipe", action="store_true", help="forget saved parameters first (ArduPilot -w)")
    p.add_argument("--defaults", metavar="FILE", action="append", default=[],
                   help="parameter defaults file (repeatable; saved values still win)")
    p.add_argument("--mission", metavar="FILE", default=None,
                   help="QGC WPL 110 mission file stored at start (replaces the saved mission)")
    p.add_argument("--log-dir", metavar="DIR", default=None, help="DataFlash log directory (default <state-dir>/logs)")
    p.add_argument("--no-log", action="store_true", help="do not write a DataFlash log")
    p.add_argument("--seed", metavar="N", type=int, default=0, help="random seed of sensors and effects (default 0)")
    p.add_argument("--duration-s", metavar="S", type=float, default=None, help="stop after S seconds of sim time")
    p.add_argument("--signing-key", metavar="FILE", default=None,
                   help="MAVLink2 signing key: file of 32 bytes or 64 hex digits (default <state-dir>/signing.key if present)")
    p.add_argument("--require-signing", action="store_true",
                   help="refuse unsigned MAVLink input on the first --master link too (needs a key; with a key "
                        "every other link refuses it anyway, as ArduPilot does off its first port)")
    p.add_argument("--quiet", action="store_true", help="no status panel and no start/stop lines")
    p.set_defaults(func=run)
    return p


def _endpoint_list(values, default: str, bare_kind: str) -> list[str]:
    specs = [default] if not values else [v for v in values if v.lower() != "none"]
    return [s if s.startswith(KNOWN_PREFIXES) or s.upper().startswith("COM") else f"{bare_kind}:{s}" for s in specs]


class Runner:
    """Builds params, simulation, logger and MAVLink server; owns the paced loop and reboots."""

    def __init__(self, args):
        from quad_sitl.link.server import MavlinkServer
        from quad_sitl.link.signing import KEY_FILE
        from quad_sitl.vehicle import load_vehicle

        self.args = args
        self.speedup = args.speedup
        if args.duration_s is not None and not (math.isfinite(args.duration_s) and args.duration_s > 0):
            raise InputError("--duration-s", None, args.duration_s, "a positive number of seconds")
        from quad_sitl.link.endpoints import parse_endpoint

        specs = (_endpoint_list(args.master, DEFAULT_MASTER, "udpin")
                 + _endpoint_list(args.out, DEFAULT_OUT, "udpout"))
        for spec in specs:                      # malformed endpoints fail before anything is built
            parse_endpoint(spec, bind_host=args.bind)
        self.vehicle = load_vehicle(args.vehicle)
        mission = None
        if args.mission is not None:            # a bad file fails before anything is built
            from quad_sitl.fc import mission_file
            mission = mission_file.read(args.mission)
        self.state_dir = Path(args.state_dir)
        self.log_dir = None if args.no_log else Path(args.log_dir) if args.log_dir else self.state_dir / "logs"
        self.params = self._make_params(wipe=args.wipe)
        from quad_sitl.warm_up import warm_up

        took = warm_up()                    # compile before the links open, not at the first arm
        if took > 3.0 and not args.quiet:
            print(f"quad-sitl run: compiled the flight kernels in {took:.0f} s (first run on this machine; "
                  "cached from now on)", flush=True)
        self.sim = self._make_sim()
        key = args.signing_key
        if key is None and (self.state_dir / KEY_FILE).exists():
            key = str(self.state_dir / KEY_FILE)
        try:
            self.server = MavlinkServer(self.sim, specs, signing_key=key, require_signing=args.require_signing,
                                        bind_host=args.bind, state_dir=self.state_dir)
        except Exception:
            self.sim.close()
            raise
        if mission is not None:
            self.server.protocol("mission").store(mission)
        self.stop_reason = None
        self.params.subscribe_group(SPEEDUP_PARAMS, self._follow_speedup)
        self._speedup_param = float(self.params.get("SIM_SPEEDUP"))
        self.reboots = 0
        self.pacer = None

    def _make_params(self, wipe: bool):
        from quad_sitl.params.files import load_param_file
        from quad_sitl.params.store import ParamStore

        try:
            params = ParamStore(state_dir=self.state_dir)
        except OSError as e:
            raise InputError("--state-dir", None, str(self.state_dir), f"a writable directory ({e.strerror})") from None
        if wipe:
            params.wipe()
        for path in self.args.defaults:
            if not Path(path).is_file():
                raise InputError("--defaults", None, path, "an existing parameter file")
            params.warnings.extend(load_param_file(params, path, as_defaults=True).warnings)
        if not self.args.quiet:
            for w in params.warnings:
                print(f"warning: {w}", file=sys.stderr)
        return params

    def _make_sim(self):
        from quad_sitl.loop import Simulation

        logger = None
        if self.log_dir is not None:
            from quad_sitl.logs.flight_logger import FlightLogger
            logger = FlightLogger(self.log_dir, self.params, self.vehicle, seed=self.args.seed)
        return Simulation(self.vehicle, self.params, seed=self.args.seed, logger=logger)

    @property
    def log_path(self):
        logger = getattr(self.sim, "logger", None)
        return getattr(logger, "path", None)

    def reboot(self) -> None:
        """Rebuild params (from disk), simulation and FC; the links and their peers stay."""
        self.sim.close()
        self.params.close()                     # pending debounced sets reach the disk first
        self.params = self._make_params(wipe=False)
        self.params.subscribe_group(SPEEDUP_PARAMS, self._follow_speedup)
        self.sim = self._make_sim()
        self.server.attach(self.sim)
        self.reboots += 1
        from quad_sitl.loop import Pacer
        self.pacer = Pacer(self.speedup)

    def _follow_speedup(self) -> None:
        """SIM_SPEEDUP set (PARAM_SET, a defaults file at a reboot): pace to it from now on.
        At start --speedup wins, as ArduPilot's command-line --speedup does."""
        value = float(self.params.get("SIM_SPEEDUP"))
        if value != self._speedup_param:
            self._speedup_param = value
            from quad_sitl.loop import Pacer
            self.speedup = value
            self.pacer = Pacer(value)

    def _on_signal(self, signum, frame) -> None:
        if self.stop_reason is not None:      # second signal: stop waiting for the loop
            raise KeyboardInterrupt
        self.stop_reason = signal.Signals(signum).name

    def loop(self) -> int:
        from quad_sitl.loop import Pacer

        a = self.args
        self.pacer = Pacer(self.speedup)
        panel = None
        if not a.quiet and sys.stdout.isatty():
            from quad_sitl.cli.status_panel import StatusPanel
            panel = StatusPanel(self)
            panel.start()
        elif not a.quiet:
            print(f"quad-sitl run: {self.vehicle.name}, links "
                  + ", ".join(ep.describe() for ep in self.server.endpoints)
                  + (f", log {self.log_path}" if self.log_path else ""), flush=True)
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        end_us = None if a.duration_s is None else int(round(a.duration_s * 1e6))
        n = 0
        try:
            while self.stop_reason is None:
                sim = self.sim
                sim.tick()
                self.pacer.pace(sim.time_us)
                if self.server.reboot_requested:
                    self.reboot()
                    end_us = None if end_us is None else max(end_us - sim.time_us, 0)
                if end_us is not None and self.sim.time_us >= end_us:
                    self.stop_reason = "duration"
                n += 1
                if panel is not None and n % PANEL_EVERY_TICKS == 0:
                    panel.maybe_refresh()
        except KeyboardInterrupt:
            self.stop_reason = self.stop_reason or "SIGINT"
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            if panel is not None:
                panel.stop()
            achieved = self.pacer.achieved(self.sim.time_us)
            self.server.close()
            self.sim.close()
            self.params.close()
        if not a.quiet:
            target = "max" if self.speedup is None else f"{self.speedup:g}x"
            print(f"quad-sitl run: stopped ({self.stop_reason}) at {self.sim.time_s:.2f} s sim time, "
                  f"speed {achieved:.1f}x (target {target})"
                  + (f", log {self.log_path}" if self.log_path else ""), flush=True)
        return EXIT_OK


def run(args: argparse.Namespace) -> int:
    try:
        runner = Runner(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return runner.loop()
