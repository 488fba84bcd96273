#!/usr/bin/env python3
"""What `quad-sitl run` costs per tick beyond the bare Simulation tick (link, telemetry, pacing).

The flight of ``/work/shared/ardupilot-sitl/side_by_side.py``: one pymavlink ground station (a
separate process) stops every stream, asks SYSTEM_TIME and GLOBAL_POSITION_INT at 10 Hz, arms
in GUIDED, takes off to 10 m and then only reads. The `run` loop is built in this process from
the real ``quad-sitl run --speedup max`` arguments (400 Hz DataFlash log on). Once it hovers,
blocks of --block-s sim seconds alternate, --rounds times:

- ``run``: the loop `quad-sitl run` runs (server tick hook, pacing and reboot checks);
- ``bare``: ``Simulation.tick`` with the server's hook taken out (the client sees a pause);
- ``hook``: the server's tick hook alone, in ``thread_time`` calls, minus what those calls cost
  (an empty wrapper, ``clock``): the link's CPU per tick, free of the load's noise.

Each block is timed in CPU time of this thread (``time.thread_time``); medians over the rounds.
``run - bare`` also holds the loop's own checks, but on a loaded machine its noise is several us. ``--profile`` also
prints a cProfile of one more run block, restricted to what is outside Simulation's own stages.

    python tools/bench_link.py [--rounds 5] [--block-s 10] [--profile] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import select
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TICK_S = 0.0025
HOVER_ALT_MM = 9500
BOOT_LIMIT_S = 240.0        # sim seconds to reach the hover (GUIDED arming waits for the EKF's GPS)


def client(port: int) -> int:
    """The ground station: side_by_side.py's set-up, then reading until stdin closes; prints
    the SYSTEM_TIME rate it saw in sim time (a check that the link kept its timing)."""
    from pymavlink import mavutil

    ML = mavutil.mavlink
    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=250, autoreconnect=False)
    if not m.wait_heartbeat(timeout=60):
        print("error: no heartbeat", flush=True)
        return 1
    ts, tc = m.target_system, m.target_component
    m.mav.request_data_stream_send(ts, tc, ML.MAV_DATA_STREAM_ALL, 0, 0)
    for mid in (ML.MAVLINK_MSG_ID_SYSTEM_TIME, ML.MAVLINK_MSG_ID_GLOBAL_POSITION_INT):
        m.mav.command_long_send(ts, tc, ML.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mid, 100000, 0, 0, 0, 0, 0)
    guided = m.mode_mapping()["GUIDED"]
    while True:                              # until the EKF lets it arm
        m.mav.set_mode_send(ts, ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, guided)
        m.mav.command_long_send(ts, tc, ML.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=2)
        if a and a.command == ML.MAV_CMD_COMPONENT_ARM_DISARM and a.result == 0:
            break
        time.sleep(0.2)
    m.mav.command_long_send(ts, tc, ML.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 10)
    while True:
        g = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        if g is not None and g.relative_alt > HOVER_ALT_MM:
            break
    print("hover", flush=True)
    stamps = []
    while not select.select([sys.stdin], [], [], 0)[0]:
        msg = m.recv_match(type="SYSTEM_TIME", blocking=True, timeout=0.2)
        if msg is not None:
            stamps.append(msg.time_boot_ms)
    span_s = (stamps[-1] - stamps[0]) / 1000 if len(stamps) > 1 else 0.0
    print(json.dumps({"system_time_msgs": len(stamps), "sim_span_s": span_s}), flush=True)
    return 0


def make_runner(state_dir: str):
    from quad_sitl.cli import main as cli_main
    from quad_sitl.cli.run import Runner

    args = cli_main.build_parser().parse_args(
        ["run", "--speedup", "max", "--out", "none", "--master", "tcpin:127.0.0.1:0",
         "--state-dir", state_dir, "--wipe", "--quiet"])
    return Runner(args)


def run_ticks(runner, ticks: int) -> None:
    """``Runner.run_ticks``; for a tree from before it (--ref-style comparisons run this file
    against an older checkout), the body of its old loop."""
    if hasattr(runner, "run_ticks"):
        runner.run_ticks(ticks)
        return
    for _ in range(ticks):
        sim = runner.sim
        sim.tick()
        runner.pacer.pace(sim.time_us)
        if runner.server.reboot_requested:
            runner.reboot()


def start(runner) -> None:
    if hasattr(runner, "start"):
        runner.start()
    else:
        from quad_sitl.loop import Pacer
        runner.pacer = Pacer(runner.speedup)


class HookClock:
    """A tick hook in ``thread_time`` calls: the CPU time of what it wraps (None: nothing, to
    measure the clock calls themselves), so the machine's load and preemption cancel."""

    def __init__(self, hook=None):
        self.hook, self.cpu_s = hook, 0.0

    def __call__(self, sim):
        t0 = time.thread_time()
        if self.hook is not None:
            self.hook(sim)
        self.cpu_s += time.thread_time() - t0


def timed_block(runner, ticks: int, kind: str) -> float:
    """CPU us per tick of ``ticks`` ticks: ``run`` (Runner.run_ticks), ``bare`` (Simulation.tick
    without the server's hook), ``hook`` (the server's hook alone, in HookClock), ``clock``
    (an empty HookClock: what the clock calls cost)."""
    sim, hook = runner.sim, runner.server.tick
    if kind == "run":
        t0 = time.thread_time()
        run_ticks(runner, ticks)
        return (time.thread_time() - t0) / ticks * 1e6
    i = sim.tick_hooks.index(hook)
    clock = HookClock(hook if kind == "hook" else None)
    if kind == "bare":
        del sim.tick_hooks[i]
    else:
        sim.tick_hooks[i] = clock
    tick = sim.tick
    t0 = time.thread_time()
    for _ in range(ticks):
        tick()
    took = time.thread_time() - t0
    if kind == "bare":
        sim.tick_hooks.insert(i, hook)
    else:
        sim.tick_hooks[i] = hook
    return (clock.cpu_s if kind in ("hook", "clock") else took) / ticks * 1e6


def profile_block(runner, ticks: int) -> None:
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    run_ticks(runner, ticks)
    prof.disable()
    st = pstats.Stats(prof)
    st.sort_stats("cumulative")
    print("\ncProfile of one run block (cumulative, link and loop only):")
    st.print_stats(r"quad_sitl/(link|cli)|socket|select|struct|pymavlink", 30)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--block-s", type=float, default=10.0, help="sim seconds per timed block")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--client", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.client is not None:
        return client(a.client)
    with tempfile.TemporaryDirectory(prefix="bench-link-") as wd:
        runner = make_runner(wd)
        port = runner.server.endpoints[0].port
        gcs = subprocess.Popen([sys.executable, __file__, "--client", str(port)], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True)
        try:
            start(runner)
            while not select.select([gcs.stdout], [], [], 0)[0]:      # boot, arm, climb
                run_ticks(runner, 40)
                if runner.sim.time_s > BOOT_LIMIT_S or gcs.poll() is not None:
                    print(f"error: no hover after {runner.sim.time_s:.0f} s of sim time", file=sys.stderr)
                    return 1
            line = gcs.stdout.readline().strip()
            if line != "hover":
                print(f"error: ground station said {line!r}", file=sys.stderr)
                return 1
            ticks = int(round(a.block_s / TICK_S))
            run_ticks(runner, ticks)                                  # settle
            sim0 = runner.sim.time_s
            kinds = ("run", "bare", "hook", "clock")
            rows = [{k: timed_block(runner, ticks, k) for k in kinds} for _ in range(a.rounds)]
            if a.profile:
                profile_block(runner, ticks)
            gcs.stdin.close()
            seen = json.loads(gcs.stdout.readline())
        finally:
            if gcs.poll() is None:
                gcs.stdin.close() if not gcs.stdin.closed else None
                try:
                    gcs.wait(10)
                except subprocess.TimeoutExpired:
                    gcs.kill()
            runner.finish() if hasattr(runner, "finish") else (runner.server.close(), runner.sim.close())
    med = {k: statistics.median(r[k] for r in rows) for k in ("run", "bare", "hook", "clock")}
    hook_us = statistics.median(r["hook"] - r["clock"] for r in rows)
    out = {"run_us_per_tick": med["run"], "bare_us_per_tick": med["bare"],
           "run_minus_bare_us": statistics.median(r["run"] - r["bare"] for r in rows),
           "server_hook_cpu_us_per_tick": hook_us, "rounds": rows, "hover_from_sim_s": sim0,
           "client": seen, "load_avg": os.getloadavg()}
    if a.json:
        print(json.dumps(out))
    else:
        for i, r in enumerate(rows):
            print(f"round {i}: run {r['run']:6.2f} us/tick, bare Simulation.tick {r['bare']:6.2f}, "
                  f"server hook {r['hook'] - r['clock']:5.2f} (its clock calls {r['clock']:4.2f})")
        print(f"median: run {med['run']:.2f} us/tick, bare {med['bare']:.2f}, run - bare "
              f"{out['run_minus_bare_us']:.2f}; server hook {hook_us:.2f} us/tick of CPU (load "
              f"{os.getloadavg()[0]:.1f}); the client got {seen['system_time_msgs']} SYSTEM_TIME in "
              f"{seen['sim_span_s']:.1f} s of sim time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
